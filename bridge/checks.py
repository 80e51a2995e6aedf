"""The scenario's checks: each kind measures one number (or a [min, max] band) on a logged signal
in its time window and compares it with the check's limits.

Every check gives a verdict, whatever the signal: `{name, passed, value, limit, kind, signal,
window, ...}` with `value` a finite number, or None and a `note` saying why there is none (no
samples in the window, a signal that is not finite, a step never reaching 90 % of its target,
a level never reached, a window shorter than its averaging, a path that fits no circle). A
check without a value fails. Everything in the result is plain JSON (no NaN, no inf).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from frobot.bridge.scenario import Check
from frobot.bridge.units import unit
from frobot.plant.paper import eq12
from frobot.plant.variables import SQUARE_INTEGRALS

EPS = 1e-12  # s: window and segment bounds take the sample at the bound itself
# `average` > 0: the statistic of the period mean, its running sum from the run's start (a mean
# begun at the window's start would be of fewer samples there: a step's "from" the mean of a
# part of a stroke)
AVERAGED = ("mean", "band", "final", "std", "reach", "steps")
TIMES = ("settling_time", "rise_time", "period")  # the metrics of steps and swing that are times
RISE_LIMITS = (0.1, 0.9)  # rise time: from 10 % to 90 % of the step (python-control's default)
# A sample beyond this is no physical value (and sums of squares of it would overflow): a check
# on it has no value, like one on a NaN.
LARGEST = 1e150


def _samples(seconds: float, dt: float, most: int) -> int:
    """How many samples of spacing dt span `seconds`: at least 1, at most `most`."""
    return max(1, int(round(min(seconds / dt, most))))


# --- the metrics ----------------------------------------------------------------------------------


def trailing_mean(t: np.ndarray, y: np.ndarray, average: float) -> np.ndarray:
    """Each sample replaced by the mean of the last `average` seconds (fewer at the start)."""
    if average <= 0 or len(y) < 2:
        return y
    n = _samples(average, t[1] - t[0], len(y))
    c = np.cumsum(np.insert(y, 0, 0.0))
    end = np.arange(1, len(y) + 1)
    begin = np.maximum(0, end - n)
    return (c[end] - c[begin]) / (end - begin)


def moving_average(t: np.ndarray, y: np.ndarray, average: float) -> tuple[np.ndarray | None, int]:
    """The means over `average` seconds (n samples), ma[i] of y[i : i + n], ending at t[i + n - 1],
    and n; None when the signal is no longer than n samples. ma[-1] is the settling check's
    final value."""
    n = _samples(average, t[1] - t[0], len(y)) if len(t) > 1 else 1
    if len(y) <= n:
        return None, n
    c = np.cumsum(np.insert(y, 0, 0.0))
    return (c[n:] - c[:-n]) / n, n


def settling_time(t: np.ndarray, y: np.ndarray, average: float, tolerance: float) -> float:
    """When the signal's moving average over `average` seconds enters, and stays in, the band
    of +-tolerance (relative) around its final value; returned as the start of that averaging
    window, relative to t[0]. The last average is the final value, so every signal settles by
    the end at the latest; inf when the signal is no longer than one averaging window."""
    ma, n = moving_average(t, y, average)
    if ma is None:
        return math.inf
    final = ma[-1]
    outside = np.abs(ma - final) > tolerance * abs(final)
    if not outside.any():
        return 0.0
    return float(t[int(np.flatnonzero(outside)[-1]) + 1] - t[0])


def reach_time(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """First time, from t[0], the signal gets to `level` (from below if it starts below, from
    above if it starts above); inf when it never does."""
    hit = y >= level if y[0] < level else y <= level
    return float(t[np.argmax(hit)] - t[0]) if hit.any() else math.inf


def step_metrics(t: np.ndarray, unit: np.ndarray, threshold: float) -> dict[str, Any]:
    """Rise time, overshoot and settling time of a unit step response (0 at the change, target
    1), by python-control's `step_info` definitions: rise from 10 % to 90 % of the step;
    overshoot in % above the target (0 if never above, None if never at 90 % of it: no step
    was made); settling when it enters and stays in
    +-threshold of the target. t in s from the change. A metric the response does not reach is
    None, with a note: step_info itself raises an IndexError there."""
    out: dict[str, Any] = {
        "rise_time": None,
        "overshoot": float(max(0.0, unit.max() - 1.0) * 100.0),
        "settling_time": None,
    }
    notes = []
    above_lo, above_hi = np.flatnonzero(unit >= RISE_LIMITS[0]), np.flatnonzero(unit >= RISE_LIMITS[1])
    if len(above_hi):
        out["rise_time"] = float(t[above_hi[0]] - t[above_lo[0]])
    else:  # nor an overshoot of a step not made: "0 %" would pass a response that never came
        out["overshoot"] = None
        notes.append(f"never reached {RISE_LIMITS[1] * 100:g} % of the step")
    outside = np.flatnonzero(np.abs(unit - 1.0) >= threshold)
    settled = 0 if len(outside) == 0 else int(outside[-1]) + 1
    if settled < len(t):
        out["settling_time"] = float(t[settled])
    else:
        notes.append(f"not within {threshold * 100:g} % of the target at the end")
    if notes:
        out["note"] = "; ".join(notes)
    return out


def step_responses(
    t: np.ndarray, y: np.ndarray, schedule: list[tuple[float, float]], average: float, threshold: float = 0.05
) -> list[dict[str, Any]]:
    """The step-response metrics (step_metrics) of every change of the setpoint, each on the
    segment up to the next change. The signal is first averaged over the trailing `average`
    seconds (one swing period) so that the stroke's ripple is not taken for overshoot; each
    segment is normalised to a unit step, so metrics read the same for steps up and down. A
    change to where the signal already is (within 1e-6) is no step and is left out."""
    smooth = trailing_mean(t, y, average)
    ends = [a for a, _ in schedule[1:]] + [math.inf]
    out = []
    for (t0, target), t1 in zip(schedule, ends):
        seg = (t >= t0 - EPS) & (t < t1 - EPS)
        step: dict[str, Any] = {"time": float(t0), "from": None, "to": float(target)}
        if not seg.any():
            out.append(
                {
                    **step,
                    "rise_time": None,
                    "overshoot": None,
                    "settling_time": None,
                    "note": "no samples after the change",
                }
            )
            continue
        ts, ys = t[seg] - t0, smooth[seg]
        step["from"] = start = float(ys[0])
        if abs(target - start) < 1e-6:
            continue
        out.append({**step, **step_metrics(ts, (ys - start) / (target - start), threshold)})
    return out


def circle_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Centre and radius (m) of the least-squares circle through the points (Kasa's algebraic
    fit); radius inf when the points fit no circle (fewer than three distinct, or all on a line)."""
    A = np.column_stack([x, y, np.ones_like(x)])
    if len(x) < 3 or np.linalg.matrix_rank(A) < 3:
        return math.nan, math.nan, math.inf
    b = x * x + y * y
    (cx2, cy2, c), *_ = np.linalg.lstsq(A, b, rcond=None)
    cx, cy = cx2 / 2, cy2 / 2
    r2 = c + cx * cx + cy * cy
    return float(cx), float(cy), float(np.sqrt(r2)) if r2 > 0 else math.inf


