"""Security (docs/security.md): the router's per-role access control, what a controller does with
hostile input, and that nothing listens beyond loopback unless asked. The network cases run
across namespace hosts (as root, like CI); every negative check has its positive control."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time

import pytest
import zenoh

from frobot.bridge import netns
from frobot.bridge.run import stop_processes
from test_deployment import FROBOT, ROOT, one_machine_reference

ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def _start(prefix, host, args, **kw):
    return subprocess.Popen(netns.cmd(host, args, prefix), cwd=ROOT, env=kw.pop("env", ENV), **kw)


def _listeners(prefix: str, host: str) -> list[str]:
    """Local addresses of every listening TCP socket on a namespace host."""
    out = subprocess.run(netns.cmd(host, ["ss", "-ltnH"], prefix), capture_output=True, text=True).stdout
    return [line.split()[3] for line in out.splitlines() if line.strip()]


# (operation, the certificate it belongs to, the certificate that would be fooled)
OPERATIONS = [
    ("serve_config", "plant", "motor"),
    ("serve_info", "motor", "plant"),
    ("alive_token", "motor", "plant"),
    ("bridge_token", "plant", "motor"),
    ("serve_plant", "plant", "plant"),
    ("put_inputs", "plant", "motor"),
    ("put_command", "motor", "plant"),
    ("read_inputs", "motor", "plant"),
]


def test_each_certificate_may_do_only_its_own_part(tmp_path):
    """With the steering certificate, none of another part's operations goes through (a forged
    config, info, liveliness token, bridge token, inputs, commands, or reading the motor's
    inputs); with the right certificate every one does, seen by the part it would fool."""
    why = netns.available()
    if why:
        pytest.fail(f"network namespace hosts: {why}")
    prefix = f"fa{os.getpid() % 10000}"
    with netns.hosts(["router", "robot"], prefix=prefix) as ip:
        certs = tmp_path / "certs"
        endpoint = f"tls/{ip['router']}:7448"
        subprocess.run(
            FROBOT
            + [
                "certs",
                "--out",
                str(certs),
                "--router-listen",
                endpoint,
                "--router-connect",
                endpoint,
                "--host",
                ip["router"],
            ],
            cwd=ROOT,
            check=True,
            capture_output=True,
        )
        router = _start(
            prefix, "router", FROBOT + ["router", "--zenoh-config", str(certs / "router/router.json5"), "--quiet"]
        )
        try:
            time.sleep(1.0)
            seen = {}
            for op, owner, fooled in OPERATIONS:
                for actor in ("steering", owner):
                    r = subprocess.run(
                        netns.cmd(
                            "robot",
                            [
                                sys.executable,
                                str(ROOT / "tests/clients/acl_probe.py"),
                                "acl",
                                op,
                                str(certs / actor / f"{actor}.json5"),
                                str(certs / fooled / f"{fooled}.json5"),
                            ],
                            prefix,
                        ),
                        cwd=ROOT,
                        env=ENV,
                        capture_output=True,
                        text=True,
                        timeout=60,
                    )
                    assert r.returncode == 0, r.stderr
                    seen[(op, actor)] = json.loads(r.stdout.splitlines()[-1])[op]
        finally:
            stop_processes([router], grace=0)
    assert {op: seen[(op, "steering")] for op, _, _ in OPERATIONS} == {op: False for op, _, _ in OPERATIONS}
    assert {op: seen[(op, owner)] for op, owner, _ in OPERATIONS} == {op: True for op, _, _ in OPERATIONS}


def test_certificates_keep_the_ca_key_apart_and_take_ipv6_addresses(tmp_path):
    from cryptography import x509

    out = tmp_path / "certs"
    r = subprocess.run(
        FROBOT
        + [
            "certs",
            "--out",
            str(out),
            "--router-listen",
            "tls/[::]:7448",
            "--router-connect",
            "tls/[fd00::1]:7448",
            "--host",
            "fd00::1",
            "--host",
            "[fd00::2]",
            "--host",
            "lab.example",
            "--host",
            "10.0.0.5",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (out / "ca").iterdir()) == ["ca.key", "ca.pem"]
    for part in ("router", "plant", "motor", "speed", "steering", "fins"):
        files = sorted(p.name for p in (out / part).iterdir())
        assert files == sorted(["ca.pem", f"{part}.key", f"{part}.pem", f"{part}.json5"])  # no CA key
        assert (out / part / f"{part}.key").stat().st_mode & 0o777 == 0o600
        assert str(out / "ca") not in (out / part / f"{part}.json5").read_text()
    assert (out / "ca" / "ca.key").stat().st_mode & 0o777 == 0o600
    cert = x509.load_pem_x509_certificate((out / "motor" / "motor.pem").read_bytes())
    san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    ips = {str(a) for a in san.get_values_for_type(x509.IPAddress)}
    assert {"fd00::1", "fd00::2", "10.0.0.5", "127.0.0.1", "::1"} <= ips
    assert "lab.example" in san.get_values_for_type(x509.DNSName)
    assert not any(":" in n for n in san.get_values_for_type(x509.DNSName))  # no address taken for a name
    ca = x509.load_pem_x509_certificate((out / "ca" / "ca.pem").read_bytes())
    cert.verify_directly_issued_by(ca)


@pytest.mark.parametrize(
    "args, expected",
    [
        (["--router-connect", "foo"], "--router-connect: 'foo': expected PROTOCOL/HOST:PORT"),
        (["--router-listen", "tcp/0.0.0.0:7448"], "expected a tls/HOST:PORT endpoint"),
        (["--router-listen", "tls/0.0.0.0"], "the port 0..65535"),
        (["--host", "a/b"], "--host: 'a/b': expected a host name or an IP address"),
        (["--host", ""], "--host: '': expected a host name"),
    ],
)
def test_certs_refuse_endpoints_and_hosts_that_cannot_work(tmp_path, args, expected):
    """Refused before anything is written (the positive control, a good set, is the test below)."""
    r = subprocess.run(
        FROBOT + ["certs", "--out", str(tmp_path / "c"), *args], cwd=ROOT, capture_output=True, text=True
    )
    assert r.returncode == 2 and expected in r.stderr, r.stderr
    assert not (tmp_path / "c").exists()


def test_certs_keep_an_existing_ca_unless_forced(tmp_path):
    out = tmp_path / "certs"
    make = FROBOT + ["certs", "--out", str(out)]
    first = subprocess.run(make, cwd=ROOT, capture_output=True, text=True)
    assert first.returncode == 0, first.stderr  # positive control: an empty folder takes a set
    ca_key = (out / "ca" / "ca.key").read_bytes()
    motor = (out / "motor" / "motor.pem").read_bytes()

    again = subprocess.run(make, cwd=ROOT, capture_output=True, text=True)
    assert again.returncode == 2
    assert str(out / "ca" / "ca.key") in again.stderr and "--force" in again.stderr
    assert (out / "ca" / "ca.key").read_bytes() == ca_key  # nothing replaced
    assert (out / "motor" / "motor.pem").read_bytes() == motor

    forced = subprocess.run(make + ["--force"], cwd=ROOT, capture_output=True, text=True)
    assert forced.returncode == 0, forced.stderr
    assert (out / "ca" / "ca.key").read_bytes() != ca_key


def _port_of(pid: int) -> int:
    """The loopback port a process listens on."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        out = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True).stdout
        for line in out.splitlines():
            if f"pid={pid}," in line:
                return int(line.split()[3].rsplit(":", 1)[1])
        time.sleep(0.1)
    raise AssertionError(f"process {pid} never listened")


