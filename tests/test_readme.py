"""Every command the README prints runs as printed (issue 20, part 6).

The commands are read from the README itself: every line of its ```sh blocks and every inline
code span that starts with a command word. Each must be claimed by exactly one entry below: a
plan that runs it (alone, or with the other processes of its section), a mention of a command
by name, or a skip with its reason. A command added to the README that nothing claims fails
`test_every_readme_command_is_claimed`, so none is skipped silently.

How they run: from a scratch folder holding links to the repository's files (so results/,
bench.json, certs/ land there), `frobot` on the PATH. Explicit changes, each in the plan:
placeholders (DIR, BRIDGE_HOST) get values; long runs get `--set duration=...` appended (a
shortened run is then allowed a failed check, exit 1, never bad input); `sudo` is dropped when
we are root without sudo. The multi-process sections run in a network namespace of their own
(root, as in CI): their fixed ports (7447, 7448) cannot collide with anything else on the
machine, and the namespace's loopback also carries 192.168.1.10, the README's workstation, so
the robot's commands reach it as printed.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from frobot.bridge import netns
from helpers import check_bench_figures

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
COMMAND_WORD = re.compile(r"^(\.venv/bin/frobot|frobot|make|sudo|docker|docker-compose|apt-get|pip|[A-Z_]+=\S+)\b")


def readme_commands() -> list[str]:
    text = README.read_text()
    commands = []
    for block in re.findall(r"```sh\n(.*?)```", text, re.S):
        for line in block.splitlines():
            line = re.sub(r"\s+#.*$", "", line).strip()
            if line:
                commands.append(line)
    prose = re.sub(r"```.*?```", "", text, flags=re.S)
    commands += [span for span in re.findall(r"`([^`\n]+)`", prose) if COMMAND_WORD.match(span)]
    return list(dict.fromkeys(commands))


# --- what is not run, and why ---------------------------------------------------------------------

NAMES = [  # a command or key named in the prose, not an invocation
    r"frobot",
    r"frobot (run|sweep|bench|certs|bridge|router)",
    r"frobot/.*",
    r"docker-compose\.yml",
    r"docker-compose",
    r"docker compose",
    r"docker\.io",
    r"pip install",
    r"frobot\.[A-Z]\w+",
    r"frobot sweep FILE --cluster tcp://HOST:8786",
    r"frobot export-ssp SCENARIO --out FILE\.ssp",
    r"FROBOT_PURE_PYTHON=1",  # an environment variable's setting (tests/test_cosim_zenoh.py runs with it)
]
SKIPS = [  # (pattern, why it does not run here)
    (r"make test(-all)?", "the test suite itself: this test is part of it"),
    (r"make lint", "make test runs it before this suite (CI: .ci/run)"),
    (r"apt-get install cmake gcc", "installs the machine's own packages; the FMU build here found cmake and gcc"),
    (
        r"(\S+=\S+ )*docker compose .*",
        "needs a Docker engine, which does not run on our machines "
        "(tests/test_deployment.py checks docker-compose.yml with docker-compose config)",
    ),
    (
        r"frobot controller motor --impl bang_bang",
        "the README's example plugin, which the reader writes and "
        "installs; tests/test_controllers.py registers the same class",
    ),
    (
        r"frobot run scenarios/land/constant_swing.yaml --set controllers.motor.impl=bang_bang",
        "the README's example plugin; tests/test_plugin.py builds, installs and runs it",
    ),
    (
        r"(\S+=\S+ )*docker-compose (build|up .*|--profile .*)|tests/make_base_image.sh",
        "tests/test_compose.py runs these as printed, on a Docker engine of its own",
    ),
    (
        r"\.venv/bin/frobot sweep \S+ --cluster tcp://(localhost|SCHEDULER_HOST):8786|docker run .*|worker tcp://.*",
        "a Dask scheduler on that host; tests/test_sweep_cluster.py runs real dask scheduler and worker processes",
    ),
    (
        r"\.venv/bin/python -c \"|from libcosimpy.*|log_output_level.*|ex = .*|obs = .*|ex\.step.*|print\('x after.*",
        "a Python snippet over several lines; tests/test_ssp.py runs the SSP export in libcosim the same way",
    ),
    (r"\.venv/bin/rerun mcap convert .*", "tests/test_mcap.py converts a run with rerun"),
    (
        r"\.venv/bin/frobot run scenarios/land/figure8.yaml --realtime --view",
        "serves until the run ends; tests/test_mcap.py subscribes to a live view over the Foxglove WebSocket",
    ),
]


# --- what runs ------------------------------------------------------------------------------------


@dataclass
class Step:
    command: str  # as printed in the README
    mode: str = "wait"  # wait: to its end; service: in the background until the plan ends;
    #                           join: in the background, waited for at the end
    append: str = ""  # a shortened run: appended to the command
    replace: dict[str, str] = field(default_factory=dict)  # placeholders
    exit: tuple[int, ...] = (0,)
    port: int | None = None  # a service's port, waited for before the next step
    derived: bool = False  # not printed as a command: the README says it in words


@dataclass
class Plan:
    steps: list[Step]
    network: bool = False  # in a namespace of its own (root)
    netns_needed: bool = False  # the command makes namespaces itself (root)


SHORT = "--set duration=2"
SHORT_FIGURE8 = "--set duration=8"  # its checks start after 6 s
SHORTENED = (0, 1)  # a short run may fail a check of the full one; never bad input (2)
PIECE = "frobot controller {role} --impl {impl} --run-id lab1 "
PLANS: dict[str, Plan] = {
    "make install": Plan([Step("make install")]),
    "make demo": Plan([Step("make demo")]),
    "run over zenoh": Plan([Step(".venv/bin/frobot run scenarios/land/constant_swing.yaml --out results/cs")]),
    "run in process": Plan([Step(".venv/bin/frobot run scenarios/land/constant_swing.yaml --transport inproc")]),
    # another swing rate than Fig. 13's, whose checks then fail: a verdict, exit 1 (the README says so)
    "run with overrides": Plan(
        [
            Step(
                ".venv/bin/frobot run scenarios/land/constant_swing.yaml --set setpoints.omega_in=2.0 --set duration=5",
                exit=(1,),
            )
        ]
    ),
    "real time": Plan(
        [Step(".venv/bin/frobot run scenarios/land/constant_swing.yaml --realtime", append=SHORT, exit=SHORTENED)]
    ),
    "sweep": Plan(
        [Step(".venv/bin/frobot sweep scenarios/land/omega_in_sweep.yaml --jobs 2", append=SHORT, exit=SHORTENED)]
    ),
    "namespace hosts": Plan(
        [Step("sudo .venv/bin/frobot run scenarios/faults/link_cut.yaml --netns")], netns_needed=True
    ),
    "sweep on dask": Plan(
        [
            Step(
                ".venv/bin/frobot sweep scenarios/land/robust_speed_steps.yaml --cluster local:2",
                append="--set sweep.lhs.n=2",
                exit=SHORTENED,
            )
        ]
    ),
    "figure8 in process": Plan(
        [
            Step(
                ".venv/bin/frobot run scenarios/land/figure8.yaml --transport inproc --quiet",
                append=SHORT_FIGURE8,
                exit=SHORTENED,
            )
        ]
    ),
    "export ssp": Plan(
        [Step(".venv/bin/frobot export-ssp scenarios/land/slope_descent_free.yaml --out results/slope.ssp")]
    ),
    "list": Plan([Step(".venv/bin/frobot list"), Step("frobot list")]),
    "plant params": Plan([Step(".venv/bin/frobot plant params")]),
    "schema": Plan([Step(".venv/bin/frobot schema --out scenario.schema.json")]),
    "plant build": Plan([Step(".venv/bin/frobot plant build --out DIR", replace={"DIR": "fmus"})]),
    "bench": Plan([Step(".venv/bin/frobot bench --json bench.json", append="--quick")]),
    "router alone": Plan([Step("frobot router --listen tcp/0.0.0.0:7447", mode="service", port=7447)], network=True),
    "the pieces": Plan(
        [
            Step(
                "frobot bridge scenarios/land/constant_swing.yaml --run-id lab1 --listen tcp/0.0.0.0:7447",
                mode="join",
                port=7447,
            ),
            Step(
                "frobot controller motor --impl pid --run-id lab1 --connect tcp/BRIDGE_HOST:7447",
                mode="join",
                replace={"BRIDGE_HOST": "127.0.0.1"},
            ),
        ],
        network=True,
    ),
    "two machines": Plan(
        [
            Step(".venv/bin/frobot router --listen tcp/0.0.0.0:7447", mode="service", port=7447),
            Step(
                ".venv/bin/frobot bridge scenarios/land/figure8.yaml --run-id lab1 --connect tcp/127.0.0.1:7447 "
                "--out results/lab1",
                mode="join",
                append=SHORT_FIGURE8,
                exit=SHORTENED,
            ),
            Step(
                ".venv/bin/frobot controller motor --impl pid --run-id lab1 --connect tcp/192.168.1.10:7447",
                mode="join",
            ),
            # "and the same for `speed --impl fuzzy_pid` and `steering --impl ccd_pd`"
            Step(
                ".venv/bin/" + PIECE.format(role="speed", impl="fuzzy_pid") + "--connect tcp/192.168.1.10:7447",
                mode="join",
                derived=True,
            ),
            Step(
                ".venv/bin/" + PIECE.format(role="steering", impl="ccd_pd") + "--connect tcp/192.168.1.10:7447",
                mode="join",
                derived=True,
            ),
        ],
        network=True,
    ),
    "secured links": Plan(
        [
            Step(
                "frobot certs --out certs --router-listen tls/0.0.0.0:7448 --router-connect tls/192.168.1.10:7448 "
                "--host 192.168.1.10"
            ),
            Step("frobot router --zenoh-config certs/router/router.json5", mode="service", port=7448),
            Step(
                "frobot bridge scenarios/land/figure8.yaml --run-id lab1 --zenoh-config certs/plant/plant.json5",
                mode="join",
                append=SHORT_FIGURE8,
                exit=SHORTENED,
            ),
            Step(
                "frobot controller motor --impl pid --run-id lab1 --zenoh-config certs/motor/motor.json5", mode="join"
            ),
            # figure8 names speed and steering too: started the same way, with their own certificates
            Step(
                PIECE.format(role="speed", impl="fuzzy_pid") + "--zenoh-config certs/speed/speed.json5",
                mode="join",
                derived=True,
            ),
            Step(
                PIECE.format(role="steering", impl="ccd_pd") + "--zenoh-config certs/steering/steering.json5",
                mode="join",
                derived=True,
            ),
        ],
        network=True,
    ),
}


def _claims(command: str) -> list[str]:
    found = [
        f"plan {name!r}" for name, plan in PLANS.items() for s in plan.steps if not s.derived and s.command == command
    ]
    found += [f"name {p!r}" for p in NAMES if re.fullmatch(p, command)]
    found += [f"skip {p!r}" for p, _ in SKIPS if re.fullmatch(p, command)]
    return found


def test_every_readme_command_is_claimed():
    commands = readme_commands()
    assert len(commands) > 20
    unclaimed = [c for c in commands if not _claims(c)]
    assert not unclaimed, f"README commands nothing runs or skips (add them to tests/test_readme.py): {unclaimed}"
    twice = {c: _claims(c) for c in commands if len(_claims(c)) > 1}
    assert not twice, twice
    stale = [s.command for p in PLANS.values() for s in p.steps if not s.derived and s.command not in commands]
    assert not stale, f"plans for commands the README no longer prints: {stale}"
    for pattern, why in SKIPS:
        assert any(re.fullmatch(pattern, c) for c in commands), f"a skip for nothing: {pattern}"
        print(f"skipped: {pattern}: {why}")


# --- running a plan ---------------------------------------------------------------------------------


def _sandbox(tmp_path: Path) -> Path:
    """A scratch folder with the repository's files linked in; `.venv` is the running environment."""
    work = tmp_path / "work"
    work.mkdir()
    for name in (
        "scenarios",
        "Makefile",
        "pyproject.toml",
        "setup.py",
        "docker-compose.yml",
        "Dockerfile",
        "plant",
        "bridge",
        "controllers",
        "README.md",
    ):
        (work / name).symlink_to(ROOT / name)
    (work / ".venv").symlink_to(Path(sys.prefix))
    return work


