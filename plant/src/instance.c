#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "instance.h"

Instance *instance_new(const char *name, Numbering numbering, void *log_env, LogFn log)
{
    Instance *inst = calloc(1, sizeof *inst);
    if (!inst) return NULL;
    model_set_defaults(&inst->model);
    inst->mode = MODE_INSTANTIATED;
    inst->numbering = numbering;
    inst->dirty = 1;
    snprintf(inst->name, sizeof inst->name, "%s", name ? name : "FroBot");
    inst->log_env = log_env;
    inst->log = log;
    return inst;
}

void instance_free(Instance *inst) { free(inst); }

void instance_logf(Instance *inst, int error, const char *fmt, ...)
{
    if (!inst->log || (!error && !inst->debug)) return;
    char message[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(message, sizeof message, fmt, ap);
    va_end(ap);
    inst->log(inst->log_env, inst->name, error, error ? "logStatusError" : "logAll", message);
}

static Status check_parameters(Instance *inst)
{
    const char *bad = model_check_parameters(&inst->model);
    if (!bad) return STATUS_OK;
    for (int k = 0; k < N_VARIABLES; k++) {
        const VarInfo *info = &VARIABLE_INFO[k];
        if (strcmp(info->name, bad) != 0) continue;
        double value = info->type == TYPE_INT32
            ? *(const int32_t *)((const char *)&inst->model.v + info->offset)
            : *(const double *)((const char *)&inst->model.v + info->offset);
        instance_logf(inst, 1, "parameter %s = %g is invalid: expected a finite value in [%g, %g]%s",
                      bad, value, info->min, info->max,
                      strcmp(bad, "wheel_direction") == 0 ? " and exactly +1 or -1" :
                      strcmp(bad, "phi_stop_min") == 0 ? " and below phi_stop_max" :
                      strcmp(bad, "phi_l0") == 0 || strcmp(bad, "phi_r0") == 0
                          ? " and between phi_stop_min and phi_stop_max (the leg's stops)" : "");
    }
    return STATUS_ERROR;
}

Status instance_enter_initialization(Instance *inst)
{
    if (inst->mode != MODE_INSTANTIATED) {
        instance_logf(inst, 1, "enter initialization mode: only allowed right after instantiation");
        return STATUS_ERROR;
    }
    inst->mode = MODE_INITIALIZATION;
    return STATUS_OK;
}

Status instance_exit_initialization(Instance *inst)
{
    if (inst->mode != MODE_INITIALIZATION) {
        instance_logf(inst, 1, "exit initialization mode: not in initialization mode");
        return STATUS_ERROR;
    }
    if (check_parameters(inst) != STATUS_OK) return STATUS_ERROR;
    model_initialize(&inst->model);
    inst->dirty = 0;
    inst->mode = MODE_STEP;
    return STATUS_OK;
}

Status instance_do_step(Instance *inst, double current_time, double step_size)
{
    if (inst->mode == MODE_ERROR) {
        instance_logf(inst, 1, "doStep: refused, the state went non-finite in an earlier step "
                      "(reset the instance or restore an FMU state)");
        return STATUS_ERROR;
    }
    if (inst->mode != MODE_STEP) {
        instance_logf(inst, 1, "doStep: not in step mode (initialize first)");
        return STATUS_ERROR;
    }
    if (!(step_size > 0) || !isfinite(step_size)) {
        instance_logf(inst, 1, "doStep: communication step size %g must be positive", step_size);
        return STATUS_ERROR;
    }
    if (fabs(current_time - inst->model.v.time) > 1e-9 * fmax(1.0, fabs(current_time))) {
        instance_logf(inst, 1, "doStep: currentCommunicationPoint %.9g does not match the FMU time %.9g",
                      current_time, inst->model.v.time);
        return STATUS_ERROR;
    }
    const double substeps = model_substeps(&inst->model, step_size);
    if (substeps > MODEL_MAX_SUBSTEPS) { /* refused before anything moves: the state is as it was */
        instance_logf(inst, 1, "doStep: a step of %g s needs %.3g substeps of max_substep = %g s, more "
                      "than the %.0e one doStep takes: use a smaller communication step",
                      step_size, substeps, inst->model.v.max_substep, MODEL_MAX_SUBSTEPS);
        return STATUS_ERROR;
    }
    inst->model.v.time = current_time;
    model_do_step(&inst->model, step_size);
    inst->dirty = 0;
    char names[256];
    const int bad = model_check_state(&inst->model, names, sizeof names);
    if (bad) {
        const Variables *p = &inst->model.v;
        inst->mode = MODE_ERROR;
        inst->model.v.time = current_time; /* the last time the state was good */
        instance_logf(inst, 1, "doStep from t = %.9g s to %.9g s: the model diverged, %d outputs not finite: "
                      "%s; inputs u_motor_l %g V, u_motor_r %g V, rudder %g rad, fin_l %g rad, fin_r %g rad, "
                      "brake %g", current_time, current_time + step_size, bad, names,
                      p->u_motor_l, p->u_motor_r, p->rudder, p->fin_l, p->fin_r, p->brake);
        return STATUS_ERROR;
    }
    return STATUS_OK;
}

Status instance_reset(Instance *inst)
{
    model_set_defaults(&inst->model);
    inst->mode = MODE_INSTANTIATED;
    inst->dirty = 1;
    return STATUS_OK;
}

/* --- access by value reference ------------------------------------------------------------ */

typedef struct {
    const VarInfo *info;
    void *data;   /* first element */
    size_t count; /* elements this reference covers */
} Ref;

static int resolve(Instance *inst, unsigned vr, Ref *ref)
{
    if (inst->numbering == NUMBERING_FMI2 && vr >= FMI2_CCD_VR_BASE && vr < FMI2_CCD_VR_BASE + CCD_PIXELS) {
        ref->info = &VARIABLE_INFO[VR_ccd];
        ref->data = &inst->model.v.ccd[vr - FMI2_CCD_VR_BASE];
        ref->count = 1;
        return 1;
    }
    if (vr >= N_VARIABLES) return 0;
    ref->info = &VARIABLE_INFO[vr];
    if (inst->numbering == NUMBERING_FMI2 && ref->info->count > 1) return 0;
    ref->data = (char *)&inst->model.v + ref->info->offset;
    ref->count = (size_t)ref->info->count;
    return 1;
}

static void refresh(Instance *inst)
{
    if (!inst->dirty) return;
    if (inst->mode == MODE_INITIALIZATION || inst->mode == MODE_INSTANTIATED) {
        if (model_check_parameters(&inst->model) == NULL) model_initialize(&inst->model);
    } else {
        model_update_truth(&inst->model);
    }
    inst->dirty = 0;
}

static Status check_access(Instance *inst, unsigned vr, Ref *ref, VarType type, int setting)
{
    if (!resolve(inst, vr, ref)) {
        instance_logf(inst, 1, "unknown value reference %u", vr);
        return STATUS_ERROR;
    }
    if (ref->info->type != type) {
        instance_logf(inst, 1, "variable %s (value reference %u) is %s", ref->info->name, vr,
                      ref->info->type == TYPE_INT32 ? "Int32" : "Float64");
        return STATUS_ERROR;
    }
    if (!setting) return STATUS_OK;
    const Causality c = ref->info->causality;
    if (c == CAUSALITY_OUTPUT || c == CAUSALITY_INDEPENDENT) {
        instance_logf(inst, 1, "variable %s is an output and cannot be set", ref->info->name);
        return STATUS_ERROR;
    }
    if (c == CAUSALITY_PARAMETER && inst->mode == MODE_STEP && !ref->info->tunable) {
        instance_logf(inst, 1, "parameter %s is fixed: set it before initialization", ref->info->name);
        return STATUS_ERROR;
    }
    if (inst->mode == MODE_TERMINATED) {
        instance_logf(inst, 1, "cannot set %s after terminate", ref->info->name);
        return STATUS_ERROR;
    }
    return STATUS_OK;
}

/* A value just outside [min, max] prints like the bound with %g: then with all its digits. */
static void log_outside(Instance *inst, const VarInfo *info, double value)
{
    char shown[32];
    snprintf(shown, sizeof shown, "%g", value);
    const double read = strtod(shown, NULL);
    if (read >= info->min && read <= info->max) snprintf(shown, sizeof shown, "%.17g", value);
    instance_logf(inst, 1, "%s: value %s outside [%g, %g]", info->name, shown, info->min, info->max);
}

static Status check_value(Instance *inst, const VarInfo *info, double value)
{
    if (!isfinite(value)) {
        instance_logf(inst, 1, "%s: value %g is not finite", info->name, value);
        return STATUS_ERROR;
    }
    /* inputs must be in the range the model description declares: the model is not meant for
     * others, and clamping them would hide a controller's fault */
    if (info->causality == CAUSALITY_INPUT && (value < info->min || value > info->max)) {
        log_outside(inst, info, value);
        return STATUS_ERROR;
    }
    /* parameters are range-checked as a whole at exit of initialization; tunables here too */
    if (info->causality == CAUSALITY_PARAMETER && inst->mode == MODE_STEP &&
        (value < info->min || value > info->max)) {
        log_outside(inst, info, value);
        return STATUS_ERROR;
    }
    return STATUS_OK;
}

#define DEFINE_ACCESS(SUFFIX, CTYPE, STORAGE, VTYPE)                                                  \
Status instance_get_##SUFFIX(Instance *inst, const unsigned vr[], size_t nvr, CTYPE values[], size_t nvalues) \
{                                                                                                     \
    refresh(inst);                                                                                    \
    size_t k = 0;                                                                                     \
    for (size_t i = 0; i < nvr; i++) {                                                                \
        Ref ref;                                                                                      \
        if (check_access(inst, vr[i], &ref, VTYPE, 0) != STATUS_OK) return STATUS_ERROR;              \
        if (k + ref.count > nvalues) {                                                                \
            instance_logf(inst, 1, "get: %zu values given, more needed", nvalues);                    \
            return STATUS_ERROR;                                                                      \
        }                                                                                             \
        for (size_t j = 0; j < ref.count; j++) values[k++] = (CTYPE)((STORAGE *)ref.data)[j];         \
    }                                                                                                 \
    return STATUS_OK;                                                                                 \
}                                                                                                     \
Status instance_set_##SUFFIX(Instance *inst, const unsigned vr[], size_t nvr, const CTYPE values[], size_t nvalues) \
{                                                                                                     \
    size_t k = 0;                                                                                     \
    for (size_t i = 0; i < nvr; i++) {                                                                \
        Ref ref;                                                                                      \
        if (check_access(inst, vr[i], &ref, VTYPE, 1) != STATUS_OK) return STATUS_ERROR;              \
        if (k + ref.count > nvalues) {                                                                \
            instance_logf(inst, 1, "set: %zu values given, more needed", nvalues);                    \
            return STATUS_ERROR;                                                                      \
        }                                                                                             \
        for (size_t j = 0; j < ref.count; j++)                                                        \
            if (check_value(inst, ref.info, (double)values[k + j]) != STATUS_OK) return STATUS_ERROR;  \
        for (size_t j = 0; j < ref.count; j++) ((STORAGE *)ref.data)[j] = (STORAGE)values[k++];       \
    }                                                                                                 \
    inst->dirty = 1;                                                                                  \
    return STATUS_OK;                                                                                 \
}

DEFINE_ACCESS(float64, double, double, TYPE_FLOAT64)
DEFINE_ACCESS(int32, int, int32_t, TYPE_INT32)

Status instance_get_state(Instance *inst, void **state)
{
    refresh(inst);
    if (!*state) *state = malloc(sizeof(Model));
    if (!*state) return STATUS_ERROR;
    memcpy(*state, &inst->model, sizeof(Model));
    return STATUS_OK;
}

Status instance_set_state(Instance *inst, const void *state)
{
    if (!state) return STATUS_ERROR;
    memcpy(&inst->model, state, sizeof inst->model);
    inst->dirty = 0;
    if (inst->mode == MODE_ERROR) inst->mode = MODE_STEP; /* back to a state that was good */
    return STATUS_OK;
}

void instance_free_state(void **state)
{
    free(*state);
    *state = NULL;
}

size_t instance_state_size(void) { return sizeof(Model); }

Status instance_serialize_state(Instance *inst, const void *state, unsigned char bytes[], size_t size)
{
    if (!state || size < sizeof(Model)) {
        instance_logf(inst, 1, "serialize state: %zu bytes given, %zu needed", size, sizeof(Model));
        return STATUS_ERROR;
    }
    memcpy(bytes, state, sizeof(Model));
    return STATUS_OK;
}

Status instance_deserialize_state(Instance *inst, const unsigned char bytes[], size_t size, void **state)
{
    if (size != sizeof(Model)) {
        instance_logf(inst, 1, "serialized state has %zu bytes, expected %zu", size, sizeof(Model));
        return STATUS_ERROR;
    }
    if (!*state) *state = malloc(size);
    if (!*state) return STATUS_ERROR;
    memcpy(*state, bytes, size);
    return STATUS_OK;
}
