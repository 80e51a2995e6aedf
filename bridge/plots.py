"""The scenario's plots as PNG files: signals against time (an axis per unit, each labelled with
it), or the path over the track. Drawn over the signals: the scenario's checks (their windows,
limits, settling bands, deadlines, measured values) and the paper's reference values (eq. (12)'s
steady speed at the set swing rates, the swing limits). Legends sit beside the axes, not over
the data. `figure` builds the matplotlib Figure (the tests read its artists), `plot` saves it."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from frobot.bridge.checks import AVERAGED, EPS, trailing_mean
from frobot.bridge.scenario import Check, Plot
from frobot.bridge.track import track_polyline
from frobot.bridge.units import label, unit
from frobot.plant.paper import SWING_RANGE, eq12

CHECK_COLOURS = ("tab:red", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive")
REFERENCE_COLOUR = "0.25"
# later signals of an axis are drawn thinner and dashed over the first, so that two that
# coincide (the legs of a symmetric gait) both stay visible
SIGNAL_STYLES = (
    {"linestyle": "-", "linewidth": 2.4, "alpha": 0.8},
    {"linestyle": "--", "linewidth": 1.2},
    {"linestyle": ":", "linewidth": 1.5},
    {"linestyle": "-.", "linewidth": 1.2},
)
LEG_ANGLES = ("phi_l", "phi_r", "hall_l", "hall_r")
SPEEDS = ("v", "encoder_v")
FIT_NAMES = {"eq12_sim": "the paper's simulation fit", "eq12_exp": "the paper's experimental fit"}
STRAIGHT_MARGIN = 1.0  # m of a straight line drawn beyond the path at each end
LEGEND_ROW_IN = 0.16  # inches a legend entry takes: the figure is as tall as its longest legend
XY_WIDEST = 2.0  # the path plot's box is at most twice as long as it is high, or the reverse


def _short(text: str, most: int = 48) -> str:
    return text if len(text) <= most else text[: most - 3] + "..."


def _num(x: float) -> str:
    return f"{x:.4g}"


def limits_text(lo: float | None, hi: float | None, u: str = "") -> str:
    """A check's limits as a person reads them: "[0.35, 0.52] m/s", "<= 1.778 s", ">= 0"."""
    lo = None if lo is None or not math.isfinite(lo) else lo
    hi = None if hi is None or not math.isfinite(hi) else hi
    unit_text = f" {u}" if u and u != "1" else ""
    if lo is not None and hi is not None:
        return f"[{lo:g}, {hi:g}]{unit_text}"
    if hi is not None:
        return f"<= {hi:g}{unit_text}"
    if lo is not None:
        return f">= {lo:g}{unit_text}"
    return "any value"


# --- the paper's references ---------------------------------------------------------------------


def _held(schedule: list[tuple[float, float]], times: np.ndarray) -> np.ndarray:
    """A setpoint schedule's value at each time (held from each change on)."""
    starts = np.array([a for a, _ in schedule])
    values = np.array([v for _, v in schedule])
    return values[np.clip(np.searchsorted(starts, times, side="right") - 1, 0, None)]


def _eq12_reference(ax, t: np.ndarray, setpoints: dict) -> None:
    """Eq. (12)'s steady speed at the swing rates set, piecewise where they change."""
    if not {"omega_in", "omega_out"} <= set(setpoints) or not len(t):
        return
    changes = sorted({a for name in ("omega_in", "omega_out") for a, _ in setpoints[name]} | {float(t[0])})
    edges = np.array([a for a in changes if a <= t[-1]] + [float(t[-1])])
    w_in, w_out = _held(setpoints["omega_in"], edges), _held(setpoints["omega_out"], edges)
    for fit, style in (("eq12_sim", "-."), ("eq12_exp", ":")):
        ref = np.array([eq12(fit, a, b) for a, b in zip(w_in, w_out)])
        at = f"{ref[0]:.3f} m/s" if np.all(ref == ref[0]) else "at the set rates"
        ax.step(
            edges,
            ref,
            where="post",
            color=REFERENCE_COLOUR,
            linestyle=style,
            linewidth=1.3,
            label=f"eq. (12), {FIT_NAMES[fit]}: {at}",
        )