def _argv(step: Step) -> str:
    cmd = step.command
    for key, value in step.replace.items():
        cmd = cmd.replace(key, value)
    if cmd.startswith("sudo ") and os.geteuid() == 0 and shutil.which("sudo") is None:
        cmd = cmd[len("sudo ") :]
    return f"{cmd} {step.append}".strip()


def _wait_port(prefix: list[str], port: int, proc: subprocess.Popen, timeout: float = 20.0) -> None:
    probe = f"import socket; socket.create_connection(('127.0.0.1', {port}), 0.5).close()"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, f"exited {proc.returncode} before listening on {port}"
        if subprocess.run([*prefix, sys.executable, "-c", probe], capture_output=True).returncode == 0:
            return
        time.sleep(0.2)
    raise AssertionError(f"nothing listening on {port} after {timeout} s")


@pytest.fixture
def namespace():
    why = netns.available()
    if why:
        pytest.fail(f"a network namespace of its own {why}")  # as tests/test_deployment.py: never skipped
    name = f"fbr{os.getpid() % 100000}"
    subprocess.run(["ip", "netns", "add", name], check=True)
    try:
        subprocess.run(["ip", "-n", name, "link", "set", "lo", "up"], check=True)
        subprocess.run(["ip", "-n", name, "addr", "add", "192.168.1.10/32", "dev", "lo"], check=True)
        yield ["ip", "netns", "exec", name]
    finally:
        subprocess.run(["ip", "netns", "del", name])


