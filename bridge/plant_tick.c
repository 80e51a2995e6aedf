/* The bridge's hot path in C: one call from Python per set of the inputs and one per step.
 *
 * bridge/plant.py drives the FMU through its own FMI functions, at the addresses fmpy loaded.
 * Done from Python, a step takes three ctypes calls (doStep, getFloat64 and, before it,
 * setFloat64) and a numpy dot for the finiteness test, and ctypes converts every argument of
 * every call: about 9 us a step more than these two calls (figure8 on our 2-core machine). The
 * same FMI calls with the same arguments in the same order, so the same numbers, bit for bit
 * (tests/test_plant_faults.py). Built by plant/build.py next to the FMUs; not part of them. */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

typedef int (*Set3)(void *, const uint32_t *, size_t, const double *, size_t);
typedef int (*Get3)(void *, const uint32_t *, size_t, double *, size_t);
typedef int (*Step3)(void *, double, double, bool, bool *, bool *, bool *, double *);
typedef int (*Set2)(void *, const uint32_t *, size_t, const double *);
typedef int (*Get2)(void *, const uint32_t *, size_t, double *);
typedef int (*Step2)(void *, double, double, int);

/* One Plant's calls, filled in once by bridge/plant.py (its PlantCalls mirrors this). */
typedef struct {
    void *instance;
    void *set, *step, *get;           /* the FMI 3 or FMI 2 functions */
    int fmi_version;                  /* 3 or 2 */
    const uint32_t *in_vr; size_t n_in; const double *in;
    const uint32_t *out_vr; size_t n_out_vr; double *out; size_t n_out;
    double t, h;                      /* the step's start time (set by the caller), its size */
    bool flags[3]; double last_time;  /* FMI 3 doStep's outputs, unused */
} PlantCalls;

enum { CALL_OK = 0, CALL_SET = 1, CALL_STEP = 2, CALL_GET = 3, CALL_NOT_FINITE = 4 };

/* Checked by bridge/plant.py before use: a library built from another version of this file is
 * not called. */
size_t plant_calls_size(void) { return sizeof(PlantCalls); }

/* The inputs into the FMU. CALL_SET when it refuses them (a status other than OK). */
int plant_set(PlantCalls *c)
{
    const int status = c->fmi_version == 3 ? ((Set3)c->set)(c->instance, c->in_vr, c->n_in, c->in, c->n_in)
                                           : ((Set2)c->set)(c->instance, c->in_vr, c->n_in, c->in);
    return status ? CALL_SET : CALL_OK;
}

/* doStep from c->t, then the outputs into c->out, then their test. CALL_STEP: the step was
 * refused (nothing read); CALL_GET, CALL_NOT_FINITE: the step was taken. */
int plant_step(PlantCalls *c)
{
    const int stepped = c->fmi_version == 3
        ? ((Step3)c->step)(c->instance, c->t, c->h, true, &c->flags[0], &c->flags[1], &c->flags[2], &c->last_time)
        : ((Step2)c->step)(c->instance, c->t, c->h, 1);
    if (stepped) return CALL_STEP;
    const int got = c->fmi_version == 3 ? ((Get3)c->get)(c->instance, c->out_vr, c->n_out_vr, c->out, c->n_out)
                                        : ((Get2)c->get)(c->instance, c->out_vr, c->n_out_vr, c->out);
    if (got) return CALL_GET;
    for (size_t i = 0; i < c->n_out; i++)
        if (!isfinite(c->out[i])) return CALL_NOT_FINITE;
    return CALL_OK;
}
