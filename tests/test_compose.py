"""docker compose for real, on a Docker engine of our own (tests/docker_engine.py): the base image
made by tests/make_base_image.sh (this machine's Debian, so the same C library as `frobot run`
here), the image built by `docker-compose build`, and the README's commands run as printed:
constant_swing (default profile), figure8 (land) and water/straight (water), each byte for byte
the timeseries of `frobot run` on this machine; the motor container killed mid-run is a fault in
summary.json and the plant's exit 1. Skipped, outside CI only, where no engine can start."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

import docker_engine

ROOT = Path(__file__).resolve().parents[1]
FROBOT = [sys.executable, "-m", "frobot.bridge.cli"]
PROJECT = f"frobottest{os.getpid()}"
COMPOSE_VARIABLES = ("SCENARIO", "RUN_ID", "BASE_IMAGE", "FROBOT_HOST", "COMPOSE_FILE", "COMPOSE_PROFILES")
TIMES: dict[str, float] = {}  # wall seconds of the shared steps, for the report

# the README's commands (test_readme_prints_these_commands), run as printed
MAKE_BASE = "tests/make_base_image.sh"
BUILD = "BASE_IMAGE=frobot-base:bookworm docker-compose build"
RUNS = {
    "constant_swing": ("scenarios/land/constant_swing.yaml", "docker-compose up --exit-code-from plant"),
    "figure8": (
        "scenarios/land/figure8.yaml",
        "SCENARIO=scenarios/land/figure8.yaml docker-compose --profile land up --exit-code-from plant",
    ),
    "water_straight": (
        "scenarios/water/straight.yaml",
        "SCENARIO=scenarios/water/straight.yaml docker-compose --profile water up --exit-code-from plant",
    ),
    "figure8_land_host": (  # the three land roles in one container (a controller host)
        "scenarios/land/figure8.yaml",
        "SCENARIO=scenarios/land/figure8.yaml docker-compose --profile land-host up --exit-code-from plant-land "
        "plant-land land",
    ),
}


def say(request, line: str) -> None:
    """A line of the report, printed as the tests go (pytest's capture set aside)."""
    with request.config.pluginmanager.getplugin("capturemanager").global_and_fixture_disabled():
        print(f"\n  compose: {line}", end="", flush=True)


def sh(line: str, env: dict, log: Path, timeout: float, run_id: str = "compose") -> tuple[int, float]:
    """Run one README line from the repository's root; (exit code, wall seconds)."""
    t0 = time.monotonic()
    with log.open("w") as out:
        r = subprocess.run(
            ["sh", "-c", line],
            cwd=ROOT,
            env={**env, "RUN_ID": run_id},
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            timeout=timeout,
        )
    return r.returncode, time.monotonic() - t0


def tail(log: Path, n: int = 40) -> str:
    return "\n".join(log.read_text(errors="replace").splitlines()[-n:])


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def megabytes(env: dict, image: str) -> float:
    out = subprocess.run(
        ["docker", "image", "inspect", "--format", "{{.Size}}", image],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return int(out) / 1e6


def host_run(scenario: str, out: Path) -> float:
    """The same scenario with `frobot run` on this machine: the reference bytes."""
    t0 = time.monotonic()
    r = subprocess.run(
        FROBOT + ["run", scenario, "--out", str(out), "--quiet"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, f"frobot run {scenario}:\n{r.stderr[-3000:]}"
    return time.monotonic() - t0


def no_engine(why: str) -> None:
    """Skip where no engine can start, except in CI (CI=true), where the compose test must run."""
    (pytest.fail if os.environ.get("CI") == "true" else pytest.skip)(f"no Docker engine can start here: {why}")


def new_root() -> Path:
    """A folder for the engine's data and sockets, once the tools are known to be there."""
    why = docker_engine.unavailable()
    if why:
        no_engine(why)
    missing = docker_engine.tools_missing()
    if missing:
        pytest.fail(f"the compose test needs: {missing} (.ci/run installs them)")
    return Path(tempfile.mkdtemp(prefix="frobot-docker-", dir="/tmp"))  # short: unix socket paths


def test_a_failed_step_still_stops_the_engine_and_restores_the_network():
    """Runs before the module's engine starts: dockerd's changes to the network (positive
    control: they are there while it runs) are undone when a step inside fails."""
    before = docker_engine.network_state()
    root = new_root()
    try:
        with pytest.raises(OSError, match="a step failed"):
            with docker_engine.engine(root) as eng:
                during, pids = docker_engine.network_state(), eng.pids
                assert "docker0" in during["links"] and during["ruleset"] != before["ruleset"]
                assert during["sysctls"][docker_engine.SYSCTLS[0]].strip() == "1"
                raise OSError("a step failed")
    except docker_engine.StartError as e:
        no_engine(str(e))
    finally:
        shutil.rmtree(root, ignore_errors=True)
    assert docker_engine.network_state() == before
    assert not any(Path(f"/proc/{pid}").exists() for pid in pids)  # stopped and reaped


@pytest.fixture(scope="module")
def engine(request):
    """A private engine: its environment (DOCKER_HOST, COMPOSE_PROJECT_NAME); afterwards compose
    down, everything removed and the machine's network checked to be as it was."""
    before = docker_engine.network_state()
    root = new_root()
    t0 = time.monotonic()
    try:
        with docker_engine.engine(root) as eng:
            TIMES["engine"] = time.monotonic() - t0
            # the compose file's variables are the test's: none leaks in from this shell
            env = {k: v for k, v in eng.env.items() if k not in COMPOSE_VARIABLES and not k.endswith("_IMPL")}
            env["COMPOSE_PROJECT_NAME"] = PROJECT
            try:
                yield env
            finally:
                t0 = time.monotonic()
                subprocess.run(
                    [
                        "docker-compose",
                        *("--profile", "land", "--profile", "water", "--profile", "land-host"),
                        *("down", "--timeout", "5"),
                    ],
                    cwd=ROOT,
                    env=env,
                    capture_output=True,
                    timeout=120,
                )
                TIMES["down"] = time.monotonic() - t0
    except docker_engine.StartError as e:
        no_engine(str(e))
    finally:
        t1 = time.monotonic()
        shutil.rmtree(root, ignore_errors=True)
    assert docker_engine.network_state() == before, "the machine's network is not as it was before dockerd started"
    say(
        request,
        f"cleaned up: compose down {TIMES['down']:.0f} s, dockerd and containerd stopped and the network "
        f"as before ({len(before['ruleset'].splitlines())} nft ruleset lines, ip_forward "
        f"{before['sysctls'][docker_engine.SYSCTLS[0]].strip()}, no docker0) {t1 - t0 - TIMES['down']:.0f} s, "
        f"{root} removed {time.monotonic() - t1:.0f} s",
    )


@pytest.fixture(scope="module")
def image(engine, tmp_path_factory):
    """The base image and frobot:latest built as the README says, while the host's reference
    runs go on: {"host": {scenario: future of its wall seconds}, "refs": their folders, "logs": ...}
    (figure8 once: the land-host layout gives the bytes of one process per role)."""
    logs = tmp_path_factory.mktemp("compose-logs")
    refs = tmp_path_factory.mktemp("host-runs")
    pool = ThreadPoolExecutor(max_workers=1)
    try:
        scenarios = dict.fromkeys(scenario for scenario, _ in RUNS.values())
        host = {s: pool.submit(host_run, s, refs / Path(s).stem) for s in scenarios}
        rc, TIMES["base"] = sh(MAKE_BASE, engine, logs / "base.log", timeout=600)
        assert rc == 0, f"{MAKE_BASE}:\n{tail(logs / 'base.log')}"
        rc, TIMES["build"] = sh(BUILD, engine, logs / "build.log", timeout=900)
        assert rc == 0, f"{BUILD}:\n{tail(logs / 'build.log')}"
        yield {"host": host, "refs": refs, "logs": logs}
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def test_readme_prints_these_commands():
    readme = (ROOT / "README.md").read_text()
    for line in [MAKE_BASE, BUILD] + [cmd for _, cmd in RUNS.values()]:
        assert line in readme, f"README.md no longer prints {line!r}"


def test_image_is_built_in_two_stages_and_runs_without_a_compiler(engine, image, request):
    say(
        request,
        f"engine up in {TIMES['engine']:.1f} s; base image frobot-base:bookworm "
        f"{megabytes(engine, 'frobot-base:bookworm'):.0f} MB in {TIMES['base']:.0f} s; "
        f"frobot:latest {megabytes(engine, 'frobot:latest'):.0f} MB built in {TIMES['build']:.0f} s",
    )

    def found(img: str) -> list[str]:
        r = subprocess.run(
            [
                "docker",
                "run",
                "--rm",
                "--entrypoint",
                "sh",
                img,
                "-c",
                "for t in cmake make gcc cc; do command -v $t || true; done",
            ],
            env=engine,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert r.returncode == 0, r.stderr
        return r.stdout.split()

    assert found("frobot:latest") == []
    # positive control: the builder stage (from the build's cache) has every one of them
    r = subprocess.run(
        [
            "docker",
            "build",
            "--quiet",
            "--target",
            "builder",
            "--build-arg",
            "BASE_IMAGE=frobot-base:bookworm",
            "-t",
            "frobot-builder",
            ".",
        ],
        cwd=ROOT,
        env=engine,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    assert [Path(p).name for p in found("frobot-builder")] == ["cmake", "make", "gcc", "cc"]
    r = subprocess.run(
        ["docker", "run", "--rm", "--entrypoint", "sh", "frobot:latest", "-c", 'ls "$FROBOT_FMU_DIR" && frobot list'],
        env=engine,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "FroBot.fmu" in r.stdout and "FroBot-fmi2.fmu" in r.stdout and "motor (period 1 ms)" in r.stdout
    # the C codec was built on this base image too (its headers from python3-dev): the figures of
    # docs/performance.md are what runs in the containers; FROBOT_PURE_PYTHON=1 says otherwise
    codec = "from frobot.controllers import protocol; print(protocol.C_CODEC)"
    for env, want in (([], "True"), (["-e", "FROBOT_PURE_PYTHON=1"], "False")):
        r = subprocess.run(
            ["docker", "run", "--rm", *env, "--entrypoint", "python", "frobot:latest", "-c", codec],
            env=engine,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert (r.returncode, r.stdout.strip()) == (0, want), r.stderr


# figure8 with a container per role under `slow` (its 85 s take two minutes here); in CI the
# land stack runs in containers as one host of three roles, and per role until the kill test's kill
@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n == "figure8" else n for n in RUNS])
def test_compose_run_is_byte_identical_to_frobot_run(engine, image, name, request, tmp_path):
    run_id = f"{name}-{os.getpid()}"  # at most 32 characters
    log = image["logs"] / f"{name}.log"
    try:
        rc, wall = sh(RUNS[name][1], engine, log, timeout=600, run_id=run_id)
        assert rc == 0, f"{RUNS[name][1]} exited {rc}:\n{tail(log)}"
    finally:
        if (ROOT / "results" / run_id).exists():
            shutil.move(ROOT / "results" / run_id, tmp_path / "compose")
    scenario = RUNS[name][0]
    host_s = image["host"][scenario].result()
    ours, theirs = tmp_path / "compose" / "timeseries.csv", image["refs"] / Path(scenario).stem / "timeseries.csv"
    summary = json.loads((tmp_path / "compose" / "summary.json").read_text())
    assert summary["passed"] and not summary["incomplete"]
    assert summary["hosts"]["plant"]["host"] == "compose"
    if name.endswith("land_host"):  # one process for the three roles (PIDs say nothing: 1 in each container)
        assert {summary["hosts"][r]["host_name"] for r in ("motor", "speed", "steering")} == {"land"}
    elif name == "figure8":
        assert [summary["hosts"][r]["host_name"] for r in ("motor", "speed", "steering")] == [
            "motor",
            "speed",
            "steering",
        ]
    same = ours.read_bytes() == theirs.read_bytes()
    say(
        request,
        f"{name}: compose up {wall:.1f} s, frobot run {host_s:.1f} s; timeseries.csv sha256 "
        f"{sha(ours)[:16]} (compose) {sha(theirs)[:16]} (host), {ours.stat().st_size} bytes, "
        f"{'identical' if same else 'DIFFERENT'}",
    )
    assert same


def test_killed_motor_container_is_a_fault_and_the_plant_exits_1(engine, image, request, tmp_path):
    """figure8 (85 s simulated, policy stop): `docker kill` the motor container once 3 s are in
    timeseries.csv; the plant notices it left, applies the safe state, writes its results and
    exits 1, which `--exit-code-from plant` passes on. Its positive control is the figure8 run
    above (the same command without the kill exits 0)."""
    run_id = f"{PROJECT}-kill"
    motor, plant = f"{PROJECT}_motor_1", f"{PROJECT}_plant_1"  # compose 1.x names its containers so
    out, log = ROOT / "results" / run_id, image["logs"] / "kill.log"
    line = RUNS["figure8"][1]
    with log.open("w") as f:
        up = subprocess.Popen(
            ["sh", "-c", line],
            cwd=ROOT,
            env={**engine, "RUN_ID": run_id},
            stdout=f,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
        )
    try:
        csv = out / "timeseries.csv"
        deadline = time.monotonic() + 300
        while not (csv.exists() and len(csv.read_bytes().splitlines()) > 300):  # 3 s at 10 ms rows
            assert up.poll() is None, f"{line} ended before the kill:\n{tail(log)}"
            assert time.monotonic() < deadline, f"no progress in {csv}:\n{tail(log)}"
            time.sleep(0.05)
        subprocess.run(["docker", "kill", motor], env=engine, check=True, capture_output=True)
        t_kill = time.monotonic()
        rc = up.wait(timeout=120)
        t_exit = time.monotonic() - t_kill
    finally:
        if up.poll() is None:
            up.kill()
            up.wait()
        if out.exists():
            shutil.move(out, tmp_path / "kill")

    def exit_code(container: str) -> int:
        return int(
            subprocess.run(
                ["docker", "inspect", "--format", "{{.State.ExitCode}}", container],
                env=engine,
                capture_output=True,
                text=True,
                check=True,
            ).stdout
        )

    assert exit_code(motor) == 137  # SIGKILL
    summary = json.loads((tmp_path / "kill" / "summary.json").read_text())  # written, whatever the exit
    assert exit_code(plant) == 1, f"the plant container exited {exit_code(plant)}:\n{tail(log, 80)}"
    assert rc == 1, f"{line} exited {rc}:\n{tail(log)}"
    assert not summary["incomplete"] and not summary["passed"]
    [fault] = summary["faults"]
    assert fault["role"] == "motor" and fault["kind"] == "left" and fault["action"] == "safe state, policy stop"
    assert 2.9 < fault["time"] < 85.0
    rows = (tmp_path / "kill" / "timeseries.csv").read_bytes().splitlines()
    assert float(rows[-1].split(b",")[0]) < fault["time"] + 0.01  # the run ended at the fault
    say(
        request,
        f"kill: motor container killed at t = {fault['time']:.2f} s simulated, the plant saw it "
        f"{fault['kind']} after {fault['detected_after_s'] * 1e3:.0f} ms, exit 1 {t_exit:.1f} s after the "
        f"kill (results written: {len(rows) - 1} rows, {len(list((tmp_path / 'kill' / 'plots').glob('*.png')))} plots)",
    )
