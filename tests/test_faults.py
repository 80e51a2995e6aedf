"""Faults injected into real controller processes and their messages, over real Zenoh.

Each scenario in scenarios/faults/ is run over Zenoh and compared with the same scenario run
without the fault (in-process): docs/faults.md tabulates what these tests assert.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FAULTS = ROOT / "scenarios" / "faults"
FROBOT = [sys.executable, "-m", "frobot.bridge.cli"]


def frobot(*args, timeout=300):
    return subprocess.run(FROBOT + [str(a) for a in args], capture_output=True, text=True, cwd=ROOT, timeout=timeout)


def faulty_and_clean(name: str, tmp_path: Path) -> tuple[int, dict, bool]:
    faulty, clean = tmp_path / "faulty", tmp_path / "clean"
    r = frobot("run", FAULTS / f"{name}.yaml", "--out", faulty, "--quiet")
    c = frobot(
        "run", FAULTS / f"{name}.yaml", "--out", clean, "--quiet", "--transport", "inproc", "--set", "faults.inject=[]"
    )
    assert c.returncode == 0, c.stderr
    summary = json.loads((faulty / "summary.json").read_text())
    same = (faulty / "timeseries.csv").read_bytes() == (clean / "timeseries.csv").read_bytes()
    return r.returncode, summary, same


def test_kill_with_policy_stop_ends_in_the_safe_state(tmp_path):
    rc, s, _ = faulty_and_clean("kill_stop", tmp_path)
    assert rc == 1 and s["passed"] is False and s["incomplete"] is False
    (f,) = s["faults"]
    assert f["kind"] == "left" and f["time"] == 2.0 and f["detected_after_s"] < 0.5
    lines = (tmp_path / "faulty" / "timeseries.csv").read_text().splitlines()
    last = dict(zip(lines[0].split(","), map(float, lines[-1].split(","))))
    assert last["u_motor_l"] == last["u_motor_r"] == 0.0 and last["brake"] == 1.0


@pytest.mark.parametrize("name,role", [("kill_restart_wait", "motor"), ("kill_restart_speed", "speed")])
def test_kill_and_restart_with_policy_wait_gives_identical_results(tmp_path, name, role):
    rc, s, same = faulty_and_clean(name, tmp_path)
    assert rc == 0 and same
    left = [f for f in s["faults"] if f["kind"] == "left"]
    assert len(left) == 1 and left[0]["role"] == role and left[0]["recovered"]
    assert left[0]["detected_after_s"] < 0.5 and left[0]["replayed_ticks"] > 0


@pytest.mark.parametrize("name,role", [("kill_restart_wait", "motor"), ("kill_restart_speed", "speed")])
def test_a_frozen_controller_fails_a_fault_scenario_it_passed_without_checks(tmp_path, name, role):
    """The fault scenarios had no checks: a frozen controller (`constant`, its outputs 0) killed,
    restarted and waited for passed 'results as without the fault' with a robot that never
    moved. Now their checks are the base scenario's over the seconds after the fault: it fails
    every one, through the same kill and restart (the control: the test above, PASS)."""
    out = tmp_path / "frozen"
    r = frobot("run", FAULTS / f"{name}.yaml", "--out", out, "--quiet", "--set", f"controllers.{role}.impl=constant")
    s = json.loads((out / "summary.json").read_text())
    assert r.returncode == 1 and [f["kind"] for f in s["faults"]] == ["left"] and s["faults"][0]["recovered"]
    assert s["checks"] and not any(c["passed"] for c in s["checks"]), s["checks"]


@pytest.mark.parametrize(
    "name,injected,rejected",
    [
        ("drop_commands", {"drop": 5}, {}),
        ("corrupt_commands", {"corrupt": 10}, {"malformed": 10}),
    ],
)
def test_lost_and_corrupted_commands_are_recovered_identically(tmp_path, name, injected, rejected):
    rc, s, same = faulty_and_clean(name, tmp_path)
    assert rc == 0 and same
    assert s["injected"] == injected and s["rejected"] == rejected
    assert s["resends"] >= 1  # asked again for the lost ticks


def test_delayed_commands_slow_lockstep_but_change_nothing(tmp_path):
    rc, s, same = faulty_and_clean("delay_commands", tmp_path)
    assert rc == 0 and same and s["injected"] == {"delay": 500}
    assert s["timing"]["wall_time_s"] > 1.0  # 500 commands held 2 ms each


def test_a_command_delayed_past_the_reply_timeout_is_a_deadline_fault_in_lockstep(tmp_path):
    """One motor command held 3 s on the way, reply_timeout 1 s: policy stop ends the run on a
    `deadline` fault at that tick; policy wait waits it out (the command asked again is held
    too) and recovers with the numbers of the clean run. (The held command must not hold the
    bridge's reader: before, it slept through the watchdog and the run passed with no fault.)
    The control: held 0.5 s, under the timeout, it is no fault."""
    delay = "faults.inject=[{action: delay, role: motor, at: 1, duration: 0.001, delay: %g}]"
    args = ["run", FAULTS / "delay_commands.yaml", "--quiet", "--set", "duration=1.5", "--set", "checks=[]"]
    args += ["--set", "faults.reply_timeout=1"]
    r = frobot(*args, "--out", tmp_path / "stop", "--set", delay % 3, "--set", "faults.policy=stop")
    s = json.loads((tmp_path / "stop" / "summary.json").read_text())
    assert r.returncode == 1 and [(f["kind"], f["tick"], f["recovered"]) for f in s["faults"]] == [
        ("deadline", 1000, False)
    ], s["faults"]
    r = frobot(*args, "--out", tmp_path / "wait", "--set", delay % 3, "--set", "faults.max_wait=30")
    s = json.loads((tmp_path / "wait" / "summary.json").read_text())
    assert r.returncode == 0 and [(f["kind"], f["tick"], f["recovered"]) for f in s["faults"]] == [
        ("deadline", 1000, True)
    ], s["faults"]
    r = frobot(*args, "--out", tmp_path / "under", "--set", delay % 0.5, "--set", "faults.policy=stop")
    s = json.loads((tmp_path / "under" / "summary.json").read_text())
    # (held too: the echoes of the requests resent every 0.1 s while it is on its way)
    assert r.returncode == 0 and s["faults"] == [] and s["injected"]["delay"] >= 1, r.stderr
    clean = frobot(*args, "--out", tmp_path / "clean", "--transport", "inproc", "--set", "faults.inject=[]")
    assert clean.returncode == 0, clean.stderr
    for name in ("wait", "under"):
        assert (tmp_path / name / "timeseries.csv").read_bytes() == (tmp_path / "clean" / "timeseries.csv").read_bytes()


def test_delayed_commands_make_deadline_misses_in_real_time_and_fail_the_run(tmp_path):
    """2 ms late for 0.5 s: a quarter of the motor's requests answered late; above
    faults.miss_limit (10 %) the plant ran on stale commands, so no pass."""
    # (its checks' windows start at 3 s: not in this 2 s run)
    args = ["run", FAULTS / "delay_commands.yaml", "--realtime", "--set", "duration=2.0", "--set", "checks=[]"]
    r = frobot(*args, "--out", tmp_path / "late")
    s = json.loads((tmp_path / "late" / "summary.json").read_text())
    misses, requests = s["realtime_stats"]["deadline_misses"]["motor"], s["realtime_stats"]["requests"]["motor"]
    assert misses >= 100 and requests == 2000
    assert r.returncode == 1 and not s["passed"]
    fault = next(f for f in s["faults"] if f["kind"] == "deadline_misses")
    assert fault["role"] == "motor" and f"{misses} of {requests} requests answered late" in fault["detail"]
    assert "FAULT motor deadline_misses" in r.stdout
    # positive control: the same run with the limit raised past what it missed passes
    # (without the checks: commands that late may move the speed past them, which is not this test)
    r = frobot(*args, "--out", tmp_path / "allowed", "--set", "faults.miss_limit=0.9", "--set", "checks=[]")
    s = json.loads((tmp_path / "allowed" / "summary.json").read_text())
    assert s["realtime_stats"]["deadline_misses"]["motor"] >= 100
    assert r.returncode == 0 and s["passed"] and not s["faults"], r.stdout


def test_fault_injection_is_refused_in_process(tmp_path):
    r = frobot("run", FAULTS / "kill_stop.yaml", "--out", tmp_path / "x", "--transport", "inproc")
    assert r.returncode == 2 and "faults.inject: the zenoh transport" in r.stderr
    assert "frobot run kill_stop:" not in r.stderr and not (tmp_path / "x").exists()  # (refused before its header)


def test_a_file_size_limit_mid_run_leaves_whole_rows_and_says_why(tmp_path):
    """A write the system cuts short (here RLIMIT_FSIZE, as a full disk) left 7 of 13 fields of
    a row at the end: the block's part that went in is taken back. Its positive control: the same
    run without the limit writes every row. (About 800 rows fit under the limit.)"""
    scenario = ROOT / "scenarios" / "land" / "constant_swing.yaml"
    args = ["run", str(scenario), "--quiet", "--transport", "inproc", "--no-mcap", "--set", "duration=30"]
    limited, free = tmp_path / "limited", tmp_path / "free"
    cmd = " ".join(f"'{a}'" for a in FROBOT + args)
    r = subprocess.run(
        ["sh", "-c", f"ulimit -f 600 && exec {cmd} --out '{limited}'"], cwd=ROOT, capture_output=True, text=True
    )
    assert r.returncode == 1 and "File too large" in r.stderr, r.stderr
    text = (limited / "timeseries.csv").read_text()
    lines = text.splitlines()
    width = len(lines[0].split(","))
    assert text.endswith("\n"), text[-200:]  # (a row cut in its last field has all its commas)
    assert all(len(line.split(",")) == width for line in lines) and len(lines) > 500
    summary = json.loads((limited / "summary.json").read_text())
    assert summary["incomplete"] is True and "File too large" in summary["error"]
    assert subprocess.run(FROBOT + args + ["--out", str(free)], cwd=ROOT).returncode == 0
    assert len((free / "timeseries.csv").read_text().splitlines()) == 30 / 0.005 + 2 > len(lines)  # (t = 0 .. 30 s)


def test_bridge_killed_leaves_readable_results_marked_incomplete(tmp_path):
    out = tmp_path / "crash"
    scenario = ROOT / "scenarios" / "land" / "constant_swing.yaml"
    proc = subprocess.Popen(
        FROBOT
        + [
            "run",
            str(scenario),
            "--out",
            str(out),
            "--quiet",
            "--transport",
            "inproc",
            "--set",
            "duration=600",
            "--set",
            "checks=[]",
        ],
        cwd=ROOT,
    )
    csv = out / "timeseries.csv"
    while not (csv.exists() and len(csv.read_bytes().splitlines()) > 600):  # 3 s simulated
        assert proc.poll() is None
        time.sleep(0.05)
    time.sleep(0.3)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    lines = csv.read_text().splitlines()
    header = lines[0].split(",")
    rows = [list(map(float, line.split(","))) for line in lines[1:]]
    assert all(len(r) == len(header) for r in rows)  # whole rows only
    times = [r[0] for r in rows]
    assert times == sorted(times) and times[0] == 0.0
    # written at least once a simulated second: at most one second lost
    assert len(rows) % 200 == 0  # 200 rows (1 s at 5 ms) per flush
    summary = json.loads((out / "summary.json").read_text())
    assert summary["incomplete"] is True and summary["passed"] is False
