"""Speed role: forward speed from the encoder -> swing rates (omega_in, omega_out), the pause
before each kick, and the brake.

Implementations:
- `fuzzy_pid`: the paper's outer loop (Fig. 18), a fuzzy self-tuning PID (Section V-C, its ref.
  [24]). Speed error e and its rate ec, scaled to the universe [-3, 3], each with 7 triangular
  terms NB NM NS ZO PS PM PB; three 7x7 rule tables give dKp, dKi, dKd (Mamdani: min for AND,
  max aggregation, centroid). Only 2 x 2 rules fire for any input, and the aggregated set is
  piecewise linear, so its centroid is integrated exactly, in closed form (no sampled universe).
- `pid`: the same loop with fixed gains, for the paper's comparison.

Both act once per stroke. The legs' hall angles mark the end of each kick; the feedback is the
mean speed over the stroke just completed (one kick, the return and the pause: the speed's own
ripple averages out, and the loop sees each stroke as soon as it ends). From the error the loop
commands, for the next stroke and within the paper's ranges:
- omega_in = feed-forward (the inverse of the simulation fit (12), for the target raised by the
  pause's share of the period) + PID, in [omega_min, omega_max], and at most the rate at which
  the wheels reach the sliding limit (eqs. 10, 11: omega L = sqrt(2) V sin(phi + pi/4), i.e.
  `slide_gain` V at mid-stroke; a faster kick only slides), a cap never below `omega_start`
  (from rest every rate slides: the slower kick lasts longer and gains more);
- omega_out and the pause by how far below the target the robot is: at an error of
  `accel_full` or more the fastest return (`omega_out_max`, the paper's 1.755 rad/s) and no
  pause, below `accel_from` the paper's nominal gait (`omega_out`, 0.78 rad/s, and `pause`,
  0.15 s), linearly between. Near the target the loop acts on omega_in alone: the gait's other
  two levers would add gain there and make the per-stroke loop hunt.
The brake is a PI on overspeed, every period, for descents. `direction = -1` drives a robot
with reversed wheels backward (targets and speeds negative).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from frobot.controllers.sdk import Controller, Param, register
from frobot.plant.paper import EQ12_FITS

# term index: 0 NB, 1 NM, 2 NS, 3 ZO, 4 PS, 5 PM, 6 PB; rows e (NB..PB), columns ec (NB..PB)
NB, NM, NS, ZO, PS, PM, PB = range(7)
RULES_KP = np.array(
    [
        [PB, PB, PM, PM, PS, ZO, ZO],
        [PB, PB, PM, PS, PS, ZO, NS],
        [PM, PM, PM, PS, ZO, NS, NS],
        [PM, PM, PS, ZO, NS, NM, NM],
        [PS, PS, ZO, NS, NS, NM, NM],
        [PS, ZO, NS, NM, NM, NM, NB],
        [ZO, ZO, NM, NM, NM, NB, NB],
    ]
)
RULES_KI = np.array(
    [
        [NB, NB, NM, NM, NS, ZO, ZO],
        [NB, NB, NM, NS, NS, ZO, ZO],
        [NB, NM, NS, NS, ZO, PS, PS],
        [NM, NM, NS, ZO, PS, PM, PM],
        [NM, NS, ZO, PS, PS, PM, PB],
        [ZO, ZO, PS, PS, PM, PB, PB],
        [ZO, ZO, PS, PM, PM, PB, PB],
    ]
)
RULES_KD = np.array(
    [
        [PS, NS, NB, NB, NB, NM, PS],
        [PS, NS, NB, NM, NM, NS, ZO],
        [ZO, NS, NM, NM, NS, NS, ZO],
        [ZO, NS, NS, NS, NS, NS, ZO],
        [ZO, ZO, ZO, ZO, ZO, ZO, ZO],
        [PB, NS, PS, PS, PS, PS, PB],
        [PB, PM, PM, PM, PS, PS, PB],
    ]
)
RULES = np.stack([RULES_KP, RULES_KI, RULES_KD])  # (3, 7, 7)

RULE_TABLES = RULES.tolist()  # nested lists: indexing them is cheaper than numpy's


def _fuzzify(x: float) -> tuple[tuple[int, int], tuple[float, float]]:
    """The two terms a value in [-3, 3] belongs to, with their membership degrees."""
    x = min(max(x, -3.0), 3.0)
    i = min(int(math.floor(x + 3.0)), 5)
    w = x + 3.0 - i
    return (i, i + 1), (1.0 - w, w)


def centroid(strength: list[float]) -> float:
    """Centroid of the set max_t min(strength[t], triangle_t) on [-3, 3], exactly; triangle_t has
    its peak at t - 3 and half-width 1. On the unit interval between peaks j - 3 and j - 2 only
    two triangles are non-zero, the falling one clipped at a = strength[j] and the rising one at
    b = strength[j + 1]; in u = x - (j - 3) the set is min(a, 1 - u) left of where they cross,
    u*, and min(b, u) right of it, each a line with one kink: integrated in closed form."""
    area = moment = 0.0
    for j in range(6):
        a, b = strength[j], strength[j + 1]
        if a == 0.0 and b == 0.0:
            continue
        u = a if a <= b and a <= 0.5 else (1.0 - b if b <= a and b <= 0.5 else 0.5)
        k = 1.0 - a  # left of u*: min(a, 1 - u), kink at k
        if u <= k:
            area_l, moment_l = a * u, 0.5 * a * u * u
        else:
            area_l = a * k + (u - 0.5 * u * u) - (k - 0.5 * k * k)
            moment_l = 0.5 * a * k * k + (0.5 * u * u - u * u * u / 3) - (0.5 * k * k - k * k * k / 3)
        m = u if u > b else b  # right of u*: min(b, u), kink at b
        area_r = 0.5 * (m * m - u * u) + b * (1.0 - m)
        moment_r = (m * m * m - u * u * u) / 3 + 0.5 * b * (1.0 - m * m)
        area_j = area_l + area_r
        area += area_j
        moment += (j - 3) * area_j + moment_l + moment_r
    return moment / area if area > 0.0 else 0.0


def fuzzy_gains(e_n: float, ec_n: float) -> tuple[float, float, float]:
    """(dKp, dKi, dKd) in [-3, 3] for normalised error and error rate (Mamdani, centroid)."""
    (e0, e1), (we0, we1) = _fuzzify(e_n)
    (c0, c1), (wc0, wc1) = _fuzzify(ec_n)
    rules = ((e0, c0, min(we0, wc0)), (e0, c1, min(we0, wc1)), (e1, c0, min(we1, wc0)), (e1, c1, min(we1, wc1)))
    gains = []
    for table in RULE_TABLES:
        strength = [0.0] * 7  # per output term: the strongest rule that concludes it (max)
        for i, j, w in rules:
            if w > strength[table[i][j]]:
                strength[table[i][j]] = w
        gains.append(centroid(strength))
    return gains[0], gains[1], gains[2]


def feedforward_omega_in(v_target: float, omega_out: float) -> float:
    """omega_in that the paper's simulation fit (12) says gives v_target (rad/s)."""
    b, a, k3, k4 = EQ12_FITS["eq12_sim"]
    c = k3 * omega_out + k4 * omega_out**2 - v_target
    disc = b * b - 4 * a * c
    return (-b + math.sqrt(disc)) / (2 * a) if disc >= 0 else 2 * b / (-2 * a)


