"""`frobot sweep`: one scenario at many points, in parallel, with a combined table and plot.

Points come from `--set PATH=V1,V2,...` (several of them: every combination), or else from the
scenario's own `sweep:` field (grid, zip, Latin hypercube or random samples: bridge/sampling.py).
Every point is validated before any runs. Each runs in-process (controllers as objects), in a
local worker process (`--jobs N`) or on a Dask cluster (`--cluster`, bridge/cluster.py), in a
temporary folder whose files come back to this process, which writes them: the results are the
same files whichever runs the points, and nothing assumes a shared filesystem. A point draws its
own plots only with `point_plots` (off by default: drawing costs more than simulating a short point).

In the sweep folder: one folder per point, `sweep.csv` (and `sweep.parquet` where pyarrow is
installed: a row per point, its parameters, checks and metrics), `sweep.json` (the rows, the
spread of every numeric column, the timing) and `sweep.png`.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import multiprocessing as mp
import os
import re
import shutil
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import yaml

from frobot.bridge import sampling
from frobot.bridge.cosim import RunPhase
from frobot.bridge.scenario import Scenario, ScenarioError, load, overridden
from frobot.bridge.scenario_yaml import UnsafeYaml, safe_dump, safe_load
from frobot.bridge.summary import metrics as summary_metrics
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
        return [safe_load(v) for v in _split_top_level(text)]
    except (yaml.YAMLError, UnsafeYaml):
        raise ScenarioError(f"--set {assignment}", "", f"comma-separated YAML values (overriding {path})") from None


class PointError(RuntimeError):
    """A point gave no result (its worker died; a point's own exception is its result, failed):
    the sweep stops, the points done stay written with their tables."""

    def __init__(self, name: str, error: BaseException):
        super().__init__(f"point {name}: {type(error).__name__}: {error}")


@dataclass
class Plan:
    """What a sweep runs: the points (each {dotted path: value}), their folder names, the
    overrides common to all, and the sweep spec's report (metrics, plot) to apply."""

    path: Path
    text: str
    points: list[dict[str, Any]]
    names: list[str]
    fixed: list[str]
    spec: dict[str, Any]
    base: Scenario
    durations: list[float]
    setpoints: list[dict[str, list[tuple[float, float]]]]


def _overlap(a: str, b: str) -> bool:
    """Two dotted paths of which one sets the other, or a part of it (setpoints, setpoints.v)."""
    return a == b or a.startswith(b + ".") or b.startswith(a + ".")


def plan(
    path: Path | str, sets: list[str], base_overrides: Sequence[str] = (), *, plot: list[str] | None = None
) -> Plan:
    """The sweep of `path`. A `--set` with one value is an override common to every point; with
    several it is an axis (axes from --set replace the scenario's `sweep:` points). Validates
    every point (ScenarioError on the first bad one) before anything runs."""
    path = Path(path)
    axes: list[list[tuple[str, Any]]] = []
    fixed = list(base_overrides)
    for a in sets:
        key, sep, text = a.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ScenarioError(f"--set {a}", "", "expected dotted.path=value1,value2,...")
        values = _values(text, path, a)
        swept = [axis[0][0] for axis in axes]
        given = [f.partition("=")[0].strip() for f in fixed]
        if any(_overlap(key, k) for k in swept) or (len(values) > 1 and any(_overlap(key, k) for k in given)):
            # (each point's value would replace the other's, silently)
            raise ScenarioError(f"--set {a}", key, "one --set per swept path: give all its values in one")
        if len(values) == 1:
            fixed.append(a)
        else:
            axes.append([(key, v) for v in values])
    base = load(path, fixed)
    spec = dict(base.sweep)
    if axes:
        points = [dict(combo) for combo in itertools.product(*axes)]
        spec = {k: v for k, v in spec.items() if k in sampling.REPORT}
    elif not spec:
        raise ScenarioError(path, "sweep", "a sweep: field in the scenario or --set PATH=V1,V2,...")
    else:
        points = sampling.points(spec, base.raw, path)
        for a in sets:  # one the points' own values would replace, silently (a relative range's base is not)
            key = a.partition("=")[0].strip()
            if any(_overlap(key, k) for k in points[0]):
                without = load(path, [f for f in fixed if f != a])
                if sampling.points(dict(without.sweep), without.raw, path) == points:
                    expected = "a path the scenario's sweep does not set at every point: sweep it (--set PATH=V1,V2)"
                    raise ScenarioError(f"--set {a}", key, expected)
    if plot:
        spec = {**spec, "plot": plot}
    durations, setpoints = [], []
    for i, p in enumerate(points):
        try:
            sc = load(path, fixed + _assignments(p))
        except ScenarioError as e:  # a point's value: named by where it came from, not as a --set
            wrote = next((k for k, a in zip(p, _assignments(p)) if e.path == f"--set {a}"), None)
            if wrote is None:
                raise
            expected = e.expected.removesuffix(f" (overriding {path})")
            axis = next((a for a in sets if a.partition("=")[0] == wrote), None) if axes else None
            if axis is not None:
                raise ScenarioError(f"--set {axis}", e.field, f"{expected} (point {point_name(i, p)})") from None
            where = f"point {point_name(i, p)}: {e.field}"
            raise ScenarioError(path, _origin(spec, wrote), f"{where}: {expected}") from None
        if sc.faults.inject:  # (run_inproc refuses them: the point would fail, not the sweep's input)
            where = ", ".join(_assignments(p)) or "every point"
            raise ScenarioError(
                path,
                "faults.inject",
                f"no injected faults in a sweep ({where}): its points run in-process, and faults are injected "
                "into controller processes; sweep the scenario without them, or run a point with `frobot run`",
            )
        durations.append(sc.duration)
        setpoints.append(sc.setpoints)
        columns = [
            *p,
            "passed",
            *(f"check_{i}" for i in range(len(sc.checks))),
            *summary_metrics({s: np.zeros(1) for s in sc.log}, np.zeros(1)),
        ]
        sampling.check_report(spec, checks=len(sc.checks), setpoints=list(sc.setpoints), columns=columns, path=path)
    return Plan(
        path,
        path.read_text(),
        points,
        [point_name(i, p) for i, p in enumerate(points)],
        fixed,
        spec,
        base,
        durations,
        setpoints,
    )


def _origin(spec: dict[str, Any], key: str) -> str:
    """The field of the sweep spec that gave points their value of `key` (sweep.lhs.ranges.KEY,
    sweep.grid.KEY, ...)."""
    for name, block in spec.items():
        if isinstance(block, dict):
            if key in block.get("ranges", {}):
                return f"sweep.{name}.ranges.{key}"
            if key in block:
                return f"sweep.{name}.{key}"
    return f"sweep.{key}"


def _yaml_value(v: Any) -> str:
    text = safe_dump(v, default_flow_style=True, width=10**6).strip()
    return text[:-3].strip() if text.endswith("...") else text


def _assignments(point: dict[str, Any]) -> list[str]:
    return [f"{k}={_yaml_value(v)}" for k, v in point.items()]


def _short(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def point_name(i: int, point: dict[str, Any]) -> str:
    parts = [f"{k.rsplit('.', 1)[-1]}={_short(v)}" for k, v in point.items() if not k.startswith("checks.")]
    return f"{i:02d}_" + "_".join(parts).replace("/", "-")


def sweep_folder(scenario_name: str) -> Path:
    """results/<name>, the scenario's name saying `sweep` once: omega_in_sweep, slope_climb_sweep."""
    return Path("results") / (scenario_name if scenario_name.endswith("sweep") else f"{scenario_name}_sweep")


def run_point(
    *, name: str, path: str, text: str, overrides: list[str], run_id: str, scratch: str | None = None
) -> dict[str, Any]:
    """One point, wherever it runs (a local process, a Dask worker on another host): the
    scenario from its text, the run in a temporary folder (in `scratch`, where given), and that
    folder's files returned as bytes with the summary's checks, metrics and timing."""
    import tempfile

    from frobot.bridge.run import run_inproc
    from frobot.controllers.net import host_name

    if _Worker.stopped:
        raise SystemExit("the sweep was interrupted")
    sc = overridden(safe_load(text), path, overrides)  # (as the scenario was read where the sweep started)
    with tempfile.TemporaryDirectory(prefix="frobot-point-", dir=scratch) as tmp:
        # no run.mcap per point, like no plots: a viewer's file, and it carries the point's wall time
        _Worker.running = True
        try:
            if _Worker.stopped:  # (told to stop while the point was being read: not run to its end)
                raise SystemExit("the sweep was interrupted")
            s = run_inproc(sc, Path(tmp), quiet=True, run_id=run_id, mcap=False)
        except Exception as e:  # the point's own failure (a controller that cannot be designed for its
            # plant, a crash): the point fails with it, the sweep goes on (its folder keeps summary.json)
            error = f"{type(e).__name__}: {e}"
            s = {"passed": False, "checks": [], "metrics": {}, "timing": {"sim_time_s": 0.0}, "error": error}
        finally:
            _Worker.running = False
        files = {p.relative_to(tmp).as_posix(): p.read_bytes() for p in sorted(Path(tmp).rglob("*")) if p.is_file()}
    ended = [f for f in s.get("faults", []) if not f.get("recovered")]
    return {
        "passed": s["passed"],
        "checks": s["checks"],
        "metrics": s["metrics"],
        "timing": s["timing"],
        "duration_s": sc.duration,
        "faults": "; ".join(
            f"{f['role']} {f['kind'] if f['kind'] != f['role'] else 'fault'} at t = {f['time']:g} s" for f in ended
        ),
        **({"error": s["error"]} if "error" in s else {}),
        "worker": f"{host_name()}:{os.getpid()}",  # (FROBOT_HOST where set, as its summary.json says)
        "files": files,
    }


def write_point(folder: Path, files: dict[str, bytes]) -> None:
    """A point's folder as the run left it (no empty `plots/`), replacing an older one whole."""
    part = folder.with_name(f".{folder.name}.part")
    shutil.rmtree(part, ignore_errors=True)
    for rel, data in files.items():
        target = part / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    part.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(folder, ignore_errors=True)
    os.replace(part, folder)


def warm(call: dict[str, Any], hold_s: float = 0.0) -> None:
    """A point run ahead, for what it imports and builds on first use (the benchmarks time
    points, not start-up); held `hold_s` so that each worker of a pool takes one."""
    run_point(**call)
    time.sleep(hold_s)


def _worker_signals() -> None:
    """A local worker's signals: Ctrl-C, which a terminal sends the whole process group, is for
    the sweep's own process to handle (no traceback per worker); SIGTERM, which the sweep sends
    when it is interrupted, ends the point being run with its clean-up (its temporary folder),
    and the points already queued to this worker end at once (run_point)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stop_worker)


class _Worker:
    stopped = False  # this local worker was told to stop: run no more points
    running = False  # in a point's run (not between points, nor sending a result: never cut short)


def _stop_worker(signum, frame):
    _Worker.stopped = True
    if _Worker.running:
        raise SystemExit(128 + signum)


class LocalRunner:
    """`--jobs N`: the points in N local processes (spawned: a fresh interpreter each)."""

    def __init__(self, jobs: int):
        self.jobs = jobs
        self.label = f"{jobs} local process{'es' if jobs > 1 else ''}"

    def __enter__(self) -> LocalRunner:
        self.pool = ProcessPoolExecutor(
            max_workers=self.jobs, mp_context=mp.get_context("spawn"), initializer=_worker_signals
        )
        return self

    def stop(self) -> None:
        """The sweep was interrupted: the points running are ended, not waited for (their
        results would not be taken)."""
        for process in list(getattr(self.pool, "_processes", {}).values()):  # (the executor has no public way)
            if process.is_alive():
                process.terminate()

    @property
    def workers(self) -> int:
        return self.jobs

    def warm_up(self, call: dict[str, Any]) -> None:
        for f in [self.pool.submit(warm, call, 1.0) for _ in range(self.jobs)]:
            f.result()

    def map(
        self, fn: Callable[..., dict[str, Any]], calls: list[dict[str, Any]]
    ) -> Iterator[tuple[int, dict[str, Any]]]:
        futures = {self.pool.submit(fn, **kw): i for i, kw in enumerate(calls)}
        try:
            for f in as_completed(futures):
                i = futures[f]
                try:
                    result = f.result()
                except Exception as e:
                    raise PointError(calls[i]["name"], e) from e
                yield i, result
        finally:
            for f in futures:
                f.cancel()

    def __exit__(self, *exc) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


class Progress:
    """Points done / total and the rate in simulated s per wall s: a bar redrawn in place on a
    terminal, a line per point elsewhere; PASS / FAIL per point on stdout."""

    def __init__(self, total: int, sim_total: float, *, quiet: bool, stream: TextIO = sys.stderr):
        self.total, self.sim_total, self.quiet, self.stream = total, sim_total, quiet, stream
        self.done, self.sim, self.t0 = 0, 0.0, time.perf_counter()
        self.tty = stream.isatty()

    def line(self) -> str:
        wall = time.perf_counter() - self.t0
        rate = self.sim / wall if wall > 0 else 0.0
        width = 24
        filled = int(width * self.done / self.total) if self.total else width
        eta = (self.sim_total - self.sim) / rate if rate > 0 else math.inf
        eta_text = f", {eta:.0f} s to go" if math.isfinite(eta) and self.done < self.total else ""
        return (
            f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} points, "
            f"{rate:.1f} simulated s per wall s{eta_text}"
        )

    def update(self, name: str, result: dict[str, Any]) -> None:
        self.done += 1
        self.sim += result["timing"]["sim_time_s"]
        if self.quiet:
            return
        if self.tty:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
        verdict = "PASS" if result["passed"] else "FAIL"
        print(f"  {verdict}  {name}" + (f": {result['error']}" if "error" in result else ""), flush=True)
        self.stream.write(("\r" if self.tty else "") + self.line() + ("" if self.tty else "\n"))
        self.stream.flush()

    def close(self) -> None:
        if not self.quiet and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def point_calls(p: Plan, *, point_plots: bool = False) -> list[dict[str, Any]]:
    """The keyword arguments of run_point for every point of the plan."""
    fixed = p.fixed + ([] if point_plots else ["plots=[]"])
    return [
        {
            "name": n,
            "path": str(p.path),
            "text": p.text,
            "overrides": fixed + _assignments(pt),
            "run_id": f"{p.base.name[:20]}-{n[:40]}",
        }
        for pt, n in zip(p.points, p.names)
    ]


def run_sweep(
    path: Path | str,
    sets: list[str],
    out: Path | str,
    *,
    jobs: int = 2,
    cluster: str | None = None,
    runner=None,
    overrides: Sequence[str] = (),
    quiet: bool = False,
    point_plots: bool = False,
    plot: list[str] | None = None,
    planned: Plan | None = None,
) -> dict[str, Any]:
    """Run every point of the sweep and write the sweep folder `out`. The points run on
    `runner` if given (an open LocalRunner or DaskRunner, reused: the benchmarks), else on a
    Dask cluster (`cluster`: local:N or a scheduler address), else in `jobs` local processes.
    planned: plan(path, sets, overrides, plot=plot) made already (the command's, for the name)."""
    from frobot.bridge.cluster import DaskRunner

    out = Path(out)
    p = planned or plan(path, list(sets), list(overrides), plot=plot)
    calls = point_calls(p, point_plots=point_plots)
    context = nullcontext(runner) if runner is not None else DaskRunner(cluster) if cluster else LocalRunner(jobs)
    results: dict[int, dict[str, Any]] = {}
    progress = Progress(len(calls), sum(p.durations), quiet=quiet)
    t0 = time.perf_counter()
    interrupted, failed = False, None
    with context as r:
        label, workers = r.label, r.workers
        out.mkdir(parents=True, exist_ok=True)  # once the runner is there: a cluster that is not leaves no folder
        _clear_earlier_sweep(out, p)
        try:
            for i, res in r.map(run_point, calls):
                if i in results:  # a point is taken once, whatever the engine did to get it
                    continue
                with RunPhase.held():  # a point's folder is written and counted whole, or not at all
                    write_point(out / p.names[i], res.pop("files"))
                    results[i] = res
                    progress.update(p.names[i], res)
        except KeyboardInterrupt:  # Ctrl-C, or SIGTERM turned into it by the command: keep the points done
            interrupted = True
            if hasattr(r, "stop"):
                r.stop()
        except PointError as e:  # the engine lost a point (its worker died): the points done are kept too
            failed = e
            if hasattr(r, "stop"):
                r.stop()
        # from here on, as after a run's ticks, SIGTERM and Ctrl-C are ignored (stop_on_sigterm):
        # the points are in, and the tables must not be cut short
        RunPhase.finishing = True
    wall = time.perf_counter() - t0
    progress.close()
    summary = write_tables(
        out, p, results, wall=wall, backend=label, workers=workers, interrupted=interrupted, error=failed
    )
    if failed is not None:
        raise failed
    return summary


def _clear_earlier_sweep(out: Path, p: Plan) -> None:
    """An earlier sweep's tables, plot and point folders in `out` go first: an interrupted sweep
    must not leave them beside its own, where they would pass for its points. A point folder is
    named NN_... and holds a summary.json (an earlier sweep of other points had other names)."""
    for name in ("sweep.csv", "sweep.parquet", "sweep.json", "sweep.png"):
        (out / name).unlink(missing_ok=True)
    earlier = [d.name for d in out.iterdir() if _a_point_folder(d)] if out.is_dir() else []
    for name in [*p.names, *earlier]:
        shutil.rmtree(out / name, ignore_errors=True)


def _ran_to_its_end(r: dict[str, Any]) -> bool:
    """The point's run was not ended early (by a fault, or an error of its own)."""
    return "error" not in r and r["timing"]["sim_time_s"] >= r.get("duration_s", 0.0) * (1 - 1e-9)


def _a_point_folder(folder: Path) -> bool:
    """A folder point_name could have named (NN_key=value_...) that holds a point's summary.json."""
    return bool(re.fullmatch(r"[0-9]{2,}_(.*=.*)?", folder.name)) and (folder / "summary.json").is_file()


def _row(plan_: Plan, i: int, r: dict[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {"point": plan_.names[i], **plan_.points[i], "passed": r["passed"]}
    # how far it ran, and the faults not recovered: a point a fault ended early has checks of
    # that part only (left out of the spread)
    row["sim_time_s"], row["faults"] = r["timing"]["sim_time_s"], r.get("faults", "")
    if "error" in r:  # (a point that raised: no checks, no metrics)
        row["error"] = r["error"]
    for k, c in enumerate(r["checks"]):  # by position: a sweep may rename a check per point
        row[f"check_{k}"] = c["value"]
        row[f"check_{k}_passed"] = c["passed"]
        row[f"check_{k}_name"] = c["name"]
    row.update(r["metrics"])
    row.update(sampling.metric_columns(plan_.spec, r["checks"], plan_.setpoints[i]))
    return row


def spread(rows: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Every numeric column over the points: n, mean, std, min, 5 / 50 / 95th percentile, max."""
    out = {}
    for key in dict.fromkeys(k for row in rows for k in row):
        values = [row.get(key) for row in rows]
        nums = [
            float(v) for v in values if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        ]
        if not nums or len(nums) < sum(v is not None for v in values):
            continue  # not a numeric column (or a mixed one)
        a = np.array(nums)
        p5, p50, p95 = np.percentile(a, [5, 50, 95])
        out[key] = {
            "n": len(a),
            "mean": float(a.mean()),
            "std": float(a.std()),
            "min": float(a.min()),
            "p5": float(p5),
            "p50": float(p50),
            "p95": float(p95),
            "max": float(a.max()),
        }
    return out


def _write_parquet(path: Path, rows: list[dict[str, Any]], columns: list[str]) -> bool:
    """The table as Parquet where pyarrow is installed (values that are not scalars as JSON text)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False

    def plain(v: Any) -> Any:
        return v if v is None or isinstance(v, (str, bool, int, float)) else json.dumps(v)

    table = pa.table({c: [plain(row.get(c)) for row in rows] for c in columns})
    pq.write_table(table, path)
    return True


def write_tables(
    out: Path,
    plan_: Plan,
    done: dict[int, dict[str, Any]],
    *,
    wall: float,
    backend: str,
    workers: int,
    interrupted: bool = False,
    error: BaseException | None = None,
) -> dict[str, Any]:
    """sweep.csv, sweep.parquet, sweep.json and the plot, of the points `done` (index -> result;
    every point unless the sweep was `interrupted` or stopped by an `error` of its engine: then
    no verdict, the points not run are named, and the error said)."""
    order = sorted(done)
    results = [done[i] for i in order]
    rows = [_row(plan_, i, done[i]) for i in order]
    columns = list(dict.fromkeys(k for row in rows for k in row)) or ["point", *plan_.points[0]]
    with open(out / "sweep.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        w.writerows(rows)
    parquet = _write_parquet(out / "sweep.parquet", rows, columns)
    sim = sum(r["timing"]["sim_time_s"] for r in results)
    cut_short = [plan_.names[i] for i, r in zip(order, results) if not _ran_to_its_end(r)]
    whole = [row for row in rows if row["point"] not in cut_short]
    summary = {
        "scenario": str(plan_.path),
        "points": rows,
        "passed": not interrupted and error is None and all(r["passed"] for r in results),
        "interrupted": interrupted,
        **({"error": str(error)} if error is not None else {}),
        "not_run": [n for i, n in enumerate(plan_.names) if i not in done],
        "spread": spread(whole),  # of the points that ran to their end
        "cut_short": cut_short,
        "report": list(plan_.spec.get("metrics", {})),
        "parquet": parquet,
        "timing": {
            "wall_time_s": wall,
            "sim_time_s": sim,
            "sim_s_per_wall_s": sim / wall if wall else None,
            "backend": backend,
            "workers": workers,
            "jobs": workers,
        },
        "details": [{"point": plan_.names[i], **done[i]} for i in order],
    }
    (out / "sweep.json").write_text(json.dumps(summary, indent=2) + "\n")
    if not results:  # interrupted before the first point was done: nothing to draw
        return summary
    if sampling.plot_columns(plan_.spec):
        _plot_columns(out, plan_, rows, sampling.plot_columns(plan_.spec))
    else:
        _plot(out, [plan_.points[i] for i in order], results)
    return summary


def _plot_columns(out: Path, plan_: Plan, rows: list[dict[str, Any]], columns: list[str]) -> None:
    """Each chosen column (a row of panels) against each parameter (a panel); its spread above."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    params = [k for k in plan_.points[0] if not k.startswith("checks.")]
    if not params:
        return
    fig, axes = plt.subplots(
        len(columns), len(params), figsize=(4.2 * len(params), 3.4 * len(columns)), dpi=110, squeeze=False
    )
    for row_axes, column in zip(axes, columns):
        ys = [row.get(column) for row in rows]
        ok = [
            i for i, y in enumerate(ys) if isinstance(y, (int, float)) and not isinstance(y, bool) and math.isfinite(y)
        ]
        for ax, key in zip(row_axes, params):
            xs = [rows[i][key] for i in ok]
            if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs):
                labels = list(dict.fromkeys(str(x) for x in xs))
                xs = [labels.index(str(x)) for x in xs]
                ax.set_xticks(range(len(labels)), labels)
            ax.scatter(xs, [ys[i] for i in ok], c=["tab:blue" if rows[i]["passed"] else "tab:red" for i in ok], s=22)
            ax.set_xlabel(key)
            ax.grid(True, alpha=0.3)
        row_axes[0].set_ylabel(column)
        s = spread([{column: ys[i]} for i in ok]).get(column)
        title = (
            f"{column}: mean {s['mean']:.4g}, std {s['std']:.3g}, range [{s['min']:.4g}, {s['max']:.4g}]"
            if s
            else f"{column}: no values"
        )
        if len(ok) < len(rows):
            title += f" ({len(rows) - len(ok)} of {len(rows)} points without a value)"
        row_axes[len(params) // 2].set_title(title, fontsize=9)
    fig.suptitle(f"{plan_.base.name}, {len(rows)} points (red: a check failed)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "sweep.png")
    plt.close(fig)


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
    if numeric:  # in order along the axis, whatever the order of the points
        order = sorted(range(len(points)), key=lambda i: points[i][key])
        points, results = [points[i] for i in order], [results[i] for i in order]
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
        ran = [(xi, r) for xi, r in zip(x, results) if "error" not in r]  # (a point that raised has no values)
        xs, rs = [xi for xi, _ in ran], [r for _, r in ran]
        for i in range(min((len(r["checks"]) for r in rs), default=0)):
            ys = [r["checks"][i]["value"] for r in rs]
            if all(isinstance(y, (int, float)) for y in ys):
                ax.plot(
                    xs,
                    ys,
                    "o-",
                    label=f"check {i}: {rs[0]['checks'][i]['kind']} {rs[0]['checks'][i]['signal']}",
                )
        if rs and all("v_mean_second_half" in r["metrics"] for r in rs):
            ax.plot(xs, [r["metrics"]["v_mean_second_half"] for r in rs], "s--", label="mean speed, 2nd half")
    ax.set_xlabel(key)
    if not numeric:
        ax.set_xticks(x, [str(p[key]) for p in points])
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "sweep.png")
    plt.close(fig)
