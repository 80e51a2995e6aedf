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
- `ff_pd`: the tight loop: reversals as fast as the supply allows, the nominal model's inverse as
  feed-forward (back-EMF, friction, inertia), a PD per leg at a 150 rad/s crossover.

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
    """The tight leg loop: a gait the motor can follow, the model's inverse as feed-forward, and a
    PD per leg for what the model leaves out (the ground's torque, the winding's inductance).

    Gait (SupplyGait): the triangular gait of `pid`, but each reversal as fast as the supply
    allows: the reference decelerates and accelerates at what `supply_share` of U_max gives the
    nominal leg at its rate, alpha = +-(share U_max eta n k_t / R) / J -+ (k_e n eta n k_t / R + b) w / J,
    braking so that the rate is zero exactly at the swing limit (the reference overshoots neither
    the range nor the rate). Per tick the feed-forward is the volts the nominal leg needs for the
    tick's mean rate and acceleration: u = (k_emf + k_friction) w + J_R dw/dt, with k_emf = k_e n
    (the back-EMF), k_friction = R b / (eta n k_t) (the joint's friction) and J_R = J R / (eta n k_t),
    J = J_leg + n^2 J_rotor. The PD acts on the angle error and its change over a tick; kp, kd: a
    150 rad/s crossover, about 76 deg phase margin and 20 dB gain margin on the discrete loop
    (controllers.motor_design.margins(kp, 0, kd)). At the default plant the legs stay within
    0.2 mrad of the range; their rates overshoot by up to 7 % for a few ms after a reversal."""

    params: ClassVar[dict[str, Any]] = {
        **GAIT_PARAMS,
        "kp": Param(950.0, min=0.0, unit="V/rad", doc="proportional gain on the leg angle error"),
        "kd": Param(6.3, min=0.0, unit="V.s/rad", doc="derivative gain on the error's change per tick"),
        "k_emf": Param(
            model=lambda m: m["k_e"] * m["gear_ratio"],
            min=0.0,
            unit="V.s/rad",
            doc="back-EMF at the leg; default k_e * gear_ratio of the plant",
        ),
        "k_friction": Param(
            model=lambda m: m["R_motor"] * m["b_leg"] / (m["gear_efficiency"] * m["gear_ratio"] * m["k_t"]),
            min=0.0,
            unit="V.s/rad",
            doc="volts per leg rate for the joint's viscous friction; default R b_leg / (eta n k_t)",
        ),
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
        "supply_share": Param(
            0.95,
            min=0.05,
            max=1.0,
            doc="share of the supply the reversals' reference may take; the rest is the PD's headroom",
        ),
    }

    def reset(self) -> None:
        super().reset()
        p = self.p
        self.supply_gait = SupplyGait(
            p["phi_min"],
            p["phi_max"],
            p["pause"],
            p["hold_angle"],
            volts=p["supply_share"] * p["u_max"],
            k_v=p["k_emf"] + p["k_friction"],
            J_R=p["J_R"],
        )
        self.last_e = [0.0, 0.0]
        self.k_v = p["k_emf"] + p["k_friction"]

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, float]:
        p, dt = self.p, self.period
        y = (inputs["hall_l"], inputs["hall_r"])
        ref, rate, accel = self.supply_gait.step(
            dt, inputs["omega_in"], inputs["omega_out"], 0.5 * (y[0] + y[1]), inputs["pause"]
        )
        ff = self.k_v * rate + p["J_R"] * accel
        out = []
        for k in (0, 1):
            e = ref - y[k]
            de = 0.0 if self.last[k] is None else (e - self.last_e[k]) / dt
            self.last[k], self.last_e[k] = y[k], e
            u = ff + p["kp"] * e + p["kd"] * de
            out.append(min(max(u, -p["u_max"]), p["u_max"]))
        return {"u_motor_l": out[0], "u_motor_r": out[1]}


class SupplyGait:
    """The triangular gait with reversals the motor can follow (FeedforwardPdMotor's reference).

    step(dt, ...) returns the reference angle at the tick's start (rad) and the reference's mean
    rate (rad/s) and mean acceleration (rad/s2) over the tick [t, t + dt]. Inside the tick the
    reference is integrated in `substeps` steps: toward the phase's rate at the acceleration
    `volts` give the nominal leg, a0 - b0 |w| (a0 = volts / J_R, b0 = k_v / J_R, k_v the volts
    per rad/s of back-EMF and friction: the back-EMF eats into it), braking at a0 + b0 |w| (the
    back-EMF helps) from where the braking distance w / b0 - a0 / b0^2 ln(1 + b0 w / a0) reaches
    the limit, and there the rate is zero."""

    def __init__(
        self,
        phi_min: float,
        phi_max: float,
        pause: float,
        hold_angle: float | None,
        *,
        volts: float,
        k_v: float,
        J_R: float,
        substeps: int = 10,
    ):
        self.limits, self.pause, self.hold = (phi_min, phi_max), pause, hold_angle
        self.a0, self.b0 = volts / J_R, k_v / J_R
        self.substeps = substeps
        self.ref: float | None = None
        self.rate = 0.0
        self.phase = "in"
        self.pause_left = 0.0

    def braking_distance(self, speed: float) -> float:
        """Angle (rad) the reference needs to stop from `speed` (rad/s)."""
        a0, b0 = self.a0, self.b0
        return speed / b0 - a0 / (b0 * b0) * math.log1p(b0 * speed / a0)

    def step(
        self, dt: float, omega_in: float, omega_out: float, measured: float, pause: float = -1.0
    ) -> tuple[float, float, float]:
        if self.hold is not None:
            return self.hold, 0.0, 0.0
        if self.ref is None:  # start from where the legs are (at rest), without a jump
            self.ref = min(max(measured, self.limits[0]), self.limits[1])
        ref0, rate0 = self.ref, self.rate
        h, a0, b0 = dt / self.substeps, self.a0, self.b0
        for _ in range(self.substeps):
            if self.phase == "pause":
                self.pause_left -= h
                if self.pause_left <= 1e-12:
                    self.phase = "in"
                continue
            d = -1.0 if self.phase == "in" else 1.0  # inward: toward phi_min
            limit = self.limits[0] if d < 0 else self.limits[1]
            target = omega_in if d < 0 else omega_out
            s = d * self.rate  # speed toward the limit
            if s > 0 and self.braking_distance(s) >= d * (limit - self.ref):
                s_new = max(0.0, s - (a0 + b0 * s) * h)
            elif s < target:
                s_new = min(target, s + max(0.0, a0 - b0 * s) * h)
            else:
                s_new = max(target, s - (a0 + b0 * s) * h)
            self.ref += d * 0.5 * (s + s_new) * h
            self.rate = d * s_new
            if d * (limit - self.ref) <= 0.0 or (s > 0 and s_new == 0.0):  # at the limit: reverse
                self.ref, self.rate = limit, 0.0
                if d < 0:
                    self.phase = "out"
                else:
                    self.pause_left = self.pause if pause < 0 else pause
                    self.phase = "pause" if self.pause_left > 1e-12 else "in"
        return ref0, (self.ref - ref0) / dt, (self.rate - rate0) / dt
