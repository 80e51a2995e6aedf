"""Controller hosts: several roles in one process and one Zenoh session, one message a tick per
host (controllers.<role>.host in a scenario, `frobot controller motor,speed --impl pid,fuzzy_pid`).
Over real Zenoh, real separate processes; the reference is always one process per role."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import zenoh

from frobot.controllers.net import config, free_tcp_port
from helpers import late_roles

ROOT = Path(__file__).resolve().parents[1]
FROBOT = [sys.executable, "-m", "frobot.bridge.cli"]
FIGURE8 = ROOT / "scenarios" / "land" / "figure8.yaml"
SPEED = ROOT / "scenarios" / "faults" / "kill_restart_speed.yaml"
SHORT = ["--set", "checks=[]", "--set", "plots=[]", "--quiet"]
LAND = [a for r in ("motor", "speed", "steering") for a in ("--set", f"controllers.{r}.host=land")]
PAIR = [a for r in ("motor", "speed") for a in ("--set", f"controllers.{r}.host=pair")]


def frobot(*args, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run(FROBOT + [str(a) for a in args], capture_output=True, text=True, cwd=ROOT, timeout=timeout)


def start(*args, env=None) -> subprocess.Popen:
    return subprocess.Popen(
        [str(a) for a in args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )


def summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


def test_one_host_and_two_hosts_give_the_bytes_of_one_process_per_role(tmp_path):
    """figure8 for 3 s (motor 1 ms, steering 10 ms, speed 20 ms: ticks with one, two and three
    roles due): one host for all three, and motor + speed on one host with steering alone."""
    runs = {
        "apart": [],
        "one_host": LAND,
        "two_hosts": PAIR,
    }
    for name, sets in runs.items():
        r = frobot("run", FIGURE8, "--out", tmp_path / name, "--set", "duration=3", *SHORT, *sets)
        assert r.returncode == 0, r.stderr
    csv = {name: (tmp_path / name / "timeseries.csv").read_bytes() for name in runs}
    assert len(csv["apart"].splitlines()) == 1 + 301  # the header, t = 0 .. 3 s every 10 ms
    assert csv["one_host"] == csv["apart"] and csv["two_hosts"] == csv["apart"]
    pids = {
        name: {r: summary(tmp_path / name)["hosts"][r]["pid"] for r in ("motor", "speed", "steering")} for name in runs
    }
    assert len(set(pids["apart"].values())) == 3  # positive control: three processes
    assert len(set(pids["one_host"].values())) == 1
    assert pids["two_hosts"]["motor"] == pids["two_hosts"]["speed"] != pids["two_hosts"]["steering"]
    impls = {r: summary(tmp_path / "one_host")["hosts"][r]["impl"] for r in ("motor", "speed", "steering")}
    assert impls == {"motor": "pid", "speed": "fuzzy_pid", "steering": "ccd_pd"}


def test_the_bridge_sends_one_message_a_tick_per_host_and_gets_one_reply(tmp_path):
    """`frobot bridge` and `frobot controller motor,speed,steering --impl ...`, with a spy on the
    run's input and command keys: one input message and one command per tick, on the host's keys,
    none on the roles' own."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / "out"
    counts: Counter[str] = Counter()
    lock = threading.Lock()

    def count(sample: zenoh.Sample) -> None:
        with lock:
            counts[str(sample.key_expr).split("/", 2)[2]] += 1

    bridge = start(*FROBOT, "bridge", FIGURE8, "--out", out, "--run-id", "spied", "--listen", endpoint,
                   "--set", "duration=0.5", *SHORT, *LAND)  # fmt: skip
    with zenoh.open(config(connect=[endpoint])) as spy:
        subs = [spy.declare_subscriber(f"frobot/spied/{k}/**", count) for k in ("in", "cmd")]
        host = start(*FROBOT, "controller", "motor,speed,steering", "--impl", "pid,fuzzy_pid,ccd_pd",
                     "--run-id", "spied", "--connect", endpoint, "--quiet")  # fmt: skip
        try:
            assert bridge.wait(timeout=180) == 0, bridge.stderr.read()
            assert host.wait(timeout=30) == 0, host.stderr.read()
        finally:
            for p in (bridge, host):
                if p.poll() is None:
                    p.kill()
        time.sleep(0.2)
        for s in subs:
            s.undeclare()
    ticks = summary(out)["timing"]["exchanges"]
    assert ticks == 500  # the motor is due every tick of 0.5 s
    assert set(counts) == {"in/land", "cmd/land"}, counts  # nothing on the roles' own keys
    # one a tick each way, never one more; the spy's copy of one may be dropped on a loaded
    # machine (Zenoh drops for a slow subscriber rather than hold the publisher: 499 seen once)
    assert ticks - 5 <= counts["in/land"] <= ticks and ticks - 5 <= counts["cmd/land"] <= ticks, counts
    assert len({summary(out)["hosts"][r]["pid"] for r in ("motor", "speed", "steering")}) == 1


