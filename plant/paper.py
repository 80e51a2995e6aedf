"""Numbers of the paper (Yang et al., ICRA 2016) that are not plant parameters: its fits and
ranges, used by controllers (feed-forward), checks and plots alike. Table 1 itself is the plant's
parameter defaults (plant/variables.py)."""

from __future__ import annotations

import math

# The fits (12) of steady speed, m/s = k1 w_in + k2 w_in^2 + k3 w_out + k4 w_out^2 (rad/s):
# its simulation and its experiment
EQ12_FITS: dict[str, tuple[float, float, float, float]] = {
    "eq12_sim": (0.4017, -0.01561, 0.01339, 0.004193),
    "eq12_exp": (0.3645, -0.01908, 0.06387, -0.016930),
}

SWING_RANGE = (3 * math.pi / 20, 11 * math.pi / 40)  # rad: the legs' swing limits (Section III)


def eq12(fit: str, omega_in: float, omega_out: float) -> float:
    """Steady speed (m/s) by the paper's fit (12) `fit` at the swing rates (rad/s)."""
    k1, k2, k3, k4 = EQ12_FITS[fit]
    return k1 * omega_in + k2 * omega_in**2 + k3 * omega_out + k4 * omega_out**2
