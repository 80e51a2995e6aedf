"""`frobot bench` runs end to end and writes the figures it promises (the figures themselves are
read by people, not asserted; see docs/performance.md). What is asserted: every key is there, the
console is a table (no Python reprs), and the peers computed our commands bit for bit."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_bench_quick_writes_every_key(tmp_path):
    out = tmp_path / "bench.json"
    r = subprocess.run(
        [sys.executable, "-m", "frobot.bridge.cli", "bench", "--quick", "--json", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=900,  # a few minutes on a quiet machine; ten were seen under load 7-9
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
    land = b["realtime_land"]  # figure8 in real time, one process per role and one host of three
    for layout in ("per_role", "one_host"):
        assert set(land[layout]["deadline_misses"]) == {"motor", "speed", "steering"}
        assert land[layout]["requests"]["motor"] == 5000 and land[layout]["jitter_p99_ms"] >= 0
    assert b["machine"]["cores"] >= 1 and b["rtf_inproc"] > 0 and b["zenoh_rtt_us"] > 0
    assert "lockstep exchange, 4 controller" in r.stdout
    assert "{" not in r.stdout and "None" not in r.stdout, "a Python repr in the console"
    assert set(b["peers"]) == {"mosaik_inproc", "mosaik_procs", "fmpy_zmq", "fmpy_zenoh", "libcosim"}
    assert all(v > 0 for v in b["peers"].values())
    assert b["exchange_raw_zenoh_us"] > 0 and b["exchange_1_over_raw"] > 0
    assert b["inproc_paths"]["identical"] is True and b["inproc_paths"]["vectors"] > 0
    cpu = b["exchange_cpu"]["4"]  # the profile behind the exchange figures: every process measured
    assert set(cpu["controller_cpu_us"]) == {"motor", "speed", "steering", "fins"}
    assert cpu["total_cpu_us"] == pytest.approx(sum(cpu["controller_cpu_us"].values()) + cpu["bridge_cpu_us"])
    assert cpu["total_cpu_us"] > 0


def test_peers_compute_our_commands_bit_for_bit_on_the_same_work(tmp_path):
    """A short peers bench: mosaik 3 (in-process and with the controller as a process), the fmpy
    loops over pyzmq and raw zenoh-python, and libcosim, each with a real-time factor; every closed
    loop gave our commands at every logged tick and our final x, bit for bit."""
    out = tmp_path / "peers.json"
    r = subprocess.run(
        [sys.executable, "-m", "frobot.bench.peers", "0.5", "0.3", "--json", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    b = json.loads(out.read_text())
    assert set(b["peers"]) == {"mosaik_inproc", "mosaik_procs", "fmpy_zmq", "fmpy_zenoh", "libcosim"}
    rows = b["peers_detail"]["rows"]
    for name, row in rows.items():
        assert row["rtf"] > 0 and row["ours_rtf"] > 0, name
        assert row["ratio"] == pytest.approx(row["ours_rtf"] / row["rtf"]), name
        if name != "libcosim":  # open loop: no commands to compare
            assert row["identical"] is True, f"{name} computed other commands than ours"
    for name in ("fmpy_zmq", "fmpy_zenoh"):
        assert rows[name]["exchange_us"] > 0 and rows[name]["ours_exchange_us"] > 0
    assert "mosaik 3, controller as a process" in r.stdout and "{" not in r.stdout


def test_the_peers_comparison_sees_one_differing_command():
    """The positive control of the check above: one command off by one ulp, or the end off, fails."""
    from frobot.bench.peers import identical

    ours = {"every": 5, "commands": np.arange(12.0).reshape(6, 2), "x_end": 1.5}  # ticks 0, 5, ..., 25
    theirs = {"commands": np.repeat(np.arange(10.0).reshape(5, 2), 5, axis=0), "x_end": 1.5}  # 25 ticks
    assert identical(theirs, ours)
    off = {**theirs, "commands": theirs["commands"].copy()}
    off["commands"][10, 1] = np.nextafter(off["commands"][10, 1], 99.0)
    assert not identical(off, ours)
    assert not identical({**theirs, "x_end": 1.5000000000000002}, ours)
    assert not identical({**theirs, "commands": theirs["commands"][:20]}, ours)
