"""`frobot sweep`: one scenario at many points, in parallel, with a combined table and plot.

Points come from `--set PATH=V1,V2,...` (several of them: every combination), or else from the
scenario's own `sweep:` field (lists of one length, zipped: point i takes the i-th value of each).
Every point is validated before any runs; each runs in-process (controllers as objects) in its
own worker process and writes its own result folder (time series and summary; its plots too
with `point_plots`, off by default: drawing them costs more than simulating a short point).
"""
from __future__ import annotations

import csv
import itertools
import json
import multiprocessing as mp
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import yaml

from frobot.bridge.scenario import ScenarioError, load
from frobot.plant.paper import eq12


def _split_top_level(text: str) -> list[str]:
    """Split on commas outside brackets and quotes: `1,[5, 10],x` -> `1`, `[5, 10]`, `x`."""
    parts, depth, quote, start = [], 0, "", 0
    for i, ch in enumerate(text):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    return parts + [text[start:]]


def _values(text: str, path: Path, assignment: str) -> list[Any]:
    try:
        return [yaml.safe_load(v) for v in _split_top_level(text)]
    except yaml.YAMLError:
        raise ScenarioError(path, f"--set {assignment}", "comma-separated YAML values") from None


def sweep_points(path: Path, sets: list[str], base_overrides: list[str]) -> tuple[list[dict[str, Any]], list[str]]:
    """The points as {dotted path: value}, and the overrides common to all of them. A `--set`
    with one value is such a common override; with several it is an axis. Validates every point
    (ScenarioError on the first bad one) before anything runs."""
    axes, fixed = [], list(base_overrides)
    for a in sets:
        key, sep, text = a.partition("=")
        if not sep or not key:
            raise ScenarioError(path, f"--set {a}", "expected dotted.path=value1,value2,...")
        values = _values(text, path, a)
        if len(values) == 1:
            fixed.append(a)
        else:
            axes.append([(key, v) for v in values])
    if axes:
        points = [dict(combo) for combo in itertools.product(*axes)]
    else:
        sc = load(path, fixed)
        if not sc.sweep:
            raise ScenarioError(path, "sweep", "a sweep: field in the scenario or --set PATH=V1,V2,...")
        n = len(next(iter(sc.sweep.values())))
        points = [{k: v[i] for k, v in sc.sweep.items()} for i in range(n)]
    for p in points:
        load(path, fixed + _assignments(p))
    return points, fixed


def _yaml_value(v: Any) -> str:
    text = yaml.safe_dump(v, default_flow_style=True, width=10**6).strip()
    return text[:-3].strip() if text.endswith("...") else text


def _assignments(point: dict[str, Any]) -> list[str]:
    return [f"{k}={_yaml_value(v)}" for k, v in point.items()]


def point_name(i: int, point: dict[str, Any]) -> str:
    parts = [f"{k.rsplit('.', 1)[-1]}={v}" for k, v in point.items() if not k.startswith("checks.")]
    return f"{i:02d}_" + "_".join(parts).replace("/", "-")


def _run_point(path: str, overrides: list[str], out: str) -> dict[str, Any]:
    from frobot.bridge.run import run_inproc

    sc = load(path, overrides)
    s = run_inproc(sc, Path(out), quiet=True)
    return {"passed": s["passed"], "checks": s["checks"], "metrics": s["metrics"], "timing": s["timing"]}


