"""Fin attitude role: depth, roll and pitch under water -> pectoral fin angles.

Equal fin angles lift (or press) the head and pitch it; opposite angles roll (Section II-C of
the paper). Commands are split into a common part c and a differential part d:
fin_l = c + d, fin_r = c - d (d > 0 rolls the right side down, the plant's positive roll).

Implementations:
- `pid`: depth PID to the common angle (deeper needs the fins pressing down: negative angle),
  plus a pitch PD, and a roll PID to the differential angle. With depth_control false the
  common angle tracks pitch_target alone.
- `lqr`: state feedback designed with python-control's lqr on the plant linearised at the
  cruise speed (heave-pitch with integral of the depth error; roll), rates from differences.
  The design's plant is its `plant` parameter over plant/variables.py's defaults (mass from G_p
  and G, the pectoral fins, inertias, damping): a scenario whose robot differs says whether the
  controller knows it by giving the same values, e.g. the water scenarios' second-generation
  robot `plant: {G_p: 112.7}` (13 kg); without them it is designed for the defaults (6 kg).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from frobot.controllers.sdk import PLANT_PARAM, Controller, Param, nominal_plant, register

FIN_MAX = 0.6  # rad: beyond the stall angle (0.35) lift only falls


def _clip(x: float, lim: float) -> float:
    return lim if x > lim else (-lim if x < -lim else x)


class _Fins(Controller):
    def __init__(self, period: float, **params: Any):
        super().__init__(period, **params)
        self.reset()

    def reset(self) -> None:
        self.last: tuple[float, float, float] | None = None
        self.i_depth = 0.0
        self.i_roll = 0.0

    def rates(self, depth: float, roll: float, pitch: float) -> tuple[float, float, float]:
        dt = self.period
        if self.last is None:
            rates = (0.0, 0.0, 0.0)
        else:
            rates = ((depth - self.last[0]) / dt, (roll - self.last[1]) / dt, (pitch - self.last[2]) / dt)
        self.last = (depth, roll, pitch)
        return rates

    @staticmethod
    def out(common: float, diff: float) -> dict[str, float]:
        common, diff = _clip(common, FIN_MAX), _clip(diff, FIN_MAX / 2)
        return {"fin_l": _clip(common + diff, FIN_MAX), "fin_r": _clip(common - diff, FIN_MAX)}


@register("fins", "pid")
class PidFins(_Fins):
    """Depth and pitch PID to the common fin angle, roll PID to the differential one."""

    params: dict[str, Any] = {
        # (against a robot 2 N off neutral, water/trim: 1.5, 0.3, 1.5 drifted 14 cm for 10 s; these
        # hold it within 1 cm from 5 s, and the linear model's closed loop stays damped >= 0.43
        # from 0.2 to 0.8 m/s: tests/test_water.py)
        "kp_depth": Param(5.0, min=0.0, unit="rad/m", doc="common fin angle per metre of depth error"),
        "ki_depth": Param(2.0, min=0.0, unit="rad/(m.s)", doc="integral gain on the depth error"),
        "kd_depth": Param(3.0, min=0.0, unit="rad.s/m", doc="gain on the depth rate"),
        "kp_pitch": Param(1.0, min=0.0, unit="rad/rad", doc="common fin angle per radian of pitch error"),
        "ki_pitch": Param(1.0, min=0.0, unit="1/s", doc="integral gain on the pitch error (without depth_control)"),
        "kd_pitch": Param(0.3, min=0.0, unit="s", doc="gain on the pitch rate"),
        "kp_roll": Param(2.0, min=0.0, unit="rad/rad", doc="differential fin angle per radian of roll error"),
        "ki_roll": Param(1.0, min=0.0, unit="1/s", doc="integral gain on the roll error"),
        "kd_roll": Param(0.3, min=0.0, unit="s", doc="gain on the roll rate"),
        "depth_control": Param(True, doc="hold depth_target; false: the common angle tracks pitch_target alone"),
    }

    def reset(self) -> None:
        super().reset()
        self.i_pitch = 0.0

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, float]:
        p, dt = self.p, self.period
        depth, roll, pitch = inputs["depth"], inputs["imu_roll"], inputs["imu_pitch"]
        d_depth, d_roll, d_pitch = self.rates(depth, roll, pitch)
        e_p = inputs["pitch_target"] - pitch
        common = p["kp_pitch"] * e_p - p["kd_pitch"] * d_pitch
        if not p["depth_control"]:  # pitch alone: the integral holds it against the righting moment
            self.i_pitch = _clip(self.i_pitch + p["ki_pitch"] * e_p * dt, 0.3)
            common += self.i_pitch
        else:
            e = inputs["depth_target"] - depth  # deeper needs the fins pressing down
            self.i_depth = _clip(self.i_depth + p["ki_depth"] * e * dt, 0.3)
            common -= p["kp_depth"] * e + self.i_depth - p["kd_depth"] * d_depth
        e_r = inputs["roll_target"] - roll
        self.i_roll = _clip(self.i_roll + p["ki_roll"] * e_r * dt, 0.2)
        diff = p["kp_roll"] * e_r + self.i_roll - p["kd_roll"] * d_roll
        return self.out(common, diff)


def linear_models(
    plant: dict[str, float] | None = None, speed: float = 0.4
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(A, B) linearised at the cruise `speed` (m/s), for: heave-pitch [depth, depth rate, pitch,
    pitch rate, integral of the depth error] by the common angle; roll [roll, roll rate, integral]
    by the differential angle; pitch alone [pitch, pitch rate, integral] by the common angle.
    `plant`: FMU parameter values over the plant's defaults (the model is plant/src/water.c's)."""
    P = nominal_plant(plant)
    g = P["g"]
    m = (P["G_p"] + 2 * P["G"]) / g
    q0 = 0.5 * P["rho_water"] * speed**2
    dL = q0 * P["pectoral_area"] * P["lift_slope"]  # lift per radian of one fin, N/rad
    m_h = m * (1 + P["added_mass_heave"])
    righting = m * g * P["metacentric_height"]
    c_w = P["rho_water"] * P["drag_heave"] * P["area_plan"] * 0.1 / m_h  # heave drag about 0.1 m/s
    # depth = -z: lift up (positive common angle) makes depth smaller; pitch up climbs at speed u
    A_hp = np.array(
        [
            [0, 1, -speed, 0, 0],
            [0, -c_w, 0, 0, 0],
            [0, 0, 0, 1, 0],
            [0, 0, -righting / P["inertia_pitch"], -P["damping_pitch"] / P["inertia_pitch"], 0],
            [1, 0, 0, 0, 0],
        ],
        dtype=float,
    )
    B_hp = np.array([[0], [-2 * dL / m_h], [0], [2 * dL * P["pectoral_arm_x"] / P["inertia_pitch"]], [0]])

    def rotation(inertia: float, damping: float, arm: float) -> tuple[np.ndarray, np.ndarray]:
        A = np.array([[0, 1, 0], [-righting / inertia, -damping / inertia, 0], [1, 0, 0]], dtype=float)
        return A, np.array([[0], [2 * dL * arm / inertia], [0]])

    return {
        "heave_pitch": (A_hp, B_hp),
        "roll": rotation(P["inertia_roll"], P["damping_roll"], P["pectoral_arm_y"]),
        "pitch": rotation(P["inertia_pitch"], P["damping_pitch"], P["pectoral_arm_x"]),
    }