def test_a_killed_host_is_restarted_and_every_role_replayed_identically(tmp_path):
    """kill_restart_speed with motor and speed in one host: the kill takes both roles down, the
    restarted host is replayed each role's inputs, the numbers are those of the clean run."""
    r = frobot("run", SPEED, "--out", tmp_path / "faulty", "--quiet", *PAIR)
    c = frobot(
        "run", SPEED, "--out", tmp_path / "clean", "--quiet", "--transport", "inproc", "--set", "faults.inject=[]"
    )
    assert c.returncode == 0, c.stderr
    assert r.returncode == 0, r.stderr
    s = summary(tmp_path / "faulty")
    (fault,) = s["faults"]
    assert fault["kind"] == "left" and fault["recovered"] and fault["role"] in ("motor", "speed")
    assert "host pair: motor, speed" in fault["detail"] and fault["replayed_ticks"] > 0
    assert abs(fault["time"] - 3.0) < 1e-9
    clean, faulty = (tmp_path / n / "timeseries.csv" for n in ("clean", "faulty"))
    assert faulty.read_bytes() == clean.read_bytes()


def _bad_speed_run(tmp_path: Path, omega: float, name: str, *host: str) -> tuple[int, dict, str]:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / name
    bridge = start(*FROBOT, "bridge", SPEED, "--out", out, "--run-id", name, "--listen", endpoint,
                   "--set", "duration=1", "--set", "faults.inject=[]", *SHORT, *PAIR)  # fmt: skip
    client = start(sys.executable, ROOT / "tests/clients/bad_speed_host.py", name, endpoint, omega, *host,
                   env={**os.environ, "PYTHONPATH": str(ROOT)})  # fmt: skip
    try:
        rc = bridge.wait(timeout=180)
        client.wait(timeout=30)
    finally:
        for p in (bridge, client):
            if p.poll() is None:
                p.kill()
    return rc, summary(out), bridge.stderr.read()


def test_a_value_out_of_range_is_a_fault_of_the_role_that_sent_it(tmp_path):
    """One host of motor (the PID) and speed (an outside implementation): speed asks for 10
    rad/s (its range is [0, 6]): a `rejected` fault of speed, not of motor or the host, the safe
    state and exit 1. Positive control: the same host asking for 1 rad/s runs through."""
    rc, s, err = _bad_speed_run(tmp_path, 1.0, "good")
    assert rc == 0 and s["faults"] == [], err
    rc, s, err = _bad_speed_run(tmp_path, 10.0, "bad")
    assert rc == 1, err
    (fault,) = s["faults"]
    assert fault["role"] == "speed" and fault["kind"] == "rejected" and "omega_in" in fault["detail"]
    assert fault["tick"] == 0
    # the motor, first in the host's reply, gives 10**400 (its host cannot encode it): the motor's
    # fault, not the last role's (before: speed was blamed, as the search found no value not Real)
    rc, s, err = _bad_speed_run(tmp_path, 1.0, "huge", "huge_motor")
    (fault,) = s["faults"]
    assert (rc, fault["role"], fault["kind"], fault["tick"]) == (1, "motor", "rejected", 300), (fault, err)


