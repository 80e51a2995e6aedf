"""The bridge's memory in a long run (issue 20): `frobot run scenarios/land/figure8.yaml` over
Zenoh (or in process), its resident memory sampled against simulated time.

    python -m frobot.bench.memory [DURATION] [--transport zenoh|inproc] [--no-mcap] [--json FILE]

Figures: the peak (the bridge's VmHWM when it writes its summary, before the plots, MB), the
growth of resident memory per simulated second while the ticks go (a least-squares slope from
a tenth of the run to the last tick), and the logged data's own rate (columns x 8 bytes /
log_interval). A run too short for 3 samples while it ticks has no growth figure; the first
minute grows faster (the allocator and Zenoh warming up), hence the default of 600 s.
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

from frobot.bridge.summary import status_mb

FIGURE8 = Path(__file__).resolve().parents[1] / "scenarios" / "land" / "figure8.yaml"


def bridge_memory(
    duration: float = 600.0, *, transport: str = "zenoh", mcap: bool = True, every: float = 0.2
) -> dict[str, Any]:
    """figure8 for `duration` simulated s (no checks); the bridge's VmRSS every `every` wall s
    against the simulated time its timeseries.csv has reached. Returns peak_mb, growth_kb_per_s
    (None if too short), logged_kb_per_s, their ratio, and about 200 of the samples
    [(simulated s, MB)]. RuntimeError if the run fails."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "frobot.bridge.cli", "run", str(FIGURE8), "--out", str(out), "--quiet"]
        cmd += ["--set", f"duration={duration}", "--set", "checks=[]", "--transport", transport]
        cmd += [] if mcap else ["--no-mcap"]
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        csv, samples, size, rows = out / "timeseries.csv", [], 0, 0
        while p.poll() is None:
            time.sleep(every)
            try:
                rss = status_mb("VmRSS", p.pid)
                with csv.open("rb") as f:  # count only the rows added since the last sample
                    f.seek(size)
                    chunk = f.read()
                if size == 0 and b"\n" not in chunk:
                    continue  # the header is not whole yet
                rows += chunk.count(b"\n") - (size == 0)
                size += len(chunk)
            except (OSError, KeyError):  # not started yet, or just ended
                continue
            samples.append((rows, rss))
        _, err = p.communicate()
        try:
            peak = json.loads((out / "summary.json").read_text())["timing"]["peak_rss_mb"]
            with csv.open() as f:  # the logged data: its columns, and its interval from two rows' times
                header, first, second = f.readline(), f.readline(), f.readline()
            interval = float(second.split(",")[0]) - float(first.split(",")[0])
        except (OSError, KeyError, ValueError, IndexError):
            raise RuntimeError(f"{' '.join(cmd)} exited {p.returncode} without two rows: {err[-2000:]}") from None
    columns = len(header.split(","))
    t = np.array([max(0, r - 1) for r, _ in samples], dtype=float) * interval  # row 1 is t = 0
    mb = np.array([m for _, m in samples])
    ticking = (t > duration / 10) & (t < t.max()) if len(t) else t > 0  # not the end: the checks, the plots
    growth = float(np.polyfit(t[ticking], mb[ticking], 1)[0]) * 1024 if ticking.sum() >= 3 else None
    logged = columns * 8 / interval / 1024
    return {
        "duration_s": duration,
        "transport": transport,
        "mcap": mcap,
        "peak_mb": round(peak, 1),
        "growth_kb_per_s": None if growth is None else round(growth, 2),
        "logged_kb_per_s": round(logged, 2),
        "growth_over_logged": None if growth is None else round(growth / logged, 3),
        "samples": [(round(a, 2), round(b, 1)) for a, b in zip(t.tolist(), mb.tolist())][:: max(1, len(t) // 200)],
    }


def print_memory(m: dict[str, Any]) -> None:
    growth = (
        "too short a run to say how fast resident memory grew"
        if m["growth_kb_per_s"] is None
        else f"resident memory grew {m['growth_kb_per_s']:.2f} kB per simulated second while the ticks went"
    )
    ratio = "" if m["growth_over_logged"] is None else f" (ratio {m['growth_over_logged']:.2f})"
    print(
        f"figure8, {m['duration_s']:g} s simulated, {m['transport']}{'' if m['mcap'] else ', no run.mcap'}: "
        f"peak {m['peak_mb']:.1f} MB; {growth}, the logged data's own {m['logged_kb_per_s']:.2f} kB/s{ratio}"
    )


def _duration(text: str) -> float:
    value = float(text)
    if not 0 < value <= 86400:
        raise argparse.ArgumentTypeError(f"simulated seconds in (0, 86400], got {text}")
    return value


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m frobot.bench.memory", description=__doc__.splitlines()[0])
    ap.add_argument("duration", nargs="?", type=_duration, default=600.0, help="simulated seconds (default 600)")
    ap.add_argument("--transport", choices=["zenoh", "inproc"], default="zenoh")
    ap.add_argument("--no-mcap", action="store_true", help="without run.mcap")
    ap.add_argument("--json", type=Path, help="also write the figures here")
    a = ap.parse_args(argv)
    try:
        m = bridge_memory(a.duration, transport=a.transport, mcap=not a.no_mcap)
    except RuntimeError as e:
        sys.exit(f"python -m frobot.bench.memory: {e}")
    print_memory(m)
    if a.json:
        a.json.write_text(json.dumps(m, indent=2) + "\n")


if __name__ == "__main__":
    main()