def design_lqr(plant: dict[str, float] | None = None, speed: float = 0.4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """LQR gains (python-control) for the three models of `linear_models`."""
    import control as ct

    models = linear_models(plant, speed)
    weights = {
        "heave_pitch": np.diag([20.0, 1.0, 5.0, 0.5, 4.0]),
        "roll": np.diag([20.0, 0.5, 5.0]),
        "pitch": np.diag([20.0, 0.5, 5.0]),
    }
    gains = {}
    for name, (A, B) in models.items():
        K, _, _ = ct.lqr(A, B, weights[name], np.array([[2.0]]))
        gains[name] = np.asarray(K).ravel()
    return gains["heave_pitch"], gains["roll"], gains["pitch"]


@register("fins", "lqr")
class LqrFins(_Fins):
    """State feedback by LQR (python-control) on the plant linearised at the cruise speed."""

    params: dict[str, Any] = {
        "depth_control": Param(True, doc="hold depth_target; false: pitch_target alone"),
        "cruise_speed": Param(0.4, positive=True, max=5.0, unit="m/s", doc="forward speed the design linearises at"),
        "plant": PLANT_PARAM,
    }

    def __init__(self, period: float, **params: Any):
        super().__init__(period, **params)
        self.K_hp, self.K_r, self.K_p = design_lqr(self.p["plant"], self.p["cruise_speed"])

    def reset(self) -> None:
        super().reset()
        self.i_pitch = 0.0

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, float]:
        dt = self.period
        depth, roll, pitch = inputs["depth"], inputs["imu_roll"], inputs["imu_pitch"]
        d_depth, d_roll, d_pitch = self.rates(depth, roll, pitch)
        if self.p["depth_control"]:
            e_z = depth - inputs["depth_target"]
            self.i_depth = _clip(self.i_depth + e_z * dt, 2.0)
            x = np.array([e_z, d_depth, pitch - inputs["pitch_target"], d_pitch, self.i_depth])
            common = -float(self.K_hp @ x)
        else:  # pitch alone: the pitch part of the gains, with an integral on the pitch error
            e_p = pitch - inputs["pitch_target"]
            self.i_pitch = _clip(self.i_pitch + e_p * dt, 2.0)
            common = -float(self.K_p @ np.array([e_p, d_pitch, self.i_pitch]))
        e_r = roll - inputs["roll_target"]
        self.i_roll = _clip(self.i_roll + e_r * dt, 2.0)
        diff = -float(self.K_r @ np.array([e_r, d_roll, self.i_roll]))
        return self.out(common, diff)
