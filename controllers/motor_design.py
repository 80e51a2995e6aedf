"""Gain design of the motor role with python-control, on the linear model of motor and leg.

    L di/dt = u - R i - k_e n dphi/dt        J dphi2/dt2 = eta n k_t i - b dphi/dt
    phi(s) / u(s) = eta n k_t / (s ((L s + R)(J s + b) + eta n^2 k_t k_e)),  J = J_leg + n^2 J_rotor

The ground's torque on the leg (about 1 N.m) is a disturbance the integrator removes. The loop
is checked in discrete time at the motor period (ZOH plant, backward-Euler PID), as it runs.
The numbers are the plant's (plant/variables.py's defaults); keyword arguments override them by
their FMU names, e.g. `design_pid(60.0, gear_ratio=100.0)`.
"""

from __future__ import annotations

import control as ct
import numpy as np

from frobot.controllers.sdk import nominal_plant


def leg_model(**plant: float) -> ct.TransferFunction:
    """Leg angle per motor volt, rad/V, continuous time, for the plant's defaults with `plant` over them."""
    p = nominal_plant(plant)
    n, eta = p["gear_ratio"], p["gear_efficiency"]
    J = p["J_leg"] + n * n * p["J_rotor"]
    s = ct.tf("s")
    return (
        eta
        * n
        * p["k_t"]
        / (s * ((p["L_motor"] * s + p["R_motor"]) * (J * s + p["b_leg"]) + eta * n * n * p["k_t"] * p["k_e"]))
    )


def pid_loop(kp: float, ki: float, kd: float, period: float = 1e-3, **plant: float) -> ct.TransferFunction:
    """Open loop C(z) G(z) of the discrete PID as PidMotor runs it."""
    z = ct.tf([1, 0], [1], period)
    C = kp + ki * period * z / (z - 1) + kd * (z - 1) / (period * z)
    return C * ct.c2d(leg_model(**plant), period, "zoh")


def margins(kp: float, ki: float, kd: float, period: float = 1e-3, **plant: float) -> dict[str, float]:
    """Gain margin (dB), phase margin (deg), crossover (rad/s) and closed-loop step metrics."""
    loop = pid_loop(kp, ki, kd, period, **plant)
    gm, pm, _, wc = ct.margin(loop)
    info = ct.step_info(ct.feedback(loop, 1))
    return {
        "gain_margin_db": float(20 * np.log10(gm)),
        "phase_margin_deg": float(pm),
        "crossover_rad_s": float(wc),
        "rise_time_s": float(info["RiseTime"]),
        "overshoot_pct": float(info["Overshoot"]),
        "settling_time_s": float(info["SettlingTime"]),
    }


def design_pid(crossover: float = 60.0, period: float = 1e-3, **plant: float) -> dict[str, float]:
    """Loop shaping: kp puts |C G| = 1 near `crossover` rad/s, the integral corner at a sixth of
    it, kd = kp / 100 (phase lead near crossover). The defaults of PidMotor (400, 4000, 4) are
    this design for 60 rad/s on the plant's defaults (386, 3863, 3.86), rounded; the tests check
    them and their margins."""
    G = leg_model(**plant)
    mag = float(np.abs(G(1j * crossover)))
    kp = 1.0 / mag
    return {"kp": kp, "ki": kp * crossover / 6.0, "kd": kp / 100.0}