def test_hostile_inputs_to_a_controller_are_rejected_counted_and_change_nothing(tmp_path):
    """`frobot run` (its low-latency loopback network): a plain client on the bridge's port sends
    the motor controller empty, 0-row replay, stale, future, foreign-session, NaN, malformed,
    oversized messages and a 50 kB one, in 3 rounds. The controller rejects each by category and
    says so in its info reply; the link stays up (no fault); the results are those of the clean
    run; the bridge does not take the motor's own checks for a second motor.

    Once in CI a whole round went uncounted, with the rounds sent back to back and the counts
    read at the end: a put Zenoh dropped on the way (its default for a put under congestion),
    or a run that had ended (a 0.3 s run passed those checks after its last tick). Now the
    puts block, each round must be counted before the next, and the run must tick after the
    last; a failure says which round and when."""
    scenario, reference = one_machine_reference(tmp_path, "land/constant_swing.yaml", duration=10.0)
    out = tmp_path / "attacked"
    run = subprocess.Popen(
        FROBOT + ["run", str(scenario), "--out", str(out), "--run-id", "attacked", "--quiet"],
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        port = _port_of(run.pid)  # (the injector waits for the motor's first input itself)
        r = subprocess.run(
            [sys.executable, str(ROOT / "tests/clients/input_injector.py"), f"tcp/127.0.0.1:{port}", "attacked", "3"],
            cwd=ROOT,
            env=ENV,
            capture_output=True,
            text=True,
            timeout=120,
        )
        if r.returncode != 0:
            run.kill()
            pytest.fail(f"the injector: {r.stderr}\nthe run (exit {run.wait()}): {run.communicate()[1]}")
        report = json.loads(r.stdout)
        run_err = run.communicate(timeout=300)[1]
        assert run.returncode == 0, run_err
        # the foreign session makes the motor look for a new bridge run: it is not a second motor
        # (the control, where a second one asks: test_trust, a second process for a served role)
        assert "a second process asked" not in run_err, run_err
        # each round counted in full, while the run still ticked (else the rounds say when not)
        assert [x["counted"] for x in report["rounds"]] == [12, 24, 36], report["rounds"]
        assert report["ticking_after"], "the run ended before the last round: no attack during it"
    finally:
        stop_processes([run], grace=0)
    # every one, by category; of the 50 kB messages, those Zenoh delivers are rejected as oversize
    # (how many it delivers whole over the 32 kB batches varies, 0 to 3 seen; none closes the link:
    # no fault and identical results, below)
    got = dict(report["info"]["rejected"])
    assert 3 <= got.pop("oversize", 0) <= 6  # the 3 of 30.5 kB always, and up to 3 of 50 kB
    assert got == {k: n for k, n in report["sent"].items() if k != "oversize"}
    assert report["sent"]["oversize"] == 3 and sum(got.values()) == 3 * 12
    summary = json.loads((out / "summary.json").read_text())
    assert summary["faults"] == [] and summary["rejected_total"] == 0
    assert (out / "timeseries.csv").read_bytes() == (reference / "timeseries.csv").read_bytes()


def test_every_configuration_we_write_has_shared_memory_off(tmp_path):
    """Zenoh's shared memory loses messages over 3 kB without a word (frobot.controllers.net.config
    says how): off in each of our configurations, the generated secured ones too. The positive
    control is Zenoh's own default, which has it on."""
    from frobot.controllers.net import config

    assert json.loads(zenoh.Config().get_json("transport/shared_memory/enabled")) is True
    for kw in ({}, {"listen": ["tcp/127.0.0.1:7447"]}, {"connect": ["tcp/127.0.0.1:7447"]}, {"low_latency": True}):
        assert json.loads(config(**kw).get_json("transport/shared_memory/enabled")) is False, kw
    subprocess.run(FROBOT + ["certs", "--out", str(tmp_path / "c")], cwd=ROOT, check=True, capture_output=True)
    files = sorted((tmp_path / "c").glob("*/*.json5"))
    assert len(files) >= 6
    for f in files:
        conf = zenoh.Config.from_file(str(f))
        assert json.loads(conf.get_json("transport/shared_memory/enabled")) is False, f


def test_nothing_listens_beyond_loopback_unless_asked(tmp_path):
    """On host `lab`: `frobot run` listens only on loopback (its controllers not at all), and so do
    `frobot router` and `frobot bridge` by default: a controller on host `robot` cannot reach
    them. The positive control: the same bridge with `--listen tcp/0.0.0.0:7447` is reached and
    the run completes."""
    scenario, reference = one_machine_reference(tmp_path, "land/constant_swing.yaml", duration=1.0)
    prefix = f"fl{os.getpid() % 10000}"
    with netns.hosts(["lab", "robot"], prefix=prefix) as ip:
        procs = []
        try:
            run = _start(
                prefix,
                "lab",
                FROBOT + ["run", str(scenario), "--out", str(tmp_path / "run"), "--quiet", "--set", "duration=30"],
            )
            procs.append(run)
            deadline = time.monotonic() + 120
            while not (tmp_path / "run" / "timeseries.csv").exists():  # the controllers are up
                assert time.monotonic() < deadline and run.poll() is None
                time.sleep(0.1)
            listening = _listeners(prefix, "lab")
            assert listening and all(a.startswith("127.0.0.1:") for a in listening), listening
            assert len(listening) == 1  # the bridge's; the controller only connects
            stop_processes([run], grace=0)

            router = _start(prefix, "lab", FROBOT + ["router", "--quiet"])
            bridge = _start(
                prefix,
                "lab",
                FROBOT
                + [
                    "bridge",
                    str(scenario),
                    "--run-id",
                    "lo",
                    "--quiet",
                    "--listen",
                    "tcp/127.0.0.1:7450",
                    "--out",
                    str(tmp_path / "lo"),
                ],
            )
            procs += [router, bridge]
            deadline = time.monotonic() + 60
            while len(_listeners(prefix, "lab")) < 2 and time.monotonic() < deadline:  # both up (slow when loaded)
                time.sleep(0.1)
            assert sorted(_listeners(prefix, "lab")) == ["127.0.0.1:7447", "127.0.0.1:7450"]
            for port in (7447, 7450):
                r = subprocess.run(
                    netns.cmd(
                        "robot",
                        FROBOT
                        + [
                            "controller",
                            "motor",
                            "--impl",
                            "pid",
                            "--run-id",
                            "lo",
                            "--connect",
                            f"tcp/{ip['lab']}:{port}",
                            "--wait",
                            "3",
                        ],
                        prefix,
                    ),
                    cwd=ROOT,
                    env=ENV,
                    capture_output=True,
                    text=True,
                    timeout=60,
                )
                assert r.returncode == 1 and "cannot open a Zenoh session" in r.stderr, r.stderr
            stop_processes([router, bridge], grace=0)

            out = tmp_path / "open"
            bridge = _start(
                prefix,
                "lab",
                FROBOT
                + [
                    "bridge",
                    str(scenario),
                    "--run-id",
                    "open",
                    "--quiet",
                    "--listen",
                    "tcp/0.0.0.0:7447",
                    "--out",
                    str(out),
                ],
                stderr=subprocess.PIPE,
                text=True,
            )
            procs.append(bridge)
            motor = subprocess.run(
                netns.cmd(
                    "robot",
                    FROBOT
                    + [
                        "controller",
                        "motor",
                        "--impl",
                        "pid",
                        "--run-id",
                        "open",
                        "--connect",
                        f"tcp/{ip['lab']}:7447",
                    ],
                    prefix,
                ),
                cwd=ROOT,
                env=ENV,
                capture_output=True,
                text=True,
                timeout=120,
            )
            assert bridge.wait(timeout=120) == 0, bridge.stderr.read()
            assert motor.returncode == 0 and "is gone" in motor.stderr, motor.stderr  # ends with the bridge's token
        finally:
            stop_processes(procs, grace=0)
        assert (out / "timeseries.csv").read_bytes() == (reference / "timeseries.csv").read_bytes()


def test_a_controller_ends_with_its_bridge_or_stays_for_the_next_one(tmp_path):
    """Default: the controller exits 0 when the bridge's token goes. With --stay it serves the next
    bridge run on the same run id from a fresh state (new session): identical results both times.
    Each run's summary has the controller as it was in that run: its info of that session (not
    the run before's: the host keeps its token between runs) and only that run's rejections (3
    malformed inputs put during the first run; none in the second). Between the runs it waits
    longer than its --wait (3 s) and stays: --stay waits for the next bridge as long as it takes."""
    from frobot.controllers.net import free_tcp_port

    scenario, reference = one_machine_reference(tmp_path, "land/constant_swing.yaml", duration=30.0)
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    motor = None
    garbage = (
        "import sys, zenoh; from frobot.controllers.net import config, wait_matched\n"
        "with zenoh.open(config(connect=[sys.argv[1]])) as s:\n"
        "    p = s.declare_publisher('frobot/twice/in/motor'); assert wait_matched(p, 10.0)\n"
        "    for _ in range(3): p.put(b'\\x00garbage')\n"
    )
    summaries = []
    try:
        for i in range(2):
            out = tmp_path / f"bridge{i}"
            bridge = subprocess.Popen(
                FROBOT
                + ["bridge", str(scenario), "--run-id", "twice", "--listen", endpoint, "--quiet", "--out", str(out)],
                cwd=ROOT,
                stderr=subprocess.PIPE,
                text=True,
            )
            if motor is None:  # after the bridge: its --wait of 3 s is for the first bridge too
                motor = subprocess.Popen(
                    FROBOT
                    + ["controller", "motor", "--impl", "pid", "--run-id", "twice", "--connect", endpoint]
                    + ["--stay", "--wait", "3"],
                    cwd=ROOT,
                    stderr=subprocess.PIPE,
                    text=True,
                )
            try:
                if i == 0:
                    csv = out / "timeseries.csv"
                    while not (csv.exists() and len(csv.read_text().splitlines()) > 100):
                        assert bridge.poll() is None, bridge.stderr.read()
                        time.sleep(0.05)
                    subprocess.run([sys.executable, "-c", garbage, endpoint], cwd=ROOT, env=ENV, check=True, timeout=60)
                    assert bridge.poll() is None, "run 1 ended before the garbage was put: make it longer"
                assert bridge.wait(timeout=120) == 0, bridge.stderr.read()
            finally:
                stop_processes([bridge], grace=0)
            assert (out / "timeseries.csv").read_bytes() == (reference / "timeseries.csv").read_bytes()
            summaries.append(json.loads((out / "summary.json").read_text()))
            if i == 0:
                time.sleep(7.0)  # no bridge for over twice its --wait
            assert motor.poll() is None  # it stayed
    finally:
        assert motor is not None
        motor.terminate()
        _, err = motor.communicate(timeout=30)
    first, second = (s["hosts"]["motor"] for s in summaries)
    assert "stale" not in first and "stale" not in second, (first, second)
    assert first["session"] != second["session"]
    assert summaries[0]["controller_rejected"] == {"motor": {"malformed": 3}}, summaries[0]["controller_rejected"]
    assert summaries[1]["controller_rejected"] == {} and summaries[1]["controller_rejected_total"] == 0
    sessions = re.findall(r"serving the new bridge run \(session (0x[0-9a-f]+)\)", err)
    assert len(sessions) >= 1 and "is gone" in err and "still waiting (--stay)" in err, err


def test_replies_nested_too_deeply_crash_neither_end(tmp_path):
    """A client on the plain network answers config/motor and info/motor with JSON nested 5000
    deep (Python's parser raises RecursionError, not ValueError) for the whole run: the host
    takes the bridge's config and the bridge its host's info (every reply is taken: with Zenoh's
    default of one per key, the forger's hid the config). Exit 0 and the results of the run
    without that client, byte for byte (the positive control is that run). (Unprintable text in
    a reply that is taken: test_protocol.)"""
    from frobot.controllers.net import free_tcp_port

    scenario, reference = one_machine_reference(tmp_path, "land/constant_swing.yaml", duration=1.0)
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    hostile = (
        "import sys, time, zenoh; from frobot.controllers.net import config\n"
        "deep = '[' * 5000\n"
        "with zenoh.open(config(connect=[sys.argv[1]])) as s:\n"
        "    qs = [s.declare_queryable(f'frobot/deep/{k}/motor', lambda q: q.reply(q.key_expr, deep))\n"
        "          for k in ('config', 'info')]\n"
        "    print('ready', flush=True); time.sleep(float(sys.argv[2]))\n"
    )
    out = tmp_path / "bridge"
    bridge = subprocess.Popen(
        FROBOT + ["bridge", str(scenario), "--run-id", "deep", "--listen", endpoint, "--quiet", "--out", str(out)],
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
    )
    client = subprocess.Popen(
        [sys.executable, "-c", hostile, endpoint, "60"], cwd=ROOT, env=ENV, stdout=subprocess.PIPE, text=True
    )
    motor = None
    try:
        assert client.stdout.readline().strip() == "ready"  # type: ignore[union-attr]
        motor = subprocess.Popen(
            FROBOT + ["controller", "motor", "--impl", "pid", "--run-id", "deep", "--connect", endpoint],
            cwd=ROOT,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert bridge.wait(timeout=120) == 0, bridge.stderr.read()  # type: ignore[union-attr]
        assert motor.wait(timeout=30) == 0, motor.stderr.read()  # type: ignore[union-attr]
    finally:
        stop_processes([p for p in (bridge, client, motor) if p is not None], grace=0)
    assert (out / "timeseries.csv").read_bytes() == (reference / "timeseries.csv").read_bytes()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["hosts"]["motor"]["impl"] == "pid" and "stale" not in summary["hosts"]["motor"]


@pytest.mark.parametrize("scheme", ["tls", "tcp"])
def test_a_session_that_cannot_open_over_tls_says_a_refused_certificate_may_be_why(scheme):
    """An expired certificate, or one of another CA, ends in Zenoh's bare "Unable to connect ...
    Timeout!" (the handshake's refusal is not passed on): over TLS the message now names those
    causes and how to look; over plain TCP it does not (no certificate there)."""
    from frobot.controllers import net

    conf = net.config(connect=[f"{scheme}/127.0.0.1:1"])  # (nothing listens on port 1)
    conf.insert_json5("connect/timeout_ms", "300")
    with pytest.raises(ConnectionError) as e:
        net.open_session(conf)
    assert str(e.value).startswith("cannot open a Zenoh session: Unable to connect"), e.value
    assert ("a certificate the other side refuses" in str(e.value)) == (scheme == "tls"), e.value