BASE_PARAMS: dict[str, Any] = {
    "kp": Param(
        2.5,
        min=0.0,
        unit="(rad/s)/(m/s)",
        doc="proportional gain on the stroke's speed error (tuned per implementation)",
    ),
    "ki": Param(1.5, min=0.0, unit="(rad/s)/m", doc="integral gain"),
    "kd": Param(0.05, min=0.0, unit="(rad/s)/(m/s2)", doc="gain on the error's rate from stroke to stroke"),
    "omega_min": Param(0.78, positive=True, max=6.0, unit="rad/s", doc="lowest inward swing rate (the paper's range)"),
    "omega_max": Param(2.34, positive=True, max=6.0, unit="rad/s", doc="highest inward swing rate (the paper's range)"),
    "omega_start": Param(1.17, positive=True, max=6.0, unit="rad/s", doc="the slowest kick the sliding cap allows"),
    "slide_gain": Param(
        4.7, min=0.0, unit="(rad/s)/(m/s)", doc="kick rate cap per m/s of speed: sqrt(2) sin(phi_mid + pi/4) / L_2"
    ),
    "omega_out": Param(0.78, positive=True, max=6.0, unit="rad/s", doc="the nominal outward (return) swing rate"),
    "omega_out_max": Param(
        1.755, positive=True, max=6.0, unit="rad/s", doc="the fastest return, the paper's highest tested"
    ),
    "pause": Param(0.15, min=0.0, max=1.0, unit="s", doc="the nominal pause before each kick"),
    "accel_from": Param(
        0.1, min=0.0, unit="m/s", doc="below the target by this much the return speeds up and the pause shortens"
    ),
    "accel_full": Param(0.25, positive=True, unit="m/s", doc="... fully at this much below"),
    "stroke": Param(
        11 * math.pi / 40 - 3 * math.pi / 20,
        positive=True,
        max=math.pi / 2,
        unit="rad",
        doc="the gait's swing (phi_max - phi_min)",
    ),
    "phi_min": Param(
        3 * math.pi / 20, min=0.0, max=math.pi / 2, unit="rad", doc="the kick ends here (the hall angles tell)"
    ),
    "stroke_timeout": Param(2.5, positive=True, unit="s", doc="act anyway when no stroke ends (legs held)"),
    "feedforward": Param(True, doc="feed omega_in forward from the inverse of the paper's fit (12)"),
    "brake_kp": Param(1.5, min=0.0, unit="1/(m/s)", doc="brake per m/s of overspeed"),
    "brake_ki": Param(3.0, min=0.0, unit="1/m", doc="brake integral gain"),
    "brake_tau": Param(0.1, min=0.0, unit="s", doc="low-pass of the speed the brake acts on"),
    "brake_enable": Param(True, doc="brake on overspeed (descents, steps down)"),
    "brake_on": Param(0.08, min=0.0, unit="m/s", doc="engage at this overspeed with the gait at its slowest"),
    "brake_hard": Param(0.1, min=0.0, unit="m/s", doc="engage at this overspeed at any gait"),
    "brake_release": Param(0.5, min=0.0, unit="s", doc="let go after this long at zero"),
    "direction": Param(1.0, choices=(1.0, -1.0), doc="+1 forward; -1 a robot with reversed wheels, driven backward"),
}