SWING_LEVELS = (0.2, 0.8)  # a stroke's rate: over the middle 60 % of the swing's range, as a rise time


def _strokes(t: np.ndarray, y: np.ndarray, a: float, b: float) -> tuple[list[tuple[float, float]], ...]:
    """The falling strokes (from above b to below a) and the rising ones (below a to above b), each
    (when it left one level, when it reached the other), with hysteresis: noise at a level is not a
    stroke, and a stroke is timed from its last pass of the level it left. Crossing times are
    interpolated between the samples (at 5 ms logging a stroke's middle is some 40 samples). A
    stroke under way when the window opens is not one."""
    falling: list[tuple[float, float]] = []
    rising: list[tuple[float, float]] = []
    state = "high" if y[0] >= b else "low" if y[0] <= a else ""
    left = math.nan  # when the signal last passed the level of the state it is in
    for i in range(1, len(y)):
        y0, y1 = float(y[i - 1]), float(y[i])
        down = y1 < y0
        for level in (b, a) if down else (a, b):  # (a fast stroke passes both in one sample)
            if not (y0 >= level > y1 if down else y0 <= level < y1):
                continue
            at = float(t[i - 1] + (level - y0) * (t[i] - t[i - 1]) / (y1 - y0))
            if level == (b if down else a) and state == ("high" if down else "low"):
                left = at  # leaving the top (or the bottom), again after noise: the last pass counts
            elif level == (a if down else b) and state != ("low" if down else "high"):
                if state == ("high" if down else "low") and left < at:  # (left is NaN at the window's start)
                    (falling if down else rising).append((left, at))
                state, left = ("low" if down else "high"), math.nan
    return falling, rising


