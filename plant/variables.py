"""The FroBot FMU's variables: one table, from which the build writes the C struct
(`variables.h`) and both model descriptions (FMI 3.0 and FMI 2.0).

Names are a contract (see DESIGN.md, "FMU interface"). Value references are the
position in this table, so append new variables at the end of their group only
if you accept renumbering; nothing outside the build should hard-code them.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import pi

CCD_PIXELS = 128
FMI2_CCD_VR_BASE = 10000  # FMI 2 has no arrays: ccd_<i> gets value reference base + i
U_IN_MAX = 30.0  # V: the motor voltage input's range, +-; within it the model clamps to +-U_max
RUDDER_IN_MAX = 0.75  # rad: the rudder input's range, +-; the model clamps to +-rudder_max
FIN_IN_MAX = pi / 4  # rad: the pectoral fins' range, +-
# outputs that are another output's square integrated from the start: an `rms` check of that
# output takes its value from them, exact between the logged samples (bridge/checks.py)
SQUARE_INTEGRALS = {"i_l": "i2t_l", "i_r": "i2t_r"}


@dataclass(frozen=True)
class Var:
    name: str
    causality: str  # "parameter", "input", "output", "independent"
    start: float | int | None
    unit: str
    description: str
    type: str = "Float64"  # or "Int32"
    variability: str = ""  # default: fixed for parameters, continuous otherwise
    min: float | None = None
    max: float | None = None
    count: int = 1  # > 1: an array (FMI 3), expanded to name_<i> in FMI 2

    @property
    def kind(self) -> str:
        if self.variability:
            return self.variability
        if self.causality == "parameter":
            return "fixed"
        return "discrete" if self.type == "Int32" else "continuous"


def P(name, start, unit, description, **kw) -> Var:
    return Var(name, "parameter", start, unit, description, **kw)


def I(name, start, unit, description, **kw) -> Var:
    return Var(name, "input", start, unit, description, **kw)


def O(name, unit, description, **kw) -> Var:
    return Var(name, "output", None, unit, description, **kw)


VARIABLES: list[Var] = [
    Var("time", "independent", None, "s", "Simulated time"),
    # --- Table 1 of the paper -------------------------------------------------
    P("G_p", 44.1, "N", "Gravity of the supporting platform (Table 1)", min=0.1),
    P("G", 7.35, "N", "Gravity of one leg (Table 1)", min=0.0),
    P("L_1", 0.25, "m", "Constant length L_1 (Table 1)", min=0.0),
    P("L_2", 0.30, "m", "Length of leg, L = L_2 (Table 1)", min=0.01),
    P("L_G", 0.12, "m", "Front wheel to barycenter of platform (Table 1)", min=0.0),
    P("h", 0.10, "m", "Height of barycenter (Table 1)", min=0.0),
    P("psi_1", 7 * pi / 18, "rad", "Constant psi_1 (Table 1; unused by eqs. 2-11)"),
    P("psi_2", pi / 9, "rad", "Constant psi_2 (Table 1)"),
    P("lambda", 39 * pi / 360, "rad", "Angle between tilted wheel axis and ground", min=0.01, max=1.5),
    P("mu_roll", 0.02, "1", "Rolling friction coefficient (eq. 5)", min=0.0, max=1.0),
    P(
        "mu_slide",
        0.25,
        "1",
        "Sliding friction coefficient (eq. 9); with lambda it gives beta_max (eq. 10)",
        min=0.0,
        max=2.0,
    ),
    P(
        "beta_max",
        pi / 4,
        "rad",
        "Sliding limit of the wheel deflection; the paper rounds asin(mu_slide / tan(lambda)) = 0.784 to pi/4",
        min=0.01,
        max=1.5,
    ),
    P(
        "v_contact_eps",
        1e-3,
        "m/s",
        "Below this wheel contact speed the anti-bias force fades out (it needs motion to build up)",
        min=1e-9,
        max=0.1,
    ),
    P("K_air", 0.1, "N.s/m", "Air resistance coefficient, f_air = K_air V_p (eq. 5)", min=0.0),
    P("g", 9.8, "m/s2", "Gravitational acceleration (Table 1 masses are round at 9.8)", min=0.1),
    # --- environment -----------------------------------------------------------
    P("slope", 0.0, "rad", "Ground slope along the heading, uphill positive", variability="tunable", min=-0.6, max=0.6),
    P("slope_start", 0.0, "m", "The slope begins at this x (with slope_length > 0)"),
    P("slope_length", 0.0, "m", "Length of the slope along x from slope_start; 0: the slope is everywhere", min=0.0),
    P(
        "wheel_direction",
        1.0,
        "1",
        "+1 normal anti-bias wheel mounting, -1 reversed (backward locomotion)",
        min=-1.0,
        max=1.0,
    ),
    P(
        "mu_reverse",
        0.11,
        "1",
        "Friction of the leg wheels pushed backward (trailing casters partly slide); calibrated to Fig. 16",
        min=0.0,
        max=2.0,
    ),
    P(
        "mu_brake",
        0.5,
        "1",
        "Brake friction coefficient on the front wheel at brake = 1",
        variability="tunable",
        min=0.0,
        max=2.0,
    ),
    # --- legs, gearbox and motors (RE 35, our choice where the paper is silent) -----
    P("phi_stop_min", pi / 36, "rad", "Mechanical stop, smallest leg angle (paper: unbalanced below pi/36)"),
    P("phi_stop_max", pi / 3, "rad", "Mechanical stop, largest leg angle (paper: unbalanced above pi/3)"),
    P("k_stop", 2000.0, "N.m/rad", "Stiffness of the mechanical stops", min=0.0),
    P("d_stop", 20.0, "N.m.s/rad", "Damping of the mechanical stops", min=0.0),
    P("J_leg", 0.03, "kg.m2", "Leg inertia about the hip (0.75 kg leg with wheel and fin)", min=1e-6),
    P("b_leg", 0.05, "N.m.s/rad", "Viscous friction of hip joint and gearbox, leg side", min=0.0),
    P("gear_ratio", 150.0, "1", "Motor to leg reduction (bevel gear and gearhead)", min=1.0),
    P("gear_efficiency", 0.8, "1", "Gearbox efficiency applied to motor torque", min=0.01, max=1.0),
    P("R_motor", 1.2, "Ohm", "Motor terminal resistance (RE 35)", min=1e-3),
    P("L_motor", 0.34e-3, "H", "Motor terminal inductance (RE 35)", min=1e-7),
    P("k_t", 0.0389, "N.m/A", "Motor torque constant (RE 35)", min=1e-5),
    P("k_e", 0.0388, "V.s/rad", "Motor back-EMF constant (RE 35)", min=1e-5),
    P("J_rotor", 6.81e-6, "kg.m2", "Motor rotor inertia (RE 35)", min=0.0),
    P("U_max", 30.0, "V", "Motor supply voltage; inputs are clamped to +-U_max", min=0.1),
    # --- steering and yaw -------------------------------------------------------
    P("wheelbase", 0.47, "m", "Front wheel to the leg wheels' midpoint", min=0.05),
    P("rudder_max", 0.75, "rad", "Front rudder full lock (0.5 m turning radius)", min=0.01, max=1.5),
    P("yaw_diff_gain", 0.05, "rad/(s.N)", "Yaw rate per newton of right-minus-left leg thrust", min=0.0),
    # --- initial state ------------------------------------------------------------
    # (a floor of 20 km and a turn either way: beyond, positions lose the millimetres the track
    # checks measure, and a squared distance overflows)
    P("x0", 0.0, "m", "Initial x", min=-1e4, max=1e4),
    P("y0", 0.0, "m", "Initial y", min=-1e4, max=1e4),
    P("psi0", 0.0, "rad", "Initial heading", min=-2 * pi, max=2 * pi),
    P("v0", 0.0, "m/s", "Initial forward speed"),
    P("phi_l0", 11 * pi / 40, "rad", "Initial left leg angle"),
    P("phi_r0", 11 * pi / 40, "rad", "Initial right leg angle"),
    P("omega_l0", 0.0, "rad/s", "Initial left leg rate d(phi_l)/dt"),
    P("omega_r0", 0.0, "rad/s", "Initial right leg rate d(phi_r)/dt"),
    # --- integrator ------------------------------------------------------------
    P("max_substep", 1e-4, "s", "Largest internal integration step inside doStep", min=1e-7, max=0.01),
    # --- sensors ---------------------------------------------------------------
    P("hall_noise", 0.0, "rad", "Hall angle sensor noise, standard deviation", min=0.0),
    P("hall_resolution", 0.0, "rad", "Hall angle quantisation step (0: off)", min=0.0),
    P("encoder_noise", 0.0, "m/s", "Speed encoder noise, standard deviation", min=0.0),
    P("encoder_resolution", 0.0, "m/s", "Speed encoder quantisation step (0: off)", min=0.0),
    P("gyro_noise", 0.0, "rad/s", "Yaw gyro noise, standard deviation", min=0.0),
    P("ccd_noise", 0.0, "1", "CCD pixel noise, standard deviation (intensity 0..1)", min=0.0),
    P("ccd_levels", 0, "1", "CCD quantisation levels, e.g. 256 (0: off)", type="Int32", min=0, max=65536),
    P("noise_seed", 1, "1", "Seed of the sensor noise generator", type="Int32", min=-(2**31), max=2**31 - 1),
    P("ccd_height", 0.12, "m", "CCD lens height above the floor", min=0.01),
    P("ccd_tilt", 0.5, "rad", "CCD view angle below horizontal", min=0.05, max=1.5707),
    P("ccd_fov", 1.6, "rad", "CCD field of view along the pixel row", min=0.01, max=2.5),
    P("ccd_offset", 0.05, "m", "CCD mount ahead of the front wheel", min=0.0),
    # --- track on the floor --------------------------------------------------------
    P(
        "track",
        0,
        "1",
        "Line on the floor: 0 none, 1 straight (x axis), 2 circle, 3 figure-8",
        type="Int32",
        min=0,
        max=3,
    ),
    P("track_size", 1.5, "m", "Circle radius, or figure-8 half length a (x = a sin t, y = a sin t cos t)", min=0.1),
    P("line_width", 0.025, "m", "Width of the line (tape)", min=0.001),
    P("floor_brightness", 0.9, "1", "Floor intensity seen by the CCD", min=0.0, max=1.0),
    P("line_brightness", 0.1, "1", "Line intensity seen by the CCD", min=0.0, max=1.0),
    # --- water (Section VI; lumped, in the style of Fossen; docs/plant.md) ---------------------
    P(
        "medium",
        0,
        "1",
        "0 land, 1 water, 2 shoreline: land for x < shore_x, water beyond shore_x + shore_band",
        type="Int32",
        min=0,
        max=2,
    ),
    P("shore_x", 0.0, "m", "Where the shoreline's transition band starts"),
    P("shore_band", 0.5, "m", "Width of the transition: wheels lose the ground as buoyancy takes over", min=0.01),
    P("rho_water", 1000.0, "kg/m3", "Water density", min=1.0),
    P("displaced_mass", 6.1, "kg", "Water displaced when submerged (the paper's second generation: 13 kg)", min=0.0),
    P("body_height", 0.26, "m", "Hull height: buoyancy grows over it at the surface (the paper: 26 cm)", min=0.01),
    P("metacentric_height", 0.02, "m", "Centre of buoyancy above the centre of gravity (restoring moments)", min=0.0),
    P("added_mass_surge", 0.1, "1", "Added mass in surge, fraction of the mass", min=0.0),
    P("added_mass_heave", 1.0, "1", "Added mass in heave, fraction of the mass", min=0.0),
    P(
        "drag_surge",
        0.25,
        "1",
        "Surge drag coefficient on the frontal area; calibrated: 0.4 m/s at the nominal swing",
        min=0.0,
    ),
    P("area_front", 0.05, "m2", "Frontal area (0.23 m x 0.22 m)", min=1e-4),
    P("drag_heave", 1.2, "1", "Heave drag coefficient on the plan area", min=0.0),
    P("area_plan", 0.16, "m2", "Plan area (0.7 m x 0.23 m)", min=1e-4),
    P("fin_area", 0.03, "m2", "Caudal fin area, each", min=0.0),
    P("fin_radius", 0.6, "m", "Hip to the caudal fin's centre of pressure (0.3 m leg, 0.3 m fin)", min=0.01),
    P("fin_thrust_in", 1.2, "1", "Caudal fin thrust coefficient, inward (power) stroke", min=0.0),
    P("fin_thrust_out", 0.1, "1", "Caudal fin thrust coefficient, outward (recovery) stroke", min=0.0),
    P("pectoral_area", 0.03, "m2", "Pectoral fin area, each (0.15 m x 0.2 m)", min=0.0),
    P("pectoral_arm_x", 0.25, "m", "Pectoral fins ahead of the centre of gravity", min=0.0),
    P("pectoral_arm_y", 0.14, "m", "Pectoral fins out from the centre line", min=0.0),
    P("lift_slope", 3.0, "1/rad", "Fin and rudder lift slope (low aspect ratio)", min=0.0),
    P("stall_angle", 0.35, "rad", "Fin and rudder stall: lift falls beyond this angle", min=0.01),
    P("rudder_area", 0.008, "m2", "Front rudder blade area", min=0.0),
    P("rudder_arm", 0.3, "m", "Front rudder ahead of the centre of gravity", min=0.0),
    P("inertia_roll", 0.08, "kg.m2", "Roll inertia with added inertia", min=1e-4),
    P("inertia_pitch", 0.6, "kg.m2", "Pitch inertia with added inertia", min=1e-4),
    P("inertia_yaw", 0.6, "kg.m2", "Yaw inertia with added inertia", min=1e-4),
    P("damping_roll", 0.4, "N.m.s/rad", "Roll damping", min=0.0),
    P("damping_pitch", 1.5, "N.m.s/rad", "Pitch damping", min=0.0),
    P("damping_yaw", 1.5, "N.m.s/rad", "Yaw damping", min=0.0),
    P("z0", 0.0, "m", "Initial height (negative: under water)"),
    # --- inputs: the FMU refuses a value outside its range (the roles' port limits) --------------
    I("u_motor_l", 0.0, "V", "Left motor voltage (positive swings the leg outward)", min=-U_IN_MAX, max=U_IN_MAX),
    I("u_motor_r", 0.0, "V", "Right motor voltage (positive swings the leg outward)", min=-U_IN_MAX, max=U_IN_MAX),
    I("rudder", 0.0, "rad", "Front rudder angle (positive turns left)", min=-RUDDER_IN_MAX, max=RUDDER_IN_MAX),
    I("fin_l", 0.0, "rad", "Left pectoral fin angle (water only)", min=-FIN_IN_MAX, max=FIN_IN_MAX),
    I("fin_r", 0.0, "rad", "Right pectoral fin angle (water only)", min=-FIN_IN_MAX, max=FIN_IN_MAX),
    I("brake", 0.0, "1", "Brake command 0..1", min=0.0, max=1.0),
    # --- truth outputs -------------------------------------------------------------
    O("x", "m", "Position x of the leg wheels' midpoint"),
    O("y", "m", "Position y of the leg wheels' midpoint"),
    O("z", "m", "Height (0 on land)"),
    O("psi", "rad", "Heading"),
    O("roll", "rad", "Roll angle"),
    O("pitch", "rad", "Pitch angle, nose up positive (the ground slope on land)"),
    O("v", "m/s", "Forward speed V_p"),
    O("a", "m/s2", "Forward acceleration a_o (eq. 8)"),
    O("yaw_rate", "rad/s", "Yaw rate d(psi)/dt"),
    O("phi_l", "rad", "Left leg angle to heading"),
    O("phi_r", "rad", "Right leg angle to heading"),
    O("omega_l", "rad/s", "Left leg rate d(phi_l)/dt"),
    O("omega_r", "rad/s", "Right leg rate d(phi_r)/dt"),
    O("beta_l", "rad", "Left anti-bias wheel deflection (eq. 11)"),
    O("beta_r", "rad", "Right anti-bias wheel deflection (eq. 11)"),
    O("N", "N", "Normal force per leg, mean of N_l and N_r (eq. 4)"),
    O("N_l", "N", "Normal force on the left leg wheel"),
    O("N_r", "N", "Normal force on the right leg wheel"),
    O("N_front", "N", "Normal force on the front wheel"),
    O("F_forward", "N", "Propulsion of both legs along the heading (eq. 3)"),
    O("F_resist", "N", "Rolling, air and brake resistance (eq. 5 plus brake)"),
    O("i_l", "A", "Left motor current"),
    O("i_r", "A", "Right motor current"),
    O("i2t_l", "A2.s", "Left motor current's square integrated from the start (an RMS between any two times)"),
    O("i2t_r", "A2.s", "Right motor current's square integrated from the start (an RMS between any two times)"),
    O("tau_l", "N.m", "Left motor torque at the leg"),
    O("tau_r", "N.m", "Right motor torque at the leg"),
    O("distance", "m", "Path length travelled, the integral of |v|"),
    O("water", "1", "How much the robot is in water: 0 on land, 1 swimming (the shoreline blends)"),
    O("heave_rate", "m/s", "Vertical speed dz/dt"),
    O("roll_rate", "rad/s", "Roll rate"),
    O("pitch_rate", "rad/s", "Pitch rate"),
    O("thrust", "N", "Caudal fins' thrust, both legs"),
    O("track_error", "m", "Signed distance of the front wheel from the line, left positive"),
    # --- sensor outputs ------------------------------------------------------------
    O("hall_l", "rad", "Left hall angle sensor"),
    O("hall_r", "rad", "Right hall angle sensor"),
    O("encoder_v", "m/s", "Speed encoder"),
    O("gyro_z", "rad/s", "Yaw gyro"),
    O("depth", "m", "Depth sensor (0 on land)"),
    O("imu_roll", "rad", "IMU roll"),
    O("imu_pitch", "rad", "IMU pitch"),
    O("imu_yaw", "rad", "IMU yaw"),
    O("ccd", "1", "Linear CCD (TSL1401) pixel intensities 0..1, pixel 0 leftmost", count=CCD_PIXELS),
    # --- appended, so that the value references above stay ------------------------
    P(
        "eq11_reverse",
        0,
        "1",
        "Reading of eq. (11) at V < 0: 0 kinematic (the wheel rolls along its contact "
        "velocity, the line taken modulo pi), 1 literal (the printed conditions: a kick gives +pi/4)",
        type="Int32",
        min=0,
        max=1,
    ),
]


def by_name() -> dict[str, Var]:
    return {v.name: v for v in VARIABLES}


def value_reference(name: str) -> int:
    """Value reference of a variable (FMI 3 numbering; same for FMI 2 scalars)."""
    for vr, v in enumerate(VARIABLES):
        if v.name == name:
            return vr
    raise KeyError(name)
