"""Tuning of the speed controllers: each for the same objective, the ITAE of the speed-steps
scenario (Fig. 20: from rest to 0.3 m/s, then 0.5, 0.4 and 0.6 m/s), by Nelder-Mead.

    ITAE = sum over the steps of  integral (t - t_step) |v_target - v_avg(t)| dt

v_avg is the speed averaged over a swing period (the stroke's own ripple is the same for any
outer loop), and the ITAE the mean over three runs with the later steps shifted through a
stroke. Each evaluation is three in-process runs of the scenario (no network), about 8 s of
one core; `tune` is bounded by `max_evals` (a 4 x 4 grid of kp, ki, then Nelder-Mead):

    python -m frobot.controllers.speed_design pid fuzzy_pid --max-evals 32   # about 5 min each
"""

from __future__ import annotations

import argparse
import csv
import itertools
import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

SPEED_STEPS = Path(__file__).resolve().parents[1] / "scenarios" / "land" / "speed_steps.yaml"
# the gains each controller is tuned by; the fuzzy PID also by the size of its adaptation
TUNED = {"pid": ("kp", "ki", "kd"), "fuzzy_pid": ("kp", "ki", "kd", "adapt")}
SHIFTS = (0.0, 0.3, 0.6)  # s: the steps moved through a stroke


def _params(impl: str, x: dict[str, float]) -> dict[str, float]:
    """Tuning variables -> controller parameters: `adapt` sets each fuzzy scale to that share of
    its base gain at the universe's edge (dK = +-3)."""
    p = {k: v for k, v in x.items() if k != "adapt"}
    if impl == "fuzzy_pid":
        for k in ("kp", "ki", "kd"):
            p[f"{k}_scale"] = x["adapt"] * x[k] / 3.0
    return p


def itae_of(t: np.ndarray, v: np.ndarray, v_target: np.ndarray, *, average: float = 0.95) -> float:
    """The objective from a run's time series (s, m/s, m/s): a step wherever v_target changes,
    the first at the start; s^2 m/s."""
    from frobot.bridge.checks import trailing_mean

    e = np.abs(v_target - trailing_mean(t, v, average))
    starts = [t[0]] + [t[i] for i in np.nonzero(np.diff(v_target))[0] + 1] + [t[-1] + (t[1] - t[0])]
    dt = t[1] - t[0]
    return float(sum(((t - a) * e)[(t >= a) & (t < b)].sum() * dt for a, b in zip(starts, starts[1:])))


def read_run(path: Path) -> dict[str, np.ndarray]:
    """A run's timeseries.csv as columns."""
    with open(path / "timeseries.csv") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def itae(
    impl: str, params: dict[str, float], *, scenario: Path = SPEED_STEPS, shifts: tuple[float, ...] = SHIFTS
) -> float:
    """The objective for `impl` with `params`, s^2 m/s: the mean over runs in process with the
    steps after the first shifted by `shifts` (s). Where a step falls in a stroke decides when
    the loop first sees it; one run alone makes the objective jump between gains a hair apart."""
    from frobot.bridge.run import run_inproc
    from frobot.bridge.scenario import load

    total = 0.0
    for shift in shifts:
        sc = load(scenario, ["plots=[]", "checks=[]"])
        steps = [[t + (shift if t > 0 else 0.0), v] for t, v in sc.setpoints["v_target"]]
        sets = [f"controllers.speed.impl={impl}", "plots=[]", "checks=[]", f"setpoints.v_target={steps}"]
        sets += [f"controllers.speed.params.{k}={float(v)!r}" for k, v in params.items()]
        with tempfile.TemporaryDirectory() as out:
            run_inproc(load(scenario, sets), Path(out), quiet=True)
            c = read_run(Path(out))
        total += itae_of(c["time"], c["v"], c["v_target"])
    return total / len(shifts)


def tune(
    impl: str, x0: dict[str, float], *, grid: dict[str, list[float]] | None = None, max_evals: int = 40
) -> tuple[dict[str, float], float]:
    """Minimise the ITAE: first on a coarse grid (the objective is jumpy: the loop acts once a
    stroke, so a small change of gain can move a stroke), then Nelder-Mead on log gains from
    the grid's best, max_evals runs in all."""
    from scipy.optimize import minimize

    names = list(x0)
    history: list[tuple[float, dict[str, float]]] = []

    def f(z: np.ndarray) -> float:
        x = {n: math.exp(zi) for n, zi in zip(names, z)}
        j = itae(impl, _params(impl, x))
        history.append((j, x))
        print(f"  {impl} {j:9.4f}  " + " ".join(f"{n}={x[n]:.4g}" for n in names), flush=True)
        return j

    axes = [grid.get(n, [x0[n]]) if grid else [x0[n]] for n in names]
    for combo in itertools.product(*axes):
        f(np.log(combo))
    j, best = min(history, key=lambda h: h[0])
    z0 = np.log([best[n] for n in names])
    simplex = np.vstack([z0] + [z0 + 0.25 * np.eye(len(names))[i] for i in range(len(names))])
    left = max_evals - len(history)
    if left > len(names) + 1:
        minimize(
            f,
            z0,
            method="Nelder-Mead",
            options={"maxfev": left, "initial_simplex": simplex, "xatol": 0.02, "fatol": 1e-3},
        )
    j, x = min(history, key=lambda h: h[0])
    return _params(impl, x), j


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("impls", nargs="+", choices=sorted(TUNED))
    ap.add_argument("--max-evals", type=int, default=40)
    args = ap.parse_args(argv)
    start: dict[str, Any] = {"kp": 2.5, "ki": 1.5, "kd": 0.04, "adapt": 0.3}
    grid = {"kp": [1.0, 1.7, 2.5, 3.5], "ki": [0.5, 1.0, 1.5, 2.5]}
    for impl in args.impls:
        params, j = tune(impl, {k: start[k] for k in TUNED[impl]}, grid=grid, max_evals=args.max_evals)
        print(f"{impl}: ITAE {j:.4f} with " + ", ".join(f"{k}={v:.4g}" for k, v in params.items()))


if __name__ == "__main__":
    main()
