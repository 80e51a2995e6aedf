"""The co-simulation over real Zenoh sessions in real separate processes, on loopback."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from frobot.controllers.net import free_tcp_port
from helpers import late_roles

ROOT = Path(__file__).resolve().parents[1]
FROBOT = [sys.executable, "-m", "frobot.bridge.cli"]


def short_scenario(tmp_path: Path, duration: float, **extra) -> Path:
    data = yaml.safe_load((ROOT / "scenarios/land/constant_swing.yaml").read_text())
    data.update({"duration": duration, "checks": [], **extra})
    path = tmp_path / f"swing_{duration:g}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def frobot(*args, timeout=120, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        FROBOT + [str(a) for a in args], capture_output=True, text=True, cwd=ROOT, timeout=timeout, **kw
    )


def start(*args) -> subprocess.Popen:
    return subprocess.Popen(
        FROBOT + [str(a) for a in args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def test_runs_are_bit_identical_over_zenoh_twice_and_inproc(tmp_path):
    """... and over Zenoh with the struct codec on both sides (FROBOT_PURE_PYTHON=1) in place of
    the C one (controllers/_codec.c), where that is built."""
    scen = short_scenario(tmp_path, 2.0)
    outs = []
    pure = {**os.environ, "FROBOT_PURE_PYTHON": "1"}
    for i, (transport, env) in enumerate([("zenoh", None), ("zenoh", None), ("inproc", None), ("zenoh", pure)]):
        out = tmp_path / f"run{i}"
        r = frobot("run", scen, "--out", out, "--transport", transport, "--quiet", env=env)
        assert r.returncode == 0, r.stderr
        outs.append((out / "timeseries.csv").read_bytes())
        summary = json.loads((out / "summary.json").read_text())
        assert summary["transport"] == transport and summary["timing"]["steps"] == 2000
    assert outs[0] == outs[1] == outs[2] == outs[3]
    assert len(outs[0].splitlines()) == 1 + 401  # header, then every 5 ms from 0 to 2 s


def test_missing_controller_gives_a_clear_timeout_error(tmp_path):
    scen = short_scenario(tmp_path, 1.0)
    port = free_tcp_port()
    t0 = time.monotonic()
    r = frobot(
        "bridge",
        scen,
        "--out",
        tmp_path / "out",
        "--run-id",
        "lonely",
        "--listen",
        f"tcp/127.0.0.1:{port}",
        "--set",
        "faults.start_timeout=1.5",
    )
    assert r.returncode == 1
    command = f"frobot controller motor --impl pid --run-id lonely --connect tcp/127.0.0.1:{port}"
    assert f"waiting for motor (0 of 1.5 s); start it with: {command}" in r.stderr  # said at once
    assert (
        f"timed out after 1.5 s waiting for controller(s) motor on run 'lonely' (start them with: {command})"
        in r.stderr
    )
    assert time.monotonic() - t0 < 30


def test_malformed_messages_are_rejected_counted_and_never_applied(tmp_path):
    scen = short_scenario(tmp_path, 12.0)
    reference = tmp_path / "reference"
    assert frobot("run", scen, "--out", reference, "--transport", "inproc", "--quiet").returncode == 0

    port = free_tcp_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    out = tmp_path / "attacked"
    bridge = start("bridge", scen, "--out", out, "--run-id", "attacked", "--listen", endpoint, "--quiet")
    motor = start("controller", "motor", "--impl", "pid", "--run-id", "attacked", "--connect", endpoint, "--quiet")
    csv = out / "timeseries.csv"
    while not (csv.exists() and len(csv.read_text().splitlines()) > 100):  # the run is under way
        assert bridge.poll() is None, bridge.stderr.read()
        time.sleep(0.05)
    client = subprocess.run(
        [sys.executable, str(ROOT / "tests/clients/garbage_client.py"), endpoint, "attacked", "motor", "5"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert client.returncode == 0, client.stderr
    sent = json.loads(client.stdout)
    assert bridge.wait(timeout=120) == 0, bridge.stderr.read()
    motor.wait(timeout=30)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["rejected"] == sent  # every one counted, by category
    assert summary["rejected_total"] == sum(sent.values()) == 50
    assert (out / "timeseries.csv").read_bytes() == (reference / "timeseries.csv").read_bytes()


def test_killed_controller_is_noticed_and_the_run_ends_in_the_safe_state(tmp_path):
    scen = short_scenario(tmp_path, 60.0)
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / "out"
    bridge = start("bridge", scen, "--out", out, "--run-id", "victim", "--listen", endpoint, "--quiet")
    motor = start("controller", "motor", "--impl", "pid", "--run-id", "victim", "--connect", endpoint)
    # wait until it is serving, let the run go a little, then kill it hard
    while "ready" not in motor.stderr.readline():
        pass
    time.sleep(1.0)
    motor.send_signal(signal.SIGKILL)
    assert bridge.wait(timeout=60) == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["passed"] is False and summary["incomplete"] is False
    (fault,) = summary["faults"]
    assert fault["role"] == "motor" and fault["kind"] == "left"
    assert fault["detected_after_s"] < 1.0
    assert 0.1 < fault["time"] < 60.0
    lines = (out / "timeseries.csv").read_text().splitlines()
    header = lines[0].split(",")
    last = dict(zip(header, map(float, lines[-1].split(","))))
    assert last["u_motor_l"] == 0.0 and last["u_motor_r"] == 0.0  # safe state applied


def test_frobot_run_writes_the_contract_files(tmp_path):
    scen = short_scenario(
        tmp_path, 2.0, checks=[{"name": "moves", "kind": "mean", "signal": "v", "window": [1.0, 2.0], "min": 0.1}]
    )
    out = tmp_path / "out"
    r = frobot("run", scen, "--out", out)
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    for key in ("scenario", "passed", "checks", "metrics", "timing", "faults"):
        assert key in summary
    assert set(summary["timing"]) >= {"sim_time_s", "wall_time_s", "real_time_factor", "steps"}
    assert summary["checks"][0]["name"] == "moves" and summary["checks"][0]["passed"] is True
    assert summary["hosts"]["motor"]["impl"] == "pid" and summary["hosts"]["motor"]["pid"] > 0
    assert {p.name for p in (out / "plots").iterdir()} == {"speed.png", "leg_angles.png"}
    assert "PASS  moves" in r.stdout


def test_failed_check_exits_1(tmp_path):
    scen = short_scenario(tmp_path, 1.0, checks=[{"kind": "mean", "signal": "v", "min": 5.0}])
    r = frobot("run", scen, "--out", tmp_path / "out", "--transport", "inproc", "--quiet")
    assert r.returncode == 1


def test_realtime_mode_reports_jitter_and_drift(tmp_path):
    scen = short_scenario(tmp_path, 1.5)
    out = tmp_path / "rt"
    r = frobot("run", scen, "--out", out, "--realtime", "--quiet")
    s = json.loads((out / "summary.json").read_text())
    stats = s["realtime_stats"]
    assert set(stats) >= {"jitter_p50_ms", "jitter_p99_ms", "drift_ms", "misses_over_5ms", "deadline_misses"}
    # the machine's own time over the loop (Linux: /proc), beside the lateness it may explain
    wall_ms = 1e3 * s["timing"]["wall_time_s"]  # (since the loop began, not since boot)
    assert 0 <= stats["cpu_steal_ms"] <= (os.cpu_count() or 1) * wall_ms and 0 <= stats["tick_wait_ms"] <= wall_ms
    assert 0 <= stats["misses_woken_late"] <= stats["misses_over_5ms"]
    # on a loaded machine the motor may miss its 1 ms deadlines, or the ticks run late: then, and
    # only then, no pass
    on_time = not late_roles(s)
    assert r.returncode == (0 if on_time else 1), (r.stderr, stats)
    assert stats["requests"]["motor"] == 1500
    assert s["timing"]["wall_time_s"] >= 1.5  # paced to the clock, never ahead of it
    assert s["metrics"]["v_final"] > 0.1  # the held commands drove the robot


def test_wait_policy_holds_time_until_a_restarted_controller_is_back(tmp_path):
    scen = short_scenario(tmp_path, 8.0, faults={"policy": "wait", "start_timeout": 60})
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / "out"
    bridge = start("bridge", scen, "--out", out, "--run-id", "phoenix", "--listen", endpoint, "--quiet")
    args = ("controller", "motor", "--impl", "pid", "--run-id", "phoenix", "--connect", endpoint)
    motor = start(*args)
    while "ready" not in motor.stderr.readline():
        pass
    time.sleep(0.5)
    motor.send_signal(signal.SIGKILL)
    motor.wait()
    time.sleep(1.0)  # simulated time is held meanwhile
    assert bridge.poll() is None
    second = start(*args, "--quiet")
    assert bridge.wait(timeout=120) == 0, bridge.stderr.read()
    second.wait(timeout=30)
    summary = json.loads((out / "summary.json").read_text())
    (fault,) = summary["faults"]
    assert fault["kind"] == "left" and fault["recovered"] is True and fault["back_after_s"] >= 0.9
    assert summary["timing"]["steps"] == 8000  # the whole run, no tick skipped
    assert summary["metrics"]["v_mean_second_half"] > 0.3


@pytest.mark.parametrize(
    "swap,why",
    [
        (["--impl", "ff_pd"], 'motor runs impl "ff_pd", not "pid"'),
        (["--impl", "pid", "--param", "kp=123"], "motor runs kp=123.0 (not 400.0)"),
        (["--impl", "pid", "--param", "ki=4000"], None),  # pid's own default: the same controller
    ],
    ids=["other_impl", "other_params", "its_default_given"],
)
def test_a_controller_back_in_the_place_of_another_is_refused_not_credited_to_it(tmp_path, swap, why):
    """Policy wait, the pid motor killed, and another controller started in its place (another
    implementation, or other parameters): the `left` fault is not recovered and says why, exit 1.
    Before, the replay let the newcomer drive the rest of the run, PASS, and summary.json credited
    the first one's impl and pid. The same controller, a default given as a --param, recovers (the
    control; also the test above)."""
    scen = short_scenario(tmp_path, 8.0, faults={"policy": "wait", "start_timeout": 60})
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / "out"
    bridge = start("bridge", scen, "--out", out, "--run-id", "swap", "--listen", endpoint, "--quiet")
    args = ("controller", "motor", "--run-id", "swap", "--connect", endpoint)
    motor = start(*args, "--impl", "pid")
    while "ready" not in motor.stderr.readline():
        pass
    time.sleep(0.5)
    motor.send_signal(signal.SIGKILL)
    motor.wait()
    second = start(*args, *swap, "--quiet")
    assert bridge.wait(timeout=120) == (0 if why is None else 1), bridge.stderr.read()
    second.wait(timeout=30)
    s = json.loads((out / "summary.json").read_text())
    (fault,) = s["faults"]
    assert fault["kind"] == "left" and fault["restarted"]["pid"] == second.pid != s["hosts"]["motor"]["pid"]
    if why is None:
        assert fault["recovered"] is True and s["timing"]["steps"] == 8000
        return
    assert fault["recovered"] is False and s["passed"] is False
    assert "the controller back in its place is not the one that left (" + why in fault["action"], fault
    assert s["timing"]["steps"] < 8000  # ended there


def test_run_through_a_router_between_bridge_and_controller(tmp_path):
    """The bridge and the controller start first and keep trying until the router is up (3 s
    later: with Zenoh's low-latency transport such peers were seen never to connect)."""
    scen = short_scenario(tmp_path, 2.0)
    reference = tmp_path / "reference"
    assert frobot("run", scen, "--out", reference, "--transport", "inproc", "--quiet").returncode == 0
    router_ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / "routed"
    bridge = start("bridge", scen, "--out", out, "--run-id", "routed", "--connect", router_ep, "--quiet")
    motor = start("controller", "motor", "--impl", "pid", "--run-id", "routed", "--connect", router_ep, "--quiet")
    time.sleep(3.0)
    router = start("router", "--listen", router_ep, "--quiet")
    try:
        assert bridge.wait(timeout=120) == 0, bridge.stderr.read()
        assert motor.wait(timeout=30) == 0
        assert (out / "timeseries.csv").read_bytes() == (reference / "timeseries.csv").read_bytes()
    finally:
        router.terminate()
        router.wait(timeout=10)


def test_a_controllers_own_param_is_said_and_recorded_in_the_summary(tmp_path):
    """`frobot controller motor --param kp=123.5` runs with its own kp: it says so, and the
    run's summary.json records it (hosts.motor: params, params_from_host), so a verdict is not
    credited to the scenario's parameters. The same without --param (the control) records the
    scenario's, none from the host; the inproc run records the scenario's too."""
    scen = short_scenario(tmp_path, 0.5, controllers={"motor": {"impl": "pid", "params": {"kd": 2.0}}})
    got = {}
    for name, extra in (("own", ["--param", "kp=123.5"]), ("control", [])):
        endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
        out = tmp_path / name
        bridge = start("bridge", scen, "--out", out, "--run-id", f"p-{name}", "--listen", endpoint, "--quiet")
        motor = start("controller", "motor", "--impl", "pid", "--run-id", f"p-{name}", "--connect", endpoint, *extra)
        try:
            assert bridge.wait(timeout=120) == 0, bridge.stderr.read()
            assert motor.wait(timeout=30) == 0
        finally:
            for p in (bridge, motor):
                if p.poll() is None:
                    p.kill()
        host = json.loads((out / "summary.json").read_text())["hosts"]["motor"]
        got[name] = (host["params"], host["params_from_host"], motor.stderr.read())
    assert got["own"][:2] == ({"kd": 2.0, "kp": 123.5}, {"kp": 123.5})
    assert "motor: --param kp=123.5 in place of its default (the scenario sets none)" in got["own"][2]
    assert got["control"][:2] == ({"kd": 2.0}, {}) and "--param" not in got["control"][2]
    r = frobot("run", scen, "--out", tmp_path / "inproc", "--transport", "inproc", "--quiet")
    assert r.returncode == 0 and json.loads((tmp_path / "inproc" / "summary.json").read_text())["hosts"]["motor"][
        "params"
    ] == {"kd": 2.0}


def test_a_controller_for_a_role_the_bridge_does_not_have_is_refused_at_once(tmp_path):
    """`frobot controller speed` against the bridge of constant_swing (a motor alone): exit 2
    within seconds, naming what the bridge has, not a wait of --wait s that blames the bridge
    for not answering. The motor's controller then serves the run (the control)."""
    scen = short_scenario(tmp_path, 0.5)
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / "out"
    bridge = start("bridge", scen, "--out", out, "--run-id", "norole", "--listen", endpoint, "--quiet")
    try:
        t0 = time.monotonic()
        r = frobot("controller", "speed", "--impl", "fuzzy_pid", "--run-id", "norole", "--connect", endpoint)
        assert r.returncode == 2 and time.monotonic() - t0 < 15, r.stderr
        assert "the bridge of run 'norole' has no speed controller: its scenario has motor" in r.stderr
        r = frobot("controller", "motor", "--impl", "pid", "--run-id", "norole", "--connect", endpoint, "--quiet")
        assert r.returncode == 0 and bridge.wait(timeout=60) == 0, r.stderr
    finally:
        if bridge.poll() is None:
            bridge.kill()
