/* FroBot on land: Section III of Yang et al., "Design, Modeling and Control of A Novel
 * Amphibious Robot with Dual-swing-legs Propulsion Mechanism" (ICRA 2016).
 *
 * The paper's equations (2)-(11) give the platform's forward dynamics for symmetric legs.
 * What the paper leaves open is ours, documented in docs/plant.md:
 *  - each leg is driven by a DC motor (RE 35) through a gearbox; the leg's swing is a state;
 *  - the legs may differ: eq. (4) is applied to each leg with its own phi and beta (the moment
 *    balance (1) as if the other leg were in the same state), so symmetric legs give exactly
 *    the paper's N, and the two legs' propulsion and resistance add up;
 *  - the wheel's lateral force F also acts on its leg: torque L F cos(beta) about the hip;
 *  - resistance is Coulomb-like (it holds the robot at rest), slope and brake are added;
 *  - heading follows bicycle kinematics of the front rudder, plus a yaw term from the
 *    difference of the legs' thrust;
 *  - reversed wheels (wheel_direction = -1) mirror the model along the heading.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "model.h"

static double clamp(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }
static double sign(double x) { return (x > 0) - (x < 0); }

/* The ground's slope where the robot is: `slope` everywhere, or on [slope_start,
 * slope_start + slope_length) along x and flat elsewhere. */
static double ground_slope(const Variables *p)
{
    if (p->slope_length <= 0.0) return p->slope;
    return (p->x >= p->slope_start && p->x < p->slope_start + p->slope_length) ? p->slope : 0.0;
}

void model_set_defaults(Model *m)
{
    memset(m, 0, sizeof *m);
    variables_set_defaults(&m->v);
}

const char *model_check_parameters(const Model *m)
{
    const Variables *p = &m->v;
    for (int k = 0; k < N_VARIABLES; k++) {
        const VarInfo *info = &VARIABLE_INFO[k];
        if (info->causality != CAUSALITY_PARAMETER) continue;
        double value = info->type == TYPE_INT32 ? *(const int32_t *)((const char *)p + info->offset)
                                                : *(const double *)((const char *)p + info->offset);
        if (!isfinite(value)) return info->name;
        if (value < info->min || value > info->max) return info->name;
    }
    if (p->wheel_direction != 1.0 && p->wheel_direction != -1.0) return "wheel_direction";
    if (p->phi_stop_min >= p->phi_stop_max) return "phi_stop_min";
    if (p->phi_l0 < p->phi_stop_min || p->phi_l0 > p->phi_stop_max) return "phi_l0";
    if (p->phi_r0 < p->phi_stop_min || p->phi_r0 > p->phi_stop_max) return "phi_r0";
    return NULL;
}

/* Eq. (10): the wheel slides when tan(lambda) sin(beta) reaches mu_slide; with Table 1 values
 * asin(mu_slide / tan(lambda)) = 0.784, which the paper rounds to pi/4, our default beta_max. */
double beta_max(const Variables *p) { return p->beta_max; }

/* Eq. (11). In the leg's frame the wheel's contact point moves at V cos(phi) along the leg and
 * at V sin(phi) + L dphi/dt across it; the passive wheel rolls along that velocity, so
 *   beta = -arctan((V sin(phi) + L dphi/dt) / (V cos(phi))),
 * which is the paper's beta_in for dphi/dt = -omega (inward) and beta_out for +omega (outward).
 * Past beta_max the wheel slides and stays at +-beta_max (eq. 10).
 * At V < 0 the paper says nothing; two readings (eq11_reverse, docs/plant.md):
 *  0 kinematic: the rolling line is undirected, the same formula modulo pi (a kick: beta < 0);
 *  1 literal: the printed conditions, which at V <= 0 always hold (a kick: beta_in = +pi/4). */
static double wheel_deflection(const Variables *p, double V, double phi, double phi_dot)
{
    const double bmax = beta_max(p);
    if (V < 0.0 && p->eq11_reverse == 1 && phi_dot != 0.0) {
        const double wL = fabs(phi_dot) * p->L_2;
        const double b = phi_dot < 0.0
            ? (wL > sqrt(2.0) * V * sin(phi + M_PI / 4) ? bmax : atan((wL - V * sin(phi)) / (V * cos(phi))))
            : (wL > sqrt(2.0) * V * cos(phi + M_PI / 4) ? -bmax : -atan((wL + V * sin(phi)) / (V * cos(phi))));
        return clamp(b, -bmax, bmax);
    }
    double across = V * sin(phi) + p->L_2 * phi_dot;
    double along = V * cos(phi);
    if (along < 0) { across = -across; along = -along; }
    double b = (across == 0.0 && along == 0.0) ? 0.0 : -atan2(across, along);
    return clamp(b, -bmax, bmax);
}

