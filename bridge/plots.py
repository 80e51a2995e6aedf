"""The scenario's plots: signals against time, or the path over the track, as PNG files."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from frobot.bridge.scenario import Plot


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


def plot(
    path: Path, plot_spec: Plot, t: np.ndarray, columns: dict[str, np.ndarray], scenario: str, plant: dict | None = None
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if plot_spec.kind == "xy":
        fig, ax = plt.subplots(figsize=(7, 5), dpi=110)
        plant = plant or {}
        track = track_polyline(int(plant.get("track", 0)), float(plant.get("track_size", 1.5)))
        xs, ys = columns[plot_spec.signals[0]], columns[plot_spec.signals[1]]
        if len(track):
            if int(plant.get("track", 0)) == 1:
                track = track.clip(min(xs.min(), 0) - 1, max(xs.max(), 0) + 1)
            ax.plot(track[:, 0], track[:, 1], color="0.2", linewidth=4, alpha=0.25, label="line on the floor")
        ax.plot(xs, ys, linewidth=1.0, label="path of the leg wheels' midpoint")
        ax.plot(xs[:1], ys[:1], "go", label="start")
        ax.set_aspect("equal")
        ax.set_xlabel(f"{plot_spec.signals[0]} (m)")
        ax.set_ylabel(f"{plot_spec.signals[1]} (m)")
    else:
        fig, ax = plt.subplots(figsize=(8, 3.5), dpi=110)
        for s in plot_spec.signals:
            ax.plot(t, columns[s], label=s, linewidth=1.0)
        ax.set_xlabel("time (s)")
    ax.set_title(f"{scenario}: {plot_spec.title}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