@pytest.mark.parametrize("name", list(PLANS))
def test_readme_command_runs_as_printed(name, tmp_path, request):
    plan = PLANS[name]
    if plan.netns_needed and netns.available():
        pytest.fail(f"makes network namespaces: {netns.available()}")
    prefix = request.getfixturevalue("namespace") if plan.network else []
    work = _sandbox(tmp_path)
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    running: list[tuple[Step, subprocess.Popen]] = []
    try:
        for step in plan.steps:
            proc = subprocess.Popen(
                [*prefix, "sh", "-c", _argv(step)],
                cwd=work,
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                start_new_session=True,
            )
            if step.mode == "wait":
                out, err = proc.communicate(timeout=900)  # the bench: ten minutes seen under load 7-9
                _assert_ran(step, proc.returncode, out, err)
                continue
            running.append((step, proc))
            if step.port:
                _wait_port(prefix, step.port, proc)
        joins = [(step, proc) for step, proc in running if step.mode == "join"]
        for i, (step, proc) in enumerate(joins):  # the first is the bridge; its controllers end with its run
            try:
                out, err = proc.communicate(timeout=600 if i == 0 else 60)
            except subprocess.TimeoutExpired:
                raise AssertionError(
                    f"{_argv(step)}: still running {'' if i == 0 else '60 s after its bridge ended'}"
                ) from None
            _assert_ran(step, proc.returncode, out, err)
        for step, proc in running:
            if step.mode == "service":
                assert proc.poll() is None, f"{step.command}: a service that ended by itself"
    finally:
        for _, proc in running:
            if proc.poll() is None:
                os.killpg(proc.pid, 15)
                try:
                    proc.wait(10)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, 9)
                    proc.wait()
    if name == "bench":  # the one run of `frobot bench --quick` in the suite: what it wrote, read
        check_bench_figures(json.loads((work / "bench.json").read_text()), out)
    if name == "schema":
        assert (work / "scenario.schema.json").read_text() == (ROOT / "scenarios" / "scenario.schema.json").read_text()
    if name == "plant build":
        assert {p.name for p in (work / "fmus").iterdir()} >= {"FroBot.fmu", "FroBot-fmi2.fmu"}
    if name.startswith("run") or name == "make demo":
        assert list((work / "results").glob("*/summary.json"))


def _assert_ran(step: Step, code: int, out: str, err: str) -> None:
    assert code in step.exit, f"{_argv(step)}: exit {code}, expected {step.exit}\n{err[-3000:]}"
    assert "Traceback" not in err, f"{_argv(step)}:\n{err[-3000:]}"
