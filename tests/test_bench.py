"""The benches' parts that `frobot bench` puts together: the peers computed our commands bit for
bit. `frobot bench --quick` itself runs once, as the README
prints it (test_readme.py), and helpers.check_bench_figures reads what it wrote."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_peers_compute_our_commands_bit_for_bit_on_the_same_work(tmp_path):
    """A short peers bench: mosaik 3 (in-process and with the controller as a process), the fmpy
    loops over pyzmq and raw zenoh-python, and libcosim, each with a real-time factor; every closed
    loop gave our commands at every logged tick and our final x, bit for bit."""
    out = tmp_path / "peers.json"
    r = subprocess.run(
        [sys.executable, "-m", "frobot.bench.peers", "0.5", "0.3", "3", "--json", str(out)],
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
    ratios = rows["fmpy_zenoh"]["pair_ratios"]  # part 0's figure: the pair of the median ratio
    chosen = rows["fmpy_zenoh"]["ours_exchange_us"] / rows["fmpy_zenoh"]["exchange_us"]
    assert len(ratios) == 5 and chosen == sorted(ratios)[2]
    part0 = b["peers_detail"]["part0"]
    assert part0["unpinned"]["pair_ratios"] == ratios and part0["unpinned"]["cpus"] is None
    assert "mosaik 3, controller as a process" in r.stdout and "{" not in r.stdout
    assert "unpinned (where the scheduler" in r.stdout
    from frobot.bench.peers import two_cpus

    if two_cpus() is None:  # one CPU: nothing to pin apart, the unpinned pairs give the figure
        assert set(part0) == {"unpinned"} and "the raw loop   (target 1.1x)" in r.stdout
        return
    pinned = part0["pinned"]
    assert len(pinned["pair_ratios"]) == 3 and pinned["ratio"] == sorted(pinned["pair_ratios"])[1]
    assert pinned["pair_ratios"] == [o / r for r, o in zip(pinned["raw_us"], pinned["ours_us"])]
    assert len(set(pinned["cpus"])) == 2 and pinned["identical"] is True
    assert "pinned   (the bridge's side on CPU" in r.stdout


def test_the_peers_bench_refuses_sizes_it_cannot_run_before_it_runs():
    """No pinned pairs, a duration that is not a number or never ends: exit 2 saying what was
    expected, nothing run (the peers test above is the positive control)."""
    for args in (["0.5", "0.3", "0"], ["abc"], ["inf"], ["0.5", "-1"]):
        r = subprocess.run(
            [sys.executable, "-m", "frobot.bench.peers", *args], capture_output=True, text=True, timeout=60
        )
        assert r.returncode == 2 and "PINNED_PAIRS >= 1" in r.stderr and r.stdout == "", (args, r.stderr)


def test_on_cpu_pins_every_thread_of_this_process_and_gives_each_its_cpus_back():
    """Part 0's pinned pairs: every thread of the bench's process (a running one here, as
    Zenoh's are) on one CPU meanwhile, and afterwards on what it had; one started meanwhile
    gets this thread's CPUs back. (Where this process has one CPU, pinned is as before: then it
    shows only that nothing breaks; CI has two.)"""
    import os
    import threading

    from frobot.bench.peers import on_cpu

    before = os.sched_getaffinity(0)
    cpu = max(before)  # (not all of `before` where there are two: what is pinned shows)
    stop, seen, started = threading.Event(), {}, threading.Event()

    def look(name: str) -> None:
        seen[name] = os.sched_getaffinity(0)
        started.set()
        stop.wait()

    old, new = threading.Thread(target=stop.wait), threading.Thread(target=look, args=("new",))
    old.start()
    try:
        with on_cpu(cpu):
            assert os.sched_getaffinity(0) == {cpu} and os.sched_getaffinity(old.native_id) == {cpu}
            new.start()
            assert started.wait(5)
        assert seen["new"] == {cpu}  # inherited while pinned
        assert os.sched_getaffinity(0) == before and os.sched_getaffinity(old.native_id) == before
        assert os.sched_getaffinity(new.native_id) == before
    finally:
        stop.set()
        for t in (old, new):
            if t.is_alive():
                t.join()


def test_a_child_of_the_run_runs_on_the_cpus_asked_for_its_threads_too():
    """bridge/run.py's child(cpus=...): the process and a thread it starts later run on those
    CPUs only; without cpus, on this process's (the control; the same where there is one CPU)."""
    import os

    cpu = max(os.sched_getaffinity(0))  # (one of two or more: the pin shows)
    code = (
        "import os, threading, time; time.sleep(0.2); out = []; "
        "t = threading.Thread(target=lambda: out.append(os.sched_getaffinity(0))); t.start(); t.join(); "
        "print(sorted(os.sched_getaffinity(0)), sorted(out[0]))"
    )
    for asked, expected in (({cpu}, [cpu]), (None, sorted(os.sched_getaffinity(0)))):
        # (the child writes to our standard output: a process between reads it)
        spawn = (
            "import sys; from frobot.bridge.run import child; "
            f"sys.exit(child([sys.executable, '-c', {code!r}], cpus={asked!r}).wait())"
        )
        out = subprocess.run([sys.executable, "-c", spawn], capture_output=True, text=True, timeout=30)
        assert out.returncode == 0, out.stderr
        assert out.stdout.strip() == f"{expected} {expected}", asked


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


