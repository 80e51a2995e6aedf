"""`frobot bench` runs end to end and writes the figures it promises (a smoke test: the figures
themselves are read by people, not asserted; see docs/performance.md)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_bench_quick_writes_every_key(tmp_path):
    out = tmp_path / "bench.json"
    r = subprocess.run(
        [sys.executable, "-m", "frobot.bridge.cli", "bench", "--quick", "--json", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    b = json.loads(out.read_text())
    for key in (
        "zenoh_rtt_us",
        "exchange_us",
        "rtf_zenoh",
        "rtf_inproc",
        "bare_fmpy_rtf",
        "libcosim_us_per_step",
        "realtime",
        "machine",
    ):
        assert key in b
    assert set(b["exchange_us"]) == {"1", "2", "4"} and all(v > 0 for v in b["exchange_us"].values())
    assert set(b["realtime"]) >= {"jitter_p50_ms", "jitter_p99_ms", "drift_ms", "misses_over_5ms"}
    assert b["machine"]["cores"] >= 1 and b["rtf_inproc"] > 0 and b["zenoh_rtt_us"] > 0
    assert "lockstep exchange, 4 controller" in r.stdout
    cpu = b["exchange_cpu"]["4"]  # the profile behind the exchange figures: every process measured
    assert set(cpu["controller_cpu_us"]) == {"motor", "speed", "steering", "fins"}
    assert cpu["total_cpu_us"] == pytest.approx(sum(cpu["controller_cpu_us"].values()) + cpu["bridge_cpu_us"])
    assert cpu["total_cpu_us"] > 0
