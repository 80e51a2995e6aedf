"""What run.mcap costs: file size and write time per simulated second, side by side with the
same run without it (`python -m frobot.bench.mcap_cost [SCENARIO ...]`)."""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from frobot.bridge import mcap_log
from frobot.bridge.mcap_log import McapLog

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = [ROOT / "scenarios" / "land" / "figure8.yaml", ROOT / "scenarios" / "land" / "constant_swing.yaml"]


def _run(scenario, mcap: bool, repeats: int) -> tuple[float, float, dict[str, int]]:
    """Least CPU time of `repeats` in-process lockstep runs (s, all threads of this process: on a
    shared machine far steadier than wall time), the least time spent in McapLog.add and close
    (s), and the result files' sizes (bytes)."""
    from frobot.bridge.run import run_inproc

    spent = [0.0]

    def timed(method):
        def wrapper(*args, **kwargs):
            t0 = time.process_time()
            try:
                return method(*args, **kwargs)
            finally:
                spent[0] += time.process_time() - t0

        return wrapper

    add, close = McapLog.add, McapLog.close
    McapLog.add, McapLog.close = timed(add), timed(close)  # instrumentation for this measurement only
    process_rows, mcap_log.PROCESS_ROWS = mcap_log.PROCESS_ROWS, 10**9  # its cost in this process's thread
    best, best_log, sizes = float("inf"), float("inf"), {}
    try:
        for _ in range(repeats):
            with tempfile.TemporaryDirectory() as out:
                spent[0] = 0.0
                t0 = time.process_time()
                run_inproc(scenario, Path(out), quiet=True, mcap=mcap)
                best = min(best, time.process_time() - t0)
                best_log = min(best_log, spent[0])
                sizes = {p.name: p.stat().st_size for p in Path(out).iterdir() if p.is_file()}
    finally:
        McapLog.add, McapLog.close = add, close
        mcap_log.PROCESS_ROWS = process_rows
    return best, best_log, sizes


def mcap_cost(scenario_path: Path | str, *, repeats: int = 3) -> dict[str, Any]:
    """Per simulated second: run.mcap's size (kB) beside timeseries.csv's, and the CPU time spent
    writing it (ms, in McapLog.add and close); the whole runs' CPU time with and without it
    beside (plots included in both). Least of `repeats` runs each."""
    from frobot.bridge.scenario import load

    sc = load(scenario_path)
    with_s, log_s, sizes = _run(sc, True, repeats)
    without_s, _, _ = _run(sc, False, repeats)
    sim = sc.duration
    return {
        "scenario": sc.name,
        "sim_s": sim,
        "rows_per_s": 1.0 / sc.log_interval,
        "mcap_kB_per_sim_s": sizes["run.mcap"] / 1e3 / sim,
        "csv_kB_per_sim_s": sizes["timeseries.csv"] / 1e3 / sim,
        "cpu_with_s": with_s,
        "cpu_without_s": without_s,
        "mcap_write_ms_per_sim_s": 1e3 * log_s / sim,
    }


def print_costs(rows: list[dict[str, Any]]) -> None:
    print("run.mcap: size and write cost per simulated second (in-process lockstep, CPU time, least of runs)")
    print(
        f"  {'scenario':16} {'rows/s':>6} {'mcap kB/s':>10} {'csv kB/s':>9} {'cpu with':>10} {'without':>9}"
        f" {'mcap write ms/s':>16}"
    )
    for r in rows:
        print(
            f"  {r['scenario']:16} {r['rows_per_s']:6.0f} {r['mcap_kB_per_sim_s']:10.1f} {r['csv_kB_per_sim_s']:9.1f} "
            f"{r['cpu_with_s']:9.2f}s {r['cpu_without_s']:8.2f}s {r['mcap_write_ms_per_sim_s']:16.2f}"
        )


if __name__ == "__main__":
    paths = sys.argv[1:] or DEFAULT
    print_costs([mcap_cost(p) for p in paths])
