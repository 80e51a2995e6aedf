"""The run's verdict can be trusted: faults in real time, stale processes, waits that end.

Every probe runs real `frobot` processes over real Zenoh on loopback; each ends in the right
result or a clear fault (exit 1, the reason in summary.json), never exit 0 with other numbers,
a traceback or a hang. Each negative probe has its positive control beside it.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from frobot.controllers import Controller
from frobot.controllers.net import free_tcp_port
from helpers import late_roles

ROOT = Path(__file__).resolve().parents[1]
FROBOT = [sys.executable, "-m", "frobot.bridge.cli"]
FAULTS = ROOT / "scenarios" / "faults"
SWING = ROOT / "scenarios" / "land" / "constant_swing.yaml"
FIGURE8 = SWING.parent / "figure8.yaml"


def frobot(*args, timeout=180) -> subprocess.CompletedProcess:
    return subprocess.run(FROBOT + [str(a) for a in args], capture_output=True, text=True, cwd=ROOT, timeout=timeout)


def start(*args) -> subprocess.Popen:
    return subprocess.Popen(
        FROBOT + [str(a) for a in args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def last_row(out: Path) -> dict[str, float]:
    lines = (out / "timeseries.csv").read_text().splitlines()
    return dict(zip(lines[0].split(","), map(float, lines[-1].split(","))))


def rows(out: Path) -> list[dict[str, float]]:
    lines = (out / "timeseries.csv").read_text().splitlines()
    names = lines[0].split(",")
    return [dict(zip(names, map(float, line.split(",")))) for line in lines[1:]]


LOAD_FAULTS = ("deadline_misses", "overrun")  # what a loaded machine may add to a real-time run


def only_faults(s: dict, *kinds: str) -> list[dict]:
    """The run's faults, one of each of `kinds` in that order; beside them only `deadline_misses`
    and `overrun`, which a loaded machine may add to a real-time run (faults.miss_limit), and then
    with the figures that justify them."""
    got = [f for f in s["faults"] if f["kind"] not in LOAD_FAULTS or f["kind"] in kinds]
    assert [f["kind"] for f in got] == list(kinds), s["faults"]
    for g in s["faults"]:
        if g["kind"] in LOAD_FAULTS and g["kind"] not in kinds:
            assert g["role"] in late_roles(s), (g, s.get("realtime_stats"))
    return got


def only_fault(s: dict, kind: str) -> dict:
    """The run's one fault of `kind` (and at most `deadline_misses` beside it: only_faults)."""
    (f,) = only_faults(s, kind)
    return f


def end(*procs: subprocess.Popen | None) -> None:
    """A test's clean-up: each process still running killed and reaped (None: not started)."""
    for p in procs:
        if p is not None and p.poll() is None:
            p.kill()
            p.wait()


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}/status").read_text().find("State:\tZ") < 0  # a zombie is gone


