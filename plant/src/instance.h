/* An FMU instance, independent of the FMI version: modes, variable access by value reference,
 * parameter checks and logging. fmi3.c and fmi2.c only translate calls to these. */
#ifndef FROBOT_INSTANCE_H
#define FROBOT_INSTANCE_H

#include <stddef.h>
#include "model.h"

/* MODE_ERROR: a step diverged; no further step until a reset or a restored FMU state. */
typedef enum { MODE_INSTANTIATED, MODE_INITIALIZATION, MODE_STEP, MODE_TERMINATED, MODE_ERROR } Mode;
typedef enum { STATUS_OK = 0, STATUS_ERROR = 1 } Status;
typedef enum { NUMBERING_FMI3, NUMBERING_FMI2 } Numbering;

/* error: 0 for an informational message, 1 for an error. */
typedef void (*LogFn)(void *env, const char *instance, int error, const char *category, const char *message);

typedef struct {
    Model model;
    Mode mode;
    Numbering numbering;
    int dirty;      /* inputs or parameters changed since the truth outputs were computed */
    int debug;
    char name[128];
    void *log_env;
    LogFn log;
} Instance;

Instance *instance_new(const char *name, Numbering numbering, void *log_env, LogFn log);
void instance_free(Instance *inst);
void instance_logf(Instance *inst, int error, const char *fmt, ...);

Status instance_enter_initialization(Instance *inst);
Status instance_exit_initialization(Instance *inst);
Status instance_do_step(Instance *inst, double current_time, double step_size);
Status instance_reset(Instance *inst);

Status instance_get_float64(Instance *inst, const unsigned vr[], size_t nvr, double values[], size_t nvalues);
Status instance_set_float64(Instance *inst, const unsigned vr[], size_t nvr, const double values[], size_t nvalues);
Status instance_get_int32(Instance *inst, const unsigned vr[], size_t nvr, int values[], size_t nvalues);
Status instance_set_int32(Instance *inst, const unsigned vr[], size_t nvr, const int values[], size_t nvalues);

/* FMU state: a copy of the whole model. `*state` NULL: a new copy, else overwritten. */
Status instance_get_state(Instance *inst, void **state);
Status instance_set_state(Instance *inst, const void *state);
void instance_free_state(void **state);
size_t instance_state_size(void);
Status instance_serialize_state(Instance *inst, const void *state, unsigned char bytes[], size_t size);
Status instance_deserialize_state(Instance *inst, const unsigned char bytes[], size_t size, void **state);

#endif
