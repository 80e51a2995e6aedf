"""The whole land stack in real time (issue 19, part 4): `frobot run scenarios/land/figure8.yaml
--realtime` over Zenoh (motor 1 kHz, fuzzy PID speed, CCD steering), once with one process per
role and once with the three roles in one controller host.

    python -m frobot.bench.realtime_land [DURATION]

Targets: jitter p99 < 1 ms, no tick late by more than 5 ms, deadline misses per role reported."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

FIGURE8 = Path(__file__).resolve().parents[1] / "scenarios" / "land" / "figure8.yaml"
ONE_HOST = [f"controllers.{role}.host=land" for role in ("motor", "speed", "steering")]
LAYOUTS = {"per_role": [], "one_host": ONE_HOST}


def realtime_land(duration: float = 60.0) -> dict[str, Any]:
    """figure8 in real time for `duration` s, one process per role and one host of three: each
    layout's jitter_p99_ms, jitter_max_ms, misses_over_5ms, deadline_misses and requests per role,
    misses_woken_late, cpu_steal_ms and tick_wait_ms (where the late ticks' time went:
    docs/cosim.md), whether it passed (faults.miss_limit), and the load average before and after."""
    out: dict[str, Any] = {"duration_s": duration, "load_before": os.getloadavg()}
    for name, sets in LAYOUTS.items():
        # `frobot run` as a user starts it: a process of its own, not the bench's, whose
        # leftover threads (Dask, mosaik, Zenoh sessions) would take the GIL from the bridge
        args = [f"duration={duration}", "checks=[]", "plots=[]", *sets]
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "frobot.bridge.cli", "run", str(FIGURE8), "--realtime", "--quiet"]
            cmd += ["--out", tmp] + [a for s in args for a in ("--set", s)]
            subprocess.run(cmd, capture_output=True, check=False, timeout=duration + 120)
            s = json.loads((Path(tmp) / "summary.json").read_text())
        rt = s["realtime_stats"]
        out[name] = {
            "jitter_p99_ms": rt["jitter_p99_ms"],
            "jitter_max_ms": rt["jitter_max_ms"],
            "misses_over_5ms": rt["misses_over_5ms"],
            "deadline_misses": rt["deadline_misses"],
            "requests": rt["requests"],
            "misses_woken_late": rt["misses_woken_late"],
            "cpu_steal_ms": rt["cpu_steal_ms"],
            "tick_wait_ms": rt["tick_wait_ms"],
            "passed": s["passed"],
        }
    out["load_after"] = os.getloadavg()
    return out


def print_realtime_land(r: dict[str, Any]) -> None:
    print(f"\nfigure8 in real time over Zenoh, {r['duration_s']:g} s (targets: p99 < 1 ms, no tick > 5 ms late)")
    head = f"  {'layout':10s}  {'jitter p99':>10s}  {'max':>10s}  {'> 5 ms':>8s} {'(woken)':>8s}"
    print(f"{head}  {'steal / wait':>19s}   deadline misses (of requests)")
    for name in LAYOUTS:
        m = r[name]
        misses = ", ".join(f"{role} {n} of {m['requests'][role]}" for role, n in m["deadline_misses"].items())
        steal, wait = m["cpu_steal_ms"], m["tick_wait_ms"]
        machine = f"{'-' if steal is None else f'{steal:.0f}'} / {'-' if wait is None else f'{wait:.1f}'} ms"
        print(
            f"  {name:10s}  {m['jitter_p99_ms']:7.3f} ms  {m['jitter_max_ms']:7.1f} ms  {m['misses_over_5ms']:8d}"
            f" {'(' + str(m['misses_woken_late']) + ')':>8s}  {machine:>19s}   {misses}"
        )
    print(
        "  (woken: the ticks over 5 ms late whose stall began while the tick slept in time; over the loop, steal:"
        " the CPU time the hypervisor took from this machine, wait: the tick's, runnable, for a CPU here)"
    )
    before, after = r["load_before"], r["load_after"]
    print(f"  load average before {before[0]:.2f}, after {after[0]:.2f}; {os.cpu_count()} cores")


if __name__ == "__main__":
    print_realtime_land(realtime_land(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0))
