"""The bridge's memory in a long run (issue 20): `frobot run scenarios/land/figure8.yaml` over
Zenoh (or in process), its resident memory sampled against simulated time.

    python -m frobot.bench.memory [DURATION] [--transport zenoh|inproc] [--no-mcap] [--json FILE]

Figures: the peak (VmHWM, MB), the growth of resident memory per simulated second while the
ticks go (a least-squares slope from a tenth of the run on; the end, with its checks and
plots, is the peak's), and the logged data's own rate (columns x 8 bytes / log_interval).
Targets: a 1-hour run under 300 MB peak, growth no more than the logged data's own."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

FIGURE8 = Path(__file__).resolve().parents[1] / "scenarios" / "land" / "figure8.yaml"


def _status_mb(pid: int, field: str) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024
    raise KeyError(field)


def bridge_memory(
    duration: float = 600.0, *, transport: str = "zenoh", mcap: bool = True, every: float = 0.2
) -> dict[str, Any]:
    """figure8 for `duration` simulated s; the bridge's VmRSS every `every` wall s against the
    simulated time its timeseries.csv has reached. Returns peak_mb, growth_kb_per_s,
    logged_kb_per_s, their ratio, and 200 of the samples [(simulated s, MB)]."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "frobot.bridge.cli", "run", str(FIGURE8), "--out", str(out), "--quiet"]
        cmd += ["--set", f"duration={duration}", "--set", "checks=[]", "--transport", transport]
        cmd += [] if mcap else ["--no-mcap"]
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        csv, samples, size, rows = out / "timeseries.csv", [], 0, 0
        peak = 0.0
        while p.poll() is None:
            time.sleep(every)
            try:
                rss, peak = _status_mb(p.pid, "VmRSS"), _status_mb(p.pid, "VmHWM")
                with csv.open("rb") as f:  # count only the rows added since the last sample
                    f.seek(size)
                    chunk = f.read()
                rows += chunk.count(b"\n") - (size == 0)
                size += len(chunk)
            except (OSError, KeyError):  # not started yet, or just ended
                continue
            samples.append((rows, rss))
        _, err = p.communicate()
        if p.returncode not in (0, 1):
            raise RuntimeError(f"{' '.join(cmd)} exited {p.returncode}: {err[-2000:]}")
        with csv.open() as f:  # the logged data: its columns, and its interval from two rows' times
            header, first, second = f.readline(), f.readline(), f.readline()
    columns = len(header.split(","))
    interval = float(second.split(",")[0]) - float(first.split(",")[0])
    t = np.array([r for r, _ in samples], dtype=float) * interval
    mb = np.array([m for _, m in samples])
    ticking = (t > duration / 10) & (t < t.max())  # the end (the checks, the plots) is the peak's
    growth = float(np.polyfit(t[ticking], mb[ticking], 1)[0]) * 1024 if ticking.sum() >= 3 else float("nan")
    logged = columns * 8 / interval / 1024
    return {
        "duration_s": duration,
        "transport": transport,
        "mcap": mcap,
        "peak_mb": round(peak, 1),
        "growth_kb_per_s": round(growth, 2),
        "logged_kb_per_s": round(logged, 2),
        "growth_over_logged": round(growth / logged, 3),
        "samples": [(round(a, 2), round(b, 1)) for a, b in zip(t.tolist(), mb.tolist())][:: max(1, len(t) // 200)],
    }


def print_memory(m: dict[str, Any]) -> None:
    print(
        f"figure8, {m['duration_s']:g} s simulated, {m['transport']}{'' if m['mcap'] else ', no run.mcap'}: "
        f"peak {m['peak_mb']:.1f} MB; resident memory grew {m['growth_kb_per_s']:.2f} kB per simulated "
        f"second while the ticks went, the logged data's own {m['logged_kb_per_s']:.2f} kB/s "
        f"(ratio {m['growth_over_logged']:.2f})"
    )


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m frobot.bench.memory", description=__doc__.splitlines()[0])
    ap.add_argument("duration", nargs="?", type=float, default=600.0, help="simulated seconds (default 600)")
    ap.add_argument("--transport", choices=["zenoh", "inproc"], default="zenoh")
    ap.add_argument("--no-mcap", action="store_true", help="without run.mcap")
    ap.add_argument("--json", type=Path, help="also write the figures here")
    a = ap.parse_args(argv)
    m = bridge_memory(a.duration, transport=a.transport, mcap=not a.no_mcap)
    print_memory(m)
    if a.json:
        a.json.write_text(json.dumps(m, indent=2) + "\n")


if __name__ == "__main__":
    main()
