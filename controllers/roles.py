"""The controller roles: which bus signals each reads and writes, and its default period.

Bus signals are the FMU's outputs, the FMU's inputs, the scenario's setpoints and other
roles' outputs (speed -> motor goes through the bridge, one tick late, like a real bus).
"""

from __future__ import annotations

import math

from frobot.controllers.sdk import Port, Role, nominal_plant

# the ports' limits are the plant's defaults (plant/variables.py): the bridge refuses commands
# beyond them; a plant with a lower U_max or rudder_max clamps its inputs further itself
_PLANT = nominal_plant()
U_MAX = _PLANT["U_max"]
RUDDER_MAX = _PLANT["rudder_max"]
FIN_LIMIT = math.pi / 4  # rad: the pectoral fins' travel
NO_PAUSE_COMMAND = -1.0  # s: a pause input below 0 leaves the motor's gait its own `pause`

MOTOR = Role(
    "motor",
    inputs=(
        Port("hall_l", "rad", description="left leg angle to the heading (hall sensor)"),
        Port("hall_r", "rad", description="right leg angle to the heading (hall sensor)"),
        # the same range as the speed role's outputs these stand in for
        Port("omega_in", "rad/s", 0.0, 6.0, description="inward (power) swing rate to follow, from speed or setpoint"),
        Port("omega_out", "rad/s", 0.0, 6.0, description="outward (recovery) swing rate to follow"),
        Port(
            "pause",
            "s",
            default=NO_PAUSE_COMMAND,
            description="pause before the next kick; negative (the default): the gait's own",
        ),
    ),
    outputs=(
        Port("u_motor_l", "V", -U_MAX, U_MAX, description="left motor voltage; positive swings the leg outward"),
        Port("u_motor_r", "V", -U_MAX, U_MAX, description="right motor voltage; positive swings the leg outward"),
    ),
    period=0.001,
    description="gait generator and leg angle control: swing rates and hall angles -> motor volts",
)

SPEED = Role(
    "speed",
    inputs=(
        Port("encoder_v", "m/s", description="forward speed (encoder)"),
        Port("v_target", "m/s", description="target speed, from a setpoint"),
        Port("hall_l", "rad", description="left leg angle: marks the strokes"),
        Port("hall_r", "rad", description="right leg angle"),
    ),
    outputs=(
        Port("omega_in", "rad/s", 0.0, 6.0, description="inward (power) swing rate for the motor role"),
        Port("omega_out", "rad/s", 0.0, 6.0, description="outward (recovery) swing rate for the motor role"),
        Port("brake", "1", 0.0, 1.0, description="front wheel brake, 0 off .. 1 full"),
        Port(
            "pause",
            "s",
            NO_PAUSE_COMMAND,
            1.0,
            default=NO_PAUSE_COMMAND,
            description="pause before the next kick; negative (the default): not commanded",
        ),
    ),
    period=0.02,
    description="forward speed: encoder speed and target -> swing rates, pause and brake",
)

STEERING = Role(
    "steering",
    inputs=(
        Port("ccd", "1", size=128, description="linear CCD pixel intensities 0..1, pixel 0 leftmost"),
        Port("encoder_v", "m/s", description="forward speed (encoder)"),
    ),
    outputs=(
        Port("rudder", "rad", -RUDDER_MAX, RUDDER_MAX, description="front rudder angle; positive turns left"),
        Port("line_lost", "1", 0.0, 1.0, description="1 while no line is in view"),
    ),
    period=0.01,
    description="line following: CCD pixels -> front rudder angle",
)

FINS = Role(
    "fins",
    inputs=(
        Port("depth", "m", description="depth below the surface (0 on land)"),
        Port("imu_roll", "rad", description="roll angle, right side down positive"),
        Port("imu_pitch", "rad", description="pitch angle, nose up positive"),
        Port("depth_target", "m", description="target depth, from a setpoint"),
        Port("roll_target", "rad", description="target roll, from a setpoint"),
        Port("pitch_target", "rad", description="target pitch, from a setpoint"),
    ),
    outputs=(
        Port("fin_l", "rad", -FIN_LIMIT, FIN_LIMIT, description="left pectoral fin angle"),
        Port("fin_r", "rad", -FIN_LIMIT, FIN_LIMIT, description="right pectoral fin angle"),
    ),
    period=0.02,
    description="attitude under water: depth, roll, pitch -> pectoral fin angles",
)

ROLES: dict[str, Role] = {r.name: r for r in (MOTOR, SPEED, STEERING, FINS)}

# FMU inputs a role may drive, and the safe state applied when a controller is lost
FMU_INPUTS = ("u_motor_l", "u_motor_r", "rudder", "fin_l", "fin_r", "brake")
SAFE_STATE = {"u_motor_l": 0.0, "u_motor_r": 0.0, "rudder": 0.0, "fin_l": 0.0, "fin_r": 0.0, "brake": 1.0}


def role(name: str) -> Role:
    try:
        return ROLES[name]
    except KeyError:
        raise KeyError(f"unknown role {name!r} (roles: {', '.join(ROLES)})") from None
