"""Scenario files: the shipped ones load; every kind of bad input names file, field, expectation."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from frobot.bridge.scenario import ScenarioError, load, parse

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "scenarios").rglob("*.yaml"))
BASE = {"duration": 2.0, "controllers": {"motor": {"impl": "pid"}}, "setpoints": {"omega_in": 1.17, "omega_out": 0.975}}


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: str(p.relative_to(ROOT)))
def test_shipped_scenarios_are_valid(path):
    sc = load(path)
    assert sc.duration > 0 and sc.steps > 0


def _bad(mutate, field, expected):
    data = yaml.safe_load(yaml.safe_dump(BASE))
    mutate(data)
    with pytest.raises(ScenarioError) as e:
        parse(data, "x.yaml")
    assert e.value.path == "x.yaml"
    assert e.value.field == field
    assert expected in e.value.expected
    assert str(e.value).startswith("x.yaml: ")


def test_each_field_wrong_in_turn():
    _bad(lambda d: d.update(duration=-1), "duration", "seconds in (0, 86400], got -1")
    _bad(lambda d: d.update(duration="long"), "duration", "seconds in (0, 86400], got 'long'")
    # no step left over (it was rounded silently, and below one step to a run of none); 2.001 runs
    _bad(lambda d: d.update(duration=1.0005), "duration", "a whole multiple of the base step 0.001 s, got 1.0005")
    _bad(lambda d: d.update(duration=1e-9), "duration", "a whole multiple of the base step 0.001 s, got 1e-09")
    assert parse({**BASE, "duration": 2.001}, "x.yaml").steps == 2001
    _bad(lambda d: d.update(step=0.5), "step", "in [")
    _bad(lambda d: d.update(durration=3), "durration", "a known field")
    _bad(lambda d: d.update(fmi_version=4), "fmi_version", "2 or 3")
    _bad(lambda d: d.update(plant={"G_q": 1}), "plant.G_q", "a parameter of the FroBot FMU")
    _bad(lambda d: d.update(plant={"G_p": -4}), "plant.G_p", "newtons at least 0.1, got -4")
    _bad(lambda d: d.update(plant={"track": 1.5}), "plant.track", "a whole number")
    _bad(lambda d: d["controllers"].update(wheels={"impl": "x"}), "controllers.wheels", "a role")
    _bad(lambda d: d["controllers"]["motor"].update(impl="nope"), "controllers.motor.impl", "available: ")
    _bad(lambda d: d["controllers"]["motor"].update(period=0.0015), "controllers.motor.period", "whole multiple")
    _bad(lambda d: d["controllers"]["motor"].update(params={"kq": 1}), "controllers.motor.params", "unknown parameter")
    _bad(
        lambda d: d["controllers"]["motor"].update(params={"hold_angle": [0.5] * 10000}),
        "controllers.motor.params",
        "expected a number in [0, 1.5708] rad, or null, got [0.5, 0.5",
    )
    _bad(lambda d: d.update(setpoints={"omega_in": 1.0}), "controllers.motor", "a source for its input 'omega_out'")
    _bad(lambda d: d["setpoints"].update(omega_in=[[1, 2], [0.5, 1]]), "setpoints.omega_in.1", "increasing order")
    _bad(lambda d: d["setpoints"].update(v=0.5), "setpoints.v", "not an FMU output")
    _bad(lambda d: d.update(log=["v", "warp"]), "log.1", "got 'warp'")
    _bad(lambda d: d.update(log_interval=0.0015), "log_interval", "whole multiple")
    _bad(lambda d: d.update(checks=[{"kind": "median", "signal": "v", "max": 1}]), "checks.0.kind", "one of")
    _bad(lambda d: d.update(checks=[{"kind": "mean", "signal": "v"}]), "checks.0", "a limit")
    # limits no value can meet (a check that could never pass); min == max can be met (the control, below)
    _bad(
        lambda d: d.update(checks=[{"kind": "mean", "signal": "v", "min": 1, "max": 0}]), "checks.0", "min at most max"
    )
    _bad(lambda d: d.update(checks=[{"kind": "mean", "signal": "v", "min": math.inf}]), "checks.0", "a finite value")
    _bad(lambda d: d.update(checks=[{"kind": "mean", "signal": "v", "max": -math.inf}]), "checks.0", "a finite value")
    assert parse({**BASE, "checks": [{"kind": "mean", "signal": "v", "min": 0.5, "max": 0.5}]}, "x.yaml").checks
    _bad(
        lambda d: d.update(checks=[{"kind": "mean", "signal": "v", "max": 1, "window": [1, 9]}]),
        "checks.0.window",
        "in [0.0, 2.0]",
    )
    _bad(
        lambda d: d.update(checks=[{"kind": "settling", "signal": "v", "max": 1}]),
        "checks.0.average",
        "a positive number (required)",
    )
    _bad(lambda d: d.update(faults={"policy": "pray"}), "faults.policy", "stop, wait")
    _bad(lambda d: d.update(plots=[{"signals": ["nope"]}]), "plots.0.signals", "got 'nope'")


def test_overrides_use_the_same_validation(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(BASE))
    sc = load(path, ["plant.slope=0.05", "controllers.motor.params.kp=300", "setpoints.omega_in=[[0, 1], [1, 2]]"])
    assert sc.plant["slope"] == 0.05 and sc.controllers["motor"].params["kp"] == 300
    assert sc.setpoints["omega_in"] == [(0.0, 1.0), (1.0, 2.0)]
    with pytest.raises(ScenarioError, match=r"--set plant.slope=3: plant.slope: radians in \[-0.6, 0.6\], got 3 \("):
        load(path, ["plant.slope=3"])
    with pytest.raises(ScenarioError, match=r"--set slope: expected dotted.path=value"):
        load(path, ["slope"])


def test_yaml_syntax_error_names_the_line(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("duration: 2\ncontrollers: [\n")
    with pytest.raises(ScenarioError, match=r"broken.yaml: line \d+: valid YAML"):
        load(path)


def test_cli_exits_2_before_anything_runs(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({**BASE, "duration": "forever"}))
    out = tmp_path / "out"
    r = subprocess.run(
        [sys.executable, "-m", "frobot.bridge.cli", "run", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert r.returncode == 2
    assert f"{path}: duration: seconds in (0, 86400], got 'forever'" in r.stderr
    assert not out.exists()


# --- the schema, relative times, one writer, parameters checked without constructing ------------

SCHEMA_FILE = ROOT / "scenarios" / "scenario.schema.json"


def test_published_schema_is_current(tmp_path):
    """scenarios/scenario.schema.json is `frobot schema` (regenerate it with --out after a change)."""
    r = subprocess.run([sys.executable, "-m", "frobot.bridge.cli", "schema"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0
    assert r.stdout == SCHEMA_FILE.read_text(), "run: frobot schema --out scenarios/scenario.schema.json"
    out = tmp_path / "new" / "s.json"  # (a folder not there yet is made, as export-ssp makes it)
    assert subprocess.run([sys.executable, "-m", "frobot.bridge.cli", "schema", "--out", str(out)]).returncode == 0
    assert out.read_text() == r.stdout


def _validator():
    import json

    import jsonschema

    schema = json.loads(SCHEMA_FILE.read_text())
    jsonschema.Draft7Validator.check_schema(schema)
    return jsonschema.Draft7Validator(schema)


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: str(p.relative_to(ROOT)))
def test_shipped_scenarios_match_the_json_schema(path):
    """An independent validator (jsonschema) accepts every shipped file, and its modeline points
    editors at the schema."""
    assert path.read_text().startswith("# yaml-language-server: $schema=../scenario.schema.json\n")
    assert (path.parent / "../scenario.schema.json").resolve() == SCHEMA_FILE
    errors = [e.message for e in _validator().iter_errors(yaml.safe_load(path.read_text()))]
    assert not errors


@pytest.mark.parametrize(
    "mutate",
    [
        lambda d: d.update(duration=-1),
        lambda d: d.update(duration=1e6),
        lambda d: d.update(step=0.5),
        lambda d: d.update(durration=3),
        lambda d: d.update(fmi_version=4),
        lambda d: d.update(name="../x"),
        lambda d: d.update(plant={"G_q": 1}),
        lambda d: d.update(plant={"G_p": -4}),
        lambda d: d.update(plant={"track": 1.5}),
        lambda d: d["controllers"].update(wheels={"impl": "x"}),
        lambda d: d.update(checks=[{"kind": "median", "signal": "v", "max": 1}]),
        lambda d: d.update(checks=[{"kind": "mean", "signal": "v", "max": 1, "level": 2}]),
        lambda d: d.update(checks=[{"kind": "settling", "signal": "v", "max": 1}]),
        lambda d: d.update(checks=[{"kind": "mean", "signal": "v", "max": 1, "window": ["end+2", "end"]}]),
        lambda d: d.update(faults={"policy": "pray"}),
        lambda d: d.update(faults={"inject": [{"action": "delay", "role": "motor", "at": 1}]}),
        lambda d: d.update(faults={"inject": [{"action": "drop", "role": "motor", "at": 1, "count": 0}]}),
    ],
    ids=lambda m: "",
)
def test_editor_and_loader_agree_on_bad_fields(mutate):
    """What the published schema flags in an editor, the loader refuses too (and the base passes both)."""
    data = yaml.safe_load(yaml.safe_dump(BASE))
    assert not list(_validator().iter_errors(data)) and parse(data, "x.yaml")
    mutate(data)
    assert list(_validator().iter_errors(data))
    with pytest.raises(ScenarioError):
        parse(data, "x.yaml")


def _with_check(window, duration=20.0, **extra):
    data = yaml.safe_load(yaml.safe_dump(BASE))
    data["duration"] = duration
    data["checks"] = [{"kind": "mean", "signal": "v", "max": 1, "window": window}]
    data.update(extra)
    return parse(data, "x.yaml")


def test_windows_relative_to_the_end():
    assert _with_check(["end-10", "end"]).checks[0].window == (10.0, 20.0)
    assert _with_check(["end - 2.5", "end-0.5"]).checks[0].window == (17.5, 19.5)
    assert _with_check([6, "end"], duration=85).checks[0].window == (6.0, 85.0)
    assert _with_check(["end-10", "end"], duration=5).checks[0].window == (0.0, 5.0)  # the last 10 s of 5 s
    assert _with_check(None).checks[0].window == (0.0, 20.0)
    with pytest.raises(
        ScenarioError,
        match=r"checks.0.window: times in \[0.0, 5.0\] \(the run\), got \[10.0, 20.0\]; "
        r"for the last N seconds of a run of any length write \[end-N, end\]",
    ):
        _with_check([10, 20], duration=5)
    for bad in (["end+1", "end"], ["start", "end"], ["end-x", "end"], [-1, "end"]):
        with pytest.raises(ScenarioError, match=r"checks.0.window.0: a time: seconds from the start"):
            _with_check(bad)
    with pytest.raises(ScenarioError, match=r"checks.0.window: start before end"):
        _with_check(["end", "end-1"])
    sc = _with_check(None, faults={"inject": [{"action": "drop", "role": "motor", "at": "end-1"}]})
    assert sc.faults.inject[0].at == 19.0


def test_a_fault_injected_at_the_end_is_refused_not_left_to_do_nothing():
    """At the end no tick is left for the fault to act on or be seen in: the run would pass as
    if none was asked for. The last step before it is the latest time (the control)."""
    expected = r"faults.inject.0.at: a time before the run's last step, in \[0.0, 19.999\] s"
    for at in ("end", 20.0, 19.9995, "end-0"):
        with pytest.raises(ScenarioError, match=expected):
            _with_check(None, faults={"inject": [{"action": "kill", "role": "motor", "at": at}]})
    sc = _with_check(None, faults={"inject": [{"action": "kill", "role": "motor", "at": 19.999}]})
    assert sc.faults.inject[0].at == 19.999


def test_the_readme_example_is_no_longer_bad_input():
    """`--set setpoints.omega_in=2.0 --set duration=5` on constant_swing used to fail on checks.1.window."""
    sc = load(ROOT / "scenarios/land/constant_swing.yaml", ["setpoints.omega_in=2.0", "duration=5"])
    assert sc.checks[1].window == (0.0, 5.0)
    assert load(ROOT / "scenarios/land/constant_swing.yaml").checks[1].window == (10.0, 20.0)


@pytest.mark.parametrize(
    "signal, role, setpoints",
    [
        ("brake", "speed", {"v_target": 0.3, "brake": 1.0}),
        ("omega_in", "speed", {"v_target": 0.3, "omega_in": 1.0}),
        ("rudder", "steering", {"omega_in": 1.0, "omega_out": 1.0, "rudder": 0.1}),
    ],
)
def test_one_writer_per_signal(signal, role, setpoints):
    data = yaml.safe_load(yaml.safe_dump(BASE))
    data["controllers"][role] = {"impl": "pid" if role == "speed" else "ccd_pd"}
    data["setpoints"] = setpoints
    with pytest.raises(ScenarioError) as e:
        parse(data, "x.yaml")
    assert e.value.field == f"setpoints.{signal}"
    assert f"the {role} controller writes {signal}" in e.value.expected
    del data["setpoints"][signal]  # positive control: the controller alone writes it
    parse(data, "x.yaml")
    # a setpoint on an FMU input no controller writes is that input's one writer
    data = yaml.safe_load(yaml.safe_dump(BASE))
    data["setpoints"]["brake"] = 0.5
    assert "brake" in parse(data, "x.yaml").setpoints


def test_parameters_checked_by_the_class_without_constructing_it(monkeypatch):
    """The loader asks the implementation's check_params and never constructs it (the LQR fins
    design ran on every load, once per sweep point)."""
    from frobot.controllers.fins import LqrFins
    from frobot.controllers.sdk import Controller, register

    def no(*a, **k):
        raise AssertionError("constructed at load")

    monkeypatch.setattr(LqrFins, "__init__", no)
    assert load(ROOT / "scenarios/water/straight.yaml", ["controllers.fins.impl=lqr"]).controllers["fins"].impl == "lqr"

    @register("motor", "test_ranged")
    class Ranged(Controller):
        params = {"gain": 1.0}

        @classmethod
        def check_params(cls, params):
            super().check_params(params)
            if not params.get("gain", 1.0) > 0:
                raise ValueError(f"gain: a positive number, got {params['gain']!r}")
            return params

        def step(self, t, inputs):
            return {"u_motor_l": 0.0, "u_motor_r": 0.0}

    data = yaml.safe_load(yaml.safe_dump(BASE))
    data["controllers"]["motor"] = {"impl": "test_ranged", "params": {"gain": -5}}
    with pytest.raises(ScenarioError, match=r"controllers.motor.params: gain: a positive number, got -5"):
        parse(data, "x.yaml")
    data["controllers"]["motor"]["params"]["gain"] = 5
    assert parse(data, "x.yaml").controllers["motor"].params == {"gain": 5}


def test_numbers_are_yaml_1_2s_not_1_1s():
    """YAML 1.1 made 90 of `1:30` and 30 of `3_0` (so `duration: 1:30` ran 90 s) and refused
    0o17; YAML 1.2, which the docs and the editors' schema follow, does the opposite. Each form
    written back reads back as it was."""
    from frobot.bridge.scenario_yaml import safe_dump, safe_load

    text = "[1:30, 3_0, 1_000, 0o17, 0x1F, 017, -5, +3, .5, 5., 1e3, .inf, -.inf, true, null]"
    got = safe_load(text)
    assert got[:-2] == ["1:30", "3_0", "1_000", 15, 31, 17, -5, 3, 0.5, 5.0, 1000.0, math.inf, -math.inf]
    assert got[-2:] == [True, None] and math.isnan(safe_load("x: .nan")["x"])
    assert safe_load(safe_dump(got)) == got
    with pytest.raises(ScenarioError, match=r"duration: seconds in \(0, 86400\], got '1:30'"):
        _with_check(None, duration="1:30")


def test_numbers_with_an_exponent_and_no_dot_are_numbers_everywhere(tmp_path):
    """YAML 1.1 (PyYAML) reads 1e3 and 1.5e3 as strings; our reader takes them as the numbers
    they are (YAML 1.2, the editors' schema), in a file, in --set and in --param, so a
    controller's parameter in that form is not refused. The run with kp=4e2 is the run with
    kp=400 (the control), byte for byte."""
    from frobot.bridge.cli import _params
    from frobot.bridge.scenario_yaml import safe_dump, safe_load

    assert safe_load("[1e3, -2E-5, 1.5e3, .5e3, 1000, 1e3x]") == [1000.0, -2e-05, 1500.0, 500.0, 1000, "1e3x"]
    assert safe_load(safe_dump(["1e3", 1e3])) == ["1e3", 1e3]  # written back (a sweep's points): the string quoted
    assert _params(["kp=4e2"]) == {"kp": 400.0}
    swing = ROOT / "scenarios" / "land" / "constant_swing.yaml"
    outs = {}
    for kp in ("4e2", "400"):
        outs[kp] = tmp_path / kp
        r = subprocess.run(
            [sys.executable, "-m", "frobot.bridge.cli", "run", str(swing), "--transport", "inproc", "--quiet"]
            + [
                "--out",
                str(outs[kp]),
                "--set",
                "duration=1",
                "--set",
                "checks=[]",
                "--set",
                f"controllers.motor.params.kp={kp}",
            ],
            capture_output=True,
            text=True,
            cwd=ROOT,
        )
        assert r.returncode == 0, r.stderr
    assert (outs["4e2"] / "timeseries.csv").read_bytes() == (outs["400"] / "timeseries.csv").read_bytes()


def test_two_plots_that_would_write_one_file_are_refused():
    """'a/b' and 'a_b' both give plots/a_b.png: the second picture replaced the first, and
    plot_errors said nothing. Distinct titles (the control) are taken, each to its own file."""
    two = [{"title": "a/b", "signals": ["v"]}, {"title": "a_b", "signals": ["x"]}]
    with pytest.raises(ScenarioError, match=r"plots.1.title: .*plots.0's \('a/b'\): both give plots/a_b.png"):
        _with_check(None, plots=two)
    sc = _with_check(None, plots=[two[0], {"title": "a b c", "signals": ["x"]}])
    assert [p.file_name for p in sc.plots] == ["a_b.png", "a_b_c.png"]


def test_a_bad_field_of_a_delay_is_named_not_its_tag():
    """A `delay` injection's tag is `action: delay`, and it has a field `delay` too: the error
    for its `duration` named `delay` (the tag followed as the field). Each bad field is named,
    and the same injection with both right loads (the control)."""
    delay = {"action": "delay", "role": "motor", "at": 1, "duration": 1.0, "delay": 0.5}
    with pytest.raises(ScenarioError, match=r"faults.inject.0.duration: a positive number of seconds, got 0"):
        _with_check(None, faults={"inject": [{**delay, "duration": 0}]})
    with pytest.raises(ScenarioError, match=r"faults.inject.0.delay: a number in \(0, 10\], got 0"):
        _with_check(None, faults={"inject": [{**delay, "delay": 0}]})
    assert _with_check(None, faults={"inject": [delay]}).faults.inject[0].delay == 0.5