def test_versus_runs_both_sides_for_real():
    """bench/versus.py with this checkout on both sides, tiny sizes, one round: every figure set
    of each side, in processes of their own (what it says about speed is not asserted here); a
    side that cannot run says so."""
    import sys

    from frobot.bench.versus import FIGURES, QUICK, versus

    with pytest.raises(RuntimeError, match="/bin/false: exit 1"):
        versus("/bin/false", sys.executable, rounds=1, sizes=QUICK)
    r = versus(sys.executable, sys.executable, rounds=1, sizes=QUICK)
    for side in ("before", "after"):
        assert set(r["runs"][side]) == set(FIGURES) and all(len(v) == 1 for v in r["runs"][side].values())
        m = r["medians"][side]
        assert m["swing"]["ratio"] == r["runs"][side]["swing"][0]["ratio"] > 0
        assert m["exchange"]["1x4"] > 0 and m["inproc"]["bare"] > 0


def test_versus_alternates_and_takes_medians(monkeypatch):
    """Which side goes first changes every round, and each figure is its runs' median (the runs
    stubbed: a unit test of the bookkeeping)."""
    from frobot.bench import versus as v

    calls = []

    def fake_run(python, code):
        calls.append(python)
        return {"x": float(len(calls)) + (100.0 if python == "b" else 0.0)}

    monkeypatch.setattr(v, "FIGURES", {"one": "$count"})
    monkeypatch.setattr(v, "_run", fake_run)
    r = v.versus("a", "b", rounds=3, sizes={"count": 1})
    assert calls == ["a", "b", "b", "a", "a", "b"]
    assert r["runs"]["before"]["one"] == [{"x": 1.0}, {"x": 4.0}, {"x": 5.0}]
    assert r["medians"] == {"before": {"one": {"x": 4.0}}, "after": {"one": {"x": 103.0}}}


def test_the_exchange_split_runs_each_side_ours_and_raw_on_the_same_commands():
    """bench.exchange_host.exchange_split for real, the motor alone, one host of four roles and
    two hosts of two (real `frobot controller`s, the raw stand-in hosts in processes of their
    own, the echo, Zenoh on loopback), interleaved in rounds: each way's last replies are for its
    last tick, and their command is the PidMotor's own on those inputs at that tick (stepped
    here, an oracle; not yet at its 30 V clamp, where any two would agree), the stand-ins' their
    constants, so the four ways time the same work; each way ran every round."""
    from frobot.bench.exchange_host import MOTOR_INPUTS, SPLITS, exchange_split
    from frobot.controllers.motor import PidMotor

    oracle = PidMotor(1e-3)
    oracle.reset()
    pid = [list(oracle.step_vector(k * 1e-3, MOTOR_INPUTS)) for k in range(50)]
    assert all(abs(u) < 29.0 for u in pid[-1]) and pid[39] != pid[49], pid[-1]
    # one host of four roles: the motor's command, then the constant stand-ins' outputs (speed's
    # swing rates, no brake, its pause; the rudder, line_lost; the fins)
    constants = [1.17, 0.975, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0]
    # on each link, the raw bridge then ours, 5 ticks each, then each 10 a round: the raw way's
    # last tick is 39, ours 49
    last = {name: 39 if bridge == "raw" else 49 for name, (bridge, _) in SPLITS.items()}
    for layout, extra in (("1x1", []), ("1x4", constants), ("2x2", constants)):
        r = exchange_split(count=20, repeats=1, chunk=10, warmup=5, layout=layout)  # 2 x 5 + 2 rounds x 2 ways x 10
        assert r["last_tick"] == last, layout
        assert r["last_command"] == {name: pid[last[name]] + extra for name in SPLITS}, layout
        assert r["rounds"] == 2 and all(0 < r[f"{name}_us"] < 1e5 for name in SPLITS) and r["raw_rtt_us"] > 0
        assert r["bridge_us"] == r["ours_raw_us"] - r["raw_raw_us"]
        assert r["host_us"] == r["raw_ours_us"] - r["raw_raw_us"] and r["layout"] == layout