/* One leg's wheel in the platform's (possibly mirrored) frame, V forward speed in that frame;
 * tl = tan(lambda) and cos_slope = cos(slope), the same for both legs. */
LegContact leg_contact(const Variables *p, double V, double phi, double phi_dot, double tl, double cos_slope)
{
    LegContact c;
    c.beta = wheel_deflection(p, V, phi, phi_dot);
    /* The anti-bias force needs the wheel to move; fading it out below v_contact_eps keeps a
     * robot at rest at rest instead of creeping on a force that has no motion behind it. */
    const double across = V * sin(phi) + p->L_2 * phi_dot, along = V * cos(phi);
    const double moving = fmin(1.0, sqrt(across * across + along * along) / p->v_contact_eps);
    const double push = moving * tl * sin(c.beta) * sin(phi + c.beta);
    /* eq. (4), weights scaled by cos(slope) */
    c.N = (p->G_p * p->L_G + 2 * p->G * p->L_1 * cos(p->psi_2) + 2 * p->G * p->L_2 * cos(phi)) * cos_slope
        / (2 * p->L_1 * cos(p->psi_2) + 2 * p->L_2 * cos(phi) - 2 * push * p->h);
    c.F = moving * c.N * tl * sin(c.beta);                          /* eq. (2) */
    c.F_forward = c.F * sin(phi + c.beta);                          /* eq. (3), one leg */
    c.f_roll = fmax(0.0, c.N * p->mu_roll * cos(phi + c.beta));     /* eq. (5), one leg */
    c.tau = p->L_2 * c.F * cos(c.beta);                             /* reaction on the leg */
    return c;
}

/* Net forces on the platform along the heading. */
typedef struct {
    LegContact left, right;
    double F_drive;      /* propulsion, gravity along the slope and air drag, N */
    double F_resist_fwd; /* Coulomb resistance when moving forward in the wheels' frame, N */
    double F_resist_back;/* ... when moving backward in the wheels' frame, N */
    double N_front;      /* front wheel normal force, N */
    double mass;         /* kg */
} PlatformForces;

static PlatformForces platform_forces(const Variables *p)
{
    PlatformForces f;
    const double wd = p->wheel_direction;
    const double W = p->G_p + 2 * p->G;
    const double V_wheels = wd * p->v; /* speed in the wheels' frame: reversed wheels mirror it */
    const double slope = ground_slope(p);
    const double tl = tan(p->lambda), cos_slope = cos(slope);
    f.left = leg_contact(p, V_wheels, p->phi_l, p->omega_l, tl, cos_slope);
    f.right = leg_contact(p, V_wheels, p->phi_r, p->omega_r, tl, cos_slope);
    f.mass = W / p->g;
    f.N_front = W * cos_slope - f.left.N - f.right.N;
    f.F_drive = wd * (f.left.F_forward + f.right.F_forward) - W * sin(slope) - p->K_air * p->v;
    const double front = fmax(0.0, f.N_front);
    const double front_resist = front * p->mu_roll + clamp(p->brake, 0.0, 1.0) * p->mu_brake * front;
    /* eq. (5) forward; pushed backward, the trailing anti-bias wheels slide (mu_reverse) */
    f.F_resist_fwd = front_resist + f.left.f_roll + f.right.f_roll;
    f.F_resist_back = front_resist + p->mu_reverse * (f.left.N + f.right.N);
    return f;
}

/* Acceleration of the platform; at V == 0 it stays put while friction can hold it. The
 * resistance depends on the direction of motion in the wheels' frame (wheel_direction). */
static double platform_acceleration(const PlatformForces *f, double V, double wd)
{
    const double s = V != 0.0 ? sign(V) : sign(f->F_drive);
    const double resist = s * wd >= 0 ? f->F_resist_fwd : f->F_resist_back;
    if (V == 0.0 && fabs(f->F_drive) <= resist) return 0.0;
    return (f->F_drive - s * resist) / f->mass;
}

static double stop_torque(const Variables *p, double phi, double phi_dot)
{
    if (phi > p->phi_stop_max) return -p->k_stop * (phi - p->phi_stop_max) - p->d_stop * fmax(phi_dot, 0.0);
    if (phi < p->phi_stop_min) return p->k_stop * (p->phi_stop_min - phi) - p->d_stop * fmin(phi_dot, 0.0);
    return 0.0;
}

