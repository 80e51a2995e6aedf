"""Deployment: the compose file, and runs spread over hosts (network namespaces) that give the
same bytes as one machine."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from frobot.bridge import netns
from frobot.bridge.run import stop_processes

ROOT = Path(__file__).resolve().parents[1]
FROBOT = [sys.executable, "-m", "frobot.bridge.cli"]


def one_machine_reference(tmp_path: Path, base: str, transport: str = "inproc", **changes) -> tuple[Path, Path]:
    """A short variant of a shipped scenario and its single-machine results: (scenario, results).
    Fails (never skips) where namespace hosts cannot be made: CI runs these as root."""
    why = netns.available()
    if why:
        pytest.fail(f"network namespace hosts: {why}")
    scenario = tmp_path / "short.yaml"
    data = yaml.safe_load((ROOT / "scenarios" / base).read_text())
    data.update(checks=[], **changes)
    scenario.write_text(yaml.safe_dump(data))
    local = tmp_path / "local"
    r = subprocess.run(
        FROBOT + ["run", str(scenario), "--out", str(local), "--quiet", "--transport", transport], cwd=ROOT
    )
    assert r.returncode == 0
    return scenario, local


def compose_config(**env: str) -> dict:
    r = subprocess.run(
        ["docker-compose", "-f", str(ROOT / "docker-compose.yml"), "--profile", "land", "--profile", "water", "config"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={k: v for k, v in os.environ.items() if k not in ("SCENARIO", "BASE_IMAGE")} | env,
    )
    assert r.returncode == 0, r.stderr
    return yaml.safe_load(r.stdout)


def test_compose_file_is_valid_and_has_every_service():
    """The file as compose reads it (tests/test_compose.py runs it on a real engine)."""
    if shutil.which("docker-compose") is None:
        pytest.fail("docker-compose is needed (Debian's package; .ci/run installs it)")
    config = compose_config(SCENARIO="scenarios/land/figure8.yaml", MOTOR_IMPL="ff_pd")
    assert set(config["services"]) == {
        "router",
        "plant",
        "motor",
        "speed",
        "steering",
        "fins",
        "plant-land",
        "land",
        "dask-scheduler",
        "dask-worker",
    }  # plant-land and land: profile land-host; the last two: profile sweep
    assert "scenarios/land/figure8.yaml" in config["services"]["plant"]["command"]
    assert "ff_pd" in config["services"]["motor"]["command"]  # swapping an implementation is one variable
    land = config["services"]["land"]["command"]  # the land roles in one process, as its plant tells the scenario
    assert land[1:4] == ["motor,speed,steering", "--impl", "ff_pd,fuzzy_pid,ccd_pd"]
    assert all(f"controllers.{r}.host=land" in config["services"]["plant-land"]["command"] for r in land[1].split(","))
    for name, service in config["services"].items():
        if name not in ("router", "dask-scheduler", "dask-worker"):
            assert "tcp/router:7447" in service["command"]
        assert service["image"] == "frobot:latest"
        assert service["build"]["args"] == {"BASE_IMAGE": "python:3.11-slim"}  # the Dockerfile's default
    assert compose_config()["services"]["plant"]["command"][1] == "scenarios/land/constant_swing.yaml"
    local = compose_config(BASE_IMAGE="frobot-base:bookworm")
    assert {s["build"]["args"]["BASE_IMAGE"] for s in local["services"].values()} == {"frobot-base:bookworm"}


def test_run_across_three_hosts_is_byte_identical_to_one_machine(tmp_path):
    scenario, local = one_machine_reference(tmp_path, "land/figure8.yaml", transport="zenoh", duration=3.0)

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    with netns.hosts(["router", "plant", "robot"], prefix=f"fb{os.getpid() % 10000}") as ip:
        prefix = f"fb{os.getpid() % 10000}"
        endpoint = f"tcp/{ip['router']}:7447"
        procs = [
            subprocess.Popen(
                netns.cmd("router", FROBOT + ["router", "--listen", endpoint, "--quiet"], prefix), cwd=ROOT, env=env
            )
        ]
        try:
            out = tmp_path / "spread"
            bridge = subprocess.Popen(
                netns.cmd(
                    "plant",
                    FROBOT
                    + ["bridge", str(scenario), "--run-id", "lab", "--connect", endpoint, "--out", str(out), "--quiet"],
                    prefix,
                ),
                cwd=ROOT,
                env={**env, "FROBOT_HOST": "plant-host"},
                stderr=subprocess.PIPE,
                text=True,
            )
            for role, impl in (("motor", "pid"), ("speed", "fuzzy_pid"), ("steering", "ccd_pd")):
                procs.append(
                    subprocess.Popen(
                        netns.cmd(
                            "robot",
                            FROBOT
                            + ["controller", role, "--impl", impl, "--run-id", "lab", "--connect", endpoint, "--quiet"],
                            prefix,
                        ),
                        cwd=ROOT,
                        env={**env, "FROBOT_HOST": "robot-host"},
                    )
                )
            assert bridge.wait(timeout=300) == 0, bridge.stderr.read()
        finally:
            stop_processes(procs, grace=0)
        assert (out / "timeseries.csv").read_bytes() == (local / "timeseries.csv").read_bytes()
        hosts = json.loads((out / "summary.json").read_text())["hosts"]
        assert hosts["plant"]["host"] == "plant-host"
        for role in ("motor", "speed", "steering"):
            assert hosts[role]["host"] == "robot-host" and hosts[role]["address"] == ip["robot"]


def test_secured_run_across_hosts_mutual_tls_and_access_control(tmp_path):
    """Router, plant and robot hosts linked by mutual TLS with the router's access control: the
    run is byte-identical to one machine; a client whose certificate is not from our CA cannot
    join; a client with a valid certificate of another role (steering) that serves a forged
    motor config and info and holds the motor's liveliness token from before the motor starts
    fools nobody (the bridge waits for the real motor, summary.json names its host), reads none
    of the motor's messages, and cannot get motor commands to the bridge."""
    scenario, local = one_machine_reference(tmp_path, "land/constant_swing.yaml", duration=4.0)

    prefix = f"fs{os.getpid() % 10000}"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    with netns.hosts(["router", "plant", "robot"], prefix=prefix) as ip:
        certs = tmp_path / "certs"
        r = subprocess.run(
            FROBOT
            + [
                "certs",
                "--out",
                str(certs),
                "--router-listen",
                f"tls/{ip['router']}:7448",
                "--router-connect",
                f"tls/{ip['router']}:7448",
                "--host",
                ip["router"],
            ],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
        assert r.returncode == 0, r.stderr
        # an outsider: a motor certificate that another CA signed
        outsider = tmp_path / "outsider"
        r = subprocess.run(
            FROBOT
            + [
                "certs",
                "--out",
                str(outsider),
                "--router-listen",
                f"tls/{ip['router']}:7448",
                "--router-connect",
                f"tls/{ip['router']}:7448",
                "--host",
                ip["router"],
            ],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
        assert r.returncode == 0, r.stderr

        def start(host, args, **kw):
            return subprocess.Popen(
                netns.cmd(host, args, prefix), cwd=ROOT, env={**env, **kw.pop("extra_env", {})}, **kw
            )

        procs = [start("router", FROBOT + ["router", "--zenoh-config", str(certs / "router/router.json5"), "--quiet"])]
        try:
            forger = start(
                "robot",
                [
                    sys.executable,
                    str(ROOT / "tests/clients/forger.py"),
                    "sec",
                    str(certs / "steering/steering.json5"),
                    "40",
                ],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            assert "holding" in forger.stderr.readline()
            out = tmp_path / "secured"
            bridge = start(
                "plant",
                FROBOT
                + [
                    "bridge",
                    str(scenario),
                    "--run-id",
                    "sec",
                    "--zenoh-config",
                    str(certs / "plant/plant.json5"),
                    "--out",
                    str(out),
                    "--quiet",
                ],
                stderr=subprocess.PIPE,
                text=True,
                extra_env={"FROBOT_HOST": "plant-host"},
            )
            intruder = start(
                "robot",
                FROBOT
                + [
                    "controller",
                    "motor",
                    "--impl",
                    "pid",
                    "--run-id",
                    "sec",
                    "--wait",
                    "5",
                    "--zenoh-config",
                    str(outsider / "motor/motor.json5"),
                    "--quiet",
                ],
                stderr=subprocess.PIPE,
                text=True,
            )
            assert intruder.wait(timeout=60) == 1  # its TLS handshake fails: it never reaches the bridge
            assert "cannot open a Zenoh session" in intruder.stderr.read()
            time.sleep(2.0)
            assert not (out / "timeseries.csv").exists()  # the forged token did not start the run
            procs.append(
                start(
                    "robot",
                    FROBOT
                    + [
                        "controller",
                        "motor",
                        "--impl",
                        "pid",
                        "--run-id",
                        "sec",
                        "--zenoh-config",
                        str(certs / "motor/motor.json5"),
                        "--quiet",
                    ],
                    extra_env={"FROBOT_HOST": "robot-host"},
                )
            )
            csv = out / "timeseries.csv"
            while not (csv.exists() and len(csv.read_text().splitlines()) > 100):
                assert bridge.poll() is None, bridge.stderr.read()
                time.sleep(0.05)
            # valid certificate, wrong role: the router drops its motor commands
            rogue = subprocess.run(
                netns.cmd(
                    "robot",
                    [
                        sys.executable,
                        str(ROOT / "tests/clients/garbage_client.py"),
                        "-",
                        "sec",
                        "motor",
                        "3",
                        str(certs / "steering/steering.json5"),
                    ],
                    prefix,
                ),
                cwd=ROOT,
                env=env,
                capture_output=True,
                text=True,
                timeout=60,
            )
            assert rogue.returncode == 0, rogue.stderr
            assert bridge.wait(timeout=300) == 0, bridge.stderr.read()
            forger.terminate()
            read, _ = forger.communicate(timeout=30)
        finally:
            stop_processes(procs, grace=0)
        summary = json.loads((out / "summary.json").read_text())
        assert summary["rejected_total"] == 0  # none of the 30 rogue commands got through
        assert summary["hosts"]["motor"]["host"] == "robot-host"  # not "forged-host"
        assert json.loads(read) == {"inputs": 0, "commands": 0}  # it read nothing of the motor's
        assert (out / "timeseries.csv").read_bytes() == (local / "timeseries.csv").read_bytes()  # not kp = 0


def test_link_cut_declared_in_the_scenario_is_survived_with_identical_results(tmp_path):
    """scenarios/faults/link_cut.yaml under `frobot run --netns`: the motor host's link goes down
    for 1.5 s mid-run (policy wait, reply_timeout 0.5 s); the bridge notices by the deadline,
    keeps asking, and goes on when the link is back: the numbers of the run without the cut."""
    why = netns.available()
    if why:
        pytest.fail(f"network namespace hosts: {why}")
    scenario = ROOT / "scenarios" / "faults" / "link_cut.yaml"
    out, clean = tmp_path / "cut", tmp_path / "clean"
    r = subprocess.run(
        FROBOT + ["run", str(scenario), "--netns", "--out", str(out), "--quiet"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert (
        subprocess.run(
            FROBOT
            + [
                "run",
                str(scenario),
                "--transport",
                "inproc",
                "--set",
                "faults.inject=[]",
                "--out",
                str(clean),
                "--quiet",
            ],
            cwd=ROOT,
        ).returncode
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    (cut,) = summary["faults"]  # one fault, asked again while the link was down
    # a 1.5 s cut, a 0.5 s deadline: asked again at least once (each wait lasts 0.5 s or more, on a
    # loaded machine more: one retry may span the rest of the cut)
    assert cut["kind"] == "deadline" and cut["recovered"] and cut["retries"] >= 1, cut
    assert summary["hosts"]["motor"]["host"] == "motor-host" and summary["hosts"]["plant"]["host"] == "plant-host"
    assert (out / "timeseries.csv").read_bytes() == (clean / "timeseries.csv").read_bytes()
    assert "fr" not in subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout  # cleaned up


def test_cut_without_hosts_is_refused(tmp_path):
    r = subprocess.run(
        FROBOT + ["run", str(ROOT / "scenarios/faults/link_cut.yaml"), "--out", str(tmp_path / "x")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and "a cut needs hosts to cut: `frobot run --netns`" in r.stderr
