"""An independent oracle: the paper's printed equations (2)-(11) with Table 1, typed in again
from the paper (nothing imported from the plant), and an integrator of them with an ideal
triangular gait (legs exactly at omega_in / omega_out between the swing limits, beta switched
at once). Where our model adds to the paper (docs/plant.md, "Ours"), the oracle takes the same
choice as a named argument, so each deviation is visible in the tests that use it."""

from __future__ import annotations

import math

# Table 1 and Section III
G_p, G, L_1, L_2, L_G, h = 44.1, 7.35, 0.25, 0.30, 0.12, 0.1
psi_2, lam, mu_roll, K_air, g = math.pi / 9, 39 * math.pi / 360, 0.02, 0.1, 9.8
TL = math.tan(lam)
BETA_MAX = math.pi / 4  # eq. (10), the paper's rounding
PHI_MIN, PHI_MAX = 3 * math.pi / 20, 11 * math.pi / 40
W = G_p + 2 * G
MASS = W / g
# ours, documented in docs/plant.md
MU_REVERSE, V_CONTACT_EPS = 0.11, 1e-3


def beta(phi: float, phi_dot: float, V: float, reading: str = "kinematic") -> float:
    """Eq. (11). phi_dot < 0 is the inward swing (omega = -phi_dot), > 0 the outward.
    V > 0: as printed. V < 0, the paper is silent: 'literal' takes the printed conditions (which
    then always hold while the leg moves: a kick gives +pi/4); 'kinematic' lets the wheel roll
    along its contact velocity (V cos phi, V sin phi + L phi_dot), the line taken modulo pi."""
    w = abs(phi_dot)
    if V > 0 or (V < 0 and reading == "literal" and phi_dot != 0):
        if phi_dot < 0:
            if w * L_2 > math.sqrt(2) * V * math.sin(phi + math.pi / 4):
                return BETA_MAX
            b = math.atan((w * L_2 - V * math.sin(phi)) / (V * math.cos(phi)))
        else:
            if w * L_2 > math.sqrt(2) * V * math.cos(phi + math.pi / 4):
                return -BETA_MAX
            b = -math.atan((w * L_2 + V * math.sin(phi)) / (V * math.cos(phi)))
    elif V == 0:
        b = 0.0 if phi_dot == 0 else -math.copysign(math.pi / 2, phi_dot)
    else:
        b = -math.atan((V * math.sin(phi) + L_2 * phi_dot) / (V * math.cos(phi)))
    return max(-BETA_MAX, min(BETA_MAX, b))


def contact(phi: float, phi_dot: float, V: float, slope: float = 0.0, reading: str = "kinematic"):
    """One leg: (beta, N, F, F_forward, f_roll) by eqs. (2)-(5); weights x cos(slope). Ours: the
    anti-bias force fades out below a contact speed of V_CONTACT_EPS (it needs the wheel to move);
    f_roll = 2 N mu cos(phi + beta) per leg is kept >= 0 (eq. 5 read literally turns negative,
    a push, when cos(phi + beta) < 0)."""
    b = beta(phi, phi_dot, V, reading)
    moving = min(1.0, math.hypot(V * math.cos(phi), V * math.sin(phi) + L_2 * phi_dot) / V_CONTACT_EPS)
    push = moving * TL * math.sin(b) * math.sin(phi + b)
    N = (
        (G_p * L_G + 2 * G * L_1 * math.cos(psi_2) + 2 * G * L_2 * math.cos(phi))
        * math.cos(slope)
        / (2 * L_1 * math.cos(psi_2) + 2 * L_2 * math.cos(phi) - 2 * push * h)
    )  # eq. (4)
    F = moving * N * TL * math.sin(b)  # eq. (2)
    return b, N, F, F * math.sin(phi + b), max(0.0, N * mu_roll * math.cos(phi + b))  # (3), (5)


def acceleration(
    phi: float, phi_dot: float, V: float, slope: float = 0.0, reading: str = "kinematic", mu_reverse: float = MU_REVERSE
) -> float:
    """Eqs. (6)-(8) for two legs alike, m/s2. Ours: the resistance is Coulomb-like (it opposes
    the motion and holds the robot at rest while it can) and, rolling backward, the leg wheels
    resist by mu_reverse N each instead of eq. (5)."""
    b, N, F, F_fwd, f_roll = contact(phi, phi_dot, V, slope, reading)
    drive = 2 * F_fwd - W * math.sin(slope) - K_air * V
    front = (W * math.cos(slope) - 2 * N) * mu_roll
    s = math.copysign(1.0, V) if V != 0 else math.copysign(1.0, drive)
    resist = front + (2 * f_roll if s > 0 else 2 * mu_reverse * N)
    if V == 0 and abs(drive) <= resist:
        return 0.0
    return (drive - s * resist) / MASS


def ideal_gait(omega_in: float, omega_out: float, pause: float = 0.0):
    """phi(t), phi_dot(t) of the triangular gait, starting with a kick at PHI_MAX."""
    amp = PHI_MAX - PHI_MIN
    t_in, t_out = amp / omega_in, amp / omega_out
    period = t_in + t_out + pause

    def at(t: float) -> tuple[float, float]:
        u = t % period
        if u < t_in:
            return PHI_MAX - omega_in * u, -omega_in
        if u < t_in + t_out:
            return PHI_MIN + omega_out * (u - t_in), omega_out
        return PHI_MAX, 0.0

    return at


def integrate(
    gait,
    *,
    duration: float,
    dt: float = 1e-4,
    slope: float = 0.0,
    reading: str = "kinematic",
    mu_reverse: float = MU_REVERSE,
    v0: float = 0.0,
) -> tuple[list[float], list[float]]:
    """Speed over time (semi-implicit Euler at dt) for the legs' gait(t) -> (phi, phi_dot), both
    legs alike, from v0. A speed that would cross zero under friction stops at zero (Coulomb).
    Returns (t, V) every dt."""
    V, ts, vs = v0, [], []
    for k in range(int(round(duration / dt))):
        phi, phi_dot = gait(k * dt)
        V_new = V + dt * acceleration(phi, phi_dot, V, slope, reading, mu_reverse)
        V = 0.0 if V != 0 and V_new * V < 0 else V_new
        ts.append((k + 1) * dt)
        vs.append(V)
    return ts, vs


def replayed_gait(t: list[float], phi: list[float], phi_dot: list[float]):
    """A logged leg trajectory (both legs alike) as a gait, linearly interpolated."""
    import numpy as np

    t, phi, phi_dot = (np.asarray(a, dtype=float) for a in (t, phi, phi_dot))

    def at(s: float) -> tuple[float, float]:
        return float(np.interp(s, t, phi)), float(np.interp(s, t, phi_dot))

    return at
