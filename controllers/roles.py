"""The controller roles: which bus signals each reads and writes, and its default period.

Bus signals are the FMU's outputs, the FMU's inputs, the scenario's setpoints and other
roles' outputs (speed -> motor goes through the bridge, one tick late, like a real bus).
"""
from __future__ import annotations

import math

from frobot.controllers.sdk import Port, Role

RUDDER_MAX = 0.75
U_MAX = 30.0
NO_PAUSE_COMMAND = -1.0  # s: a pause input below 0 leaves the motor's gait its own `pause`

MOTOR = Role(
    "motor",
    inputs=(
        Port("hall_l", "rad", description="left leg angle"),
        Port("hall_r", "rad", description="right leg angle"),
        Port("omega_in", "rad/s", description="inward swing rate"),
        Port("omega_out", "rad/s", description="outward swing rate"),
        Port("pause", "s", default=NO_PAUSE_COMMAND,
             description="pause before the next kick; negative (the default): the gait's own"),
    ),
    outputs=(
        Port("u_motor_l", "V", -U_MAX, U_MAX),
        Port("u_motor_r", "V", -U_MAX, U_MAX),
    ),
    period=0.001,
    description="gait generator and leg angle control: swing rates and hall angles -> motor volts",
)

SPEED = Role(
    "speed",
    inputs=(Port("encoder_v", "m/s"), Port("v_target", "m/s"),
            Port("hall_l", "rad", description="left leg angle: marks the strokes"),
            Port("hall_r", "rad", description="right leg angle")),
    outputs=(
        Port("omega_in", "rad/s", 0.0, 6.0),
        Port("omega_out", "rad/s", 0.0, 6.0),
        Port("brake", "1", 0.0, 1.0),
        Port("pause", "s", NO_PAUSE_COMMAND, 1.0, default=NO_PAUSE_COMMAND,
             description="pause before the next kick; negative (the default): not commanded"),
    ),
    period=0.02,
    description="forward speed: encoder speed and target -> swing rates, pause and brake",
)

STEERING = Role(
    "steering",
    inputs=(Port("ccd", "1", size=128), Port("encoder_v", "m/s")),
    outputs=(Port("rudder", "rad", -RUDDER_MAX, RUDDER_MAX),
             Port("line_lost", "1", 0.0, 1.0, description="1 while no line is in view")),
    period=0.01,
    description="line following: CCD pixels -> front rudder angle",
)

FINS = Role(
    "fins",
    inputs=(
        Port("depth", "m"), Port("imu_roll", "rad"), Port("imu_pitch", "rad"),
        Port("depth_target", "m"), Port("roll_target", "rad"), Port("pitch_target", "rad"),
    ),
    outputs=(Port("fin_l", "rad", -math.pi / 4, math.pi / 4), Port("fin_r", "rad", -math.pi / 4, math.pi / 4)),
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
