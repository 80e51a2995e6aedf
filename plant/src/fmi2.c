/* FMI 2.0 co-simulation glue: translates FMI calls into instance.c, nothing else.
 * FMI 2 has no arrays: the CCD's pixels are the scalars ccd_0 .. ccd_127. */
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
#include "instance.h"

typedef struct {
    Instance *inst;
    fmi2CallbackFunctions callbacks;
} Fmi2Env;

static void log_fmi2(void *env, const char *instance, int error, const char *category, const char *message)
{
    Fmi2Env *e = env;
    if (e->callbacks.logger)
        e->callbacks.logger(e->callbacks.componentEnvironment, instance, error ? fmi2Error : fmi2OK,
                            category, "%s", message);
}

#define INST(c) (((Fmi2Env *)(c))->inst)
static fmi2Status status(Status s) { return s == STATUS_OK ? fmi2OK : fmi2Error; }
static fmi2Status unsupported(fmi2Component c, const char *what)
{
    instance_logf(INST(c), 1, "%s is not supported by this FMU", what);
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[])
{
    INST(c)->debug = on;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging)
{
    if (type != fmi2CoSimulation) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "FroBot supports co-simulation only");
        return NULL;
    }
    if (guid && strcmp(guid, INSTANTIATION_TOKEN) != 0) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "GUID does not match this binary");
        return NULL;
    }
    Fmi2Env *e = calloc(1, sizeof *e);
    if (!e) return NULL;
    if (functions) e->callbacks = *functions;
    e->inst = instance_new(name, NUMBERING_FMI2, e, log_fmi2);
    if (!e->inst) { free(e); return NULL; }
    e->inst->debug = logging;
    return e;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (!c) return;
    instance_free(INST(c));
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real startTime,
                               fmi2Boolean stopDefined, fmi2Real stopTime)
{
    INST(c)->model.v.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return status(instance_enter_initialization(INST(c))); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return status(instance_exit_initialization(INST(c))); }
fmi2Status fmi2Terminate(fmi2Component c) { INST(c)->mode = MODE_TERMINATED; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return status(instance_reset(INST(c))); }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{ return status(instance_get_float64(INST(c), vr, n, v, n)); }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[])
{ return status(instance_set_float64(INST(c), vr, n, v, n)); }
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
{ return status(instance_get_int32(INST(c), vr, n, v, n)); }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[])
{ return status(instance_set_int32(INST(c), vr, n, v, n)); }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
{ return n == 0 ? fmi2OK : unsupported(c, "fmi2GetBoolean (no such variables)"); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[])
{ return n == 0 ? fmi2OK : unsupported(c, "fmi2SetBoolean (no such variables)"); }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
{ return n == 0 ? fmi2OK : unsupported(c, "fmi2GetString (no such variables)"); }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[])
{ return n == 0 ? fmi2OK : unsupported(c, "fmi2SetString (no such variables)"); }

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{ return status(instance_get_state(INST(c), state)); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{ return status(instance_set_state(INST(c), state)); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{ instance_free_state(state); return fmi2OK; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{ *size = instance_state_size(); return fmi2OK; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{ return status(instance_serialize_state(INST(c), state, (unsigned char *)bytes, size)); }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{ return status(instance_deserialize_state(INST(c), (const unsigned char *)bytes, size, state)); }

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
{ return unsupported(c, "directional derivatives"); }

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[])
{ return unsupported(c, "input derivatives"); }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[])
{ return unsupported(c, "output derivatives"); }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{
    return status(instance_do_step(INST(c), t, h));
}
fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "asynchronous steps"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { return unsupported(c, "fmi2GetStatus"); }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v)
{
    if (s != fmi2LastSuccessfulTime) return unsupported(c, "this status kind");
    *v = INST(c)->model.v.time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { return unsupported(c, "fmi2GetIntegerStatus"); }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v)
{
    if (s != fmi2Terminated) return unsupported(c, "this status kind");
    *v = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { return unsupported(c, "fmi2GetStringStatus"); }
