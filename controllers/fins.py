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
The plant's numbers the design uses are the water scenarios' (13 kg, 0.4 m/s); see PLANT.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from frobot.controllers.sdk import Controller, register

FIN_MAX = 0.6  # rad: beyond the stall angle (0.35) lift only falls

# the second-generation robot in water (scenarios/water/*.yaml) and the plant's fin data
PLANT = {"mass": 13.0, "speed": 0.4, "rho": 1000.0, "fin_area": 0.03, "lift_slope": 3.0, "arm_x": 0.25,
         "arm_y": 0.14, "metacentric_height": 0.02, "inertia_roll": 0.08, "inertia_pitch": 0.6,
         "damping_roll": 0.4, "damping_pitch": 1.5, "added_mass_heave": 1.0, "drag_heave": 1.2, "area_plan": 0.16}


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
    params: dict[str, Any] = {"kp_depth": 1.5, "ki_depth": 0.3, "kd_depth": 1.5, "kp_pitch": 1.0, "ki_pitch": 1.0,
                              "kd_pitch": 0.3, "kp_roll": 2.0, "ki_roll": 1.0, "kd_roll": 0.3, "depth_control": True}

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


def linear_models(plant: dict[str, float] = PLANT) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(A, B) linearised at the cruise speed, for: heave-pitch [depth, depth rate, pitch, pitch
    rate, integral of the depth error] by the common angle; roll [roll, roll rate, integral] by
    the differential angle; pitch alone [pitch, pitch rate, integral] by the common angle."""
    P = plant
    g, m = 9.8, P["mass"]
    q0 = 0.5 * P["rho"] * P["speed"] ** 2
    dL = q0 * P["fin_area"] * P["lift_slope"]  # lift per radian of one fin, N/rad
    m_h = m * (1 + P["added_mass_heave"])
    righting = m * g * P["metacentric_height"]
    c_w = P["rho"] * P["drag_heave"] * P["area_plan"] * 0.1 / m_h  # heave drag about 0.1 m/s
    # depth = -z: lift up (positive common angle) makes depth smaller; pitch up climbs at speed u
    A_hp = np.array([[0, 1, -P["speed"], 0, 0],
                     [0, -c_w, 0, 0, 0],
                     [0, 0, 0, 1, 0],
                     [0, 0, -righting / P["inertia_pitch"], -P["damping_pitch"] / P["inertia_pitch"], 0],
                     [1, 0, 0, 0, 0]], dtype=float)
    B_hp = np.array([[0], [-2 * dL / m_h], [0], [2 * dL * P["arm_x"] / P["inertia_pitch"]], [0]])

    def rotation(inertia: float, damping: float, arm: float) -> tuple[np.ndarray, np.ndarray]:
        A = np.array([[0, 1, 0], [-righting / inertia, -damping / inertia, 0], [1, 0, 0]], dtype=float)
        return A, np.array([[0], [2 * dL * arm / inertia], [0]])

    return {"heave_pitch": (A_hp, B_hp),
            "roll": rotation(P["inertia_roll"], P["damping_roll"], P["arm_y"]),
            "pitch": rotation(P["inertia_pitch"], P["damping_pitch"], P["arm_x"])}


def design_lqr(plant: dict[str, float] = PLANT) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """LQR gains (python-control) for the three models of `linear_models`."""
    import control as ct

    models = linear_models(plant)
    weights = {"heave_pitch": np.diag([20.0, 1.0, 5.0, 0.5, 4.0]), "roll": np.diag([20.0, 0.5, 5.0]),
               "pitch": np.diag([20.0, 0.5, 5.0])}
    gains = {}
    for name, (A, B) in models.items():
        K, _, _ = ct.lqr(A, B, weights[name], np.array([[2.0]]))
        gains[name] = np.asarray(K).ravel()
    return gains["heave_pitch"], gains["roll"], gains["pitch"]


@register("fins", "lqr")
class LqrFins(_Fins):
    params: dict[str, Any] = {"depth_control": True}

    def __init__(self, period: float, **params: Any):
        self.K_hp, self.K_r, self.K_p = design_lqr()
        super().__init__(period, **params)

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