def _tuned(**defaults: float) -> dict[str, Any]:
    """BASE_PARAMS with other defaults for some (an implementation's tuned gains)."""
    return {**BASE_PARAMS, **{name: replace(BASE_PARAMS[name], default=v) for name, v in defaults.items()}}


class _SpeedLoop(Controller):
    """Shared structure of both speed controllers; subclasses choose the gains each stroke."""

    def __init__(self, period: float, **params: Any):
        super().__init__(period, **params)
        self.reset()

    def reset(self) -> None:
        self.cmd: dict[str, float] | None = None
        self.target = 0.0
        self.v_sum, self.n_sum, self.since = 0.0, 0, 0.0  # this stroke's speeds, its duration
        self.kick_low = False
        self.v_stroke: float | None = None
        self.integral = 0.0
        self.v_brake: float | None = None
        self.braking = False
        self.brake_idle = 0.0
        self.brake_integral = 0.0

    def gains(self, e: float, ec: float) -> tuple[float, float, float]:
        return self.p["kp"], self.p["ki"], self.p["kd"]

    def _stroke_ended(self, phi: float) -> bool:
        """True once per stroke, when the legs leave phi_min after a kick."""
        lo = self.p["phi_min"]
        if phi < lo + 0.02:
            self.kick_low = True
        elif self.kick_low and phi > lo + 0.04:
            self.kick_low = False
            return True
        return self.since >= self.p["stroke_timeout"]

    def _feedforward(self, target: float, gait: dict[str, float]) -> float:
        """omega_in by the inverse of fit (12) for the target, raised by the pause's share."""
        p = self.p
        if not p["feedforward"] or target <= 0:
            return 0.0
        omega_out, pause = gait["omega_out"], gait["pause"]
        swing = p["stroke"] / feedforward_omega_in(target, omega_out) + p["stroke"] / omega_out
        return feedforward_omega_in(target * (1.0 + pause / swing), omega_out)

    def _command(self, v_now: float, target: float) -> dict[str, float]:
        """The next stroke's gait from the last stroke's mean speed (v_now at the start)."""
        p = self.p
        duration = max(self.since, self.period)
        v = self.v_sum / self.n_sum if self.n_sum else v_now
        e = target - v
        ec = 0.0 if self.v_stroke is None else -(v - self.v_stroke) / duration
        self.v_stroke = v
        kp, ki, kd = self.gains(e, ec)
        # 1: accelerating; 0 near the target (no extra loop gain there: the nominal gait)
        s = min(max((e - p["accel_from"]) / (p["accel_full"] - p["accel_from"]), 0.0), 1.0)
        omega_out = p["omega_out"] + s * (p["omega_out_max"] - p["omega_out"])
        pause = (1.0 - s) * p["pause"]
        u = self._feedforward(target, {"omega_out": omega_out, "pause": pause}) + kp * e + self.integral + kd * ec
        hi = min(p["omega_max"], max(p["omega_start"], p["slide_gain"] * v_now))
        lo = min(p["omega_min"], hi)
        # conditional integration: not at a limit it pushes further into
        if lo < u < hi or (u >= hi and e < 0) or (u <= lo and e > 0):
            self.integral += ki * e * duration
        omega_in = min(max(u, lo), hi)
        self.v_sum, self.n_sum, self.since = 0.0, 0, 0.0
        return {"omega_in": omega_in, "omega_out": omega_out, "pause": pause}

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, float]:
        omega_in, omega_out, brake, pause = self.step_vector(
            t, (inputs["encoder_v"], inputs["v_target"], inputs["hall_l"], inputs["hall_r"])
        )
        return {"omega_in": omega_in, "omega_out": omega_out, "brake": brake, "pause": pause}

    def step_vector(self, t: float, x: Sequence[float]) -> tuple[float, float, float, float]:
        """(encoder_v, v_target, hall_l, hall_r) -> (omega_in, omega_out, brake, pause)."""
        encoder_v, v_target, hall_l, hall_r = x
        p, dt = self.p, self.period
        d = p["direction"]
        v = d * encoder_v
        target = d * v_target
        if self.cmd is None or self._stroke_ended(0.5 * (hall_l + hall_r)):
            self.cmd = self._command(v, target)
        elif target != self.target:  # a new target moves the feed-forward at once, not a stroke late
            step = self._feedforward(target, self.cmd) - self._feedforward(self.target, self.cmd)
            self.cmd = {**self.cmd, "omega_in": min(max(self.cmd["omega_in"] + step, p["omega_min"]), p["omega_max"])}
        self.target = target
        self.v_sum += v
        self.n_sum += 1
        self.since += dt

        # The brake engages when the robot is clearly too fast (more than the stroke's own
        # ripple, brake_on, above the target: a descent, or a step down) and the gait is
        # already at its slowest (braking while the legs drive harder only fights them), or
        # at once when it is far too fast (brake_hard: the legs held on a descent),
        # then a PI on the overspeed holds it; it lets go after brake_release s at zero, or at
        # once when the robot is clearly too slow. It acts every period on the speed low-passed
        # over brake_tau: braking cannot wait a stroke.
        a = dt / (p["brake_tau"] + dt)
        self.v_brake = v if self.v_brake is None else self.v_brake + a * (v - self.v_brake)
        over = self.v_brake - target  # overspeed, m/s
        brake = 0.0
        if self.braking and over < -p["brake_on"]:  # clearly too slow now: let go at once
            self.braking, self.brake_integral, self.brake_idle = False, 0.0, 0.0
        slowest = self.cmd["omega_in"] <= p["omega_min"]
        if p["brake_enable"] and (self.braking or over > p["brake_hard"] or (over > p["brake_on"] and slowest)):
            self.braking = True
            self.brake_integral = min(max(self.brake_integral + p["brake_ki"] * over * dt, 0.0), 1.0)
            brake = min(max(p["brake_kp"] * over + self.brake_integral, 0.0), 1.0)
            self.brake_idle = self.brake_idle + dt if brake == 0.0 else 0.0
            if self.brake_idle >= p["brake_release"]:
                self.braking, self.brake_integral, self.brake_idle = False, 0.0, 0.0
        cmd = self.cmd
        return cmd["omega_in"], cmd["omega_out"], brake, cmd["pause"]


