/* FMI 3.0 co-simulation glue: translates FMI calls into instance.c, nothing else. */
#include <stdlib.h>
#include <string.h>
#include "fmi3Functions.h"
#include "instance.h"

typedef struct {
    Instance *inst;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} Fmi3Env;

static void log_fmi3(void *env, const char *instance, int error, const char *category, const char *message)
{
    Fmi3Env *e = env;
    if (e->log) e->log(e->env, error ? fmi3Error : fmi3OK, category, message);
}

#define INST(c) (((Fmi3Env *)(c))->inst)
static fmi3Status status(Status s) { return s == STATUS_OK ? fmi3OK : fmi3Error; }
static fmi3Status unsupported(fmi3Instance c, const char *what)
{
    instance_logf(INST(c), 1, "%s is not supported by this FMU", what);
    return fmi3Error;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String categories[])
{
    INST(c)->debug = on;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources,
                                          fmi3Boolean visible, fmi3Boolean logging,
                                          fmi3InstanceEnvironment env, fmi3LogMessageCallback log)
{
    if (log) log(env, fmi3Error, "logStatusError", "FroBot supports co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources,
                                         fmi3Boolean visible, fmi3Boolean logging,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference required[], size_t nRequired,
                                         fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback update)
{
    if (token && strcmp(token, INSTANTIATION_TOKEN) != 0) {
        if (log) log(env, fmi3Error, "logStatusError", "instantiation token does not match this binary");
        return NULL;
    }
    Fmi3Env *e = calloc(1, sizeof *e);
    if (!e) return NULL;
    e->env = env;
    e->log = log;
    e->inst = instance_new(name, NUMBERING_FMI3, e, log_fmi3);
    if (!e->inst) { free(e); return NULL; }
    e->inst->debug = logging;
    return e;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String resources,
                                               fmi3Boolean visible, fmi3Boolean logging,
                                               fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                               fmi3ClockUpdateCallback clock, fmi3LockPreemptionCallback lock,
                                               fmi3UnlockPreemptionCallback unlock)
{
    if (log) log(env, fmi3Error, "logStatusError", "FroBot supports co-simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c)
{
    if (!c) return;
    instance_free(INST(c));
    free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDefined, fmi3Float64 tol,
                                       fmi3Float64 startTime, fmi3Boolean stopDefined, fmi3Float64 stopTime)
{
    INST(c)->model.v.time = startTime;
    return status(instance_enter_initialization(INST(c)));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { return status(instance_exit_initialization(INST(c))); }
fmi3Status fmi3EnterEventMode(fmi3Instance c) { return unsupported(c, "event mode"); }
fmi3Status fmi3Terminate(fmi3Instance c) { INST(c)->mode = MODE_TERMINATED; return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { return status(instance_reset(INST(c))); }

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 v[], size_t nv)
{
    return status(instance_get_float64(INST(c), vr, nvr, v, nv));
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 v[], size_t nv)
{
    return status(instance_set_float64(INST(c), vr, nvr, v, nv));
}
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 v[], size_t nv)
{
    return status(instance_get_int32(INST(c), vr, nvr, v, nv));
}
fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 v[], size_t nv)
{
    return status(instance_set_int32(INST(c), vr, nvr, v, nv));
}

/* The model has no variables of the other types. */
#define NO_VARIABLES_OF(TYPE, CTYPE)                                                                 \
fmi3Status fmi3Get##TYPE(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, CTYPE v[], size_t nv) \
{ return nvr == 0 ? fmi3OK : unsupported(c, "fmi3Get" #TYPE " (no such variables)"); }              \
fmi3Status fmi3Set##TYPE(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const CTYPE v[], size_t nv) \
{ return nvr == 0 ? fmi3OK : unsupported(c, "fmi3Set" #TYPE " (no such variables)"); }

NO_VARIABLES_OF(Float32, fmi3Float32)
NO_VARIABLES_OF(Int8, fmi3Int8)
NO_VARIABLES_OF(UInt8, fmi3UInt8)
NO_VARIABLES_OF(Int16, fmi3Int16)
NO_VARIABLES_OF(UInt16, fmi3UInt16)
NO_VARIABLES_OF(UInt32, fmi3UInt32)
NO_VARIABLES_OF(Int64, fmi3Int64)
NO_VARIABLES_OF(UInt64, fmi3UInt64)
NO_VARIABLES_OF(Boolean, fmi3Boolean)
NO_VARIABLES_OF(String, fmi3String)

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock v[])
{ return nvr == 0 ? fmi3OK : unsupported(c, "fmi3GetClock (no clocks)"); }
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock v[])
{ return nvr == 0 ? fmi3OK : unsupported(c, "fmi3SetClock (no clocks)"); }

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t sizes[], fmi3Binary v[], size_t nv)
{ return nvr == 0 ? fmi3OK : unsupported(c, "fmi3GetBinary (no such variables)"); }
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t sizes[], const fmi3Binary v[], size_t nv)
{ return nvr == 0 ? fmi3OK : unsupported(c, "fmi3SetBinary (no such variables)"); }

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t *n)
{ return unsupported(c, "variable dependencies"); }
fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent, size_t elementIndices[],
                                       fmi3ValueReference independents[], size_t independentElementIndices[],
                                       fmi3DependencyKind kinds[], size_t n)
{ return unsupported(c, "variable dependencies"); }

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state)
{ return status(instance_get_state(INST(c), state)); }
fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state)
{ return status(instance_set_state(INST(c), state)); }
fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state)
{ instance_free_state(state); return fmi3OK; }
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size)
{ *size = instance_state_size(); return fmi3OK; }
fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte bytes[], size_t size)
{ return status(instance_serialize_state(INST(c), state, (unsigned char *)bytes, size)); }
fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte bytes[], size_t size, fmi3FMUState *state)
{ return status(instance_deserialize_state(INST(c), (const unsigned char *)bytes, size, state)); }

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference u[], size_t nu,
                                        const fmi3ValueReference k[], size_t nk, const fmi3Float64 seed[],
                                        size_t ns, fmi3Float64 s[], size_t nsens)
{ return unsupported(c, "directional derivatives"); }
fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference u[], size_t nu,
                                    const fmi3ValueReference k[], size_t nk, const fmi3Float64 seed[],
                                    size_t ns, fmi3Float64 s[], size_t nsens)
{ return unsupported(c, "adjoint derivatives"); }

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) { return unsupported(c, "configuration mode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) { return unsupported(c, "configuration mode"); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 i[], fmi3IntervalQualifier q[])
{ return unsupported(c, "clocks"); }
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3UInt64 i[], fmi3UInt64 r[], fmi3IntervalQualifier q[])
{ return unsupported(c, "clocks"); }
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 s[])
{ return unsupported(c, "clocks"); }
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3UInt64 s[], fmi3UInt64 r[])
{ return unsupported(c, "clocks"); }
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 i[])
{ return unsupported(c, "clocks"); }
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 i[], const fmi3UInt64 r[])
{ return unsupported(c, "clocks"); }
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 s[])
{ return unsupported(c, "clocks"); }
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 s[], const fmi3UInt64 r[])
{ return unsupported(c, "clocks"); }
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) { return unsupported(c, "event mode"); }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *a, fmi3Boolean *b, fmi3Boolean *d,
                                    fmi3Boolean *e, fmi3Boolean *f, fmi3Float64 *g)
{ return unsupported(c, "event mode"); }

/* Model exchange functions: not supported (co-simulation only). */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { return unsupported(c, "model exchange"); }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSet, fmi3Boolean *enter, fmi3Boolean *term)
{ return unsupported(c, "model exchange"); }
fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) { return unsupported(c, "model exchange"); }
fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t n) { return unsupported(c, "model exchange"); }
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 d[], size_t n) { return unsupported(c, "model exchange"); }
fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 e[], size_t n) { return unsupported(c, "model exchange"); }
fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) { return unsupported(c, "model exchange"); }
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) { return unsupported(c, "model exchange"); }
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) { *n = 0; return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { *n = 0; return fmi3OK; }

fmi3Status fmi3EnterStepMode(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 v[], size_t nv)
{ return unsupported(c, "output derivatives"); }

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    Status s = instance_do_step(INST(c), t, h);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = INST(c)->model.v.time;
    return status(s);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clock, fmi3Float64 t)
{ return unsupported(c, "scheduled execution"); }
