"""A controller host from outside the package, for the tests: one process serving the motor
role (the built-in PID) and the speed role with an implementation that asks for `omega` rad/s,
whatever its range. Run as `python bad_speed_host.py RUN_ID ENDPOINT OMEGA`; it serves like
`frobot controller motor,speed --impl pid,too_fast`."""

from __future__ import annotations

import sys

from frobot.controllers import Controller, register
from frobot.controllers.host import serve
from frobot.controllers.net import config


@register("speed", "too_fast")
class TooFast(Controller):
    params = {"omega": 1.0}

    def step(self, t, inputs):
        w = self.p["omega"]
        return {"omega_in": w, "omega_out": w, "brake": 0.0, "pause": -1.0}


run_id, endpoint, omega = sys.argv[1], sys.argv[2], float(sys.argv[3])
sys.exit(
    serve(
        ["motor", "speed"],
        ["pid", "too_fast"],
        run_id=run_id,
        zenoh_config=config(connect=[endpoint]),
        params={"speed": {"omega": omega}},
        quiet=True,
    )
)