def _swing_limits(ax) -> None:
    lo, hi = SWING_RANGE
    ax.axhline(lo, color=REFERENCE_COLOUR, linestyle="-.", linewidth=1.0, label=f"swing limits {lo:.3f}, {hi:.3f} rad")
    ax.axhline(hi, color=REFERENCE_COLOUR, linestyle="-.", linewidth=1.0)


# --- the checks ----------------------------------------------------------------------------------


def _limit_lines(ax, check: Check, w: tuple[float, float], colour: str, text: str) -> None:
    """The check's finite limits as dashed lines over its window."""
    values = [x for x in (check.min, check.max) if math.isfinite(x)]
    if values:
        ax.hlines(values, *w, colors=colour, linestyles="--", linewidth=1.3, label=text)


def _draw_check(
    ax, check: Check, result: dict[str, Any], t: np.ndarray, y: np.ndarray, colour: str, drawn: set
) -> None:
    """What the check measured, where and against what, on the axis of its signal; `drawn`
    holds the moving averages already on the axis."""
    name = _short(check.name)
    u = unit(check.signal)
    in_window = (t >= check.window[0] - EPS) & (t <= check.window[1] + EPS)
    if not in_window.any():
        return
    tw = t[in_window]
    w = (float(tw[0]), float(tw[-1]))
    value = result.get("value")
    kind = check.kind
    partial = w[0] > t[0] + EPS or w[1] < t[-1] - EPS
    if partial:  # named in the legend where no limit line spans the window
        named = kind in ("std", "settling", "reach")
        ax.axvspan(*w, color=colour, alpha=0.07, linewidth=0, label=f"window of '{name}'" if named else "_window")
    smoothing = (check.signal, check.average, kind in AVERAGED, w)
    if check.average > 0 and kind in AVERAGED + ("steps", "settling") and smoothing not in drawn:
        # the check reads the mean over `average` seconds, drawn as it reads it (once): from the
        # run's start (AVERAGED kinds) or from the window's (steps, settling)
        drawn.add(smoothing)
        if kind in AVERAGED:
            smooth = trailing_mean(t, y, check.average)[in_window]
        else:
            smooth = trailing_mean(tw, y[in_window], check.average)
        ax.plot(tw, smooth, color=colour, linewidth=1.0, label=f"{check.signal}: mean over {check.average:g} s")
    if kind in ("mean", "final", "band", "rms"):
        _limit_lines(ax, check, w, colour, f"{name}: {kind} in {limits_text(check.min, check.max, u)}")
        if kind in ("mean", "rms") and value is not None:
            ax.hlines(value, *w, colors=colour, linewidth=2.0, label=f"measured {kind} {_num(value)} {u}")
        elif kind == "final" and value is not None:
            ax.plot([w[1]], [value], "o", color=colour, label=f"measured final {_num(value)} {u}")
    elif kind == "std":
        measured = f", measured {_num(value)} {u}" if value is not None else ""
        ax.plot([], [], " ", label=f"{name}: std in {limits_text(check.min, check.max, u)}{measured}")
    elif kind == "settling":
        final = result.get("final")
        if final is not None:
            half = check.tolerance * abs(final)
            ax.fill_between(
                w,
                final - half,
                final + half,
                color=colour,
                alpha=0.2,
                linewidth=0,
                label=f"settling band {_num(final)} {u} +- {check.tolerance * 100:g} %",
            )
        if math.isfinite(check.max):
            ax.axvline(w[0] + check.max, color=colour, linestyle="--", label=f"{name}: by {w[0] + check.max:g} s")
        if value is not None:
            ax.axvline(w[0] + value, color=colour, linestyle=":", label=f"settled at {w[0] + value:.3g} s")
    elif kind == "reach":
        ax.hlines(check.level, *w, colors=colour, linestyles="-.", linewidth=1.2, label=f"level {check.level:g} {u}")
        if math.isfinite(check.max):
            ax.axvline(w[0] + check.max, color=colour, linestyle="--", label=f"{name}: by {w[0] + check.max:g} s")
        if value is not None:
            ax.axvline(w[0] + value, color=colour, linestyle=":", label=f"reached at {w[0] + value:.3g} s")
    elif kind == "steps":
        _draw_steps(ax, check, result, w, colour, name)
    elif kind == "paper_fit":
        ref = result.get("reference")
        if ref:
            ax.hlines(
                [ref * (1 + x) for x in (check.min, check.max) if math.isfinite(x)],
                *w,
                colors=colour,
                linestyles="--",
                linewidth=1.3,
                label=f"{name}: eq. (12) {limits_text(check.min * 100, check.max * 100, '%')}",
            )
            if result.get("mean") is not None:
                ax.hlines(
                    result["mean"], *w, colors=colour, linewidth=2.0, label=f"measured mean {_num(result['mean'])} {u}"
                )


