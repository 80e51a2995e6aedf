/* FroBot plant model: the state and the functions the FMI glue calls.
 * Physics lives in model.c (land, Section III of the paper), water.c (water and the shoreline,
 * Section VI) and ccd.c (track and camera); nothing here knows about FMI. */
#ifndef FROBOT_MODEL_H
#define FROBOT_MODEL_H

#include <stddef.h>
#include <stdint.h>
#include "variables.h"

#define TRACK_MAX_POINTS 1200
#define TRACK_CHUNK 32  /* segments per bounding box: the CCD and the distance skip far chunks */
#define TRACK_MAX_CHUNKS (TRACK_MAX_POINTS / TRACK_CHUNK + 1)

typedef struct {
    Variables v;          /* every FMU variable, by name (parameters, inputs, states, outputs) */
    int stuck;            /* platform held at rest by Coulomb friction */
    uint64_t rng;         /* sensor noise generator state */
    int n_track;          /* track as a polyline (closed curves repeat the first point) */
    double track_x[TRACK_MAX_POINTS], track_y[TRACK_MAX_POINTS];
    int n_chunks;         /* bounding boxes of TRACK_CHUNK segments: xmin, xmax, ymin, ymax */
    double chunk_box[TRACK_MAX_CHUNKS][4];
    int track_hint;       /* segment nearest at the last distance query: a search bound only */
    /* water states (water.c): height and heave rate, roll, pitch and their rates, yaw rate */
    double z_w, w_w, roll_w, p_w, pitch_w, q_w, r_w;
} Model;

/* Forces and moments in water, body frame. */
typedef struct {
    double thrust_l, thrust_r;  /* caudal fins along the heading, N */
    double tau_l, tau_r;        /* the water's moment on each leg, N.m */
    double surge, heave;        /* N */
    double roll, pitch, yaw;    /* N.m */
    double mass_surge, mass_heave; /* with added mass, kg */
} WaterForces;

/* Forces and torques of one leg's anti-bias wheel in the current state. */
typedef struct {
    double beta;      /* wheel deflection, eq. (11), rad */
    double N;         /* normal force, eq. (4), N */
    double F;         /* anti-bias force, eq. (2), N */
    double F_forward; /* this leg's share of the propulsion, eq. (3), N */
    double f_roll;    /* this leg's wheel rolling friction along the heading, eq. (5), N */
    double tau;       /* ground torque on the leg about the hip, N.m */
} LegContact;

void model_set_defaults(Model *m);
/* NULL when the parameters are usable, otherwise a sentence naming the offending one. */
const char *model_check_parameters(const Model *m);
void model_initialize(Model *m);                 /* states from the *0 parameters, then outputs */
/* Most substeps one doStep may take: 10^8 is about 20 s of CPU; more is a step the caller
 * hardly meant (over 2.7 hours in one doStep at max_substep = 1e-4 s), or one that would not
 * end, or whose count would overflow. */
#define MODEL_MAX_SUBSTEPS 1e8
double model_substeps(const Model *m, double step_size); /* substeps a step of step_size takes */
void model_do_step(Model *m, double step_size);  /* integrate over one communication step */
/* How many outputs are not finite (0: the state is good), their names into `names`. */
int model_check_state(const Model *m, char *names, size_t size);
void model_update_outputs(Model *m);             /* truth outputs, then sample the sensors */
void model_update_truth(Model *m);               /* forces and truth outputs (no noise drawn) */
void model_sample_sensors(Model *m);             /* sensor outputs, drawing their noise */

LegContact leg_contact(const Variables *p, double V, double phi, double phi_dot, double tl, double cos_slope);
double beta_max(const Variables *p);

/* ccd.c */
void track_build(Model *m);
void ccd_render(Model *m, double pixels[CCD_PIXELS]);
double track_signed_distance(Model *m, double px, double py);

/* water.c */
double water_fraction(const Variables *p);
WaterForces water_forces(const Model *m);
void water_substep(Model *m, const WaterForces *f, double wf, double dt);

/* noise, shared by sensors */
double model_gauss(Model *m);

#endif
