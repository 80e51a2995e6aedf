"""`constant`: every role's simplest implementation, outputs held at fixed values.

Useful as a stand-in (fins neutral on land, a fixed rudder, fixed swing rates), and for
measuring the exchange itself: its step costs next to nothing. Parameters are the role's
output names, each within its port's range; unset outputs are 0 (the safe value of every FMU
input but the brake), or the port's default where it has one (the speed role's `pause`: not
commanded).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from frobot.controllers.roles import ROLES
from frobot.controllers.sdk import Controller, Param


def _constant(role: str) -> type[Controller]:
    ports = ROLES[role].outputs
    outputs = [p.name for p in ports]

    def bound(x: float) -> float | None:
        return x if math.isfinite(x) else None

    class Constant(Controller):
        params = {
            p.name: Param(
                0.0 if p.default is None else p.default,
                min=bound(p.min),
                max=bound(p.max),
                unit=p.unit,
                doc=p.description,
            )
            for p in ports
        }

        def __init__(self, period: float, **params: Any):
            super().__init__(period, **params)
            self.reset()

        def reset(self) -> None:
            self.y = tuple(float(self.p[n]) for n in outputs)  # what pack_outputs makes of `step`

        def step(self, t: float, inputs: dict[str, Any]) -> dict[str, float]:
            return self.p

        def step_vector(self, t: float, x: Sequence[float]) -> tuple[float, ...]:
            return self.y

    Constant.__name__ = Constant.__qualname__ = f"Constant{role.capitalize()}"
    Constant.__doc__ = f"{role}: outputs {', '.join(outputs)} held at their parameters' values."
    return Constant


ConstantMotor = _constant("motor")
ConstantSpeed = _constant("speed")
ConstantSteering = _constant("steering")
ConstantFins = _constant("fins")
