"""Motor role: the gait generator and the leg angle loop.

The gait (Section IV of the paper): inward swing at omega_in from phi_max down to phi_min, outward
at omega_out back to phi_max, then a pause (~150 ms) before the next kick; the range is
[3 pi/20, 11 pi/40]. The pause is the `pause` parameter unless the speed role commands one
(its `pause` output, read at each reversal at phi_max). Both legs follow the same reference,
so they swing symmetrically.

Implementations:
- `pid`: the paper's inner loop, a PID per leg on the hall angle (derivative on the error rate,
  with the reference rate known), output clamped to the supply, conditional integration as
  anti-windup. Gains from `controllers.motor_design` (python-control).
- `ff_pd`: feed-forward of the back-EMF and inertia the reference needs, plus a PD on the error.

What they know of the plant (the supply limit; ff_pd's back-EMF and inertia) is their `plant`
parameter over plant/variables.py's defaults: a scenario that changes the motor or gear tells
the controller by giving it the same values (`params: {plant: {gear_ratio: 100}}`), or not.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar

from frobot.controllers.sdk import PLANT_PARAM, Controller, Param, register
from frobot.plant.paper import SWING_RANGE

PHI_MIN, PHI_MAX = SWING_RANGE

GAIT_PARAMS: dict[str, Any] = {
    "phi_min": Param(PHI_MIN, min=0.0, max=math.pi / 2, unit="rad", doc="inner swing limit (the paper's 3 pi/20)"),
    "phi_max": Param(PHI_MAX, min=0.0, max=math.pi / 2, unit="rad", doc="outer swing limit (the paper's 11 pi/40)"),
    "pause": Param(0.15, min=0.0, max=10.0, unit="s", doc="pause at the outer limit before each kick"),
    "hold_angle": Param(
        None,
        type=float,
        optional=True,
        min=0.0,
        max=math.pi / 2,
        unit="rad",
        doc="hold both legs at this angle instead of swinging (Fig. 17's descent); null: swing",
    ),
    "plant": PLANT_PARAM,
    "u_max": Param(
        model=lambda m: m["U_max"], positive=True, unit="V", doc="output limit; default the plant's supply U_max"
    ),
}


class Gait:
    """Reference leg angle and rate. Phases: 'in' (power stroke), 'out', 'pause'."""

    def __init__(self, phi_min: float, phi_max: float, pause: float, hold_angle: float | None = None):
        self.phi_min, self.phi_max, self.pause, self.hold = phi_min, phi_max, pause, hold_angle
        self.ref: float | None = None
        self.phase = "in"
        self.pause_left = 0.0

    def step(
        self, dt: float, omega_in: float, omega_out: float, measured: float, pause: float = -1.0
    ) -> tuple[float, float]:
        """Advance by dt (s); returns (reference angle rad, reference rate rad/s). pause (s): the
        pause taken at the next reversal at phi_max; negative: the gait's own."""
        if self.hold is not None:
            return self.hold, 0.0
        if self.ref is None:  # start from where the legs are, without a jump
            self.ref = min(max(measured, self.phi_min), self.phi_max)
        if self.phase == "in":
            self.ref -= omega_in * dt
            rate = -omega_in
            if self.ref <= self.phi_min:
                self.ref, self.phase = self.phi_min, "out"
        elif self.phase == "out":
            self.ref += omega_out * dt
            rate = omega_out
            if self.ref >= self.phi_max:
                self.ref, self.phase = self.phi_max, "pause"
                self.pause_left = self.pause if pause < 0 else pause
        else:
            rate = 0.0
            self.pause_left -= dt
            if self.pause_left <= 1e-12:
                self.phase = "in"
        return self.ref, rate


class _GaitMotor(Controller):
    """A motor controller: the gait's reference for both legs, a law per leg."""

    def __init__(self, period: float, **params: Any):
        super().__init__(period, **params)
        self.reset()

    @classmethod
    def check_together(cls, p: dict[str, Any]) -> None:
        if not p["phi_min"] < p["phi_max"]:
            raise ValueError(f"phi_min ({p['phi_min']}) must be below phi_max ({p['phi_max']})")

    def reset(self) -> None:
        p = self.p
        self.gait = Gait(p["phi_min"], p["phi_max"], p["pause"], p["hold_angle"])
        self.last: list[float | None] = [None, None]