/* Motor and leg over one substep dt: the current is integrated exactly for the frozen back-EMF
 * (the electrical time constant L/R = 0.28 ms is far below any step), the leg by semi-implicit
 * Euler. decay = exp(-dt R / L), the same for every substep of a step. i2t gains the integral of
 * the current's square over the substep, exact for the same exponential (its winding's heat over
 * R: an RMS current from it sees a chatter between any two samples). Returns the motor torque at
 * the leg. */
static double leg_substep(const Variables *p, double u, double tau_ground, double dt, double decay,
                          double *i, double *i2t, double *phi, double *phi_dot)
{
    const double n = p->gear_ratio;
    const double u_clamped = clamp(u, -p->U_max, p->U_max);
    const double i_ss = (u_clamped - p->k_e * n * *phi_dot) / p->R_motor;
    const double d = *i - i_ss, tau_e = p->L_motor / p->R_motor; /* i(s) = i_ss + d exp(-s / tau_e) */
    const double gained = i_ss * i_ss * dt + 2.0 * i_ss * d * tau_e * (1.0 - decay)
                        + 0.5 * d * d * tau_e * (1.0 - decay * decay);
    *i2t += gained < 0.0 ? 0.0 : gained; /* (>= 0 as a square's integral: no rounding lets it fall; NaN stays NaN) */
    *i = i_ss + d * decay;
    const double tau_motor = p->gear_efficiency * n * p->k_t * *i;
    const double J = p->J_leg + n * n * p->J_rotor;
    const double phi_ddot = (tau_motor - p->b_leg * *phi_dot + tau_ground + stop_torque(p, *phi, *phi_dot)) / J;
    *phi_dot += dt * phi_ddot;
    *phi += dt * *phi_dot;
    return tau_motor;
}

static double yaw_rate(const Variables *p, const PlatformForces *f)
{
    const double rudder = clamp(p->rudder, -p->rudder_max, p->rudder_max);
    return p->v * tan(rudder) / p->wheelbase
         + p->yaw_diff_gain * p->wheel_direction * (f->right.F_forward - f->left.F_forward);
}

static void substep(Model *m, double dt, double decay)
{
    Variables *p = &m->v;
    PlatformForces f = platform_forces(p);
    double a = platform_acceleration(&f, p->v, p->wheel_direction);
    double r = yaw_rate(p, &f);
    double tau_l = f.left.tau, tau_r = f.right.tau;
    const double wf = water_fraction(p);
    WaterForces w = {0};
    if (p->medium != 0) { /* water, or the shoreline: land and water forces weighted by wf */
        w = water_forces(m);
        a = (1.0 - wf) * a + wf * w.surge / w.mass_surge;
        r = (1.0 - wf) * r + wf * m->r_w;
        tau_l = (1.0 - wf) * tau_l + wf * w.tau_l;
        tau_r = (1.0 - wf) * tau_r + wf * w.tau_r;
    }

    p->tau_l = leg_substep(p, p->u_motor_l, tau_l, dt, decay, &p->i_l, &p->i2t_l, &p->phi_l, &p->omega_l);
    p->tau_r = leg_substep(p, p->u_motor_r, tau_r, dt, decay, &p->i_r, &p->i2t_r, &p->phi_r, &p->omega_r);

    const double V_old = p->v;
    double V = V_old + dt * a;
    if (wf < 0.5 && V_old != 0.0 && V * V_old < 0.0) V = 0.0; /* friction stops it, never reverses it */
    p->v = V;
    p->psi += dt * r;
    if (p->medium != 0) {
        water_substep(m, &w, wf, dt);
        V *= cos(m->pitch_w);
    }
    p->x += dt * V * cos(p->psi);
    p->y += dt * V * sin(p->psi);
    p->distance += dt * fabs(p->v);
}

void model_initialize(Model *m)
{
    Variables *p = &m->v;
    p->x = p->x0; p->y = p->y0; p->z = 0.0; p->psi = p->psi0; p->v = p->v0;
    p->phi_l = p->phi_l0; p->phi_r = p->phi_r0;
    p->omega_l = p->omega_l0; p->omega_r = p->omega_r0;
    p->i_l = p->i_r = 0.0;
    p->i2t_l = p->i2t_r = 0.0;
    p->distance = 0.0;
    m->z_w = p->medium != 0 ? p->z0 : 0.0;
    m->w_w = m->roll_w = m->p_w = m->pitch_w = m->q_w = m->r_w = 0.0;
    m->rng = 0x9E3779B97F4A7C15ull ^ (uint64_t)(uint32_t)p->noise_seed;
    track_build(m);
    model_update_outputs(m);
}

/* A double, so that no step size can overflow the count; at least one substep. */
double model_substeps(const Model *m, double step_size)
{
    return fmax(1.0, ceil(step_size / m->v.max_substep - 1e-9));
}

