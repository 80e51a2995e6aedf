"""A controller host from outside the package, for the tests: one process serving the motor
role (the built-in PID) and the speed role with an implementation that asks for `omega` rad/s,
whatever its range. Run as `python bad_speed_host.py RUN_ID ENDPOINT OMEGA [huge_motor]`; it
serves like `frobot controller motor,speed --impl pid,too_fast`. With `huge_motor` the motor's
step_vector gives an int no float holds from 0.3 s on (the motor is first in the host's reply)."""

from __future__ import annotations

import sys

from frobot.controllers import Controller, register
from frobot.controllers.host import serve
from frobot.controllers.motor import PidMotor
from frobot.controllers.net import config


@register("speed", "too_fast")
class TooFast(Controller):
    params = {"omega": 1.0}

    def step(self, t, inputs):
        w = self.p["omega"]
        return {"omega_in": w, "omega_out": w, "brake": 0.0, "pause": -1.0}


@register("motor", "huge")
class Huge(PidMotor):
    def step_vector(self, t, x):
        y = super().step_vector(t, x)
        return (10**400, y[1]) if t >= 0.3 else y


run_id, endpoint, omega = sys.argv[1], sys.argv[2], float(sys.argv[3])
motor = "huge" if sys.argv[4:] == ["huge_motor"] else "pid"
sys.exit(
    serve(
        ["motor", "speed"],
        [motor, "too_fast"],
        run_id=run_id,
        zenoh_config=config(connect=[endpoint]),
        params={"speed": {"omega": omega}},
        quiet=True,
    )
)