def swing_metrics(t: np.ndarray, y: np.ndarray) -> dict[str, Any]:
    """A swinging signal (a leg angle) in its window: the rate of each falling stroke (the
    paper's power stroke, phi_max to phi_min) and rising one, over the middle 60 % of the range
    in the window (its crossing time, as a rise time); `inward_rate` and `outward_rate` their
    means (positive, the signal's unit per second), `inward_rates` and `outward_rates` each
    stroke's; `period`, the mean time between falling strokes; `amplitude`, the range's width.
    Each is None, with a `note`, without a whole swing in the window (two falling strokes and a
    rising one), or when the swing stops: no stroke for two periods at the window's start or end."""
    lo, hi = float(y.min()), float(y.max())
    a, b = lo + SWING_LEVELS[0] * (hi - lo), lo + SWING_LEVELS[1] * (hi - lo)
    out: dict[str, Any] = {
        "range": [lo, hi],
        "amplitude": None,
        "inward_rate": None,
        "outward_rate": None,
        "period": None,
    }
    falling, rising = _strokes(t, y, a, b) if a < b else ([], [])  # (a range a float cannot split: none)
    out["inward_strokes"], out["outward_strokes"] = len(falling), len(rising)
    if len(falling) < 2 or not rising:
        out["note"] = f"no whole swing in the window (falling strokes: {len(falling)}, rising: {len(rising)})"
        return out
    period = float(np.mean(np.diff([s for s, _ in falling])))
    first, last = min(falling[0][0], rising[0][0]), max(falling[-1][1], rising[-1][1])
    if first - t[0] > 2 * period or t[-1] - last > 2 * period:
        quiet = (t[0], first) if first - t[0] > t[-1] - last else (last, t[-1])
        out["note"] = (
            f"the swing stops: no stroke from t = {quiet[0]:.3f} to {quiet[1]:.3f} s (its period {period:.3g} s)"
        )
        return out
    out["inward_rates"] = [(b - a) / (e - s) for s, e in falling]
    out["outward_rates"] = [(b - a) / (e - s) for s, e in rising]
    out["inward_rate"] = float(np.mean(out["inward_rates"]))
    out["outward_rate"] = float(np.mean(out["outward_rates"]))
    out["period"], out["amplitude"] = period, hi - lo
    return out


def circle_radius(x: np.ndarray, y: np.ndarray) -> float:
    """Radius of the least-squares circle through the points (circle_fit), m; inf for no circle."""
    return circle_fit(x, y)[2]


# --- one function a kind: (value, note, extra fields) from the samples in the window ----------------

Measured = tuple[Any, str, dict[str, Any]]


def _mean(check: Check, t: np.ndarray, y: np.ndarray, **_) -> Measured:
    return float(y.mean()), "", {}


def _final(check: Check, t: np.ndarray, y: np.ndarray, **_) -> Measured:
    return float(y[-1]), "", {}


def _std(check: Check, t: np.ndarray, y: np.ndarray, **_) -> Measured:
    if len(y) < 2:  # (its 0 would pass any limit: one sample has no spread to measure)
        return None, f"{len(y)} sample in the window: a spread needs two or more", {}
    return float(y.std()), "", {}


def _rms(check: Check, t: np.ndarray, y: np.ndarray, *, integral: np.ndarray | None = None, **_) -> Measured:
    """The samples' RMS; where the FMU integrates the signal's square (`integral`, its samples in
    the window: a motor current's i2t), the RMS over the window from that integral's rise, exact
    however the signal moved between the samples (a chatter the log's interval hides)."""
    if integral is None:
        return float(np.sqrt(np.mean(np.square(y)))), "", {}
    name = SQUARE_INTEGRALS[check.signal]
    if len(t) < 2 or t[-1] <= t[0]:
        return None, f"{len(t)} sample(s) in the window over no time: the RMS from {name} needs two", {}
    if np.any(np.diff(integral) < 0.0):  # (a square's integral never falls: not the FMU's)
        return None, f"{name} falls in the window: it is not the running integral of {check.signal}'s square", {}
    mean_square = (integral[-1] - integral[0]) / (t[-1] - t[0])
    return float(np.sqrt(mean_square)), "", {"from": name}


