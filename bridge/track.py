"""The line on the floor, as the plant draws it for its CCD (plant/src/ccd.c): for the plots and
run.mcap's scene. numpy alone, so that run.mcap's writer process starts quickly."""

from __future__ import annotations

import numpy as np


def track_polyline(shape: int, size: float) -> np.ndarray:
    """The line on the floor as the plant draws it (plant/src/ccd.c), for plots: (n, 2)."""
    if shape == 1:
        return np.array([[-1e4, 0.0], [1e4, 0.0]])
    t = np.linspace(0, 2 * np.pi, 1025)
    if shape == 2:
        return np.column_stack([size * np.sin(t), size - size * np.cos(t)])
    if shape == 3:
        return np.column_stack([size * np.sin(t), size * np.sin(t) * np.cos(t)])
    return np.empty((0, 2))
