"""The paper's land experiments (Section V) as scenario files, on the real FMU.

Short variants where the full one is slow; the full sweeps run with `pytest -m slow`.
Tolerances are the paper's where it states one (eq. 12 +-10 %), else stated in the scenario.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import oracle
from frobot.bridge.run import run_inproc
from frobot.bridge.scenario import load
from frobot.plant.paper import SWING_RANGE, eq12

ROOT = Path(__file__).resolve().parents[1]
LAND = ROOT / "scenarios" / "land"


def run(name: str, tmp_path: Path, *overrides: str) -> dict:
    summary = run_inproc(load(LAND / f"{name}.yaml", list(overrides)), tmp_path / name, quiet=True)
    failed = [(c["name"], c["value"], c["limit"]) for c in summary["checks"] if not c["passed"]]
    assert summary["passed"], failed
    return summary


def sweep(name: str, tmp_path: Path, *sets: str) -> dict:
    out = tmp_path / f"{name}_sweep"
    args = [
        sys.executable,
        "-m",
        "frobot.bridge.cli",
        "sweep",
        str(LAND / f"{name}.yaml"),
        "--out",
        str(out),
        "--quiet",
    ]
    for s in sets:
        args += ["--set", s]
    r = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=900)
    summary = json.loads((out / "sweep.json").read_text())
    assert r.returncode == 0, [
        (d["point"], [(c["name"], c["value"]) for c in d["checks"] if not c["passed"]]) for d in summary["details"]
    ]
    assert (out / "sweep.png").exists() and (out / "sweep.csv").exists()
    for d in summary["details"]:  # every point's own results, without its plots (not asked for) nor an empty plots/
        assert (out / d["point"] / "timeseries.csv").exists() and not (out / d["point"] / "plots").exists()
    return summary


def _fit_deviations(summary: dict, fit: str) -> list[float]:
    """Each point's steady mean against the paper's fit (12) `fit`, relative."""
    out = []
    for d in summary["details"]:
        c = d["checks"][0]
        out.append(c["mean"] / eq12(fit, c["omega_in"], c["omega_out"]) - 1.0)
    return out


SHORT = {"omega_in_sweep": "setpoints.omega_in=0.78,1.56,2.34", "omega_out_sweep": "setpoints.omega_out=0.78,1.755"}
# the tight loop's runs log the legs at 1 ms, and the sweep's own check is against the experiment
# fit: with legs that follow the ideal gait the FMU is where the paper's equations are, 10 %
# below its simulation fit at omega_in 2.34 (checked against the oracle instead)
TIGHT = ("controllers.motor.impl=ff_pd", "log=[v, phi_l, omega_l]", "log_interval=0.001", "checks.0.fit=eq12_exp")


def _ideal_gait_mean(w_in: float, w_out: float, window: tuple[float, float]) -> float:
    """The oracle (tests/oracle.py) with the ideal gait, no pause: mean speed over `window`, s."""
    ts, vs = oracle.integrate(oracle.ideal_gait(w_in, w_out), duration=window[1], dt=2e-4)
    t, v = np.array(ts), np.array(vs)
    return float(v[t > window[0]].mean())


def _check_tight_sweep(tmp_path: Path, s: dict, window: tuple[float, float]) -> None:
    """ff_pd's sweep: within +-10 % of the experiment fit; each point's mean within 1 % of the
    oracle's with the ideal gait (so against the simulation fit it deviates as the paper's own
    equations do); the legs within 1 mrad of the swing range and their rates within 8 % of the
    commanded ones (the issue: 0.465-0.868 rad and 1.36 rad/s at 1.17 with the soft loop)."""
    assert max(abs(d) for d in _fit_deviations(s, "eq12_exp")) <= 0.10
    for d in s["details"]:
        c = d["checks"][0]
        w_in, w_out = c["omega_in"], c["omega_out"]
        assert c["mean"] == pytest.approx(_ideal_gait_mean(w_in, w_out, window), rel=0.01), d["point"]
        ts = np.genfromtxt(tmp_path / d["point"] / "timeseries.csv", delimiter=",", names=True)
        late = ts["time"] > 1.0
        phi, rate = ts["phi_l"][late], ts["omega_l"][late]
        assert SWING_RANGE[0] - 1e-3 < phi.min() and phi.max() < SWING_RANGE[1] + 1e-3, d["point"]
        assert -rate.min() < 1.08 * w_in and rate.max() < 1.08 * w_out, d["point"]


@pytest.mark.parametrize("name", list(SHORT))
def test_omega_sweeps_short_within_10_percent_of_both_fits(tmp_path, name):
    """Eq. (12), both fits, with the motor PID: within the paper's +-10 % of each (the full
    sweeps' figures are in docs/fidelity.md)."""
    s = sweep(name, tmp_path, SHORT[name], "duration=12", "checks.0.window=[6, 12]")
    for fit in ("eq12_sim", "eq12_exp"):
        assert max(abs(d) for d in _fit_deviations(s, fit)) <= 0.10, fit