def _band(check: Check, t: np.ndarray, y: np.ndarray, **_) -> Measured:
    return [float(y.min()), float(y.max())], "", {}


def _settling(check: Check, t: np.ndarray, y: np.ndarray, **_) -> Measured:
    value = settling_time(t, y, check.average, check.tolerance)
    if not math.isfinite(value):
        return None, f"the window ({len(y)} samples) is no longer than the averaging ({check.average:g} s)", {}
    ma, _n = moving_average(t, y, check.average)
    assert ma is not None  # a finite settling time has a moving average
    final = {"final": float(ma[-1])}  # the band is final +- tolerance * |final|
    # every signal "settles" on its own last average: only an average that then stays in the
    # band for `hold` seconds shows it (a run cut short would pass on its final transient)
    hold = check.average if check.hold is None else check.hold
    held = float(t[-1] - t[0]) - check.average - value
    if held < hold - 1e-9:
        return (
            None,
            f"in the band only for the last {max(held, 0.0):.3g} s of averages; {hold:g} s (hold) are needed "
            "to call it settled: a longer window or run",
            {"settling_time": value, **final},
        )
    return value, "", final


def _reach(check: Check, t: np.ndarray, y: np.ndarray, **_) -> Measured:
    value = reach_time(t, y, check.level)
    return (value, "", {}) if math.isfinite(value) else (None, f"never reached {check.level:g}", {})


def _steps(check: Check, t: np.ndarray, y: np.ndarray, *, setpoints: dict, **_) -> Measured:
    schedule = [(a, b) for a, b in setpoints[check.setpoint] if check.window[0] <= a < check.window[1]]
    steps = step_responses(t, y, schedule, 0.0, check.tolerance)  # (y is averaged already: evaluate)
    extra = {"steps": steps}
    if not steps:
        return None, f"no step of {check.setpoint} in the window", extra
    missing = [s for s in steps if s[check.metric] is None]
    if missing:
        return None, "; ".join(f"the step at t = {s['time']:g} s: {s['note']}" for s in missing), extra
    return max(s[check.metric] for s in steps), "", extra


def _paper_fit(check: Check, t: np.ndarray, y: np.ndarray, *, setpoints: dict, **_) -> Measured:
    at = {name: _in_force(setpoints, name, check.window[0]) for name in ("omega_in", "omega_out")}  # (at its start)
    reference = eq12(check.fit, at["omega_in"], at["omega_out"])
    mean = float(y.mean())
    extra = {"mean": mean, "reference": reference, **at}
    if reference == 0.0:
        return None, "eq. (12) gives 0 m/s at these rates: no relative deviation", extra
    deviation = mean / reference - 1.0
    if not math.isfinite(deviation):  # a reference of 1e-276 m/s
        return None, f"eq. (12) gives {reference:g} m/s at these rates: the relative deviation is not finite", extra
    return deviation, "", extra


def _in_force(setpoints: dict, name: str, at: float) -> float:
    """The value of setpoint `name` at time `at` (one not yet set is 0 on the bus)."""
    return ([v for a, v in setpoints[name] if a <= at] or [0.0])[-1]


def _swing(check: Check, t: np.ndarray, y: np.ndarray, *, setpoints: dict, **_) -> Measured:
    metrics = swing_metrics(t, y)
    value = metrics.pop(check.metric)
    if value is None:
        lo, hi = metrics["range"]
        return None, f"{metrics.pop('note')} ({check.signal} from {lo:g} to {hi:g})", metrics
    if not check.setpoint:
        return value, "", metrics
    # against its setpoint: the stroke farthest from it (every stroke is to keep the rate)
    reference = abs(_in_force(setpoints, check.setpoint, check.window[0]))  # (a rate: its size)
    metrics.update(rate=value, reference=reference)
    with np.errstate(all="ignore"):
        deviations = np.asarray(metrics[check.metric + "s"]) / reference - 1.0 if reference else np.array([math.inf])
    worst = float(deviations[np.argmax(np.abs(deviations))])
    if not math.isfinite(worst):  # (0, or 1e-300, against a rate)
        return None, f"{check.setpoint} is {reference:g} at the window's start: no relative deviation", metrics
    return worst, "", metrics