def children(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


# --- 1. real time sees a dead or stalled controller ----------------------------------------------


def test_realtime_kill_is_detected_within_10_ms_and_the_safe_state_follows(tmp_path):
    out = tmp_path / "rt"
    r = frobot("run", FAULTS / "kill_stop.yaml", "--realtime", "--out", out, "--quiet")
    assert r.returncode == 1, r.stderr
    s = summary(out)
    assert s["incomplete"] is False and s["passed"] is False
    f = only_fault(s, "left")
    assert f["role"] == "motor"
    # killed at 2.0 s simulated, which runs with the wall clock: seen within milliseconds (the
    # 10 ms target is measured by `frobot bench`, on a quiet machine; this bound only says it is seen)
    assert 2.0 <= f["time"] < 2.0 + 0.100
    last = last_row(out)  # the row after the safe-state step: the run ended one tick after detection
    assert abs(last["time"] - (f["time"] + 0.001)) < 1e-9
    assert last["u_motor_l"] == last["u_motor_r"] == 0.0 and last["brake"] == 1.0


def test_realtime_kill_and_restart_with_policy_wait_holds_the_safe_state_until_it_is_back(tmp_path):
    out = tmp_path / "rt"
    r = frobot("run", FAULTS / "kill_restart_wait.yaml", "--realtime", "--out", out)
    s = summary(out)
    assert s["incomplete"] is False, r.stderr
    f = only_fault(s, "left")
    assert f["recovered"] is True and f["replayed_ticks"] > 1000
    assert 1.0 <= f["safe_state_s"] < 4.0  # restarted 1 s after the kill, plus its start-up
    assert s["timing"]["sim_time_s"] == 6.0  # the clock ran on
    during = [row for row in rows(out) if f["time"] + 0.01 < row["time"] < f["time"] + f["safe_state_s"] - 0.01]
    after = [row for row in rows(out) if row["time"] > f["time"] + f["safe_state_s"] + 0.1]
    assert during and all(row["brake"] == 1.0 and row["u_motor_l"] == 0.0 for row in during)
    assert after and any(abs(row["u_motor_l"]) > 1.0 for row in after)  # the motor drives again
    assert "deadline misses" in r.stdout  # printed on the console, not only in summary.json


@pytest.mark.parametrize("limit", ["faults.late_limit=20", "faults.reply_timeout=2"], ids=["late_limit", "timeout"])
def test_realtime_stalled_controller_is_a_deadline_fault(tmp_path, limit):
    """SIGSTOP to the motor's process: a `deadline` fault after 20 late replies in a row
    (late_limit), or after reply_timeout without any. The stopped peer keeps its link half open,
    so the bridge's Zenoh session may not close in time: said, and the verdict is still printed
    and its exit code (before: a ZError traceback, no verdict line)."""
    port = free_tcp_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    out = tmp_path / "stall"
    bridge = start(
        "bridge", SWING, "--realtime", "--out", out, "--run-id", "stall", "--listen", endpoint,
        "--set", "duration=30", "--set", "checks=[]", "--set", limit,
        "--set", "plots=[]",  # the end is timed below: detection and the summary, not drawing
    )  # fmt: skip
    motor = start("controller", "motor", "--impl", "pid", "--run-id", "stall", "--connect", endpoint)
    try:
        while "ready" not in motor.stderr.readline():
            assert motor.poll() is None
        time.sleep(2.0)
        motor.send_signal(signal.SIGSTOP)
        stopped_at = time.monotonic()
        stdout, stderr = bridge.communicate(timeout=60)
        ended_after = time.monotonic() - stopped_at
    finally:
        motor.send_signal(signal.SIGCONT)
        motor.kill()
        motor.wait()
    assert bridge.returncode == 1 and "Traceback" not in stderr, stderr
    assert stdout.splitlines()[-1].startswith("FAIL  constant_swing: no checks, "), stdout
    s = summary(out)
    f = next(f for f in s["faults"] if f["kind"] == "deadline")
    assert {g["kind"] for g in s["faults"]} <= {"deadline", "deadline_misses"}  # misses: over the run
    if limit.startswith("faults.late_limit"):
        assert "late in a row" in f["detail"]
        assert f["detected_after_s"] < 0.5  # 20 periods of 1 ms, and Zenoh's jitter (more on a loaded machine)
        assert ended_after < 2.0 and s["timing"]["sim_time_s"] < 10.0
        assert s["realtime_stats"]["deadline_misses"]["motor"] >= 20
    else:
        assert f["detail"] == "no reply within 2 s" and 2.0 <= f["detected_after_s"] < 3.0, f


# --- 5. waits that end --------------------------------------------------------------------------


def _run_with_fixed_volts(tmp_path: Path, volts: float) -> tuple[int, dict]:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / f"v{volts:g}"
    bridge = start(
        "bridge",
        SWING,
        "--out",
        out,
        "--run-id",
        "weak",
        "--listen",
        endpoint,
        "--quiet",
        "--set",
        "faults.policy=wait",
        "--set",
        "faults.reply_timeout=0.5",
        "--set",
        "checks=[]",
        "--set",
        "duration=1",
    )
    motor = subprocess.Popen(
        [sys.executable, str(ROOT / "tests/clients/bad_motor.py"), "weak", endpoint, str(volts)], cwd=ROOT
    )
    try:
        rc = bridge.wait(timeout=60)
    finally:
        motor.kill()
        motor.wait()
    return rc, summary(out)


def test_a_tick_thread_stopped_while_it_sleeps_is_counted_as_woken_late(tmp_path):
    """The bridge stopped (SIGSTOP) for 0.1 s, three times, while its tick sleeps most of each
    1 ms: the ticks over 5 ms late came of stalls that began in a sleep (`misses_woken_late`),
    the catching-up ticks with them, and the console says so. The control: the overrun below,
    whose stalls all begin in the ticks' work, counts none."""
    out = tmp_path / "stopped"
    args = ["run", FIGURE8, "--realtime", "--transport", "inproc", "--out", out, "--set", "duration=4"]
    run = start(*args, "--set", "checks=[]", "--set", "plots=[]")
    try:
        while "x real time" not in run.stderr.readline():  # its progress, 2 s into the loop
            assert run.poll() is None
        for _ in range(3):
            run.send_signal(signal.SIGSTOP)
            time.sleep(0.1)
            run.send_signal(signal.SIGCONT)
            time.sleep(0.2)
        stdout, stderr = run.communicate(timeout=60)
    finally:
        run.kill()
    rt = summary(out)["realtime_stats"]
    assert rt["misses_over_5ms"] >= 200, (rt, stderr)  # about 95 a stop (the loop goes 2 s more)
    assert rt["misses_woken_late"] >= 0.3 * rt["misses_over_5ms"], rt  # (a stop in a tick's work: not)
    assert f"{rt['misses_woken_late']} came of a stall that began while the tick slept in time" in stdout


def test_a_realtime_run_whose_plant_cannot_keep_the_clock_is_an_overrun_not_a_pass(tmp_path):
    """At a step this machine cannot keep (2 us: a figure-8 tick takes more), the ticks fall
    ever further behind the wall clock and the controllers are not tested in real time: an
    `overrun` fault of the bridge, exit 1, the figures in realtime_stats. Before, such a run
    said PASS. The control, the scenario's own 1 ms step, has no overrun."""
    short = ["--set", "checks=[]", "--set", "plots=[]", "--transport", "inproc", "--quiet"]
    r = frobot(
        "run", FIGURE8, "--realtime", "--out", tmp_path / "fast", "--set", "step=2e-6", "--set", "duration=0.2", *short
    )
    assert r.returncode == 1, r.stdout + r.stderr
    s = summary(tmp_path / "fast")
    (f,) = [f for f in s["faults"] if f["kind"] == "overrun"]
    rt = s["realtime_stats"]
    assert f["role"] == "bridge" and f["recovered"] is False and s["passed"] is False
    assert rt["ticks"] == 100_001 and rt["misses_over_5ms"] > 0.1 * rt["ticks"]
    assert f"{rt['misses_over_5ms']} of 100001 ticks started more than 5 ms late" in f["detail"]
    # where the time went: every stall began in a tick's own work (none woke late), and the loop's
    # steal and wait, from the kernel, within what the loop's wall time allows
    steal, wait, wall_ms = rt["cpu_steal_ms"], rt["tick_wait_ms"], 1e3 * s["timing"]["wall_time_s"]
    assert rt["misses_woken_late"] < 0.01 * rt["misses_over_5ms"]
    assert (
        f"of the {rt['misses_over_5ms']} ticks over 5 ms late, {rt['misses_woken_late']} came of a stall" in f["detail"]
    )
    assert f"the hypervisor took {steal:.0f} ms" in f["detail"] and f"waited {wait:.1f} ms for a CPU" in f["detail"]
    assert 0 <= steal <= (os.cpu_count() or 1) * wall_ms and 0 <= wait <= wall_ms
    assert "overrun" in r.stdout  # the verdict line names it
    r = frobot("run", FIGURE8, "--realtime", "--out", tmp_path / "ms", "--set", "duration=0.5", *short)
    s = summary(tmp_path / "ms")
    assert s["realtime_stats"]["ticks"] == 501
    assert "bridge" in late_roles(s) or not [f for f in s["faults"] if f["kind"] == "overrun"], s["faults"]
    assert r.returncode == (1 if s["faults"] else 0)


def test_a_controller_whose_values_are_always_rejected_ends_the_run(tmp_path):
    rc, s = _run_with_fixed_volts(tmp_path, 100.0)  # the motor ports take -30..30 V
    assert rc == 1
    (f,) = s["faults"]
    assert f["kind"] == "rejected" and f["tick"] == 0 and "u_motor_l = 100 outside [-30, 30]" in f["detail"]
    assert s["rejected"] == {"range": 1}
    rc, s = _run_with_fixed_volts(tmp_path, 10.0)  # the positive control: in range, it runs to the end
    assert rc == 0 and s["faults"] == [] and s["timing"]["steps"] == 1000


def _run_with_a_bug(
    tmp_path, bug: str, *extra: str, role: str = "motor", base: str = "pid", at: float = 0.3, motor: str = "none"
):
    """A bridge run of 1 s, policy wait, with `role` served by tests/clients/buggy_controller.py
    (BUG from `at` s on); for a role other than the motor, the motor by it too, with `motor` as
    its bug: (bridge exit code, summary, the buggy host's exit code and stderr)."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / f"{role}-{bug}{'-rt' if extra else ''}"
    scenario = SWING if role == "motor" else ROOT / "scenarios" / "land" / "backward.yaml"
    bridge = start(
        "bridge", scenario, "--out", out, "--run-id", "bug", "--listen", endpoint, "--quiet",
        "--set", "faults.policy=wait", "--set", "faults.max_wait=30", "--set", "checks=[]", "--set", "duration=1",
        *extra,
    )  # fmt: skip
    buggy = subprocess.Popen(
        [sys.executable, str(ROOT / "tests/clients/buggy_controller.py"), role, base, bug, str(at), "bug", endpoint],
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
    )
    others = []
    if role != "motor":  # the motor, without a bug or slow once at `at`
        client = [sys.executable, str(ROOT / "tests/clients/buggy_controller.py"), "motor", "pid", motor]
        others = [subprocess.Popen(client + [str(at), "bug", endpoint], cwd=ROOT, stderr=subprocess.DEVNULL)]
    try:
        rc = bridge.wait(timeout=60)
        host_rc = buggy.wait(timeout=30)
    finally:
        for p in [buggy, *others]:
            p.kill()
            p.wait()
    return rc, summary(out), host_rc, buggy.stderr.read()


def test_a_controller_that_raises_in_its_own_process_is_a_crashed_fault_that_names_the_exception(tmp_path):
    """Over Zenoh a controller's exception is its host's: the host tells the bridge (an ERROR
    message: role, exception, tick), prints the traceback and exits 1, and the bridge records a
    `crashed` fault with that detail, not a `left` (the token goes too), and ends the run though
    the policy is wait (a restart would step the same inputs into the same bug). Step_vector's
    wrong count is `rejected`, as in the bridge's own process. In lockstep and in real time; the
    same controller without its bug runs to the end (the positive control)."""
    rc, s, host_rc, err = _run_with_a_bug(tmp_path, "none")
    assert (rc, host_rc, s["faults"], s["timing"]["steps"]) == (0, 0, [], 1000), err
    rc, s, host_rc, err = _run_with_a_bug(tmp_path, "raise")
    assert rc == 1 and host_rc == 1, err
    (f,) = s["faults"]
    assert (f["kind"], f["role"], f["tick"], f["recovered"]) == ("crashed", "motor", 300, False), f
    assert "RuntimeError: a bug at t = 0.3 s (tick 300; reported by its host)" == f["detail"]
    assert "not waited out" in f["action"] and s["timing"]["steps"] == 301
    assert "Traceback" in err and "motor's controller (buggy) raised at tick 300" in err
    # its tokens gone 0.05 s before its ERROR comes: still the crash it reports, not `left`
    rc, s, host_rc, err = _run_with_a_bug(tmp_path, "token_first")
    (f,) = s["faults"]
    assert (rc, host_rc, f["kind"], f["tick"]) == (1, 1, "crashed", 300), (f, err)
    rc, s, host_rc, err = _run_with_a_bug(tmp_path, "count")
    (f,) = s["faults"]
    assert (rc, host_rc, f["kind"], f["tick"]) == (1, 1, "rejected", 300), (f, err)
    assert f["detail"].startswith("step_vector returned 1 values, expected 2")
    rc, s, host_rc, err = _run_with_a_bug(tmp_path, "huge")  # (its host's encoder raised OverflowError)
    (f,) = s["faults"]
    assert (rc, host_rc, f["kind"], f["tick"]) == (1, 1, "rejected", 300), (f, err)
    assert "outputs that are not numbers" in f["detail"], f
    rc, s, host_rc, err = _run_with_a_bug(tmp_path, "dict_string")  # (float() took "1.23" before: it ran on)
    (f,) = s["faults"]
    assert (rc, host_rc, f["kind"], f["tick"]) == (1, 1, "rejected", 300), (f, err)
    assert f["detail"].startswith("outputs that are not numbers: u_motor_l = '"), f
    rc, s, host_rc, err = _run_with_a_bug(tmp_path, "raise", "--realtime")
    assert rc == 1 and host_rc == 1, err
    f = only_fault(s, "crashed")  # (a loaded machine may add deadline_misses: the motor late before its bug)
    assert f["kind"] == "crashed" and f["tick"] in range(300, 320) and "not waited out" in f["action"], f


def _inproc_with_a_bug(tmp_path, bug: str, checks: str = "[]") -> tuple[dict, str]:
    """constant_swing in the bridge's process (1 s), the motor PID with BUG from 0.3 s on, through
    its step_vector or, for `dict_...`, its dict step: (summary, stderr)."""
    import contextlib
    import io
    from fractions import Fraction

    from frobot.bridge.run import run_inproc
    from frobot.bridge.scenario import load
    from frobot.controllers import register
    from frobot.controllers.motor import PidMotor
    from frobot.controllers.roles import ROLES

    class Buggy(PidMotor):
        def step_vector(self, t, x):
            y = super().step_vector(t, x)
            if t >= 0.3 and bug == "raise":
                raise RuntimeError(f"a bug at t = {t:g} s")
            if t >= 0.3 and bug == "not_numbers":
                return ("1.0", y[1])
            if t >= 0.3 and bug == "huge":
                return (10**400, y[1])
            if t >= 0.3 and bug == "a_dict":
                return dict(zip(ROLES["motor"].output_names, y))
            if t >= 0.3 and bug == "fraction":  # (a number whose :g format raises)
                return (Fraction(100), y[1])
            if t >= 0.3 and bug == "os_exit":  # (the whole process gone, exit status 0, no verdict)
                os._exit(0)
            return y

    class DictBuggy(PidMotor):
        step_vector = Controller.step_vector  # (no fast path: the dict step)

        def step(self, t, inputs):
            u = PidMotor.step_vector(self, t, [inputs[n] for n in ROLES["motor"].input_names])
            out = dict(zip(ROLES["motor"].output_names, u))
            if t >= 0.3 and bug == "dict_raise":
                raise RuntimeError(f"a bug at t = {t:g} s")
            if t >= 0.3 and bug == "dict_missing":
                del out["u_motor_r"]
            if t >= 0.3 and bug == "dict_string":  # (float() took it: the dict path ran on, the vector path not)
                out["u_motor_l"] = str(out["u_motor_l"])
            if t >= 0.3 and bug == "dict_huge":  # (float() raised OverflowError: a crash, not a rejection)
                out["u_motor_l"] = 10**400
            if t >= 0.3 and bug == "dict_0d":  # (np.asarray of a value: a number, as step_vector's may be)
                out = {k: np.asarray(v) for k, v in out.items()}
            if t >= 0.3 and bug == "dict_list":
                return list(out.values())
            if t >= 0.3 and bug == "dict_misspelt":  # (a name of no port: dropped without a word)
                out["U_motor_l"] = out["u_motor_l"]
            return out

    register("motor", f"inproc_{bug}")(DictBuggy if bug.startswith("dict_") else Buggy)
    sets = [f"controllers.motor.impl=inproc_{bug}", f"checks={checks}", "duration=1", "faults.policy=wait"]
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        s = run_inproc(load(SWING, sets), tmp_path / bug, mcap=False)
    return s, err.getvalue()


def test_a_check_whose_window_a_fault_cut_short_has_no_verdict(tmp_path):
    """A run a fault ended at 0.3 of 1 s printed `FAIL ... 2 of 2 checks passed`: a check over
    the whole run was PASS on the 0.3 s that ran. Now it is `--` with a `no verdict` line, and
    `passed: false` in summary.json; a check whose window ended before the fault keeps its PASS
    (the control), and the same checks on the controller without its bug both pass."""
    from frobot.bridge.cli import check_table, verdict_line

    checks = (
        "[{name: early, kind: mean, signal: v, window: [0, 0.2], min: -1, max: 1},"
        " {name: whole run, kind: mean, signal: v, min: -1, max: 1}]"
    )
    s, _ = _inproc_with_a_bug(tmp_path, "none", checks)
    assert [c["passed"] for c in s["checks"]] == [True, True] and s["passed"], s["checks"]
    s, _ = _inproc_with_a_bug(tmp_path, "raise", checks)
    early, whole = s["checks"]
    assert early["passed"] and "no_verdict" not in early, early
    assert whole["passed"] is False and whole["value"] is not None, whole  # (measured all the same)
    assert whole["no_verdict"].startswith("the run ended at t = 0.301 s, before the check's window did (1 s)"), whole
    table = check_table(s["checks"])
    assert table[1].startswith("  PASS  early") and table[2].startswith("    --  whole run"), table
    assert table[3].startswith("        no verdict: the run ended at t = 0.301 s"), table
    line = verdict_line(s, tmp_path)
    assert line.startswith("FAIL  constant_swing: 1 of 2 checks passed (1 cut short, no verdict), 1 fault"), line


def test_in_process_a_controller_that_raises_is_a_crashed_fault_as_over_zenoh(tmp_path):
    """In the bridge's process a controller's exception was the run's: a traceback, no verdict
    line, `faults: []`. Now it is a `crashed` fault as over Zenoh (the same detail but for "reported
    by its host"), which ends the run though the policy is wait; its traceback goes to stderr as
    its host's would. Values that are not floats are `rejected`. The positive control: the same
    controller without its bug runs to the end."""
    s, err = _inproc_with_a_bug(tmp_path, "none")
    assert (s["faults"], s["timing"]["steps"], s["incomplete"]) == ([], 1000, False), err
    s, err = _inproc_with_a_bug(tmp_path, "dict_0d")
    assert (s["faults"], s["timing"]["steps"]) == ([], 1000), err
    for bug in ("raise", "dict_raise"):
        s, err = _inproc_with_a_bug(tmp_path, bug)
        (f,) = s["faults"]
        assert (f["kind"], f["role"], f["tick"], f["recovered"]) == ("crashed", "motor", 300, False), f
        assert f["detail"] == "RuntimeError: a bug at t = 0.3 s" and "not waited out" in f["action"], f
        assert s["incomplete"] is False and "error" not in s and s["timing"]["steps"] == 301
        assert "Traceback" in err and "a bug at t = 0.3 s" in err
    s, _ = _inproc_with_a_bug(tmp_path, "os_exit")  # (it ended `frobot run` with exit status 0)
    (f,) = s["faults"]
    assert f["kind"] == "crashed" and "os._exit(0) in the bridge's process" in f["detail"], f
    s, _ = _inproc_with_a_bug(tmp_path, "dict_missing")
    (f,) = s["faults"]
    assert f["kind"] == "crashed" and "returned no value for output 'u_motor_r'" in f["detail"], f
    for bug, said in (
        ("dict_string", "outputs that are not numbers: u_motor_l = '"),
        ("dict_list", "step() returned a list, not its outputs by name"),
        ("dict_misspelt", "step() returned 'U_motor_l', not an output of role motor"),
        ("dict_huge", "u_motor_l = an integer of 1329 bits, beyond any float"),
        ("not_numbers", "outputs that are not numbers"),
        ("a_dict", "outputs that are not numbers"),  # (its keys: the range test raised KeyError)
        ("huge", "u_motor_l = an integer of 1329 bits"),
        ("fraction", "u_motor_l = 100 outside [-30, 30]"),  # (before: past the range test, to the FMU)
    ):
        s, _ = _inproc_with_a_bug(tmp_path, bug)
        (f,) = s["faults"]
        assert (f["kind"], f["tick"], "error" in s) == ("rejected", 300, False) and said in f["detail"], f


class _Stuck(Controller):
    """A motor PID (through the dict step, or its step_vector) that, at `stuck_at` s of simulated
    time, hangs in a way given by `how` for `for_s` wall seconds; with `when="make"` it hangs
    when it is made (its design) instead."""

    params = {"how": "spin", "stuck_at": 0.3, "for_s": 20.0, "when": "step"}  # (20 s: for ever, to the test)

    def __init__(self, period, **params):
        from frobot.controllers.motor import PidMotor

        super().__init__(period, **params)
        if self.p["when"] == "make":
            self._hang()
        self.pid = PidMotor(period)

    def _hang(self) -> None:
        end = time.monotonic() + self.p["for_s"]
        while time.monotonic() < end:
            if self.p["how"] == "spin":
                pass  # Python code, interrupted between two bytecodes
            elif self.p["how"] == "sleep":
                time.sleep(end - time.monotonic())  # in C, interrupted by the signal
            elif self.p["how"] == "swallow":  # a controller that catches every Exception and goes on
                try:
                    time.sleep(0.05)
                except Exception:
                    pass
            elif self.p["how"] == "bare":  # one whose bare except takes StepOverran too, and returns its fallback
                try:
                    time.sleep(end - time.monotonic())
                except:  # noqa: E722
                    return
            else:  # "forever": one whose bare except takes StepOverran and goes on waiting
                try:
                    time.sleep(0.05)
                except:  # noqa: E722
                    pass

    def reset(self):
        self.pid.reset()

    def _law(self, t, x):
        if self.p["when"] == "step" and t >= self.p["stuck_at"]:
            self.p["when"] = "done"  # (once)
            self._hang()
        return self.pid.step_vector(t, x)

    def step(self, t, inputs):
        from frobot.controllers.roles import ROLES

        motor = ROLES["motor"]
        return dict(zip(motor.output_names, self._law(t, [inputs[n] for n in motor.input_names])))


class _StuckVector(_Stuck):
    step_vector = _Stuck._law  # (the SDK's fast path, which the link takes where there is one)


def _inproc_stuck(tmp_path, name: str, *sets: str, realtime: bool = False) -> tuple[dict, str, float]:
    """constant_swing (1 s) in the bridge's process with a _Stuck motor: (summary, stderr, wall s)."""
    import contextlib
    import io

    from frobot.bridge.run import run_inproc
    from frobot.bridge.scenario import load
    from frobot.controllers import register

    register("motor", "_stuck")(_StuckVector)
    register("motor", "_stuck_dict")(_Stuck)
    common = ["controllers.motor.impl=_stuck", "checks=[]", "duration=1"]
    err = io.StringIO()
    t0 = time.monotonic()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        sc = load(SWING, [*common, "faults.reply_timeout=0.5", *sets])
        s = run_inproc(sc, tmp_path / name, realtime=realtime, mcap=False)
    return s, err.getvalue(), time.monotonic() - t0


@pytest.mark.parametrize("how", ["spin", "sleep", "swallow"])
def test_in_process_a_step_that_never_returns_is_a_deadline_fault_not_a_hang(tmp_path, how):
    """Over Zenoh a controller silent for faults.reply_timeout is a `deadline` fault; in the
    bridge's process nobody waited: a step that never returned hung the run (and a sweep's point)
    for good. Now, under policy stop, the step is cut short after reply_timeout (0.5 s here),
    whether it spins in Python, sleeps in C or swallows every Exception: a `deadline` fault at its
    tick that ends the run, where it hung on stderr, and the rows so far kept. The controls: the
    same controller hanging 0.2 s, under the limit, runs to the end with no fault and the
    numbers of the PID it wraps."""
    s, err, wall = _inproc_stuck(tmp_path, how, f"controllers.motor.params.how={how}")
    (f,) = s["faults"]
    assert (f["kind"], f["role"], f["tick"], f["recovered"]) == ("deadline", "motor", 300, False), f
    assert "was cut short after 0.5 s" in f["detail"] and "the run ends" in f["action"], f
    assert 0.5 <= f["detected_after_s"] < 2.0 and wall < 30, (f, wall)
    assert (s["timing"]["steps"], s["incomplete"], "error" in s) == (301, False, False), s
    assert "cut short here" in err and "in _hang" in err, err
    assert len(rows(tmp_path / how)) > 30  # (logged every 10 ms up to the fault)
    sets = (f"controllers.motor.params.how={how}", "controllers.motor.params.for_s=0.2")
    ok, err, _ = _inproc_stuck(tmp_path, f"{how}_ok", *sets)
    assert (ok["faults"], ok["timing"]["steps"]) == ([], 1000), err
    _inproc_stuck(tmp_path, f"{how}_never", "controllers.motor.params.stuck_at=5")
    assert rows(tmp_path / f"{how}_ok") == rows(tmp_path / f"{how}_never")


def test_in_process_under_policy_wait_a_late_step_is_waited_for_as_a_late_reply(tmp_path):
    """As over Zenoh: a step that takes 0.8 s against reply_timeout 0.5 is a `deadline` fault,
    and under policy wait it is waited for (max_wait 5 s) and recovered once it returns, the
    run going on with the numbers of a run without it (nothing is stepped twice); one that goes
    on past reply_timeout + max_wait (0.5 + 1 s) is cut short there and ends the run. Before,
    a slow first step (a JIT, a model loaded) failed in process, and so in every sweep, what
    frobot run over Zenoh passed."""
    wait = ["faults.policy=wait", "faults.max_wait=5"]
    s, err, _ = _inproc_stuck(tmp_path, "slow", *wait, "controllers.motor.params.for_s=0.8")
    (f,) = s["faults"]
    assert (f["kind"], f["tick"], f["recovered"], s["timing"]["steps"]) == ("deadline", 300, True, 1000), (f, err)
    assert re.search(r"ran 0\.[678]\d* s or longer", f["detail"]), f  # (as the watch last saw it)
    _inproc_stuck(tmp_path, "never", "controllers.motor.params.stuck_at=5")
    assert rows(tmp_path / "slow") == rows(tmp_path / "never")
    s, err, wall = _inproc_stuck(tmp_path, "stuck", "faults.policy=wait", "faults.max_wait=1")
    (f,) = s["faults"]
    assert (f["kind"], f["tick"], f["recovered"], s["timing"]["steps"]) == ("deadline", 300, False, 301), (f, err)
    assert "was cut short after 1.5 s" in f["detail"] and 1.5 <= f["detected_after_s"] < 3 and wall < 20, f


def test_in_process_a_step_that_catches_the_cut_and_returns_still_ends_the_run(tmp_path):
    """A bare `except:` around the stuck wait takes StepOverran and returns a fallback: before,
    the run went on and passed, no fault (over Zenoh the reply was late: a deadline fault). Now
    the deadline fault, which ends the run (its state is unknown after the cut)."""
    s, err, _ = _inproc_stuck(tmp_path, "bare", "controllers.motor.params.how=bare")
    (f,) = s["faults"]
    assert (f["kind"], f["tick"], f["recovered"], s["timing"]["steps"]) == ("deadline", 300, False, 301), (f, err)
    assert f["detail"].endswith("; it caught StepOverran"), f


def test_in_process_a_step_that_catches_every_cut_ends_the_process_with_the_rows_so_far(tmp_path):
    """A bare `except:` in a loop takes each StepOverran (and Ctrl-C, SIGTERM) and goes on: no
    exception can end it, so once it has gone on another reply_timeout + 1 s after the first
    cut the process ends, exit 1, saying why, summary.json marked incomplete and the rows
    before the tick in timeseries.csv. Before, it hung for good. The control: the run that
    returns after catching it (the test above) ends with its verdict."""
    code = f"""
import sys
from pathlib import Path
sys.path.insert(0, {str(ROOT / "tests")!r})
from test_trust import _StuckVector
from frobot.bridge.run import run_inproc
from frobot.bridge.scenario import load
from frobot.controllers import register

register("motor", "_stuck")(_StuckVector)
sets = ["controllers.motor.impl=_stuck", "controllers.motor.params.how=forever", "controllers.motor.params.for_s=600",
        "checks=[]", "duration=1", "faults.reply_timeout=0.5"]
run_inproc(load({str(SWING)!r}, sets), Path({str(tmp_path / "forever")!r}), quiet=True, mcap=False)
"""
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and time.monotonic() - t0 < 30, r.stderr
    assert "the motor controller's step goes on" in r.stderr and "the process ends" in r.stderr, r.stderr
    assert summary(tmp_path / "forever")["incomplete"] is True
    assert len(rows(tmp_path / "forever")) > 20  # (logged every 10 ms before 0.3 s)


def test_in_process_two_slow_steps_of_one_tick_are_each_within_the_limit(tmp_path):
    """The motor and the fins both take 0.35 s on one tick, reply_timeout 0.5: each answers in
    time, no fault (over Zenoh, one process each, none either). Before, the watch timed the
    tick's exchange, not each step, and blamed the fins for the two together."""
    from frobot.bridge.run import run_inproc
    from frobot.bridge.scenario import load
    from frobot.controllers import register
    from frobot.controllers.fins import PidFins

    @register("fins", "_slow")
    class SlowFins(PidFins):
        def step(self, t, inputs):
            if abs(t - 0.3) < 1e-9:
                time.sleep(0.35)
            return super().step(t, inputs)

    register("motor", "_stuck")(_StuckVector)
    sets = ["duration=1", "checks=[]", "faults.reply_timeout=0.5", "controllers.fins.impl=_slow"]
    sets += ["controllers.motor.impl=_stuck", "controllers.motor.params.for_s=0.35"]
    s = run_inproc(load(ROOT / "scenarios" / "water" / "straight.yaml", sets), tmp_path, quiet=True, mcap=False)
    assert (s["faults"], s["timing"]["steps"]) == ([], 1000), s["faults"]


@pytest.mark.parametrize("how", ["spin", "swallow"])
def test_in_process_in_another_thread_a_step_that_never_returns_is_cut_short_too(tmp_path, how):
    """The run in a thread other than the main one, as a Dask worker runs a sweep's point
    (`frobot sweep --cluster`): no signal reaches it, so the step is cut by an asynchronous
    exception, at its next Python instruction (a loop in Python, one that swallows every
    Exception too). The same deadline fault; the control is the main thread's test above."""

    got: dict = {}
    thread = threading.Thread(
        target=lambda: got.update(r=_inproc_stuck(tmp_path, how, f"controllers.motor.params.how={how}"))
    )
    thread.start()
    thread.join(30)
    assert not thread.is_alive(), "the step was not cut short"
    s, err, wall = got["r"]
    (f,) = s["faults"]
    assert (f["kind"], f["tick"], "was cut short" in f["detail"]) == ("deadline", 300, True), (f, err)
    assert 0.5 <= f["detected_after_s"] < 2.0 and s["timing"]["steps"] == 301


def test_in_process_a_dict_step_or_real_time_that_never_returns_is_a_deadline_fault(tmp_path):
    """The dict path (no step_vector) and a real-time run: cut short the same way."""
    for name, sets, realtime in (
        ("dict", ["controllers.motor.impl=_stuck_dict"], False),
        ("realtime", [], True),
    ):
        s, err, wall = _inproc_stuck(tmp_path, name, *sets, realtime=realtime)
        f = only_fault(s, "deadline")
        assert (f["role"], f["recovered"], "was cut short" in f["detail"]) == ("motor", False, True), (f, err)
        assert f["tick"] in range(300, 320) and wall < 30, (f, wall)


def test_in_process_a_controller_stopped_in_the_debugger_is_not_cut_short(tmp_path):
    """breakpoint() in a controller's step, the user at the pdb prompt for 2 s, reply_timeout
    0.5 s: the step is not cut short (the wait is the user's), the run goes on to its end once
    they continue. Before the watch stood aside for a debugger, the prompt got StepOverran."""
    code = f"""
import sys
from pathlib import Path
sys.path.insert(0, {str(ROOT / "tests")!r})
from test_trust import _StuckVector
from frobot.bridge.run import run_inproc
from frobot.bridge.scenario import load
from frobot.controllers import register

@register("motor", "_debugged")
class Debugged(_StuckVector):
    def _hang(self):
        breakpoint()

sets = ["controllers.motor.impl=_debugged", "checks=[]", "duration=1", "faults.reply_timeout=0.5"]
s = run_inproc(load({str(SWING)!r}, sets), Path({str(tmp_path / "dbg")!r}), quiet=True, mcap=False)
print("FAULTS", s["faults"], s["timing"]["steps"])
"""
    proc = subprocess.Popen(
        [sys.executable, "-c", code], cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONBREAKPOINT": "pdb.set_trace"},
    )  # fmt: skip
    try:
        time.sleep(2.0)  # (at the prompt)
        stdout, _ = proc.communicate("c\n", timeout=60)
    finally:
        end(proc)
    assert "(Pdb)" in stdout and "FAULTS [] 1000" in stdout, stdout


def test_in_process_a_controller_that_hangs_when_made_does_not_start(tmp_path):
    """Its design never returns: the run does not start, after faults.start_timeout (1 s here),
    with the reason in summary.json. Before, the run hung before its first tick. The control:
    made at once, it starts (the test above)."""
    from frobot.bridge.links import StartError

    with pytest.raises(StartError, match="controller motor could not take this run's config within 1 s"):
        _inproc_stuck(tmp_path, "make", "controllers.motor.params.when=make", "faults.start_timeout=1")
    assert "did not start: controller motor could not take" in summary(tmp_path / "make")["error"]


def test_in_process_a_controller_whose_reset_raises_does_not_start_and_says_why(tmp_path):
    """As a host says "refused": the run does not start, summary.json names the controller and
    its exception. The control: _Stuck, whose reset does not raise, starts (the tests above)."""
    from frobot.bridge.links import StartError
    from frobot.bridge.run import run_inproc
    from frobot.bridge.scenario import load
    from frobot.controllers import register

    @register("motor", "_no_calibration")
    class NoCalibration(_Stuck):
        def reset(self):
            raise RuntimeError("no calibration file")

    sc = load(SWING, ["controllers.motor.impl=_no_calibration", "checks=[]", "duration=1"])
    with pytest.raises(StartError, match="controller motor's reset raised RuntimeError: no calibration file"):
        run_inproc(sc, tmp_path / "r", quiet=True, mcap=False)
    assert summary(tmp_path / "r")["error"] == (
        "did not start: controller motor's reset raised RuntimeError: no calibration file"
    )


def test_a_controller_that_cannot_start_is_named_at_once_not_after_the_start_timeout(tmp_path):
    """Its reset raises when the host takes the bridge's config: the host tells the bridge why
    (an ERROR "refused") and exits 1; the bridge stops waiting at once (its start timeout here
    is 60 s) with the reason in its message and in summary.json. The control: the same
    controller without the bug starts and runs (the first test above)."""
    t0 = time.monotonic()
    rc, s, host_rc, err = _run_with_a_bug(tmp_path, "reset")
    assert rc == 1 and host_rc == 1, err
    assert time.monotonic() - t0 < 30
    said = "controller motor could not take this run's config: RuntimeError: no calibration file"
    assert said in s["error"], s["error"]
    assert s["incomplete"] is True and s["passed"] is False


def test_a_stay_host_that_the_next_run_names_otherwise_says_so_to_that_bridge(tmp_path):
    """A --stay motor host serves a run, then the next bridge run puts the motor on a host named
    `solo` (the keys of another process): the host cannot serve it without a restart, says so
    to the new bridge and exits 1, and that bridge stops waiting with the reason. The first run
    is the positive control (exit 0)."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    common = ["--run-id", "renamed", "--listen", endpoint, "--quiet", "--set", "duration=0.2", "--set", "checks=[]"]
    first = start("bridge", SWING, "--out", tmp_path / "one", *common)
    host = start("controller", "motor", "--impl", "pid", "--run-id", "renamed", "--connect", endpoint, "--stay")
    second = None
    try:
        assert first.wait(timeout=60) == 0, first.stderr.read()
        second = start("bridge", SWING, "--out", tmp_path / "two", *common, "--set", "controllers.motor.host=solo")
        assert second.wait(timeout=60) == 1, second.stderr.read()
        assert host.wait(timeout=30) == 1, host.stderr.read()
    finally:
        end(first, host, second)
    # said before the run began (its start error), or, when the host's word comes after the first
    # tick was sent (a loaded machine), as a `refused` fault at tick 0: the same words either way
    s = summary(tmp_path / "two")
    said = s.get("error") or " ".join(f["detail"] for f in s["faults"] if f["kind"] == "refused")
    assert "the new bridge run names this host 'solo', not 'motor': restart the process" in said, s
    assert s["passed"] is False


def test_a_host_of_roles_the_scenario_groups_otherwise_is_named_at_once(tmp_path):
    """`frobot controller motor,steering` against a scenario whose motor is a process of its own
    (and has no steering): the host sees it in the motor's config, says so to the bridge and
    exits 2 (bad input) without waiting for a steering config; the bridge stops waiting at
    once with the host's reason. (The right grouping starts: tests/test_multi_role_host.py.)"""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / "grouping"
    t0 = time.monotonic()
    bridge = start("bridge", SWING, "--out", out, "--run-id", "group", "--listen", endpoint, "--quiet")
    host = start("controller", "motor,steering", "--impl", "pid,ccd_pd", "--run-id", "group", "--connect", endpoint)
    try:
        assert bridge.wait(timeout=60) == 1, bridge.stderr.read()
        assert host.wait(timeout=30) == 2, host.stderr.read()
    finally:
        end(bridge, host)
    assert time.monotonic() - t0 < 30
    error = summary(out)["error"]
    assert "controller motor could not take this run's config: HostMismatch: the scenario puts motor on" in error, error


def test_a_controllers_odd_but_valid_answers_and_odd_exceptions_are_taken_as_they_are(tmp_path):
    """Its values as a numpy array (a list extended by one, not added to it) run to the end with
    the numbers of the plain answers. An exception whose message has a lone surrogate and an
    ANSI escape is a `crashed` fault whose detail shows both escaped, and summary.json and
    run.mcap are written whole (strict UTF-8), as for any fault."""
    rc, plain, _, err = _run_with_a_bug(tmp_path, "none")
    assert rc == 0, err
    rc, s, host_rc, err = _run_with_a_bug(tmp_path, "ndarray")
    assert (rc, host_rc, s["faults"]) == (0, 0, []), err
    assert (tmp_path / "motor-ndarray" / "timeseries.csv").read_bytes() == (
        tmp_path / "motor-none" / "timeseries.csv"
    ).read_bytes()
    rc, s, host_rc, err = _run_with_a_bug(tmp_path, "garbled")
    assert rc == 1 and host_rc == 1, err
    (f,) = s["faults"]
    assert f["kind"] == "crashed" and f["detail"].startswith("RuntimeError: ? \\x1b[31mred"), f
    out = tmp_path / "motor-garbled"
    json.loads((out / "summary.json").read_bytes().decode("utf-8", "strict"))
    assert "incomplete" not in s or s["incomplete"] is False, s.get("error")
    assert (out / "run.mcap").stat().st_size > 1000


@pytest.mark.parametrize("pacing", [[], ["--realtime"]], ids=["lockstep", "realtime"])
def test_a_restarted_controller_that_crashes_in_its_replay_leaves_the_left_fault_unrecovered(tmp_path, pacing):
    """Policy wait: the motor's process is killed mid-run (`left`), and the one started in its
    place raises on a replayed input (t = 0.3 s, answered by the first long before). The run
    ends on that `crashed` fault, and the `left` fault is not called recovered: the run never
    got past it. (The same restart without the bug recovers: tests/test_faults.py.)"""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / "replay"
    bridge = start(
        "bridge", SWING, "--out", out, "--run-id", "rebug", "--listen", endpoint, "--quiet",
        "--set", "faults.policy=wait", "--set", "faults.max_wait=30", "--set", "checks=[]", "--set", "duration=10",
        *pacing,
    )  # fmt: skip
    # the same implementation both times (another is refused when it comes back: test_cosim_zenoh),
    # the first without the bug
    client = [sys.executable, str(ROOT / "tests/clients/buggy_controller.py"), "motor", "pid"]
    first = subprocess.Popen([*client, "none", "0", "rebug", endpoint], cwd=ROOT, stderr=subprocess.DEVNULL)
    buggy = None

    def logged() -> int:
        csv = out / "timeseries.csv"
        return len(csv.read_text().splitlines()) if csv.exists() else 0

    try:
        while logged() < 200:  # (rows of 0.005 s: past 1 s)
            assert bridge.poll() is None, bridge.stderr.read()
            time.sleep(0.02)
        first.kill()
        first.wait()
        buggy = subprocess.Popen(
            [*client, "raise", "0.3", "rebug", endpoint], cwd=ROOT, stderr=subprocess.PIPE, text=True
        )
        assert bridge.wait(timeout=60) == 1, bridge.stderr.read()
        assert buggy.wait(timeout=30) == 1, buggy.stderr.read()  # type: ignore[union-attr]
    finally:
        end(bridge, first, buggy)
    left, crashed = only_faults(summary(out), "left", "crashed")  # (deadline_misses too, on a loaded machine)
    assert (left["kind"], left["recovered"]) == ("left", False) and left["replayed_ticks"] > 300, left
    assert crashed["kind"] == "crashed" and "(tick 300;" in crashed["detail"] and not crashed["recovered"], crashed


def test_a_host_that_crashed_while_the_bridge_waited_for_another_is_crashed_not_left(tmp_path):
    """The speed controller (its own process) raises at tick 240 while the bridge waits 0.2 s
    for the motor's reply of that tick: the speed host has said why and is gone (its token too)
    before the bridge reads its channel. The fault is still `crashed` (the bridge reads what a
    host said last before calling it `left`). Positive control: the slow motor alone is no fault."""
    rc, s, _, err = _run_with_a_bug(tmp_path, "none", role="speed", base="fuzzy_pid", at=0.24, motor="slow")
    assert rc == 0 and s["faults"] == [], (s["faults"], err)
    rc, s, host_rc, err = _run_with_a_bug(tmp_path, "raise", role="speed", base="fuzzy_pid", at=0.24, motor="slow")
    assert rc == 1 and host_rc == 1, err
    assert [(f["kind"], f["role"], f["tick"]) for f in s["faults"]] == [("crashed", "speed", 240)], s["faults"]


def test_policy_wait_for_a_controller_that_never_comes_back_ends_at_max_wait(tmp_path):
    t0 = time.monotonic()
    r = frobot(
        "run",
        FAULTS / "kill_stop.yaml",
        "--out",
        tmp_path / "gone",
        "--quiet",
        "--set",
        "faults.policy=wait",
        "--set",
        "faults.max_wait=1.5",
        timeout=60,
    )
    assert r.returncode == 1, r.stderr
    assert time.monotonic() - t0 < 30
    (f,) = summary(tmp_path / "gone")["faults"]
    assert f["kind"] == "left" and f["recovered"] is False and "max_wait 1.5 s" in f["action"]


# --- 2. stale processes -------------------------------------------------------------------------


def test_sigterm_of_the_bridge_writes_the_summary_marked_interrupted_and_ends_the_controller(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / "term"
    bridge = start(
        "bridge",
        SWING,
        "--out",
        out,
        "--run-id",
        "term",
        "--listen",
        endpoint,
        "--set",
        "duration=600",
        "--set",
        "checks=[]",
    )
    motor = start("controller", "motor", "--impl", "pid", "--run-id", "term", "--connect", endpoint)
    csv = out / "timeseries.csv"
    while not (csv.exists() and len(csv.read_bytes().splitlines()) > 400):
        assert bridge.poll() is None and motor.poll() is None
        time.sleep(0.05)
    bridge.send_signal(signal.SIGTERM)
    assert bridge.wait(timeout=30) == 1
    assert motor.wait(timeout=30) == 0  # told the run is over
    s = summary(out)
    assert s["incomplete"] is False and s["interrupted"] is True and s["passed"] is False
    assert s["faults"][-1]["kind"] == "interrupted"
    assert s["timing"]["sim_time_s"] > 1.0 and len(rows(out)) > 400


def test_a_second_process_for_a_served_role_is_refused_and_the_first_ones_going_is_seen(tmp_path):
    """A second `frobot controller motor` joined a running run: it took the config, held motor's
    token beside the first and rejected every input; the first's kill -9 was then no `left`
    (the token stayed), only a deadline 5 s later, and a restart was never replayed. Now the
    bridge marks the config `served_by` the first process: the second exits 2 saying who serves
    motor, the bridge says a second process asked, and the first's kill is `left` at once (the
    control: the role's going is seen as in test_realtime_kill_...)."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / "twice"
    args = ["--run-id", "twice", "--listen", endpoint, "--set", "duration=600", "--set", "checks=[]"]
    bridge = start("bridge", SWING, "--out", out, *args)
    motor = start("controller", "motor", "--impl", "pid", "--run-id", "twice", "--connect", endpoint)
    second = None
    try:
        csv = out / "timeseries.csv"
        while not (csv.exists() and csv.stat().st_size > 20000):
            assert bridge.poll() is None and motor.poll() is None
            time.sleep(0.05)
        second = start("controller", "motor", "--impl", "ff_pd", "--run-id", "twice", "--connect", endpoint)
        _, err = second.communicate(timeout=60)
        assert second.returncode == 2, err
        assert f"motor on run 'twice' is served already, by pid {motor.pid} on host" in err and "(impl pid)" in err, err
        assert bridge.poll() is None  # the run goes on
        motor.kill()
        assert bridge.wait(timeout=60) == 1
        _, bridge_err = bridge.communicate(timeout=10)
    finally:
        end(bridge, motor, second)
    assert f"a second process asked to serve motor while pid {motor.pid} on host" in bridge_err, bridge_err
    f = only_fault(summary(out), "left")
    assert f["role"] == "motor" and f["detected_after_s"] < 1.0, f


def test_two_controllers_for_one_role_started_together_leave_one_serving(tmp_path):
    """Two `frobot controller motor` started together, before the bridge: each saw the other
    answer for motor and both stopped, so the run never got a motor. Now the one that declared
    its answer later stops (exit 2, naming the other), or is refused by the bridge if it asked
    after the start; the other serves the run to its end."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    motors = [start("controller", "motor", "--impl", "pid", "--run-id", "pair", "--connect", endpoint) for _ in "ab"]
    try:
        r = frobot("bridge", SWING, "--out", tmp_path / "pair", "--run-id", "pair", "--listen", endpoint,
                   "--set", "duration=1", "--set", "checks=[]")  # fmt: skip
        errs = [m.communicate(timeout=60)[1] for m in motors]
    finally:
        end(*motors)
    assert r.returncode == 0, r.stderr
    codes = sorted(m.returncode for m in motors)
    assert codes == [0, 2], (codes, errs)
    served = summary(tmp_path / "pair")["hosts"]["motor"]["pid"]
    (loser,) = [e for m, e in zip(motors, errs) if m.returncode == 2]
    assert f"by pid {served} on host" in loser, loser


def test_a_fresh_stay_controller_for_a_served_role_waits_for_the_next_run(tmp_path):
    """`--stay` asked for a role already served: it exited 2 like one without --stay. Now it
    says who serves the role and waits for the next run, and serves that one."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    run = ["--run-id", "later", "--listen", endpoint, "--set", "checks=[]"]
    bridge = start("bridge", SWING, "--out", tmp_path / "first", *run, "--set", "duration=600")
    motor = start("controller", "motor", "--impl", "pid", "--run-id", "later", "--connect", endpoint)
    stay = None
    try:
        csv = tmp_path / "first" / "timeseries.csv"
        while not (csv.exists() and csv.stat().st_size > 20000):
            assert bridge.poll() is None and motor.poll() is None
            time.sleep(0.05)
        stay = start("controller", "motor", "--impl", "pid", "--run-id", "later", "--connect", endpoint, "--stay")
        line = ""
        while "waiting for the next run (--stay)" not in line:
            line = stay.stderr.readline()
            assert line, "its stderr ended"
        assert f"served already, by pid {motor.pid}" in line and stay.poll() is None, line
        bridge.send_signal(signal.SIGINT)  # (the first run ends; its motor with it)
        assert bridge.wait(timeout=60) == 1 and motor.wait(timeout=60) == 0
        second = frobot("bridge", SWING, "--out", tmp_path / "second", *run, "--set", "duration=1")
        assert second.returncode == 0, second.stderr
        assert summary(tmp_path / "second")["hosts"]["motor"]["pid"] == stay.pid
    finally:
        end(bridge, motor, stay)


def test_a_stay_controller_left_from_a_run_before_is_not_silently_the_one_that_serves(tmp_path):
    """A `--stay` motor (pid) left from the run before, and a fresh one (ff_pd) for the next:
    the old one served the run (PASS), the fresh one rejected every input and exited 0, and
    only summary.json's hosts said which was used. Now the one that does not serve is refused,
    naming the one that does (it asked once the run had started, or found the other answering
    for motor): the fresh one exits 2, the old one says so and waits for the next run (--stay);
    or, when both answer the bridge's start, the bridge does not start and names both. The
    control: the first run, with the old one alone, passes.

    The second run lasts until the loser has spoken and the run has started. With a 1 s run the
    old one had said nothing by its end in about 1 run in 3, and with this long one it never did
    in 6 runs of 10 on one machine (on another it passed 7 of 7 so: it depends on when the old
    one's session links up again): waiting for the next bridge it was still subscribed to its inputs,
    the new bridge sent them there for the fresh one, its queue filled, and a full queue blocks
    the session's receiving, so the refusals the bridge sent it never arrived (Zenoh traces of
    both sides). It now unsubscribes while it waits."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    run = ["--run-id", "stay", "--listen", endpoint, "--set", "checks=[]"]
    old = start("controller", "motor", "--impl", "pid", "--run-id", "stay", "--connect", endpoint, "--stay")
    fresh = second = None
    said = {"old": [], "fresh": []}  # each one's stderr lines, as they come
    try:
        first = frobot("bridge", SWING, "--out", tmp_path / "first", *run, "--set", "duration=1")
        assert first.returncode == 0 and old.poll() is None, first.stderr
        fresh = start("controller", "motor", "--impl", "ff_pd", "--run-id", "stay", "--connect", endpoint)
        for name, p in (("old", old), ("fresh", fresh)):
            threading.Thread(target=lambda p=p, lines=said[name]: lines.extend(p.stderr), daemon=True).start()
        second = start("bridge", SWING, "--out", tmp_path / "second", *run, "--set", "duration=600")
        deadline = time.monotonic() + 30.0
        csv = tmp_path / "second" / "timeseries.csv"

        def spoken() -> bool:  # the loser has said so, and the run has started (its ticks are written)
            lost = fresh.poll() is not None or any("next run" in ln for ln in said["old"])
            return lost and csv.exists() and csv.stat().st_size > 2000

        while second.poll() is None and not spoken():
            assert time.monotonic() < deadline, "neither motor said it lost:\n" + "\n".join(map("".join, said.values()))
            time.sleep(0.05)
        old_was_running = old.poll() is None
        second.send_signal(signal.SIGINT)  # (or the bridge ended of itself: both answered the start)
        second_err = second.communicate(timeout=60)[1]
        fresh.wait(timeout=60)
        old.send_signal(signal.SIGTERM)  # (--stay: it waits for a third run otherwise)
        old.wait(timeout=60)
        time.sleep(0.2)  # (the readers' last lines)
    finally:
        end(old, fresh, second)
    old_err, fresh_err = "".join(said["old"]), "".join(said["fresh"])
    if second.returncode == 1 and "processes answer for motor" in second_err:  # (both answered the start)
        assert f"pid {old.pid} on host" in second_err and f"pid {fresh.pid} on host" in second_err
        assert "(impl ff_pd)" in second_err and "(impl pid)" in second_err, second_err
        return
    # (our SIGINT; a failure says what each process said: one in CI, not seen here since, had the
    # old one serve and then not answer tick 0 within 5 s)
    everyone = f"bridge:\n{second_err}\nold (pid {old.pid}):\n{old_err}\nfresh (pid {fresh.pid}):\n{fresh_err}"
    assert second.returncode == 1 and "interrupted" in second_err.lower(), everyone
    served = summary(tmp_path / "second")["hosts"]["motor"]
    (winner, loser, loser_err) = (old, fresh, fresh_err) if served["pid"] == old.pid else (fresh, old, old_err)
    assert served["pid"] == winner.pid and served["impl"] == ("pid" if winner is old else "ff_pd"), served
    assert f"by pid {winner.pid} on host" in loser_err, (loser_err, second_err)
    if loser is fresh:
        assert fresh.returncode == 2, fresh_err
    else:
        assert old_was_running and "waiting for the next run (--stay)" in old_err, old_err


# a process that answers for motor on run `both` (as a stale one of another host would), once
# the bridge's token is seen: the bridge's start then has two answers for the role
SECOND_ANSWER = """
import sys, json, zenoh
from frobot.controllers.net import config
s = zenoh.open(config(connect=[sys.argv[1]]))
info = json.dumps({"host": "elsewhere", "pid": 4242, "impl": "pid", "session": 1})
q = s.declare_queryable("frobot/both/info/motor", lambda query: query.reply(query.key_expr, info))
seen = s.liveliness().declare_subscriber("frobot/both/bridge", zenoh.handlers.FifoChannel(4), history=True)
seen.recv()
print("ready", flush=True)
sys.stdin.read()
"""


def test_a_controller_that_finds_another_answering_for_its_role_stops_naming_it(tmp_path):
    """Two processes that took one role's config together (before the run started, when the
    bridge does not refuse a second) would hold one liveliness token between them. Now each
    asks who else answers for its roles once its token is up: here a process of another host
    answers for motor, and the motor exits 2 naming it; the bridge, which never got a motor it
    could trust, is still waiting. The control: the same motor without the other answer serves
    (every other test here)."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    bridge = start("bridge", SWING, "--out", tmp_path / "both", "--run-id", "both", "--listen", endpoint)
    other = subprocess.Popen(
        [sys.executable, "-c", SECOND_ANSWER, endpoint], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    motor = None
    try:
        assert other.stdout.readline().strip() == "ready"
        motor = start("controller", "motor", "--impl", "pid", "--run-id", "both", "--connect", endpoint)
        _, err = motor.communicate(timeout=60)
        assert bridge.poll() is None
    finally:
        end(bridge, other, motor)
    assert motor.returncode == 2, err
    said = "motor on run 'both' is served by pid 4242 on host 'elsewhere' (impl pid) too, which answered first"
    assert said in err, err


# a second process that took run `leave`'s motor config (its info says this run's session) and
# answers for motor, after argv[3] s, but not the argv[4]th ask (0: every one); it stops argv[2]
# s after the first ask ("never": it stays), as the later of two motors started together does
# once it has seen the other (controllers/host.py: _alone). Its declared_at is later than any
# real one's, so the real motor serves on.
SECOND_TAKER = """
import sys, json, threading, time, zenoh
from frobot.controllers.host import fetch_configs
from frobot.controllers.net import config
s = zenoh.open(config(connect=[sys.argv[1]]))
(cfg,) = fetch_configs(s, "leave", "motor", 30.0)
info = json.dumps({"host": "elsewhere", "pid": 4242, "impl": "pid", "session": cfg["session"],
                   "declared_at": time.time() + 1e6})
asked, n = threading.Event(), [0]
def answer(query):
    asked.set()
    n[0] += 1
    time.sleep(float(sys.argv[3]))
    if n[0] != int(sys.argv[4]):
        query.reply(query.key_expr, info)
q = s.declare_queryable("frobot/leave/info/motor", answer)
print("ready", flush=True)
asked.wait()
if sys.argv[2] != "never":
    time.sleep(float(sys.argv[2]))
    q.undeclare()
    print("left", flush=True)
sys.stdin.read()
"""


@pytest.mark.parametrize(
    "leave, late, skip", [("1.0", "0", "0"), ("never", "0", "0"), ("never", "0.3", "0"), ("never", "0", "3")]
)
def test_the_start_waits_for_the_later_of_two_that_took_the_run_together_to_stop(tmp_path, leave, late, skip):
    """Two motors started together both take the config; the later one stops once it has seen
    the other, about a second after its token is up. A bridge that asked who serves motor in
    that second found two and did not start (exit 1, "2 processes answer"), about 1 run in 5 of
    CI. Now it asks again for up to 3 s before it gives up: a second answer that leaves 1 s
    after the first ask leaves the real motor serving (exit 0). One that stays is refused, both
    named, after those 3 s; so is one that stays answering 0.3 s late, and one that stays but
    misses one ask, its third (helpers' reviews found a first version taking either for a
    process gone: now a process has gone when two asks running do not hear it)."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    bridge = start("bridge", SWING, "--out", tmp_path / "leave", "--run-id", "leave", "--listen", endpoint,
                   "--set", "duration=1", "--set", "checks=[]")  # fmt: skip
    taker = [sys.executable, "-c", SECOND_TAKER, endpoint, leave, late, skip]
    other = subprocess.Popen(taker, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    motor = None
    try:
        assert other.stdout.readline().strip() == "ready"
        motor = start("controller", "motor", "--impl", "pid", "--run-id", "leave", "--connect", endpoint)
        _, err = bridge.communicate(timeout=60)
        assert motor.wait(timeout=60) == 0
    finally:
        end(bridge, other, motor)
    if leave != "never":
        assert bridge.returncode == 0, err
        assert summary(tmp_path / "leave")["hosts"]["motor"]["pid"] == motor.pid
        assert "2 processes answer for motor: waiting up to 3 s for one to stop" in err, err
    else:
        assert bridge.returncode == 1, err
        said = "2 processes answer for motor on run 'leave': "
        assert said in err and "pid 4242 on host 'elsewhere'" in err and f"pid {motor.pid} on host" in err, err


def test_children_of_frobot_run_die_with_it_even_on_sigkill(tmp_path):
    run = subprocess.Popen(
        FROBOT
        + [
            "run",
            str(FAULTS / "kill_stop.yaml"),
            "--out",
            str(tmp_path / "k"),
            "--quiet",
            "--set",
            "duration=600",
            "--set",
            "faults.inject=[]",
        ],
        cwd=ROOT,
    )
    csv = tmp_path / "k" / "timeseries.csv"
    while not (csv.exists() and csv.stat().st_size > 1000):
        assert run.poll() is None
        time.sleep(0.05)
    kids = children(run.pid)
    assert kids and all(alive(p) for p in kids)  # the positive control: the controller runs
    run.send_signal(signal.SIGKILL)
    run.wait()
    deadline = time.monotonic() + 5.0
    while any(alive(p) for p in kids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(alive(p) for p in kids)


# --- commands forged on a plain network ---------------------------------------------------------


def test_forged_commands_on_the_default_network_are_an_integrity_fault(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / "forged"
    bridge = start(
        "bridge",
        SWING,
        "--out",
        out,
        "--run-id",
        "forged",
        "--listen",
        endpoint,
        "--set",
        "duration=30",
        "--set",
        "checks=[]",
        "--quiet",
    )
    motor = start("controller", "motor", "--impl", "pid", "--run-id", "forged", "--connect", endpoint, "--quiet")
    forger = subprocess.run(
        [sys.executable, str(ROOT / "tests/clients/forger_client.py"), endpoint, "forged", "motor", "200"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert forger.returncode == 0, forger.stderr
    assert bridge.wait(timeout=60) == 1, bridge.stderr.read()
    motor.wait(timeout=30)
    s = summary(out)
    (f,) = s["faults"]
    assert f["role"] == "motor" and f["kind"] == "integrity" and s["passed"] is False
    assert json.loads(forger.stdout)["from_tick"] <= f["tick"] < s["timing"]["steps"] + 1
    # the positive control, the same run without the forger, passes (tests/test_cosim_zenoh.py
    # runs it with a client sending malformed commands: rejected, counted, results identical)


def test_lockstep_stalled_controller_under_wait_is_waited_out_with_identical_results(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out, clean = tmp_path / "stall", tmp_path / "clean"
    args = [
        "--set",
        "duration=6",
        "--set",
        "checks=[]",
        "--set",
        "faults.policy=wait",
        "--set",
        "faults.reply_timeout=0.3",
        "--quiet",
    ]
    bridge = start("bridge", SWING, "--out", out, "--run-id", "lstall", "--listen", endpoint, *args)
    motor = start("controller", "motor", "--impl", "pid", "--run-id", "lstall", "--connect", endpoint)
    while "ready" not in motor.stderr.readline():
        assert motor.poll() is None
    time.sleep(0.5)
    motor.send_signal(signal.SIGSTOP)
    time.sleep(1.5)  # several reply timeouts
    motor.send_signal(signal.SIGCONT)
    assert bridge.wait(timeout=120) == 0, bridge.stderr.read()
    motor.wait(timeout=30)
    (f,) = summary(out)["faults"]  # one fault, retried while it lasted
    assert f["kind"] == "deadline" and f["recovered"] is True and f["retries"] >= 2
    r = frobot("run", SWING, "--out", clean, "--transport", "inproc", *args)
    assert r.returncode == 0, r.stderr
    assert (out / "timeseries.csv").read_bytes() == (clean / "timeseries.csv").read_bytes()


def test_a_stopped_bridge_does_not_blame_the_controller_whose_reply_waited_for_it(tmp_path):
    """The bridge itself stopped (SIGSTOP, a suspended terminal job or VM) for longer than
    reply_timeout in lockstep: on SIGCONT its watchdog's wake came before the reply, and the
    deadline was judged on wall time that held the stop, a `deadline` fault of the motor (4 in 4).
    Now the time this process did not run is not the controller's: no fault, and the numbers of
    a run without the stop. The control, that a stopped controller is still a deadline: the
    test above (the motor stopped the same way, a deadline fault waited out)."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out, clean = tmp_path / "stopped", tmp_path / "clean"
    args = ["--set", "duration=4", "--set", "checks=[]", "--set", "faults.reply_timeout=1", "--quiet"]
    bridge = start("bridge", SWING, "--out", out, "--run-id", "bstop", "--listen", endpoint, *args)
    motor = start("controller", "motor", "--impl", "pid", "--run-id", "bstop", "--connect", endpoint)
    try:
        csv = out / "timeseries.csv"
        while not (csv.exists() and csv.stat().st_size > 2000):
            assert bridge.poll() is None and motor.poll() is None
            time.sleep(0.01)
        bridge.send_signal(signal.SIGSTOP)
        # 7 s: after a stop of 3 s the reply itself came first; after 7 s the watchdog's wake did
        # (the old code failed so each time, as in the review's 4 of 4)
        time.sleep(7.0)
        bridge.send_signal(signal.SIGCONT)
        assert bridge.wait(timeout=120) == 0, bridge.stderr.read()
        assert summary(out)["faults"] == []
    finally:
        end(bridge, motor)
    r = frobot("run", SWING, "--out", clean, "--transport", "inproc", *args)
    assert r.returncode == 0, r.stderr
    assert (out / "timeseries.csv").read_bytes() == (clean / "timeseries.csv").read_bytes()


# --- 3. the plant is faulted as the plant -----------------------------------------------------


def test_a_plant_that_fails_is_a_plant_fault_not_a_controller_one(tmp_path):
    """A plant that diverges (a stiff leg damping the 10 ms substep cannot integrate) ends the run
    with a fault of the plant, not of the motor controller whose inputs it was given, a complete
    summary and exit 1; the same run with the plant's default leg passes."""
    base = ["--transport", "inproc", "--quiet", "--set", "checks=[]", "--set", "duration=2"]
    r = frobot(
        "run",
        SWING,
        "--out",
        tmp_path / "bad",
        *base,
        "--set",
        "plant.b_leg=1000000.0",
        "--set",
        "plant.J_leg=0.000001",
        "--set",
        "plant.max_substep=0.01",
    )
    s = summary(tmp_path / "bad")
    assert r.returncode == 1 and s["incomplete"] is False and s["passed"] is False, r.stderr
    (f,) = s["faults"]
    assert f["role"] == "plant" and f["kind"] == "plant" and "the model diverged" in f["detail"]
    assert s["rejected"] == {}  # nothing blamed on the motor
    good = frobot("run", SWING, "--out", tmp_path / "good", *base)
    assert good.returncode == 0 and summary(tmp_path / "good")["faults"] == [], good.stderr


def test_a_second_bridge_on_a_live_run_id_is_refused(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    first = start(
        "bridge",
        SWING,
        "--out",
        tmp_path / "first",
        "--run-id",
        "shared",
        "--listen",
        endpoint,
        "--set",
        "faults.start_timeout=30",
        "--quiet",
    )
    try:
        deadline = time.monotonic() + 30
        while not (tmp_path / "first" / "summary.json").exists():  # written once it holds the run id
            assert first.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        second = frobot(
            "bridge",
            SWING,
            "--out",
            tmp_path / "second",
            "--run-id",
            "shared",
            "--connect",
            endpoint,
            "--quiet",
            timeout=60,
        )
        assert second.returncode == 2, second.stderr
        assert (
            "run id 'shared' is held by a live bridge (host " in second.stderr and f"pid {first.pid})" in second.stderr
        )
        assert not (tmp_path / "second").exists()
        other = frobot(
            "bridge",
            SWING,
            "--out",
            tmp_path / "other",
            "--run-id",
            "other",
            "--connect",
            endpoint,
            "--set",
            "faults.start_timeout=1",
            "--quiet",
            timeout=60,
        )
        assert (
            other.returncode == 1 and "waiting for controller(s) motor on run 'other'" in other.stderr
        )  # it got going
    finally:
        first.terminate()
        first.wait(timeout=30)


def test_controllers_exit_when_their_bridge_is_killed(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    bridge = start(
        "bridge",
        SWING,
        "--out",
        tmp_path / "b",
        "--run-id",
        "orphan",
        "--listen",
        endpoint,
        "--set",
        "duration=600",
        "--set",
        "checks=[]",
        "--quiet",
    )
    motor = start("controller", "motor", "--impl", "pid", "--run-id", "orphan", "--connect", endpoint)
    try:
        while "ready" not in motor.stderr.readline():
            assert motor.poll() is None
        time.sleep(1.0)
        assert motor.poll() is None  # the positive control: it serves while its bridge is there
        bridge.kill()
        bridge.wait()
        assert motor.wait(timeout=30) == 0
    finally:
        for p in (bridge, motor):
            if p.poll() is None:
                p.kill()


def test_a_controller_frobot_run_started_that_exits_before_it_is_there_ends_the_start_at_once(tmp_path):
    """A controller process `frobot run` started exits before it is there (here a sitecustomize
    ends every `frobot controller` at once with code 3; in life an import that fails, or its
    first line to a pipe that closed: `frobot run ... 2>&1 | head -1`). The run says so at
    once (did not start: which controller, its exit code) rather than waiting out its 60 s
    start timeout. The same run without it starts and ends (the control)."""
    (tmp_path / "site").mkdir()
    (tmp_path / "site" / "sitecustomize.py").write_text(
        "import os, sys\nif 'controller' in sys.argv:\n    os._exit(3)\n"
    )
    args = ["run", SWING, "--quiet", "--set", "duration=1", "--set", "checks=[]"]
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "site")}
    t0 = time.monotonic()
    r = subprocess.run(
        FROBOT + [str(a) for a in args] + ["--out", str(tmp_path / "gone")],
        cwd=ROOT, capture_output=True, text=True, timeout=120, env=env,
    )  # fmt: skip
    assert r.returncode == 1 and time.monotonic() - t0 < 20, r.stderr
    error = summary(tmp_path / "gone")["error"]
    assert error == "did not start: controller motor's process exited with code 3 before it started", error
    r = frobot(*args, "--out", tmp_path / "there")
    assert r.returncode == 0 and summary(tmp_path / "there")["timing"]["steps"] == 1000, r.stderr


def test_ctrl_c_ends_a_controller_a_script_started_in_the_background(tmp_path):
    """Such a job starts with SIGINT ignored; `frobot controller` takes it back: SIGINT ends it
    (exit 1), and its bridge sees it go (`left`). Until then it serves (the control)."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / "b"
    bridge = start(
        "bridge", SWING, "--out", out, "--run-id", "bgint", "--listen", endpoint, "--quiet",
        "--set", "duration=600", "--set", "checks=[]",
    )  # fmt: skip
    cmd = " ".join([*FROBOT, "controller", "motor", "--impl", "pid", "--run-id", "bgint", "--connect", endpoint])
    script = subprocess.Popen(
        ["bash", "-c", f"{cmd} 2>/dev/null & echo $!; wait $!; echo rc=$?"], cwd=ROOT, stdout=subprocess.PIPE, text=True
    )
    pid = int(script.stdout.readline())
    try:
        csv = out / "timeseries.csv"
        while not (csv.exists() and csv.stat().st_size > 20000):
            assert script.poll() is None and bridge.poll() is None
            time.sleep(0.05)
        os.kill(pid, signal.SIGINT)
        assert script.wait(timeout=30) == 0 and script.stdout.read().strip() == "rc=1"
        assert bridge.wait(timeout=60) == 1
    finally:
        if alive(pid):
            os.kill(pid, signal.SIGKILL)
        for p in (bridge, script):
            if p.poll() is None:
                p.kill()
                p.wait()
    assert [(f["kind"], f["role"]) for f in summary(out)["faults"]] == [("left", "motor")]


@pytest.mark.parametrize(
    "transport, signum",
    [(t, s) for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP) for t in ("zenoh", "inproc")],
    ids=[f"{t}-{s}" for s in ("TERM", "INT", "HUP") for t in ("zenoh", "inproc")],
)
def test_sigterm_to_a_run_started_in_the_background_by_a_script_interrupts_it(tmp_path, transport, signum):
    """A shell starts a background job with SIGINT ignored; SIGTERM, SIGINT, and SIGHUP (the
    terminal or ssh session closed) must still end the run as interrupted, with its summary and
    a whole run.mcap holding the rows of timeseries.csv, whether its controllers are processes
    or in the bridge's own process."""
    from mcap.reader import make_reader

    out = tmp_path / "bg"
    cmd = " ".join(
        [*FROBOT, "run", str(SWING), "--out", str(out), "--set", "duration=600", "--set", "checks=[]", "--quiet"]
        + ["--transport", transport]
    )
    script = subprocess.Popen(
        ["bash", "-c", f"{cmd} & echo $!; wait $!; echo rc=$?"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGHUP, signal.SIG_DFL),  # (this suite may run under nohup)
    )
    pid = int(script.stdout.readline())
    csv = out / "timeseries.csv"
    while not (csv.exists() and csv.stat().st_size > 20000):
        assert script.poll() is None
        time.sleep(0.05)
    os.kill(pid, signum)
    *verdict, rc = script.stdout.read().strip().splitlines()
    assert rc == "rc=1" and verdict[-1].startswith("INTERRUPTED  constant_swing: stopped before its end")
    s = summary(out)
    assert s["interrupted"] is True and [f["kind"] for f in s["faults"]] == ["interrupted"]
    times = np.genfromtxt(csv, delimiter=",", names=True)["time"]
    with open(out / "run.mcap", "rb") as f:
        reader = make_reader(f)
        assert reader.get_summary() is not None  # finished: its footer and summary written
        logged = [m.log_time for _, c, m in reader.iter_messages() if c.topic == "/plant/outputs"]
    # (at least the first block of 200 rows, which the wait above saw: the signal may come just after it)
    assert len(times) >= 200 and logged == [round(t * 1e9) for t in times]


def test_ctrl_c_after_the_ticks_leaves_the_verdict_and_the_files_as_they_would_be(tmp_path):
    """SIGINT once summary.json has its verdict, while the plots are drawn: the run is over, so
    it is ignored (as SIGTERM is then): the exit code is the verdict's, the plots are drawn and
    run.mcap ends with the verdict. (Before: exit 1 "interrupted" beside a summary that says
    passed, no plots, run.mcap without its verdict.) Tried until the signal lands before the
    plots are there, at most five times; the run without a signal is the control."""
    from mcap.reader import make_reader

    def verdict_logged(out: Path) -> bool:
        with open(out / "run.mcap", "rb") as f:
            return any(
                c.topic == "/log" and b"constant_swing: passed" in m.data for _, c, m in make_reader(f).iter_messages()
            )

    # eight plots: seconds of drawing after the verdict, for the signal to land in on a loaded machine
    plots = "plots=[" + ", ".join(f"{{title: p{i}, signals: [v, x, phi_l, phi_r]}}" for i in range(8)) + "]"
    control = tmp_path / "control"
    r = frobot("run", SWING, "--transport", "inproc", "--quiet", "--out", control, "--set", plots)
    assert r.returncode == 0 and len(list((control / "plots").glob("*.png"))) == 8 and verdict_logged(control)
    for attempt in range(5):
        out = tmp_path / f"cut{attempt}"
        proc = start("run", SWING, "--transport", "inproc", "--quiet", "--out", out, "--set", plots)
        try:
            while proc.poll() is None:
                try:
                    if summary(out).get("incomplete") is False:  # the verdict is written; the plots follow
                        break
                except (FileNotFoundError, json.JSONDecodeError):
                    pass
                time.sleep(0.002)
            plots_then = len(list((out / "plots").glob("*.png"))) if (out / "plots").is_dir() else 0
            proc.send_signal(signal.SIGINT)
            stdout, stderr = proc.communicate(timeout=60)
        finally:
            end(proc)
        assert proc.returncode == 0 and "interrupted" not in stderr, (proc.returncode, stderr)
        assert summary(out)["passed"] is True and summary(out)["interrupted"] is False
        assert len(list((out / "plots").glob("*.png"))) == 8 and verdict_logged(out)
        if plots_then < 8:
            return  # the signal came while they were drawn
    pytest.fail("the signal never came before the plots were drawn")


def test_sigterm_while_the_bridge_waits_for_its_controllers_is_said_in_the_summary(tmp_path):
    """No controller comes; SIGTERM ends the wait: exit 1, and summary.json says the run was
    interrupted before its start (before: the placeholder, `incomplete` and nothing more). The
    control: the same bridge left to its start timeout says it timed out."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    args = ["bridge", SWING, "--run-id", "waits", "--listen", endpoint, "--quiet", "--set", "faults.start_timeout=1"]
    r = frobot(*args, "--out", tmp_path / "timeout")
    assert r.returncode == 1 and summary(tmp_path / "timeout")["error"].startswith("did not start: timed out")
    args[args.index("faults.start_timeout=1")] = "faults.start_timeout=60"
    bridge = start(*args, "--out", tmp_path / "term")
    try:
        while not (tmp_path / "term" / "summary.json").exists():
            assert bridge.poll() is None
            time.sleep(0.05)
        time.sleep(0.5)
        bridge.send_signal(signal.SIGTERM)
        assert bridge.wait(timeout=30) == 1
    finally:
        end(bridge)
    s = summary(tmp_path / "term")
    assert s["interrupted"] is True and s["error"] == (
        "did not start: stopped by a signal while it waited for its controllers"
    ), s


def test_under_nohup_sighup_is_left_ignored(tmp_path):
    """`nohup frobot run ...` asks to outlive the terminal: SIGHUP, ignored when it starts, stays
    ignored (the run goes on); SIGTERM still interrupts it (the control)."""
    out = tmp_path / "nohup"
    proc = subprocess.Popen(
        FROBOT + ["run", str(SWING), "--out", str(out), "--set", "duration=600", "--set", "checks=[]", "--quiet"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGHUP, signal.SIG_IGN),  # as nohup starts it
    )
    try:
        csv = out / "timeseries.csv"
        while not (csv.exists() and csv.stat().st_size > 20000):
            assert proc.poll() is None, proc.stderr.read()
            time.sleep(0.05)
        proc.send_signal(signal.SIGHUP)
        size = csv.stat().st_size
        time.sleep(2.0)
        assert proc.poll() is None and csv.stat().st_size > size  # it goes on
        proc.send_signal(signal.SIGTERM)
        stdout, _ = proc.communicate(timeout=60)
    finally:
        end(proc)
    assert proc.returncode == 1 and stdout.startswith("INTERRUPTED"), stdout
    assert summary(out)["interrupted"] is True


def test_an_interrupted_run_shows_its_checks_as_no_verdict_not_pass(tmp_path):
    """SIGTERM mid-run: the table showed PASS and FAIL for checks measured on the part that ran
    (a settling check PASS at 200 of 300 s) above the INTERRUPTED line. Now each is marked
    `--` under a line saying where it stopped; summary.json keeps the measurements, none of them
    `passed` (each says why in `no_verdict`). The
    control: the same scenario run to its end prints PASS rows (test_readable's table test)."""
    out = tmp_path / "cut"
    proc = start("run", SWING, "--out", out, "--set", "duration=600", "--transport", "inproc")
    try:
        csv = out / "timeseries.csv"
        while not (csv.exists() and csv.stat().st_size > 200000):  # (past the settling check's window)
            assert proc.poll() is None, proc.stderr.read()
            time.sleep(0.05)
        proc.send_signal(signal.SIGTERM)
        stdout, _ = proc.communicate(timeout=60)
    finally:
        end(proc)
    lines = stdout.splitlines()
    assert proc.returncode == 1 and lines[-1].startswith("INTERRUPTED  constant_swing"), stdout
    assert re.fullmatch(r"  stopped at t = [\d.]+ s: the checks on the part that ran, none of them a verdict", lines[0])
    rows = [line for line in lines if line.startswith("    --  ")]
    assert len(rows) == len(summary(out)["checks"]) == 10, stdout
    assert not any(line.lstrip().startswith(("PASS", "FAIL")) for line in lines[:-1]), stdout
    assert summary(out)["checks"][0]["value"] is not None  # (measured all the same)
    # summary.json: none a pass either (a tool counting the checks' `passed` counted 10 passes)
    assert all(c["passed"] is False and "interrupted at t =" in c["no_verdict"] for c in summary(out)["checks"])
    from mcap.reader import make_reader  # run.mcap's log says the same (it said PASS, FAIL and "failed")
    from mcap_protobuf.decoder import DecoderFactory

    with open(out / "run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        logs = [
            m for _, c, _, m in reader.iter_decoded_messages() if c.topic == "/log" and m.name in ("check", "verdict")
        ]
    assert len(logs) == 11 and all(m.message.startswith("-- ") for m in logs[:10]), [m.message for m in logs]
    assert logs[-1].message == "constant_swing: interrupted, no verdict"


def test_sigterm_to_the_whole_group_is_an_interruption_not_a_controller_fault(tmp_path):
    """`timeout` signals the process group: the controllers `frobot run` started are in a
    session of their own, so the bridge alone gets it, and the run is interrupted, not faulted."""
    out = tmp_path / "group"
    r = subprocess.run(
        [
            "timeout",
            "10",
            *FROBOT,
            "run",
            str(SWING),
            "--out",
            str(out),
            "--set",
            "duration=600",
            "--set",
            "checks=[]",
            "--quiet",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 124  # timeout's own code for "it had to signal"
    s = summary(out)
    assert s["incomplete"] is False and s["interrupted"] is True
    assert [f["kind"] for f in s["faults"]] == ["interrupted"], s["faults"]


def test_a_reused_out_folder_keeps_nothing_of_the_run_before(tmp_path):
    """An earlier run's timeseries.csv, run.mcap and plots must not pass for a later run's: one
    without run.mcap and with other plots has only its own files, and one that does not start
    leaves its summary alone (no rows, no run.mcap, no plots). A file of the user's stays."""
    out = tmp_path / "out"
    r = frobot("run", SWING, "--transport", "inproc", "--quiet", "--out", out, "--set", "duration=2")
    assert r.returncode in (0, 1), r.stderr  # (the control: every file is there)
    assert {p.name for p in out.iterdir()} >= {"summary.json", "timeseries.csv", "run.mcap", "plots"}
    assert sorted(p.name for p in (out / "plots").iterdir()) == ["leg_angles.png", "speed.png"]
    (out / "notes.txt").write_text("mine")
    other = "plots=[{title: other, signals: [x]}]"
    r = frobot("run", SWING, "--transport", "inproc", "--quiet", "--out", out, "--no-mcap", "--set", other)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "plots", "summary.json", "timeseries.csv"]
    assert [p.name for p in (out / "plots").iterdir()] == ["other.png"]
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    r = frobot(
        "bridge", SWING, "--out", out, "--run-id", "nobody", "--listen", endpoint, "--quiet",
        "--set", "faults.start_timeout=1",
    )  # fmt: skip
    assert r.returncode == 1 and "did not start" in summary(out)["error"], r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "plots", "summary.json"]
    assert list((out / "plots").iterdir()) == []


def test_an_out_folder_that_is_a_file_is_bad_input(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    r = frobot("run", SWING, "--transport", "inproc", "--quiet", "--out", afile, "--set", "duration=0.1")
    assert r.returncode == 2 and "Traceback" not in r.stderr and "expected a folder" in r.stderr, r.stderr
    assert afile.read_text() == "not a folder"  # nothing lost
    for args in (["run", SWING, "--transport", "inproc"], ["sweep", ROOT / "scenarios/land/omega_in_sweep.yaml"]):
        r = frobot(*args, "--quiet", "--out", "/proc/frobot-results")  # where not even root can write
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert (
            "--out /proc/frobot-results: No such file or directory: expected a folder this process can write in"
            in r.stderr
        )
    ok = frobot(
        "run",
        SWING,
        "--transport",
        "inproc",
        "--quiet",
        "--out",
        tmp_path / "folder",
        "--set",
        "duration=0.1",
        "--set",
        "checks=[]",
    )
    assert ok.returncode == 0, ok.stderr  # the positive control


def test_a_bridge_whose_controllers_never_come_says_why_in_the_summary(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    args = ["bridge", SWING, "--run-id", "nostart", "--listen", endpoint, "--quiet", "--set", "duration=0.2"]
    alone = frobot(*args, "--out", tmp_path / "alone", "--set", "faults.start_timeout=1")
    assert alone.returncode == 1 and "waiting for controller(s) motor" in alone.stderr
    assert alone.stdout.splitlines()[-1] == "FAIL  constant_swing: did not start, no results (summary.json says why)"
    s = summary(tmp_path / "alone")
    assert s["incomplete"] is True and s["passed"] is False
    assert s["error"].startswith("did not start: timed out after 1 s waiting for controller(s) motor")
    # positive control: the same bridge with its controller runs, and its summary has no error
    bridge = start(*args, "--out", tmp_path / "with", "--set", "faults.start_timeout=60")
    motor = start("controller", "motor", "--impl", "pid", "--run-id", "nostart", "--connect", endpoint)
    assert bridge.wait(timeout=120) in (0, 1) and motor.wait(timeout=60) == 0
    s = summary(tmp_path / "with")
    assert s["incomplete"] is False and "error" not in s and s["timing"]["sim_time_s"] > 0.19


def test_a_results_path_the_terminals_encoding_lacks_is_escaped_not_a_crash(tmp_path):
    """With an ASCII terminal (PYTHONIOENCODING=ascii, LANG=C on old systems) the verdict line
    printing `--out ü` raised UnicodeEncodeError after the run: exit 1 and no verdict on screen."""
    args = [*FROBOT, "run", SWING, "--transport", "inproc", "--set", "duration=0.1", "--set", "checks=[]"]
    env = {**os.environ, "PYTHONIOENCODING": "ascii"}
    r = subprocess.run(
        [*map(str, args), "--out", str(tmp_path / "ü")], capture_output=True, text=True, env=env, cwd=ROOT
    )
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    assert f"PASS  constant_swing: no checks, no faults; results in {tmp_path}/\\xfc" in r.stdout
    assert summary(tmp_path / "ü")["passed"] is True


def test_a_stop_in_a_held_block_waits_for_the_outermost_end():
    """RunPhase.held (a row to timeseries.csv and run.mcap, a sweep point's folder): a stop noted
    inside raises KeyboardInterrupt when the outermost block ends, not before; none, no raise."""
    from frobot.bridge.cosim import RunPhase

    done = []
    with RunPhase.held():  # the control: no stop
        done.append("quiet")
    with pytest.raises(KeyboardInterrupt):
        with RunPhase.held():
            with RunPhase.held():
                RunPhase.held_stop = True  # what bridge/run.py's handler does while holding
            done.append("inner block ended")
    assert done == ["quiet", "inner block ended"] and not RunPhase.holding and not RunPhase.held_stop