@pytest.mark.parametrize("name", list(SHORT))
def test_omega_sweeps_short_with_the_tight_leg_loop_follow_the_papers_equations(tmp_path, name):
    """Eq. (12) with the tight leg loop `ff_pd`, so that the result does not hang on a leg loop's
    overshoot: see _check_tight_sweep (the full sweeps' figures are in docs/fidelity.md)."""
    s = sweep(name, tmp_path, SHORT[name], "duration=12", "checks.0.window=[6, 12]", *TIGHT)
    _check_tight_sweep(tmp_path / f"{name}_sweep", s, (6.0, 12.0))


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SHORT))
def test_full_omega_sweeps(tmp_path, name):
    s = sweep(name, tmp_path)
    for fit in ("eq12_sim", "eq12_exp"):
        assert max(abs(d) for d in _fit_deviations(s, fit)) <= 0.10, fit


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SHORT))
def test_full_omega_sweeps_with_the_tight_leg_loop(tmp_path, name):
    s = sweep(name, tmp_path, *TIGHT)
    _check_tight_sweep(tmp_path / f"{name}_sweep", s, (12.0, 24.0))


def test_constant_swing_settles_within_two_periods_fig_13(tmp_path):
    s = run("constant_swing", tmp_path)
    assert s["checks"][0]["value"] <= 2 * 0.889  # the period-mean speed, s


def test_fuzzy_pid_reaches_and_tracks_0_5(tmp_path):
    """Fig. 19: from rest to 95 % of 0.5 m/s within 1.0 s (the paper: within a swing period),
    then 0.500 +- 0.01 m/s on average (the scenario's checks)."""
    s = run("fuzzy_pid_target", tmp_path)
    assert s["checks"][0]["value"] <= 1.0
    assert s["checks"][2]["value"] == pytest.approx(0.5, abs=0.01)


def test_speed_steps_metrics_per_step(tmp_path):
    s = run("speed_steps", tmp_path)
    steps = s["checks"][0]["steps"]
    assert [round(st["to"], 2) for st in steps] == [0.5, 0.4, 0.6]
    for st in steps:
        assert st["rise_time"] > 0 and st["settling_time"] <= 6.0


def test_regression_calibrated_mu_reverse_gives_fig_16(tmp_path):
    """A regression test of a calibration, not a fidelity check: mu_reverse was fitted so that
    the robot climbs below 4 deg and not at 4 deg (docs/fidelity.md). The physics of slopes is
    tested without it (test_plant_physics, test_oracle, and the readings below)."""
    s = sweep("slope_climb", tmp_path)
    means = [d["checks"][0]["value"] for d in s["details"]]
    assert all(m >= 0.02 for m in means[:4]) and all(m <= 0.0 for m in means[4:])
    assert means == sorted(means, reverse=True)  # steeper, slower


def test_slope_limit_depends_on_the_reading_of_eq_11_at_v_below_0(tmp_path):
    """At 4 deg, omega_in = 1.56 rad/s: with the kinematic reading the robot rolls back between
    kicks and loses ground (mean <= 0), with the literal one (a kick while rolling back gets
    +pi/4) it climbs (>= 0.02 m/s); the rest of the model the same."""
    means = {}
    for reading in (0, 1):
        s = run_inproc(
            load(LAND / "slope_climb.yaml", ["plant.slope=0.069813", f"plant.eq11_reverse={reading}", "plots=[]"]),
            tmp_path / f"r{reading}",
            quiet=True,
        )
        means[reading] = s["checks"][0]["value"]
    assert means[0] <= 0.0 < 0.02 <= means[1], means


def test_slope_descent_held_with_brake_control(tmp_path):
    s = run("slope_descent", tmp_path)
    assert s["metrics"]["x_final"] > 9.0  # it got down the whole slope


def test_slope_descent_speed_grows_without_brake_control(tmp_path):
    s = run("slope_descent_free", tmp_path)
    assert s["metrics"]["v_final"] > 1.5


def test_backward_locomotion_is_controllable(tmp_path):
    run("backward", tmp_path)


def test_pid_and_fuzzy_pid_compared_each_tuned_for_the_same_itae(tmp_path):
    """The comparison docs/fidelity.md reports: each tuned for the ITAE of the speed steps
    (controllers/speed_design.py), the plain PID reaches the lower ITAE (measured 2.81 against
    3.08, the mean over three placings of the steps in a stroke), and the ripple is the stroke's,
    the same for both within 5 % (0.0318 m/s at 0.6 m/s): the paper's "smoother with the fuzzy
    PID" is not reproduced. Both pass the scenario's checks (rise, overshoot, settling)."""
    from frobot.controllers.speed_design import itae

    s = sweep("pid_vs_fuzzy", tmp_path)
    by_impl = {d["point"].split("impl=")[1]: {c["name"]: c["value"] for c in d["checks"]} for d in s["details"]}
    assert set(by_impl) == {"pid", "fuzzy_pid"}
    ripple = {k: v["ripple at 0.6 m/s (speed std)"] for k, v in by_impl.items()}
    assert ripple["pid"] == pytest.approx(ripple["fuzzy_pid"], rel=0.05)
    j = {impl: itae(impl, {}) for impl in ("pid", "fuzzy_pid")}
    assert j["pid"] < j["fuzzy_pid"], j
