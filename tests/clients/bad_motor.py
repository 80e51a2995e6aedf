"""A weak controller from outside the package, for the tests: a motor implementation that
answers every tick with `volts` on both motors, whatever its range. Run as
`python bad_motor.py RUN_ID ENDPOINT VOLTS`; it serves like `frobot controller`."""

from __future__ import annotations

import sys

from frobot.controllers import Controller, register
from frobot.controllers.host import serve
from frobot.controllers.net import config


@register("motor", "fixed_volts")
class FixedVolts(Controller):
    params = {"volts": 0.0}

    def step(self, t, inputs):
        return {"u_motor_l": self.p["volts"], "u_motor_r": self.p["volts"]}


run_id, endpoint, volts = sys.argv[1], sys.argv[2], float(sys.argv[3])
sys.exit(
    serve(
        "motor",
        "fixed_volts",
        run_id=run_id,
        zenoh_config=config(connect=[endpoint]),
        params={"volts": volts},
        quiet=True,
    )
)
