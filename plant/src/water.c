/* FroBot in water (Section VI of the paper): lumped, in the style of Fossen, not CFD.
 *
 * The same legs swing; the flexible caudal fins at their ends push on the water. Each fin's
 * normal force opposes the water's flow across it, whose speed is the land model's contact
 * velocity again: u sin(phi) + r_fin dphi/dt. The inward (power) stroke meets the water with the
 * fin spread (fin_thrust_in), the outward recovery with it feathered (fin_thrust_out): more
 * thrust in, less drag out. Its component along the heading is the thrust; its moment about the
 * hip loads the leg. Against it: quadratic drag in surge and heave, buoyancy with a surface
 * (the hull's height), restoring moments from the metacentric height, damping in roll, pitch
 * and yaw. Pectoral fins give lift u|u| C_L(angle) with stall: equal angles heave and pitch,
 * opposite angles roll. The front rudder gives the yaw moment.
 *
 * Frames: x forward, z up (depth = -z); roll positive right side down, pitch positive nose up,
 * yaw positive to the left. */
#include <math.h>
#include "model.h"

static double clampd(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

/* How much the robot is in water: 0 on land, 1 swimming; smooth across the shoreline's band. */
double water_fraction(const Variables *p)
{
    if (p->medium == 0) return 0.0;
    if (p->medium == 1) return 1.0;
    const double s = clampd((p->x - p->shore_x) / p->shore_band, 0.0, 1.0);
    return s * s * (3.0 - 2.0 * s);
}

/* Lift coefficient with stall: linear to the stall angle, then falling back to zero by twice it. */
static double lift_coefficient(const Variables *p, double angle)
{
    const double a = fabs(angle), s = p->stall_angle;
    const double cl = a <= s ? p->lift_slope * a : p->lift_slope * s * fmax(0.0, 2.0 - a / s);
    return angle >= 0 ? cl : -cl;
}

/* One caudal fin: its normal force (positive along +phi) for the leg at phi swinging at phi_dot. */
static double fin_normal_force(const Variables *p, double u, double phi, double phi_dot)
{
    const double across = u * sin(phi) + p->fin_radius * phi_dot;
    const double c = phi_dot < 0 ? p->fin_thrust_in : p->fin_thrust_out;
    return -0.5 * p->rho_water * p->fin_area * c * across * fabs(across);
}

WaterForces water_forces(const Model *m)
{
    const Variables *p = &m->v;
    WaterForces f;
    const double u = p->v, g = p->g, mass = (p->G_p + 2 * p->G) / g;
    const double q = 0.5 * p->rho_water * u * fabs(u); /* dynamic pressure, signed */

    const double Fn_l = fin_normal_force(p, u, p->phi_l, p->omega_l);
    const double Fn_r = fin_normal_force(p, u, p->phi_r, p->omega_r);
    f.thrust_l = Fn_l * sin(p->phi_l);
    f.thrust_r = Fn_r * sin(p->phi_r);
    /* Fn acts along +phi at r_fin from the hip, so its moment there is +r_fin Fn: it opposes
     * the swing. (With the sign flipped the water pushed the leg along its swing, a positive
     * feedback that blew up within 30 ms at fast swings or high motor volts.) */
    f.tau_l = p->fin_radius * Fn_l;
    f.tau_r = p->fin_radius * Fn_r;

    /* buoyancy grows from nothing at z = +h/2 (resting on the surface) to full at z = -h/2 */
    const double submerged = clampd(0.5 - m->z_w / p->body_height, 0.0, 1.0);
    const double buoyancy = p->displaced_mass * g * submerged;

    const double lift_l = q * p->pectoral_area * lift_coefficient(p, p->fin_l);
    const double lift_r = q * p->pectoral_area * lift_coefficient(p, p->fin_r);
    const double rudder = q * p->rudder_area * lift_coefficient(p, p->rudder);

    f.surge = f.thrust_l + f.thrust_r - p->drag_surge * p->area_front * q
            - (mass * g - buoyancy) * sin(m->pitch_w);
    f.heave = buoyancy - mass * g + (lift_l + lift_r) * cos(m->roll_w)
            - 0.5 * p->rho_water * p->drag_heave * p->area_plan * m->w_w * fabs(m->w_w);
    const double righting = mass * g * p->metacentric_height * submerged;
    f.roll = (lift_l - lift_r) * p->pectoral_arm_y - righting * sin(m->roll_w) - p->damping_roll * m->p_w;
    f.pitch = (lift_l + lift_r) * p->pectoral_arm_x - righting * sin(m->pitch_w) - p->damping_pitch * m->q_w;
    f.yaw = rudder * p->rudder_arm + (f.thrust_r - f.thrust_l) * p->pectoral_arm_y - p->damping_yaw * m->r_w;
    f.mass_surge = mass * (1.0 + p->added_mass_surge);
    f.mass_heave = mass * (1.0 + p->added_mass_heave);
    return f;
}

/* Heave, roll, pitch and yaw rate over dt, with the forces weighted by the water fraction wf;
 * out of the water (wf = 0) the ground holds the body level at z = 0. Semi-implicit Euler. */
void water_substep(Model *m, const WaterForces *f, double wf, double dt)
{
    const Variables *p = &m->v;
    const double ground = 1.0 - wf; /* support of the ground, fading across the shoreline */
    const double k = 400.0, c = 40.0; /* ground stiffness and damping per unit mass, 1/s2, 1/s */
    const double a_z = wf * f->heave / f->mass_heave - ground * (k * m->z_w + c * m->w_w);
    m->w_w += dt * a_z;
    m->z_w += dt * (m->w_w + wf * p->v * sin(m->pitch_w));
    m->p_w += dt * (wf * f->roll / p->inertia_roll - ground * (k * m->roll_w + c * m->p_w));
    m->roll_w += dt * m->p_w;
    m->q_w += dt * (wf * f->pitch / p->inertia_pitch - ground * (k * m->pitch_w + c * m->q_w));
    m->pitch_w += dt * m->q_w;
    m->r_w += dt * (f->yaw / p->inertia_yaw);
}