@register("motor", "pid")
class PidMotor(_GaitMotor):
    """The paper's inner loop: a PID per leg on the hall angle, clamped, with anti-windup."""

    # the gains: motor_design.design_pid at a 60 rad/s crossover on the plant's defaults (386, 3863,
    # 3.86), rounded; for another plant, design them with design_pid(crossover, **plant)
    params: ClassVar[dict[str, Any]] = {
        **GAIT_PARAMS,
        "kp": Param(400.0, min=0.0, unit="V/rad", doc="proportional gain on the leg angle error"),
        "ki": Param(4000.0, min=0.0, unit="V/(rad.s)", doc="integral gain"),
        "kd": Param(4.0, min=0.0, unit="V.s/rad", doc="derivative gain on the error rate"),
    }

    def reset(self) -> None:
        super().reset()
        p = self.p
        self.integral = [0.0, 0.0]
        # the gains as plain attributes: this runs at 1 kHz
        self.kp, self.ki, self.kd, self.u_max = p["kp"], p["ki"], p["kd"], p["u_max"]

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, float]:
        u_l, u_r = self.step_vector(
            t, (inputs["hall_l"], inputs["hall_r"], inputs["omega_in"], inputs["omega_out"], inputs["pause"])
        )
        return {"u_motor_l": u_l, "u_motor_r": u_r}

    def step_vector(self, t: float, x: Sequence[float]) -> tuple[float, float]:
        """(hall_l, hall_r, omega_in, omega_out, pause) -> (u_motor_l, u_motor_r). The law is
        written out for each leg: a loop over the legs cost 0.4 us more a step (of 2-3 us)."""
        y_l, y_r, omega_in, omega_out, pause = x
        dt, kp, kd, u_max, integral = self.period, self.kp, self.kd, self.u_max, self.integral
        ref, rate = self.gait.step(dt, omega_in, omega_out, 0.5 * (y_l + y_r), pause)
        last_l, last_r = self.last
        self.last = [y_l, y_r]
        # left leg: PID on the angle, derivative on the error rate, clamped to the supply
        e = ref - y_l
        u = kp * e + integral[0] + kd * (rate - (0.0 if last_l is None else (y_l - last_l) / dt))
        if not (u >= u_max or u <= -u_max) or (u > 0) != (e > 0):  # integrate unless it winds up
            integral[0] += self.ki * e * dt
        u_l = u_max if u > u_max else (-u_max if u < -u_max else u)
        # right leg: the same
        e = ref - y_r
        u = kp * e + integral[1] + kd * (rate - (0.0 if last_r is None else (y_r - last_r) / dt))
        if not (u >= u_max or u <= -u_max) or (u > 0) != (e > 0):
            integral[1] += self.ki * e * dt
        u_r = u_max if u > u_max else (-u_max if u < -u_max else u)
        return u_l, u_r


@register("motor", "ff_pd")
class FeedforwardPdMotor(_GaitMotor):
    """Feed-forward of the back-EMF and the reversals' inertia, plus a PD per leg.

    u = emf_gain * k_emf * rate_ref + J_R * accel_ref + kp * e + kd * de/dt, from the nominal
    plant: k_emf = k_e * gear_ratio (V.s/rad) the back-EMF at the leg, J_R = J R / (eta gear k_t)
    (V.s2/rad) the volts a reversal's acceleration takes, J = J_leg + gear_ratio^2 J_rotor."""

    params: ClassVar[dict[str, Any]] = {
        **GAIT_PARAMS,
        "kp": Param(300.0, min=0.0, unit="V/rad", doc="proportional gain on the leg angle error"),
        "kd": Param(3.0, min=0.0, unit="V.s/rad", doc="derivative gain on the error rate"),
        "k_emf": Param(
            model=lambda m: m["k_e"] * m["gear_ratio"],
            min=0.0,
            unit="V.s/rad",
            doc="back-EMF at the leg; default k_e * gear_ratio of the plant",
        ),
        # 1.25 (first written as a division by the gear efficiency 0.8, which the back-EMF does not
        # have): the surplus drives the current the ground's load and the joint's friction take
        "emf_gain": Param(1.25, min=0.0, max=5.0, doc="feed-forward per volt of back-EMF (tuned)"),
        "J_R": Param(
            model=lambda m: (
                (m["J_leg"] + m["gear_ratio"] ** 2 * m["J_rotor"])
                * m["R_motor"]
                / (m["gear_efficiency"] * m["gear_ratio"] * m["k_t"])
            ),
            min=0.0,
            unit="V.s2/rad",
            doc="volts per leg acceleration; default from the plant's inertias and motor",
        ),
    }

    def reset(self) -> None:
        super().reset()
        self.last_rate = 0.0

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, float]:
        p, dt = self.p, self.period
        y = (inputs["hall_l"], inputs["hall_r"])
        ref, rate = self.gait.step(dt, inputs["omega_in"], inputs["omega_out"], 0.5 * (y[0] + y[1]), inputs["pause"])
        accel = (rate - self.last_rate) / dt
        self.last_rate = rate
        emf = p["emf_gain"] * p["k_emf"]
        out = []
        for k in (0, 1):
            measured_rate = 0.0 if self.last[k] is None else (y[k] - self.last[k]) / dt
            self.last[k] = y[k]
            u = emf * rate + p["J_R"] * accel + p["kp"] * (ref - y[k]) + p["kd"] * (rate - measured_rate)
            out.append(min(max(u, -p["u_max"]), p["u_max"]))
        return {"u_motor_l": out[0], "u_motor_r": out[1]}