void model_do_step(Model *m, double step_size)
{
    const long n = (long)model_substeps(m, step_size);
    const double dt = step_size / n;
    const double decay = exp(-dt * m->v.R_motor / m->v.L_motor);
    for (long k = 0; k < n; k++) substep(m, dt, decay);
    m->v.time += step_size;
    model_update_outputs(m);
}

/* Every state is an output (the water states through z, roll, pitch and their rates), so one
 * pass over the outputs finds a diverged state. The names of the non-finite ones go into
 * `names` (comma separated, as many as fit); returns how many there are. */
int model_check_state(const Model *m, char *names, size_t size)
{
    int bad = 0;
    size_t used = 0;
    if (size) names[0] = '\0';
    for (int k = 0; k < N_VARIABLES; k++) {
        const VarInfo *info = &VARIABLE_INFO[k];
        if (info->causality != CAUSALITY_OUTPUT || info->type != TYPE_FLOAT64) continue;
        const double *value = (const double *)((const char *)&m->v + info->offset);
        int finite = 1;
        for (int j = 0; j < info->count; j++) finite &= isfinite(value[j]) != 0;
        if (finite) continue;
        if (used < size) used += (size_t)snprintf(names + used, size - used, "%s%s", bad ? ", " : "", info->name);
        bad++;
    }
    return bad;
}

/* Sensor noise: splitmix64 and Box-Muller, seeded by noise_seed, so runs are reproducible. */
static double uniform01(Model *m)
{
    uint64_t z = (m->rng += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return ((z >> 11) + 0.5) * (1.0 / 9007199254740992.0);
}

double model_gauss(Model *m)
{
    return sqrt(-2.0 * log(uniform01(m))) * cos(2.0 * M_PI * uniform01(m));
}

static double measure(Model *m, double truth, double noise, double resolution)
{
    double y = truth + (noise > 0 ? noise * model_gauss(m) : 0.0);
    return resolution > 0 ? resolution * round(y / resolution) : y;
}

void model_update_outputs(Model *m)
{
    model_update_truth(m);
    model_sample_sensors(m);
}

void model_update_truth(Model *m)
{
    Variables *p = &m->v;
    PlatformForces f = platform_forces(p);
    p->a = platform_acceleration(&f, p->v, p->wheel_direction);
    p->yaw_rate = yaw_rate(p, &f);
    const double wf = water_fraction(p);
    p->water = wf;
    if (p->medium != 0) {
        const WaterForces w = water_forces(m);
        p->a = (1.0 - wf) * p->a + wf * w.surge / w.mass_surge;
        p->yaw_rate = (1.0 - wf) * p->yaw_rate + wf * m->r_w;
        p->thrust = w.thrust_l + w.thrust_r;
    }
    p->beta_l = f.left.beta;
    p->beta_r = f.right.beta;
    p->N_l = f.left.N;
    p->N_r = f.right.N;
    p->N = 0.5 * (f.left.N + f.right.N);
    p->N_front = f.N_front;
    p->F_forward = p->wheel_direction * (f.left.F_forward + f.right.F_forward);
    /* eq. (6): what resists the propulsion, f = F_forward - m a (less gravity on a slope) */
    p->F_resist = p->F_forward - (p->G_p + 2 * p->G) * sin(ground_slope(p)) - f.mass * p->a;
    p->roll = m->roll_w;
    p->pitch = (1.0 - wf) * ground_slope(p) + m->pitch_w; /* nose up positive: uphill pitches up */
    p->z = m->z_w;
    p->heave_rate = m->w_w;
    p->roll_rate = m->p_w;
    p->pitch_rate = m->q_w;
    const double lookahead = p->wheelbase;
    p->track_error = m->n_track > 1 ? track_signed_distance(m, p->x + lookahead * cos(p->psi),
                                                            p->y + lookahead * sin(p->psi)) : 0.0;
}

/* Sensors are sampled once per communication point: that draws the noise. */
void model_sample_sensors(Model *m)
{
    Variables *p = &m->v;

    p->hall_l = measure(m, p->phi_l, p->hall_noise, p->hall_resolution);
    p->hall_r = measure(m, p->phi_r, p->hall_noise, p->hall_resolution);
    p->encoder_v = measure(m, p->v, p->encoder_noise, p->encoder_resolution);
    p->gyro_z = measure(m, p->yaw_rate, p->gyro_noise, 0.0);
    p->depth = -p->z;
    p->imu_roll = p->roll;
    p->imu_pitch = p->pitch;
    p->imu_yaw = p->psi;
    ccd_render(m, p->ccd);
}