def run_sweep(path: Path | str, sets: list[str], out: Path | str, *, jobs: int = 2,
              overrides: list[str] = (), quiet: bool = False, point_plots: bool = False) -> dict[str, Any]:
    path, out = Path(path), Path(out)
    points, overrides = sweep_points(path, list(sets), list(overrides))
    if not point_plots:
        overrides.append("plots=[]")
    out.mkdir(parents=True, exist_ok=True)
    names = [point_name(i, p) for i, p in enumerate(points)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
        futures = [pool.submit(_run_point, str(path), list(overrides) + _assignments(p), str(out / n))
                   for p, n in zip(points, names)]
        results = []
        for n, f in zip(names, futures):
            results.append(f.result())
            if not quiet:
                r = results[-1]
                print(f"  {'PASS' if r['passed'] else 'FAIL'}  {n}", flush=True)
    wall = time.perf_counter() - t0
    rows = []
    for n, p, r in zip(names, points, results):
        row: dict[str, Any] = {"point": n, **p, "passed": r["passed"]}
        for i, c in enumerate(r["checks"]):  # by position: a sweep may rename a check per point
            row[f"check_{i}"] = c["value"]
            row[f"check_{i}_passed"] = c["passed"]
            row[f"check_{i}_name"] = c["name"]
        row.update(r["metrics"])
        rows.append(row)
    columns = list(dict.fromkeys(k for row in rows for k in row))
    with open(out / "sweep.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        w.writerows(rows)
    sim = sum(r["timing"]["sim_time_s"] for r in results)
    summary = {"scenario": str(path), "points": rows, "passed": all(r["passed"] for r in results),
               "timing": {"wall_time_s": wall, "sim_time_s": sim, "sim_s_per_wall_s": sim / wall, "jobs": jobs},
               "details": [{"point": n, **r} for n, r in zip(names, results)]}
    (out / "sweep.json").write_text(json.dumps(summary, indent=2) + "\n")
    _plot(out, points, results)
    return summary


def _plot(out: Path, points: list[dict[str, Any]], results: list[dict[str, Any]]) -> None:
    """One numeric swept value against the checks' values; the paper's eq. (12) fits beside a
    paper_fit check's measured means, and below them the deviation from each fit in %."""
    axes = [k for k in points[0] if not k.startswith("checks.")]
    if not axes:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key = axes[0]
    numeric = all(isinstance(p[key], (int, float)) and not isinstance(p[key], bool) for p in points)
    x = [p[key] for p in points] if numeric else list(range(len(points)))
    fits = [[c for c in r["checks"] if c["kind"] == "paper_fit"] for r in results]
    if all(fits):
        fig, (ax, dev) = plt.subplots(2, 1, figsize=(7, 6), dpi=110, sharex=True, height_ratios=(2, 1))
        means = [f[0]["mean"] for f in fits]
        ax.plot(x, means, "o-", label="FroBot FMU, steady mean speed")
        names = {"eq12_sim": "simulation fit (12)", "eq12_exp": "experiment fit (12)"}
        for fit, style in (("eq12_sim", "--"), ("eq12_exp", ":")):
            ref = [eq12(fit, f[0]["omega_in"], f[0]["omega_out"]) for f in fits]
            ax.plot(x, ref, style, label=f"paper, {names[fit]}")
            dev.plot(x, [100 * (m / r - 1) for m, r in zip(means, ref)], "o" + style, label=f"against the {names[fit]}")
        ref = [eq12("eq12_sim", f[0]["omega_in"], f[0]["omega_out"]) for f in fits]
        ax.fill_between(x, [0.9 * r for r in ref], [1.1 * r for r in ref], alpha=0.15, label="simulation fit +-10 %")
        ax.set_ylabel("speed (m/s)")
        dev.axhline(0.0, color="k", lw=0.5)
        dev.set_ylabel("FMU deviation (%)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        ax = dev  # what follows labels the lower panel, whose x axis it is
    else:
        fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
        for i in range(min(len(r["checks"]) for r in results)):
            ys = [r["checks"][i]["value"] for r in results]
            if all(isinstance(y, (int, float)) for y in ys):
                ax.plot(x, ys, "o-", label=f"check {i}: {results[0]['checks'][i]['kind']} {results[0]['checks'][i]['signal']}")
        if all("v_mean_second_half" in r["metrics"] for r in results):
            ax.plot(x, [r["metrics"]["v_mean_second_half"] for r in results], "s--", label="mean speed, 2nd half")
    ax.set_xlabel(key)
    if not numeric:
        ax.set_xticks(x, [str(p[key]) for p in points])
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "sweep.png")
    plt.close(fig)