def _draw_steps(ax, check: Check, result: dict[str, Any], w: tuple[float, float], colour: str, name: str) -> None:
    """Each step's tolerance band around its target, on its segment, and the metric's limit."""
    steps = [s for s in result.get("steps", []) if s.get("from") is not None]
    ends = [s["time"] for s in steps[1:]] + [w[1]]
    labelled = False
    for s, t1 in zip(steps, ends):
        size = abs(s["to"] - s["from"])
        half = check.tolerance * size
        if check.metric == "settling_time":  # the band the settling time is measured with
            text = f"{name}: +-{check.tolerance * 100:g} % of each step" if not labelled else None
            ax.fill_between(
                [s["time"], t1], s["to"] - half, s["to"] + half, color=colour, alpha=0.2, linewidth=0, label=text
            )
        if math.isfinite(check.max):
            if check.metric == "overshoot":
                over = s["to"] + math.copysign(check.max / 100 * size, s["to"] - s["from"])
                ax.hlines(
                    over, s["time"], t1, colors=colour, linestyles="--", label=None if labelled else "overshoot limit"
                )
            else:
                ax.axvline(
                    s["time"] + check.max,
                    color=colour,
                    linestyle="--",
                    linewidth=1.0,
                    label=None
                    if labelled
                    else f"{check.metric.replace('_', ' ')} limit {check.max:g} s after each step",
                )
        labelled = True


# --- the figures -----------------------------------------------------------------------------------


def _legend(ax) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=7.5, frameon=False)


def _time_figure(spec: Plot, t, columns, checks, results, setpoints):
    import matplotlib.pyplot as plt

    groups: dict[str, list[str]] = {}  # an axis per unit, in the order the signals come
    for s in spec.signals:
        groups.setdefault(unit(s), []).append(s)
    fig, axes = plt.subplots(
        len(groups), 1, sharex=True, squeeze=False, figsize=(10, 1.2 + 2.4 * len(groups)), dpi=110, layout="constrained"
    )
    colours = itertools.cycle(CHECK_COLOURS)  # (as many checks as the scenario has)
    for ax, names in zip(axes[:, 0], groups.values()):
        for i, s in enumerate(names):
            ax.plot(t, columns[s], label=s, color=f"C{i}", **SIGNAL_STYLES[i % len(SIGNAL_STYLES)])
        if any(n in SPEEDS for n in names):
            _eq12_reference(ax, t, setpoints)
        if any(n in LEG_ANGLES for n in names):
            _swing_limits(ax)
        drawn: set = set()
        for check, result in zip(checks, results):
            if check.kind != "turn_radius" and check.signal in names and check.signal in columns and len(t):
                _draw_check(ax, check, result, t, columns[check.signal], next(colours), drawn)
        ax.set_ylabel(label(names))
        ax.grid(True, alpha=0.3)
        _legend(ax)
    axes[-1, 0].set_xlabel("time (s)")
    entries = max(len(ax.get_legend_handles_labels()[1]) for ax in axes[:, 0])
    fig.set_figheight(max(fig.get_figheight(), LEGEND_ROW_IN * entries * len(groups) + 1.0))
    return fig, list(axes[:, 0])


def _bounds(points: np.ndarray) -> tuple[float, float, float, float] | None:
    finite = points[np.isfinite(points).all(axis=1)] if len(points) else points
    if not len(finite):
        return None
    return finite[:, 0].min(), finite[:, 0].max(), finite[:, 1].min(), finite[:, 1].max()


