"""Hostile scenario input (issue 20, part 6): each case is `frobot run` in a subprocess on a bad
file, and must exit 2 before anything runs, naming the file and the field (or the line), without
a traceback and without writing anything. Each has its positive control: the same file with the
field put right loads, and one of them runs end to end."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from frobot.bridge.scenario import ScenarioError, load

ROOT = Path(__file__).resolve().parents[1]
BASE = {
    "name": "probe",
    "duration": 0.05,
    "step": 0.001,
    "controllers": {"motor": {"impl": "pid"}},
    "setpoints": {"omega_in": 1.17, "omega_out": 0.975},
    "log": ["v"],
    "plots": [],
    "checks": [{"kind": "mean", "signal": "v", "min": -1, "max": 1}],
}


def frobot(*args: str, cwd: Path, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "frobot.bridge.cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
    )


def files_under(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*")}


def assert_refused(r: subprocess.CompletedProcess, *expected: str) -> None:
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr, r.stderr
    for text in expected:
        assert text in r.stderr, r.stderr
    assert len(r.stderr) < 2000, "messages stay short"


def scenario_text(**fields) -> str:
    return yaml.safe_dump({**BASE, **fields}, sort_keys=False, allow_unicode=True)


def _bomb(field: str) -> str:
    """A "billion laughs" in `field`: 9 levels of 9 aliases, 9^9 = 387 million strings expanded."""
    levels = ['&a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]'] + [
        f"&{n} [{', '.join([f'*{p}'] * 9)}]" for p, n in zip("abcdefgh", "bcdefghi")
    ]
    rest = {k: v for k, v in BASE.items() if k != field}
    return f"{field}: [{', '.join(levels)}]\n" + yaml.safe_dump(rest, sort_keys=False)


# (id, file text, --set overrides, expected in stderr, the text or overrides put right)
CASES = [
    (
        "alias bomb in description",
        _bomb("description"),
        [],
        ["line 1: aliases that expand to at most 100000 values"],
        scenario_text(description="lol"),
    ),
    (
        "alias bomb in duration",
        _bomb("duration"),
        [],
        ["line 1: aliases that expand to at most 100000 values"],
        scenario_text(),
    ),
    (
        "name escapes results/",
        scenario_text(name="../../../../tmp/frobot-escaped"),
        [],
        ["name: an identifier"],
        scenario_text(name="escaped"),
    ),
    (
        "absolute name",
        scenario_text(name="/tmp/frobot-absolute"),
        [],
        ["name: an identifier"],
        scenario_text(name="absolute"),
    ),
    (
        "absolute name by --set",
        scenario_text(),
        ["name=/tmp/frobot-absolute"],
        ["name: an identifier"],
        ["name=absolute"],
    ),
    (
        "unicode in name",
        scenario_text(name="pr\u00f6be"),
        [],
        ["name: an identifier", "ASCII"],
        scenario_text(name="probe"),
    ),
    ("* in name", scenario_text(name="pro*be"), [], ["name: an identifier"], scenario_text(name="pro_be")),
    ("# in name", scenario_text(name="pro#be"), [], ["name: an identifier"], scenario_text(name="pro-be")),
    (
        "duration 1e12",
        scenario_text().replace("duration: 0.05", "duration: 1e12"),
        [],
        ["duration: seconds in (0, 86400], got 1000000000000.0"],
        scenario_text().replace("duration: 0.05", "duration: 5e-2"),
    ),
    (
        "huge duration, real time",
        scenario_text().replace("duration: 0.05", "duration: 1e9"),
        ["--realtime"],
        ["duration: seconds in (0, 86400]"],
        scenario_text(),
    ),
    (
        "non-UTF-8 file",
        scenario_text(description="caf\u00e9").encode("latin-1"),
        [],
        ["line ", "UTF-8 text"],
        scenario_text(description="caf\u00e9").encode("utf-8"),
    ),
    (
        "50 000-deep nesting",
        scenario_text() + "sweep:\n  x: " + "[" * 50000 + "]" * 50000 + "\n",
        [],
        ["nesting at most 64 levels deep"],
        scenario_text() + "sweep:\n  x: [[[1]]]\n",
    ),
    (
        "a key twice",
        scenario_text() + "duration: 9\n",
        [],
        ["line ", "each key once in a mapping, got 'duration' again"],
        scenario_text(),
    ),
    (
        "step 1e-320",
        scenario_text().replace("step: 0.001", "step: 1e-320"),
        [],
        ["step: seconds in [1e-06, 0.1]"],
        scenario_text().replace("step: 0.001", "step: 1e-3"),
    ),
    (
        "log_interval 1e-13",
        scenario_text(log_interval=1e-13),
        [],
        ["log_interval: a whole multiple of the base step"],
        scenario_text(log_interval=0.01),
    ),
    (
        "two writers of brake",
        scenario_text(
            controllers={"motor": {"impl": "pid"}, "speed": {"impl": "pid"}}, setpoints={"v_target": 0.3, "brake": 1.0}
        ),
        [],
        ["setpoints.brake: a signal no controller writes: the speed controller writes brake"],
        scenario_text(controllers={"motor": {"impl": "pid"}, "speed": {"impl": "pid"}}, setpoints={"v_target": 0.3}),
    ),
    (
        "two writers of omega_in",
        scenario_text(
            controllers={"motor": {"impl": "pid"}, "speed": {"impl": "pid"}},
            setpoints={"v_target": 0.3, "omega_in": 1.0},
        ),
        [],
        ["setpoints.omega_in: a signal no controller writes: the speed controller writes omega_in"],
        scenario_text(controllers={"motor": {"impl": "pid"}, "speed": {"impl": "pid"}}, setpoints={"v_target": 0.3}),
    ),
    (
        "a setpoint nothing reads (a typo)",
        scenario_text(setpoints={"omega_in": 1.17, "omega_out": 0.975, "omega_inn": 2.0}),
        [],
        ["setpoints.omega_inn: a signal an FMU input or a controller of this scenario reads", "nothing reads this"],
        scenario_text(setpoints={"omega_in": 2.0, "omega_out": 0.975}),
    ),
    (
        "a swing rate no motor controller takes",
        scenario_text(setpoints={"omega_in": [[0, 1.17], [0.02, 1e6]], "omega_out": 0.975}),
        [],
        ["setpoints.omega_in.1: omega_in in [0, 6] rad/s (what the motor controller takes), got 1e+06"],
        scenario_text(setpoints={"omega_in": [[0, 1.17], [0.02, 6]], "omega_out": 0.975}),
    ),
    (
        "an FMU input beyond its range",
        scenario_text(controllers={}, setpoints={"u_motor_l": 100, "u_motor_r": 0}),
        [],
        ["setpoints.u_motor_l: u_motor_l in [-30, 30] V (what the FMU takes), got 100"],
        scenario_text(controllers={}, setpoints={"u_motor_l": 30, "u_motor_r": 0}),
    ),
    (  # (rounded to ticks, both changes fell on tick 2, and the larger value was held to the end)
        "a setpoint change between two ticks",
        scenario_text(setpoints={"omega_in": [[0, 1.17], [0.0015, 2.0], [0.0025, 1.0]], "omega_out": 0.975}),
        [],
        ["setpoints.omega_in.1: a time on the base step's grid (a whole multiple of 0.001 s", "got 0.0015"],
        scenario_text(setpoints={"omega_in": [[0, 1.17], [0.002, 2.0], [0.003, 1.0]], "omega_out": 0.975}),
    ),
    (  # (within the grid's rounding, both on tick 100: the second held, the check read a step to the first)
        "two setpoint changes on one tick",
        scenario_text(setpoints={"omega_in": [[0, 1.17], [0.01, 2.0], [0.0100000000001, 1.0]], "omega_out": 0.975}),
        [],
        ["setpoints.omega_in.2: a time at least a step (0.001 s) after the one before, got 0.0100000000001"],
        scenario_text(setpoints={"omega_in": [[0, 1.17], [0.01, 2.0], [0.011, 1.0]], "omega_out": 0.975}),
    ),
    (  # (it ran to the end, then the check found no column named ccd: a traceback, no verdict)
        "a check on the CCD's array",
        scenario_text(checks=[{"kind": "mean", "signal": "ccd", "min": 0, "max": 1}]),
        [],
        ["checks.0.signal: a signal of one value (a check measures one number), got ccd, an array of 128"],
        scenario_text(checks=[{"kind": "mean", "signal": "v", "min": 0, "max": 1}]),
    ),
    (
        "a swing check without its metric",
        scenario_text(checks=[{"kind": "swing", "signal": "phi_l", "min": 0.8}]),
        [],
        ["checks.0.metric: inward_rate, outward_rate (unit/s), period (s) or amplitude (the range's width) (required)"],
        scenario_text(checks=[{"kind": "swing", "signal": "phi_l", "metric": "period", "min": 0.8}]),
    ),
    (
        "a swing period against a setpoint",
        scenario_text(
            checks=[{"kind": "swing", "signal": "phi_l", "metric": "period", "setpoint": "omega_in", "min": 0}]
        ),
        [],
        ["checks.0.setpoint: no setpoint for the period (only the rates have one)"],
        scenario_text(
            checks=[{"kind": "swing", "signal": "phi_l", "metric": "inward_rate", "setpoint": "omega_in", "min": 0}]
        ),
    ),
    (
        "a swing rate against a setpoint the scenario has not",
        scenario_text(
            checks=[{"kind": "swing", "signal": "phi_l", "metric": "inward_rate", "setpoint": "v_target", "min": 0}]
        ),
        [],
        ["checks.0.setpoint: a setpoint of this scenario, got 'v_target'"],
        scenario_text(
            checks=[{"kind": "swing", "signal": "phi_l", "metric": "inward_rate", "setpoint": "omega_out", "min": 0}]
        ),
    ),
    (
        "a plot of the CCD's array",
        scenario_text(plots=[{"signals": ["v", "ccd"]}]),
        [],
        ["plots.0.signals: signals of one value each, got ccd, an array of 128"],
        scenario_text(plots=[{"signals": ["v"]}]),
    ),
    (  # (the FMU refused these two at initialization: exit 1, after the results folder was made)
        "wheels half reversed",
        scenario_text(plant={"wheel_direction": 0.5}),
        [],
        ["plant.wheel_direction: +1 (wheels mounted as usual) or -1 (reversed), got 0.5"],
        scenario_text(plant={"wheel_direction": -1}),
    ),
    (
        "the leg's stops crossed",
        scenario_text(),
        ["plant.phi_stop_min=2"],
        ["plant.phi_stop_min: phi_stop_min below phi_stop_max (the leg's two stops), got 2 and 1.047198 rad"],
        ["plant.phi_stop_min=0.5"],
    ),
    (
        "a setpoint change after the run's end",
        scenario_text(),
        ["setpoints.omega_in=[[0, 1.17], [0.05, 2.0]]"],
        ["setpoints.omega_in.1: a time before the run's end at 0.05 s (a change then never takes effect), got 0.05"],
        ["setpoints.omega_in=[[0, 1.17], [0.049, 2.0]]"],
    ),
    (
        "a setpoint change after the end of a run a --set shortened, with the schedule --set too",
        scenario_text(setpoints={"omega_in": [[0, 1.17], [0.04, 2.0]], "omega_out": 0.975}),
        ["duration=0.04", "setpoints.omega_in=[[0, 1.17], [0.04, 2.0]]"],
        ["setpoints.omega_in.1: a time before the run's end at 0.04 s"],
        ["setpoints.omega_in=[[0, 1.17], [0.04, 2.0]]", "duration=0.05"],
    ),
    (
        "a setpoint change after the end, with a --set duration that does not shorten the run",
        scenario_text(setpoints={"omega_in": [[0, 1.17], [0.06, 2.0]], "omega_out": 0.975}),
        ["duration=0.05"],
        ["setpoints.omega_in.1: a time before the run's end at 0.05 s"],
        ["duration=0.05", "setpoints.omega_in=[[0, 1.17], [0.04, 2.0]]"],
    ),
    (
        "a setpoint change after the end of a shortened run, one change of the schedule --set",
        scenario_text(duration=0.1, setpoints={"omega_in": [[0, 1.17], [0.02, 2.0]], "omega_out": 0.975}),
        ["duration=0.05", "setpoints.omega_in.1=[0.07, 2.0]"],
        ["setpoints.omega_in.1: a time before the run's end at 0.05 s"],
        ["duration=0.05", "setpoints.omega_in.1=[0.03, 2.0]"],
    ),
    (
        "a leg started beyond its stops",
        scenario_text(),
        ["plant.phi_l0=100"],
        ["plant.phi_l0: a leg angle between the stops, 0.08726646 to 1.047198 rad, got 100"],
        ["plant.phi_l0=1.0"],
    ),
    (
        "a leg started between the stops it was given, outside the default ones",
        scenario_text(),
        ["plant.phi_stop_min=0.9", "plant.phi_l0=0.95", "plant.phi_r0=0.5"],
        ["plant.phi_r0: a leg angle between the stops, 0.9 to 1.047198 rad, got 0.5"],
        ["plant.phi_stop_min=0.9", "plant.phi_l0=0.95", "plant.phi_r0=0.95"],
    ),
    (
        "stops moved past a leg's default start",
        scenario_text(),
        ["plant.phi_stop_min=0.9"],
        ["plant.phi_l0: a leg angle between the stops, 0.9 to 1.047198 rad, got 0.863938 (its default)"],
        ["plant.phi_stop_min=0.9", "plant.phi_l0=0.95", "plant.phi_r0=0.95"],
    ),
    (
        "a noise seed beyond the FMU's Int32 (it would wrap onto another seed's run)",
        scenario_text(),
        ["plant.noise_seed=4294967297"],
        ["plant.noise_seed: a whole number in [-2147483648, 2147483647], got 4294967297"],
        ["plant.noise_seed=2147483647"],
    ),
    (
        "a start position no track check can measure",
        scenario_text(),
        ["plant.x0=1e300"],
        ["plant.x0: metres in [-10000, 10000], got 1e+300"],
        ["plant.x0=-9999.5"],
    ),
    (
        "a signal logged twice",
        scenario_text(log=["v", "x", "v"]),
        [],
        ["log.2: each signal once, got v again"],
        scenario_text(log=["v", "x"]),
    ),
    (
        "a plot of nothing",
        scenario_text(plots=[{"signals": []}]),
        [],
        ["plots.0.signals: at least one signal"],
        scenario_text(),
    ),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_input_exits_2_naming_file_and_field(case, tmp_path):
    _, text, sets, expected, fixed = case
    work = tmp_path / "work"
    work.mkdir()
    path = work / "probe.yaml"
    (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)
    before = files_under(tmp_path)
    args = ["run", path, "--transport", "inproc", "--quiet"]
    for s in sets:
        args += [s] if s.startswith("--") else ["--set", s]
    t0 = time.perf_counter()
    r = frobot(*args, cwd=work)
    assert_refused(r, str(path), *expected)
    assert time.perf_counter() - t0 < 30
    assert files_under(tmp_path) == before, "nothing written"
    assert not Path("/tmp/frobot-escaped").exists() and not Path("/tmp/frobot-absolute").exists()
    # positive control: the same file (or overrides) put right loads
    if isinstance(fixed, list):
        sc = load(path, [s for s in fixed if not s.startswith("--")])
    else:
        (path.write_bytes if isinstance(fixed, bytes) else path.write_text)(fixed)
        sc = load(path)
    assert sc.duration == 0.05 and sc.name in ("probe", "escaped", "absolute", "pro_be", "pro-be")


def test_the_bomb_is_refused_fast_and_small(tmp_path):
    """The alias bomb took 3.1 GB and 40 s before a MemoryError: now refused while reading."""
    path = tmp_path / "bomb.yaml"
    path.write_text(_bomb("description"))
    code = (
        "import time, sys\n"
        "from frobot.bridge.scenario import load, ScenarioError\n"
        "t = time.perf_counter()\n"
        "try:\n    load(sys.argv[1])\nexcept ScenarioError as e:\n    print(e)\n"
        # VmHWM is this program's peak: ru_maxrss starts at the parent's (pytest's) size at fork
        "hwm = [line.split()[1] for line in open('/proc/self/status') if line.startswith('VmHWM')][0]\n"
        "print(time.perf_counter() - t, hwm)\n"
    )
    r = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=60)
    message, figures = r.stdout.strip().splitlines()
    seconds, kb = map(float, figures.split())
    assert "aliases that expand to at most 100000 values" in message
    assert seconds < 2 and kb < 300_000, (seconds, kb)


def test_a_good_probe_runs_end_to_end(tmp_path):
    """The positive control of the CLI path: the base file runs, exit 0, results written."""
    path = tmp_path / "probe.yaml"
    path.write_text(scenario_text())
    r = frobot("run", path, "--transport", "inproc", "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "results" / "probe" / "summary.json").exists()


@pytest.mark.parametrize(
    "command",
    [
        ["run", "probe.yaml"],
        ["bridge", "probe.yaml", "--set", "faults.start_timeout=1"],
        ["controller", "motor", "--impl", "pid", "--wait", "1"],
    ],
    ids=lambda c: c[0],
)
def test_run_id_fits_the_wire(command, tmp_path):
    """The wire's run id field is 32 bytes and the run id is a Zenoh key chunk: checked by the
    command line of run, bridge and controller."""
    (tmp_path / "probe.yaml").write_text(scenario_text())
    for bad in ["x" * 33, "lab/1", "lab*", "l\u00e4b", "#1", ""]:
        r = frobot(*command, "--run-id", bad, cwd=tmp_path, timeout=30)
        assert_refused(r, "--run-id", "at most 32 characters")
    assert files_under(tmp_path) == {tmp_path / "probe.yaml"}
    # positive control: 32 characters pass (run: runs; bridge: no controller comes within 1 s;
    # controller: no bridge within 1 s; both exit 1, a fault, not bad input)
    r = frobot(*command, "--run-id", "x" * 32, "--quiet", cwd=tmp_path, timeout=60)
    assert r.returncode == (0 if command[0] == "run" else 1), r.stderr
    assert "Traceback" not in r.stderr and "argument --run-id" not in r.stderr


def test_numeric_strings_are_numbers(tmp_path):
    """YAML 1.1 reads 1e3 (no dot) as a string: where a number is expected it is one."""
    path = tmp_path / "s.yaml"
    path.write_text(scenario_text().replace("duration: 0.05", "duration: 2e0") + "log_interval: 1e-2\n")
    sc = load(path)
    assert sc.duration == 2.0 and sc.log_interval == 0.01
    for bad in ["duration: 1e", "duration: nan", "duration: '.inf'", "duration: 0x10p3"]:
        path.write_text(scenario_text().replace("duration: 0.05", bad))
        with pytest.raises(ScenarioError, match=r"duration: seconds in \(0, 86400\], got"):
            load(path)


@pytest.mark.parametrize("param", ["kp=.nan", "u_max=-5"])
def test_bad_controller_parameters_exit_2(param, tmp_path):
    path = tmp_path / "probe.yaml"
    path.write_text(scenario_text())
    r = frobot(
        "run", path, "--transport", "inproc", "--quiet", "--set", f"controllers.motor.params.{param}", cwd=tmp_path
    )
    assert_refused(r, str(path), "controllers.motor.params", param.split("=")[0])
    assert not (tmp_path / "results").exists()


def test_controller_parameters_checked_before_joining(tmp_path):
    """`frobot controller --param` goes through the implementation's check_params and a YAML
    reader within budgets: exit 2 before any network."""
    for bad, expected in [
        ("kq=3", "--param: unknown parameter(s) kq"),
        ("kq", "expected name=value"),
        ("kp=[", "the value in YAML"),
    ]:
        r = frobot("controller", "motor", "--impl", "pid", "--param", bad, "--wait", "0.5", cwd=tmp_path)
        assert_refused(r, expected)
    r = frobot("controller", "motor", "--impl", "pid", "--param", "kp=500", "--wait", "0.5", "--quiet", cwd=tmp_path)
    assert r.returncode == 1 and "no bridge answered" in r.stderr, r.stderr  # positive control: it waited


@pytest.mark.parametrize("bad", ["tcp/127.0.0.1:99999", "foo/bar", "tcp/127.0.0.1", "127.0.0.1:7447"])
def test_a_malformed_endpoint_exits_2_saying_what_an_endpoint_is(bad, tmp_path):
    r = frobot("controller", "motor", "--impl", "pid", "--connect", bad, "--wait", "1", cwd=tmp_path)
    assert_refused(r, f"--connect: {bad!r}: expected PROTOCOL/HOST:PORT")
    # positive control: a well-formed endpoint with nobody there gets as far as Zenoh, whose
    # message comes without its Rust source path
    r = frobot("controller", "motor", "--impl", "pid", "--connect", "tcp/127.0.0.1:1", "--wait", "1", cwd=tmp_path)
    assert r.returncode == 1 and "cannot open a Zenoh session: Unable to connect" in r.stderr, r.stderr
    assert ".rs:" not in r.stderr and "Traceback" not in r.stderr


def test_setpoint_changes_on_consecutive_ticks_are_applied_as_written(tmp_path):
    """The schedule the checks read is the one applied: changes one tick apart, each held from
    its tick (before, times between ticks were rounded and could land on one tick, in the order
    of their values)."""
    from frobot.bridge.run import run_inproc
    from frobot.bridge.scenario import parse

    schedule = [[0, 1.17], [0.002, 2.0], [0.003, 1.0], [0.004, 1.5]]
    data = yaml.safe_load(scenario_text(setpoints={"omega_in": schedule, "omega_out": 0.975}))
    data.update(log=["omega_in"], log_interval=0.001, duration=0.01)
    run_inproc(parse(data, tmp_path / "probe.yaml"), tmp_path / "out", quiet=True, mcap=False)
    csv = tmp_path / "out" / "timeseries.csv"
    column = csv.read_text().splitlines()[0].split(",").index("omega_in")
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    held = {round(row[0], 6): row[column] for row in rows}
    assert [held[t] for t in (0.0, 0.001, 0.002, 0.003, 0.004, 0.009)] == [1.17, 1.17, 2.0, 1.0, 1.5, 1.5]


def test_an_output_where_a_folder_stands_is_named_and_leaves_no_part_file(tmp_path):
    """export-ssp into an existing folder wrote `<folder>.part` beside it, outside the folder, and
    named that in its error; a run whose summary.json is a folder named summary.json.part. Both
    exit 2 naming the path given. Positive control: export-ssp to a file's path writes it."""
    (tmp_path / "probe.yaml").write_text(scenario_text())
    folder = tmp_path / "out"
    folder.mkdir()
    r = frobot("export-ssp", "probe.yaml", "--out", f"{folder}/", cwd=tmp_path)
    assert_refused(r, f"{folder}: Is a directory")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "probe.yaml"] and not any(folder.iterdir())
    (folder / "summary.json").mkdir()
    r = frobot("run", "probe.yaml", "--transport", "inproc", "--quiet", "--out", folder, cwd=tmp_path)
    assert_refused(r, f"{folder / 'summary.json'}: Is a directory")
    assert ".part" not in r.stderr and not list(folder.glob("*.part"))
    assert frobot("export-ssp", "probe.yaml", "--out", folder / "probe.ssp", cwd=tmp_path).returncode == 0
    assert (folder / "probe.ssp").stat().st_size > 1000
