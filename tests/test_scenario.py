"""Scenario files: the shipped ones load; every kind of bad input names file, field, expectation."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from frobot.bridge.scenario import ScenarioError, load, parse

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "scenarios").rglob("*.yaml"))
BASE = {"duration": 2.0, "controllers": {"motor": {"impl": "pid"}},
        "setpoints": {"omega_in": 1.17, "omega_out": 0.975}}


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
    _bad(lambda d: d.update(duration=-1), "duration", "a number in (0, 86400], got -1")
    _bad(lambda d: d.update(duration="long"), "duration", "finite number")
    _bad(lambda d: d.update(step=0.5), "step", "in [")
    _bad(lambda d: d.update(durration=3), "durration", "a known field")
    _bad(lambda d: d.update(fmi_version=4), "fmi_version", "2 or 3")
    _bad(lambda d: d.update(plant={"G_q": 1}), "plant.G_q", "a parameter of the FroBot FMU")
    _bad(lambda d: d.update(plant={"G_p": -4}), "plant.G_p", "a number at least 0.1, got -4")
    _bad(lambda d: d.update(plant={"track": 1.5}), "plant.track", "a whole number")
    _bad(lambda d: d["controllers"].update(wheels={"impl": "x"}), "controllers.wheels", "a role")
    _bad(lambda d: d["controllers"]["motor"].update(impl="nope"), "controllers.motor.impl", "available: ")
    _bad(lambda d: d["controllers"]["motor"].update(period=0.0015), "controllers.motor.period", "whole multiple")
    _bad(lambda d: d["controllers"]["motor"].update(params={"kq": 1}), "controllers.motor.params", "unknown parameter")
    _bad(lambda d: d["controllers"]["motor"].update(params={"hold_angle": [0.5] * 10000}), "controllers.motor.params",
         "under 30 kB")
    _bad(lambda d: d.update(setpoints={"omega_in": 1.0}), "controllers.motor", "a source for its input 'omega_out'")
    _bad(lambda d: d["setpoints"].update(omega_in=[[1, 2], [0.5, 1]]), "setpoints.omega_in.1", "increasing order")
    _bad(lambda d: d["setpoints"].update(v=0.5), "setpoints.v", "not an FMU output")
    _bad(lambda d: d.update(log=["v", "warp"]), "log.1", "got 'warp'")
    _bad(lambda d: d.update(log_interval=0.0015), "log_interval", "whole multiple")
    _bad(lambda d: d.update(checks=[{"kind": "median", "signal": "v", "max": 1}]), "checks.0.kind", "one of")
    _bad(lambda d: d.update(checks=[{"kind": "mean", "signal": "v"}]), "checks.0", "a limit")
    _bad(lambda d: d.update(checks=[{"kind": "mean", "signal": "v", "max": 1, "window": [1, 9]}]),
         "checks.0.window", "in [0.0, 2.0]")
    _bad(lambda d: d.update(checks=[{"kind": "settling", "signal": "v", "max": 1}]), "checks.0.average", "a positive number (required)")
    _bad(lambda d: d.update(faults={"policy": "pray"}), "faults.policy", "stop, wait")
    _bad(lambda d: d.update(plots=[{"signals": ["nope"]}]), "plots.0.signals", "got 'nope'")


def test_overrides_use_the_same_validation(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(BASE))
    sc = load(path, ["plant.slope=0.05", "controllers.motor.params.kp=300", "setpoints.omega_in=[[0, 1], [1, 2]]"])
    assert sc.plant["slope"] == 0.05 and sc.controllers["motor"].params["kp"] == 300
    assert sc.setpoints["omega_in"] == [(0.0, 1.0), (1.0, 2.0)]
    with pytest.raises(ScenarioError, match=r"s.yaml: plant.slope: a number in \[-0.6, 0.6\], got 3"):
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
    r = subprocess.run([sys.executable, "-m", "frobot.bridge.cli", "run", str(path), "--out", str(out)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2
    assert f"{path}: duration: a finite number, got 'forever'" in r.stderr
    assert not out.exists()