def xy_view(points: np.ndarray, *, widest: float = XY_WIDEST) -> tuple[tuple[float, float], tuple[float, float]]:
    """x and y limits (m) that show the points with a margin, the shorter side widened about its
    centre to at least 1/widest of the longer: at equal aspect a straight path stays a readable
    box, not a strip, and a path that stands still a 0.5 m square."""
    x0, x1, y0, y1 = _bounds(points) or (-1.0, 1.0, -1.0, 1.0)
    pad = max(0.08 * max(x1 - x0, y1 - y0), 0.25)
    (x0, x1), (y0, y1) = (x0 - pad, x1 + pad), (y0 - pad, y1 + pad)
    least = max(x1 - x0, y1 - y0) / widest
    if x1 - x0 < least:
        x0, x1 = (x0 + x1 - least) / 2, (x0 + x1 + least) / 2
    if y1 - y0 < least:
        y0, y1 = (y0 + y1 - least) / 2, (y0 + y1 + least) / 2
    return (x0, x1), (y0, y1)


def _xy_figure(spec: Plot, columns, plant, checks, results):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 6), dpi=110, layout="constrained")
    shape, size = int(plant.get("track", 0)), float(plant.get("track_size", 1.5))
    xs, ys = np.asarray(columns[spec.signals[0]]), np.asarray(columns[spec.signals[1]])
    path = np.column_stack([xs, ys])
    box = _bounds(path) or (-1.0, 1.0, -1.0, 1.0)
    track = track_polyline(shape, size)
    if shape == 1:  # the straight line, as far as the path goes and a metre beyond
        track = np.array([[box[0] - STRAIGHT_MARGIN, 0.0], [box[1] + STRAIGHT_MARGIN, 0.0]])
    if len(track):
        ax.plot(track[:, 0], track[:, 1], color="0.2", linewidth=4, alpha=0.25, label="line on the floor")
    ax.plot(xs, ys, linewidth=1.2, label="path of the leg wheels' midpoint")
    if len(xs):
        ax.plot(xs[:1], ys[:1], "o", color="tab:green", label="start")
        ax.plot(xs[-1:], ys[-1:], "s", color="tab:red", label="end")
    view = xy_view(np.vstack([path, track]) if shape in (2, 3) else path)
    colours = itertools.cycle(CHECK_COLOURS)  # (as many checks as the scenario has)
    for check, result in zip(checks, results):
        if check.kind == "turn_radius" and result.get("center") is not None:
            _draw_circles(ax, check, result, next(colours))
    ax.set_xlim(*view[0])
    ax.set_ylim(*view[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(label([spec.signals[0]]))
    ax.set_ylabel(label([spec.signals[1]]))
    ax.grid(True, alpha=0.3)
    _legend(ax)
    return fig, [ax]


def _draw_circles(ax, check: Check, result: dict[str, Any], colour: str) -> None:
    """The circle fitted to the path in the window, and the limits' radii about its centre."""
    import matplotlib.patches as patches

    (cx, cy), r = result["center"], result["value"]
    ax.add_patch(
        patches.Circle((cx, cy), r, fill=False, color=colour, linewidth=1.5, label=f"fitted circle r = {_num(r)} m")
    )
    for i, limit in enumerate(x for x in (check.min, check.max) if math.isfinite(x) and x > 0):
        ax.add_patch(
            patches.Circle(
                (cx, cy),
                limit,
                fill=False,
                color=colour,
                linestyle="--",
                linewidth=1.0,
                label=f"{_short(check.name)}: r in {limits_text(check.min, check.max, 'm')}" if i == 0 else None,
            )
        )


def figure(
    spec: Plot,
    t: np.ndarray,
    columns: dict[str, np.ndarray],
    *,
    scenario: str,
    plant: dict | None = None,
    checks: Sequence[Check] = (),
    results: Sequence[dict[str, Any]] = (),
    setpoints: dict | None = None,
):
    """The plot as a matplotlib Figure (Agg), and its axes. t in s; `checks` and their `results`
    (summary.json's) in the same order; `plant` the scenario's parameters (the track);
    `setpoints` the schedules (the swing rates of eq. (12))."""
    import matplotlib

    matplotlib.use("Agg")
    if spec.kind == "xy":
        fig, axes = _xy_figure(spec, columns, plant or {}, checks, results)
    else:
        fig, axes = _time_figure(spec, t, columns, checks, results, setpoints or {})
    fig.suptitle(f"{scenario}: {spec.title}")
    return fig, axes


def plot(path: Path, spec: Plot, t: np.ndarray, columns: dict[str, np.ndarray], **kwargs: Any) -> None:
    """figure(...) saved as a PNG at `path`."""
    import matplotlib.pyplot as plt

    fig, _ = figure(spec, t, columns, **kwargs)
    fig.savefig(path)
    plt.close(fig)