@register("speed", "pid")
class PidSpeed(_SpeedLoop):
    # gains tuned for the ITAE of speed_steps (controllers/speed_design.py, 32 evaluations)
    params = _tuned(kp=2.206, ki=0.5666, kd=0.04533)


@register("speed", "fuzzy_pid")
class FuzzyPidSpeed(_SpeedLoop):
    """Gains K = K0 + scale * dK(e, ec), e scaled by 3 / e_max and ec by 3 / ec_max."""

    # gains and scales tuned for the ITAE of speed_steps (controllers/speed_design.py, 32 evaluations)
    params = {
        **_tuned(kp=3.288, ki=1.048, kd=0.0475),
        "e_max": Param(0.3, positive=True, unit="m/s", doc="speed error mapped to the universe's edge (3)"),
        "ec_max": Param(0.5, positive=True, unit="m/s2", doc="error rate mapped to the universe's edge"),
        "kp_scale": Param(0.3446, min=0.0, unit="(rad/s)/(m/s)", doc="kp change per unit of dKp"),
        "ki_scale": Param(0.1098, min=0.0, unit="(rad/s)/m", doc="ki change per unit of dKi"),
        "kd_scale": Param(0.004978, min=0.0, unit="(rad/s)/(m/s2)", doc="kd change per unit of dKd"),
    }

    def gains(self, e: float, ec: float) -> tuple[float, float, float]:
        p = self.p
        dkp, dki, dkd = fuzzy_gains(3.0 * e / p["e_max"], 3.0 * ec / p["ec_max"])
        return (
            max(0.0, p["kp"] + p["kp_scale"] * dkp),
            max(0.0, p["ki"] + p["ki_scale"] * dki),
            max(0.0, p["kd"] + p["kd_scale"] * dkd),
        )