def test_a_process_grouped_otherwise_than_the_scenario_says_is_refused(tmp_path):
    """The scenario puts motor and speed on host `pair`: a process for motor alone exits 2 and
    says what to start (positive control: the tests above, where the grouping agrees)."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    bridge = start(*FROBOT, "bridge", SPEED, "--out", tmp_path / "out", "--run-id", "grouped", "--listen", endpoint,
                   "--set", "faults.inject=[]", "--set", "faults.start_timeout=20", *SHORT, *PAIR)  # fmt: skip
    try:
        r = frobot("controller", "motor", "--impl", "pid", "--run-id", "grouped", "--connect", endpoint, "--wait", "20")
    finally:
        bridge.kill()
        bridge.wait()
    assert r.returncode == 2
    assert "puts motor on host 'pair' (motor, speed)" in r.stderr and "frobot controller motor,speed" in r.stderr


def test_real_time_with_one_host_reports_every_role(tmp_path):
    r = frobot("run", FIGURE8, "--out", tmp_path, "--realtime", "--set", "duration=1.5", *SHORT, *LAND)
    s = summary(tmp_path)
    rt = s["realtime_stats"]
    assert set(rt["deadline_misses"]) == {"motor", "speed", "steering"}
    assert rt["requests"]["motor"] == 1500
    # on a loaded machine a role may answer late too often (faults.miss_limit): then, and only then, no pass
    late = late_roles(s)
    kinds = [(role, "overrun" if role == "bridge" else "deadline_misses") for role in late]
    assert [(f["role"], f["kind"]) for f in s["faults"]] == kinds
    assert r.returncode == (1 if late else 0), (r.stdout, rt)


def test_host_names_and_controller_lists_are_checked_before_anything_runs(tmp_path):
    r = frobot("run", FIGURE8, "--out", tmp_path / "x", "--set", "controllers.speed.host=steering")
    assert r.returncode == 2 and "controllers.speed.host: a host name that is not a role's" in r.stderr
    r = frobot("run", FIGURE8, "--out", tmp_path / "y", "--set", "controllers.speed.host=no/slash")
    assert r.returncode == 2 and "controllers.speed.host" in r.stderr
    r = frobot("controller", "motor,speed", "--impl", "pid", "--wait", "1")
    assert r.returncode == 2 and "one implementation per role" in r.stderr
    r = frobot("controller", "motor,speed", "--impl", "pid,pid", "--param", "kp=1", "--wait", "1")
    assert r.returncode == 2 and "ROLE.NAME=VALUE" in r.stderr
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_the_host_bench_measures_every_layout_beside_the_raw_round_trip():
    """bench/exchange_host.py (frobot bench's exchange_host_us), short: every layout over real
    processes, interleaved in rounds with the raw round trip of the same run, each process's CPU
    (a smoke test: the figures are read in docs/performance.md, not asserted)."""
    from frobot.bench.exchange_host import LAYOUTS, exchange_host

    r = exchange_host(count=200, repeats=2, chunk=50, warmup=20)
    assert set(r["over_raw"]) == set(LAYOUTS) == {"1x1", "1x4", "2x2", "4x1"}
    assert r["rounds"] == 8 and len(r["raw_rtt_runs_us"]) == 2 and all(len(r[f"{n}_runs_us"]) == 2 for n in LAYOUTS)
    for name in LAYOUTS:  # the mean over all its exchanges lies between its repeats' means
        assert min(r[f"{name}_runs_us"]) - 1e-9 <= r[name] <= max(r[f"{name}_runs_us"]) + 1e-9
        assert r[name] > 0 and r["over_raw"][name] > 0
    assert [len(r[f"{name}_cpu_us"]["hosts"]) for name in ("1x4", "2x2", "4x1")] == [1, 2, 4]
    assert r["raw_rtt_us"] > 0 and len(r["load_average"]) == 2


def test_the_replay_history_stays_bounded_through_send_and_gather_as_through_exchange():
    """A lockstep loop of send + gather (as the bridge's fault recovery runs it) writes a host's
    replay history to its file as exchange does, while it waits for the replies: what is kept in
    memory stays under the history's 64 kB (with four roles' 1.2 kB messages; gather once kept
    them all), and every answered message is kept. A real four-role host process."""
    import zenoh

    from frobot.bench.exchange_host import LAYOUTS, _Layout
    from frobot.bridge.run import stop_processes
    from frobot.controllers import net

    endpoint = f"tcp/127.0.0.1:{net.free_tcp_port()}"
    with zenoh.open(net.config(listen=[endpoint], low_latency=True)) as session:
        layout = _Layout(session, endpoint, "1x4", LAYOUTS["1x4"])
        try:
            link, roles = layout.link, layout.roles
            history = link.history["h0"]
            for k in range(300):  # the control: exchange
                link.exchange(roles, k, k * 1e-3, 5.0)
            assert len(history) == 300 and history._written > 0 and history._buffered < history.BUFFER_BYTES
            written = history._written
            for k in range(300, 600):
                link.send(roles, k, k * 1e-3)
                link.gather(roles, k, 5.0)
            assert len(history) == 600 and history._written > written and history._buffered < history.BUFFER_BYTES
        finally:
            layout.link.close()
            stop_processes(layout.procs)
