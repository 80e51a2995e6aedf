"""Speed role: forward speed from the encoder -> swing rates (omega_in, omega_out) and brake.

Implementations:
- `fuzzy_pid`: the paper's outer loop, a fuzzy self-tuning PID (Section V-C, its ref. [24]).
  Speed error e and its rate ec, scaled to the universe [-3, 3], each with 7 triangular terms
  NB NM NS ZO PS PM PB; three 7x7 rule tables give dKp, dKi, dKd (Mamdani: min for AND, max
  aggregation, centroid). Only 2 x 2 rules fire for any input, and the aggregated set is
  piecewise linear, so its centroid is integrated exactly, in closed form (no sampled universe).
- `pid`: the same loop with fixed gains, for the paper's comparison.

Both: the encoder speed swings within each stroke, so it is averaged over the last swing period
(computed from the commanded rates, the stroke and the pause; `averaging: lowpass` uses a
first-order filter instead), omega_in = feed-forward
from the inverse of the paper's fit (12) + PID, clamped to [omega_min, omega_max] with
conditional integration; omega_out is held (0.78 rad/s by default); the brake is a PI on
overspeed, for descents. `direction = -1` drives a robot with reversed wheels backward
(targets and speeds negative).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from frobot.controllers.sdk import Controller, Param, register
from frobot.plant.paper import EQ12_FITS

# term index: 0 NB, 1 NM, 2 NS, 3 ZO, 4 PS, 5 PM, 6 PB; rows e (NB..PB), columns ec (NB..PB)
NB, NM, NS, ZO, PS, PM, PB = range(7)
RULES_KP = np.array([
    [PB, PB, PM, PM, PS, ZO, ZO],
    [PB, PB, PM, PS, PS, ZO, NS],
    [PM, PM, PM, PS, ZO, NS, NS],
    [PM, PM, PS, ZO, NS, NM, NM],
    [PS, PS, ZO, NS, NS, NM, NM],
    [PS, ZO, NS, NM, NM, NM, NB],
    [ZO, ZO, NM, NM, NM, NB, NB]])
RULES_KI = np.array([
    [NB, NB, NM, NM, NS, ZO, ZO],
    [NB, NB, NM, NS, NS, ZO, ZO],
    [NB, NM, NS, NS, ZO, PS, PS],
    [NM, NM, NS, ZO, PS, PM, PM],
    [NM, NS, ZO, PS, PS, PM, PB],
    [ZO, ZO, PS, PS, PM, PB, PB],
    [ZO, ZO, PS, PM, PM, PB, PB]])
RULES_KD = np.array([
    [PS, NS, NB, NB, NB, NM, PS],
    [PS, NS, NB, NM, NM, NS, ZO],
    [ZO, NS, NM, NM, NS, NS, ZO],
    [ZO, NS, NS, NS, NS, NS, ZO],
    [ZO, ZO, ZO, ZO, ZO, ZO, ZO],
    [PB, NS, PS, PS, PS, PS, PB],
    [PB, PM, PM, PM, PS, PS, PB]])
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
    c = k3 * omega_out + k4 * omega_out ** 2 - v_target
    disc = b * b - 4 * a * c
    return (-b + math.sqrt(disc)) / (2 * a) if disc >= 0 else 2 * b / (-2 * a)


BASE_PARAMS: dict[str, Any] = {
    "kp": Param(2.5, min=0.0, unit="(rad/s)/(m/s)", doc="proportional gain on the speed error"),
    "ki": Param(3.0, min=0.0, unit="(rad/s)/m", doc="integral gain"),
    "kd": Param(0.1, min=0.0, unit="(rad/s)/(m/s2)", doc="gain on the error's rate"),
    # the paper's range of swing rates; the speed peaks at omega_max
    "omega_out": Param(0.78, positive=True, max=6.0, unit="rad/s", doc="outward swing rate, held"),
    "omega_min": Param(0.78, positive=True, max=6.0, unit="rad/s", doc="lowest inward swing rate commanded"),
    "omega_max": Param(2.34, positive=True, max=6.0, unit="rad/s", doc="highest inward swing rate commanded"),
    "averaging": Param("period", choices=("period", "lowpass"),
                       doc="speed averaging: the mean over the last swing period, or a first-order filter"),
    "stroke": Param(11 * math.pi / 40 - 3 * math.pi / 20, positive=True, max=math.pi / 2, unit="rad",
                    doc="the gait's swing (phi_max - phi_min), for the swing period"),
    "pause": Param(0.15, min=0.0, max=10.0, unit="s", doc="the gait's pause, for the swing period"),
    "filter_tau": Param(0.25, min=0.0, unit="s", doc="time constant with averaging lowpass"),
    "feedforward": Param(True, doc="feed omega_in forward from the inverse of the paper's fit (12)"),
    "integral_band": Param(0.1, min=0.0, unit="m/s", doc="integrate only while |error| is below (integral separation)"),
    "brake_kp": Param(1.5, min=0.0, unit="1/(m/s)", doc="brake per m/s of overspeed"),
    "brake_ki": Param(3.0, min=0.0, unit="1/m", doc="brake integral gain"),
    "brake_tau": Param(0.1, min=0.0, unit="s", doc="low-pass of the speed the brake acts on"),
    "brake_enable": Param(True, doc="brake on overspeed (descents, steps down)"),
    "brake_on": Param(0.08, min=0.0, unit="m/s", doc="engage at this overspeed over the target"),
    "brake_release": Param(0.5, min=0.0, unit="s", doc="let go after this long at zero"),
    "direction": Param(1.0, choices=(1.0, -1.0), doc="+1 forward; -1 a robot with reversed wheels, driven backward"),
}


class _SpeedLoop(Controller):
    """Shared structure of both speed controllers; subclasses choose the gains each step."""

    def __init__(self, period: float, **params: Any):
        super().__init__(period, **params)
        if self.p["direction"] not in (1, -1, 1.0, -1.0):
            raise ValueError(f"direction must be +1 or -1, got {self.p['direction']!r}")
        if self.p["averaging"] not in ("period", "lowpass"):
            raise ValueError(f"averaging must be 'period' or 'lowpass', got {self.p['averaging']!r}")
        self.reset()

    def reset(self) -> None:
        p = self.p
        longest = p["stroke"] / max(p["omega_min"], 1e-3) * 2 + p["pause"]
        self.history = [0.0] * (int(math.ceil(longest / self.period)) + 1)  # a ring of speeds
        self.n_seen = 0
        self.omega_in = p["omega_min"]
        self.v_f: float | None = None
        self.v_last: float | None = None
        self.v_brake: float | None = None
        self.braking = False
        self.brake_idle = 0.0
        self.integral = 0.0
        self.brake_integral = 0.0

    def gains(self, e: float, ec: float) -> tuple[float, float, float]:
        return self.p["kp"], self.p["ki"], self.p["kd"]

    def _average(self, v: float) -> float:
        p, dt = self.p, self.period
        if p["averaging"] == "lowpass":
            alpha = dt / (p["filter_tau"] + dt)
            self.v_f = v if self.v_f is None else self.v_f + alpha * (v - self.v_f)
            return self.v_f
        # mean over one swing period at the rates last commanded
        ring, size = self.history, len(self.history)
        end = self.n_seen % size
        ring[end] = v
        self.n_seen += 1
        end += 1
        period = p["stroke"] / self.omega_in + p["stroke"] / p["omega_out"] + p["pause"]
        n = min(self.n_seen, size, max(1, int(round(period / dt))))
        total = sum(ring[end - n:end]) if n <= end else sum(ring[end - n:]) + sum(ring[:end])
        return total / n

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, float]:
        p, dt = self.p, self.period
        d = p["direction"]
        v = d * inputs["encoder_v"]
        target = d * inputs["v_target"]
        v_avg = self._average(v)
        e = target - v_avg
        # the error's rate from the speed alone: a step of the target gives no derivative kick
        ec = 0.0 if self.v_last is None else -(v_avg - self.v_last) / dt
        self.v_last = v_avg
        kp, ki, kd = self.gains(e, ec)
        ff = feedforward_omega_in(max(target, 0.0), p["omega_out"]) if p["feedforward"] else 0.0
        u = ff + kp * e + self.integral + kd * ec
        lo, hi = p["omega_min"], p["omega_max"]
        # conditional integration: not at a limit it pushes further into, not far from the target
        if (lo < u < hi or (u >= hi and e < 0) or (u <= lo and e > 0)) and abs(e) < p["integral_band"]:
            self.integral += ki * e * dt
        omega_in = min(max(u, lo), hi)
        self.omega_in = omega_in

        # The brake engages when the robot is clearly too fast (more than the stroke's own
        # ripple, brake_on, above the target: a descent, or a step down), then a PI on the
        # overspeed holds it; it lets go after brake_release s at zero, or at once when the
        # robot is clearly too slow. It acts on the speed
        # low-passed over brake_tau, not the period mean: braking cannot wait a period.
        a = dt / (p["brake_tau"] + dt)
        self.v_brake = v if self.v_brake is None else self.v_brake + a * (v - self.v_brake)
        over = self.v_brake - target  # overspeed, m/s
        brake = 0.0
        if self.braking and over < -p["brake_on"]:  # clearly too slow now: let go at once
            self.braking, self.brake_integral, self.brake_idle = False, 0.0, 0.0
        if p["brake_enable"] and (self.braking or over > p["brake_on"]):
            self.braking = True
            self.brake_integral = min(max(self.brake_integral + p["brake_ki"] * over * dt, 0.0), 1.0)
            brake = min(max(p["brake_kp"] * over + self.brake_integral, 0.0), 1.0)
            self.brake_idle = self.brake_idle + dt if brake == 0.0 else 0.0
            if self.brake_idle >= p["brake_release"]:
                self.braking, self.brake_integral, self.brake_idle = False, 0.0, 0.0
        return {"omega_in": omega_in, "omega_out": p["omega_out"], "brake": brake}


@register("speed", "pid")
class PidSpeed(_SpeedLoop):
    params = dict(BASE_PARAMS)


@register("speed", "fuzzy_pid")
class FuzzyPidSpeed(_SpeedLoop):
    """Gains K = K0 + scale * dK(e, ec), e scaled by 3 / e_max and ec by 3 / ec_max."""

    params = {**BASE_PARAMS,
              "e_max": Param(0.3, positive=True, unit="m/s", doc="speed error mapped to the universe's edge (3)"),
              "ec_max": Param(1.0, positive=True, unit="m/s2", doc="error rate mapped to the universe's edge"),
              "kp_scale": Param(0.5, min=0.0, unit="(rad/s)/(m/s)", doc="kp change per unit of dKp"),
              "ki_scale": Param(0.8, min=0.0, unit="(rad/s)/m", doc="ki change per unit of dKi"),
              "kd_scale": Param(0.02, min=0.0, unit="(rad/s)/(m/s2)", doc="kd change per unit of dKd")}

    def gains(self, e: float, ec: float) -> tuple[float, float, float]:
        p = self.p
        dkp, dki, dkd = fuzzy_gains(3.0 * e / p["e_max"], 3.0 * ec / p["ec_max"])
        return (max(0.0, p["kp"] + p["kp_scale"] * dkp), max(0.0, p["ki"] + p["ki_scale"] * dki),
                max(0.0, p["kd"] + p["kd_scale"] * dkd))