def _turn_radius(check: Check, t: np.ndarray, y: np.ndarray, *, path: tuple[np.ndarray, np.ndarray], **_) -> Measured:
    cx, cy, value = circle_fit(*path)
    if math.isfinite(value) and math.isfinite(cx) and math.isfinite(cy):
        return value, "", {"center": [cx, cy]}
    return (
        None,
        f"the path in the window ({len(t)} points) fits no circle (fewer than 3 distinct points, or a line)",
        {},
    )


# kind -> f(check, t, y, *, setpoints, path) -> (value, note, extra)
KINDS: dict[str, Callable[..., tuple[Any, Any, Any]]] = {
    "mean": _mean,
    "final": _final,
    "std": _std,
    "band": _band,
    "rms": _rms,
    "settling": _settling,
    "reach": _reach,
    "steps": _steps,
    "swing": _swing,
    "paper_fit": _paper_fit,
    "turn_radius": _turn_radius,
}


def check_unit(check: Check) -> str:
    """The unit of a check's value: the signal's for its levels and spread, s for times, % for
    overshoot, m for a radius, 1 for paper_fit's relative deviation."""
    if check.kind in ("settling", "reach") or (check.kind in ("steps", "swing") and check.metric in TIMES):
        return "s"
    if check.kind == "swing":
        if check.metric == "amplitude":
            return unit(check.signal)
        return "1" if check.setpoint else f"{unit(check.signal)}/s"
    if check.kind == "steps":
        return "%"
    if check.kind == "turn_radius":
        return "m"
    if check.kind == "paper_fit":
        return "1"
    return unit(check.signal)


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _unusable(t: np.ndarray, y: np.ndarray, span: np.ndarray, what: str) -> str:
    """A note when a sample in `span` is not finite or beyond LARGEST, else ''."""
    with np.errstate(invalid="ignore"):
        bad = span & ~(np.abs(y) <= LARGEST)
    if not bad.any():
        return ""
    return f"{what} is not finite (or beyond {LARGEST:g}) at {int(bad.sum())} samples from t = {t[np.argmax(bad)]:g} s"


def evaluate(
    check: Check, t: np.ndarray, y: np.ndarray, setpoints: dict | None = None, columns: dict | None = None
) -> dict[str, Any]:
    """The verdict of one check on the logged time `t` and signal `y` (the columns of the run's
    timeseries; `columns` gives x and y for turn_radius, `setpoints` the schedules)."""
    columns = columns or {}  # only turn_radius reads it
    w0, w1 = check.window
    result: dict[str, Any] = {
        "name": check.name,
        "passed": False,
        "value": None,
        "limit": [_finite(check.min), _finite(check.max)],
        "unit": check_unit(check),  # of value and limit
        "kind": check.kind,
        "signal": check.signal,
        "window": list(check.window),
    }
    mask = (t >= w0 - EPS) & (t <= w1 + EPS)
    if not mask.any():
        return {**result, "note": "no samples in the window"}
    averaged = check.kind in AVERAGED and check.average > 0
    # the samples the value depends on: the window's, and with a period mean (a running sum
    # from the start) every one before it
    span = (t <= w1 + EPS) if averaged else mask
    if check.kind == "turn_radius":
        note = _unusable(t, columns["x"], span, "x") or _unusable(t, columns["y"], span, "y")
    else:
        note = _unusable(t, y, span, check.signal)
    # an rms of a signal whose square the FMU integrates: from that (scenario.py logs it with it)
    square = SQUARE_INTEGRALS.get(check.signal) if check.kind == "rms" else None
    integral = columns[square] if square in columns else None
    if integral is not None and not note:
        note = _unusable(t, integral, span, str(square))
    if note:
        return {**result, "note": note}
    if averaged:
        y = trailing_mean(t, y, check.average)
    path = (columns["x"][mask], columns["y"][mask]) if check.kind == "turn_radius" else None
    value, note, extra = KINDS[check.kind](
        check,
        t[mask],
        y[mask],
        setpoints=setpoints or {},
        path=path,
        integral=None if integral is None else integral[mask],
    )
    if value is None:
        passed = False
    elif check.kind == "band":
        passed = check.min <= value[0] and value[1] <= check.max
    else:
        passed = check.min <= value <= check.max
    result.update(passed=bool(passed), value=value, **extra)
    return {**result, "note": note} if note else result
