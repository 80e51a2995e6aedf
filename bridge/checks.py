"""The scenario's checks: each kind measures one number (or a [min, max] band) on a logged signal
in its time window and compares it with the check's limits."""
from __future__ import annotations

from typing import Any

import numpy as np

from frobot.bridge.scenario import Check
from frobot.plant.paper import eq12


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def settling_time(t: np.ndarray, y: np.ndarray, average: float, tolerance: float) -> float:
    """When the signal's moving average over `average` seconds enters, and stays in, the band
    of +-tolerance (relative) around its final value; returned as the start of that averaging
    window, relative to t[0]. inf when it never settles."""
    dt = t[1] - t[0] if len(t) > 1 else 1.0
    n = max(1, int(round(average / dt)))
    if len(y) <= n:
        return float("inf")
    c = np.cumsum(np.insert(y, 0, 0.0))
    ma = (c[n:] - c[:-n]) / n  # ma[i] averages y[i : i + n], ending at t[i + n - 1]
    final = ma[-1]
    outside = np.abs(ma - final) > tolerance * abs(final)
    if not outside.any():
        return 0.0
    last_out = int(np.flatnonzero(outside)[-1])
    if last_out == len(ma) - 1:
        return float("inf")
    return float(t[last_out + 1] - t[0])


def reach_time(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """First time, from t[0], the signal gets to `level` (from below if it starts below, from
    above if it starts above); inf when it never does."""
    hit = y >= level if y[0] < level else y <= level
    return float(t[np.argmax(hit)] - t[0]) if hit.any() else float("inf")


def trailing_mean(t: np.ndarray, y: np.ndarray, average: float) -> np.ndarray:
    """Each sample replaced by the mean of the last `average` seconds (fewer at the start)."""
    if average <= 0 or len(y) < 2:
        return y
    n = max(1, int(round(average / (t[1] - t[0]))))
    c = np.cumsum(np.insert(y, 0, 0.0))
    end = np.arange(1, len(y) + 1)
    begin = np.maximum(0, end - n)
    return (c[end] - c[begin]) / (end - begin)


def step_responses(t: np.ndarray, y: np.ndarray, schedule: list[tuple[float, float]], average: float,
                   threshold: float = 0.05) -> list[dict[str, Any]]:
    """python-control's step-response metrics for every change of the setpoint, each on the
    segment up to the next change. The signal is first averaged over the trailing `average`
    seconds (one swing period) so that the stroke's ripple is not taken for overshoot; each
    segment is normalised to a unit step, so metrics read the same for steps up and down.
    Times in s from the change; overshoot in % of the step; settling within `threshold`."""
    import control as ct

    dt = t[1] - t[0]
    smooth = trailing_mean(t, y, average)
    ends = [a for a, _ in schedule[1:]] + [t[-1] + dt]
    out = []
    for (t0, target), t1 in zip(schedule, ends):
        seg = (t >= t0 - 1e-12) & (t < t1 - 1e-12)
        if seg.sum() < 3:
            continue
        ts, ys = t[seg] - t0, smooth[seg]
        start = float(ys[0])
        if abs(target - start) < 1e-6:
            continue
        unit = (ys - start) / (target - start)
        info = ct.step_info(unit, T=ts, yfinal=1.0, SettlingTimeThreshold=threshold)
        out.append({"time": float(t0), "from": start, "to": float(target), "rise_time": float(info["RiseTime"]),
                    "overshoot": float(info["Overshoot"]), "settling_time": float(info["SettlingTime"])})
    return out


def circle_radius(x: np.ndarray, y: np.ndarray) -> float:
    """Radius of the least-squares circle through the points (Kasa's algebraic fit), m."""
    A = np.column_stack([x, y, np.ones_like(x)])
    b = x * x + y * y
    (cx2, cy2, c), *_ = np.linalg.lstsq(A, b, rcond=None)
    cx, cy = cx2 / 2, cy2 / 2
    return float(np.sqrt(c + cx * cx + cy * cy))


def evaluate(check: Check, t: np.ndarray, y: np.ndarray, setpoints: dict | None = None,
             columns: dict | None = None) -> dict[str, Any]:
    if check.kind in ("mean", "band", "final", "std", "reach"):
        y = trailing_mean(t, y, check.average)  # optional: the statistic of the period mean
    mask = (t >= check.window[0] - 1e-12) & (t <= check.window[1] + 1e-12)
    tw, yw = t[mask], y[mask]
    limit = [_finite(check.min), _finite(check.max)]
    if len(yw) == 0:
        return {"name": check.name, "passed": False, "value": None, "limit": limit, "kind": check.kind,
                "signal": check.signal, "window": list(check.window), "note": "no samples in the window"}
    if check.kind == "mean":
        value = float(yw.mean())
        ok = check.min <= value <= check.max
    elif check.kind == "final":
        value = float(yw[-1])
        ok = check.min <= value <= check.max
    elif check.kind == "std":
        value = float(yw.std())
        ok = check.min <= value <= check.max
    elif check.kind == "band":
        value = [float(yw.min()), float(yw.max())]
        ok = check.min <= value[0] and value[1] <= check.max
    elif check.kind == "steps":
        steps = step_responses(tw, yw, [(a, b) for a, b in setpoints[check.setpoint]
                                        if check.window[0] <= a < check.window[1]], check.average,
                               check.tolerance)
        value = max((st[check.metric] for st in steps), default=float("inf"))
        ok = bool(steps) and check.min <= value <= check.max
        return {"name": check.name, "passed": bool(ok), "value": _finite(value), "limit": limit,
                "kind": check.kind, "signal": check.signal, "window": list(check.window), "steps": steps}
    elif check.kind == "paper_fit":
        at = lambda name: [v for a, v in setpoints[name] if a <= check.window[0]][-1]
        reference = eq12(check.fit, at("omega_in"), at("omega_out"))
        mean = float(yw.mean())
        value = mean / reference - 1.0
        ok = check.min <= value <= check.max
        return {"name": check.name, "passed": bool(ok), "value": value, "limit": limit, "kind": check.kind,
                "signal": check.signal, "window": list(check.window), "mean": mean, "reference": reference,
                "omega_in": at("omega_in"), "omega_out": at("omega_out")}
    elif check.kind == "turn_radius":  # the path's x, y in the window, whatever `signal` is
        xs, ys = columns["x"][mask], columns["y"][mask]
        value = circle_radius(xs, ys)
        ok = check.min <= value <= check.max
    elif check.kind == "reach":
        value = reach_time(tw, yw, check.level)
        ok = check.min <= value <= check.max
        value = _finite(value)
    else:  # settling
        value = settling_time(tw, yw, check.average, check.tolerance)
        ok = check.min <= value <= check.max
        value = _finite(value)
    return {"name": check.name, "passed": bool(ok), "value": value, "limit": limit, "kind": check.kind,
            "signal": check.signal, "window": list(check.window)}
