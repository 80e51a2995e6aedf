"""The paper's land experiments (Section V) as scenario files, on the real FMU.

Short variants where the full one is slow; the full sweeps run with `pytest -m slow`.
Tolerances are the paper's where it states one (eq. 12 +-10 %), else stated in the scenario.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from frobot.bridge.run import run_inproc
from frobot.bridge.scenario import load

ROOT = Path(__file__).resolve().parents[1]
LAND = ROOT / "scenarios" / "land"


def run(name: str, tmp_path: Path, *overrides: str) -> dict:
    summary = run_inproc(load(LAND / f"{name}.yaml", list(overrides)), tmp_path / name, quiet=True)
    failed = [(c["name"], c["value"], c["limit"]) for c in summary["checks"] if not c["passed"]]
    assert summary["passed"], failed
    return summary


def sweep(name: str, tmp_path: Path, *sets: str) -> dict:
    out = tmp_path / f"{name}_sweep"
    args = [sys.executable, "-m", "frobot.bridge.cli", "sweep", str(LAND / f"{name}.yaml"), "--out", str(out), "--quiet"]
    for s in sets:
        args += ["--set", s]
    r = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=900)
    summary = json.loads((out / "sweep.json").read_text())
    assert r.returncode == 0, [(d["point"], [(c["name"], c["value"]) for c in d["checks"] if not c["passed"]])
                               for d in summary["details"]]
    assert (out / "sweep.png").exists() and (out / "sweep.csv").exists()
    for d in summary["details"]:  # every point's own results, without its plots (not asked for) nor an empty plots/
        assert (out / d["point"] / "timeseries.csv").exists() and not (out / d["point"] / "plots").exists()
    return summary


def _fit_deviations(summary: dict) -> list[float]:
    return [d["checks"][0]["value"] for d in summary["details"]]


def test_omega_in_sweep_short_within_10_percent_of_eq_12(tmp_path):
    s = sweep("omega_in_sweep", tmp_path, "setpoints.omega_in=0.78,1.56,2.34", "duration=12",
              "checks.0.window=[6, 12]")
    dev = _fit_deviations(s)
    assert max(abs(d) for d in dev) <= 0.10
    assert dev[-1] < dev[0]  # the FMU falls behind the fit at high swing rates, as measured


def test_omega_out_sweep_short_within_10_percent_of_eq_12(tmp_path):
    s = sweep("omega_out_sweep", tmp_path, "setpoints.omega_out=0.78,1.755", "duration=12",
              "checks.0.window=[6, 12]")
    assert max(abs(d) for d in _fit_deviations(s)) <= 0.10


@pytest.mark.slow
@pytest.mark.parametrize("name", ["omega_in_sweep", "omega_out_sweep"])
def test_full_omega_sweeps(tmp_path, name):
    s = sweep(name, tmp_path)
    assert max(abs(d) for d in _fit_deviations(s)) <= 0.10


def test_fuzzy_pid_reaches_and_tracks_0_5(tmp_path):
    s = run("fuzzy_pid_target", tmp_path)
    reach = s["checks"][0]["value"]
    assert 1.0 < reach <= 4.0  # seconds from rest (the paper: within one period, ~0.8 s)


def test_speed_steps_metrics_per_step(tmp_path):
    s = run("speed_steps", tmp_path)
    steps = s["checks"][0]["steps"]
    assert [round(st["to"], 2) for st in steps] == [0.5, 0.4, 0.6]
    for st in steps:
        assert st["rise_time"] > 0 and st["settling_time"] <= 6.0


def test_slope_climb_fig_16(tmp_path):
    s = sweep("slope_climb", tmp_path)
    means = [d["checks"][0]["value"] for d in s["details"]]
    assert all(m >= 0.02 for m in means[:4]) and all(m <= 0.0 for m in means[4:])
    assert means == sorted(means, reverse=True)  # steeper, slower


def test_slope_descent_held_with_brake_control(tmp_path):
    s = run("slope_descent", tmp_path)
    assert s["metrics"]["x_final"] > 9.0  # it got down the whole slope


def test_slope_descent_speed_grows_without_brake_control(tmp_path):
    s = run("slope_descent_free", tmp_path)
    assert s["metrics"]["v_final"] > 1.5


def test_backward_locomotion_is_controllable(tmp_path):
    run("backward", tmp_path)


def test_pid_and_fuzzy_pid_compared_on_the_same_target(tmp_path):
    s = sweep("pid_vs_fuzzy", tmp_path)
    by_impl = {d["point"].split("impl=")[1]: {c["name"]: c["value"] for c in d["checks"]} for d in s["details"]}
    assert set(by_impl) == {"pid", "fuzzy_pid"}
    for values in by_impl.values():
        assert values["speed std in steady state"] < 0.05
