"""The FMU against an independent oracle of the paper's equations (tests/oracle.py), over whole
trajectories: forward, on slopes rolling back (V < 0, both readings of eq. 11), and through the
states where cos(phi + beta) < 0. The legs' logged trajectory drives the oracle, so the platform's
equations are compared alone. With the ideal triangular gait the oracle is compared with the FMU
driven by the tight leg loop (`ff_pd`), motors and leg inertia included: what the legs add."""

from __future__ import annotations

import math

import numpy as np
import pytest

import oracle
from frobot.bridge.run import run_inproc
from frobot.bridge.scenario import parse
from frobot.plant.paper import eq12
from helpers import drive_gait

OUT = ("v", "phi_l", "omega_l", "beta_l", "N_l", "F_forward", "a")

# (omega_in, omega_out, pause, slope deg, eq11_reverse)
CASES = {
    "forward, Fig. 13 gait": (1.17, 0.975, 0.15, 0.0, 0),
    "forward, fastest, no pause": (2.34, 0.78, 0.0, 0.0, 0),
    "5 deg uphill, rolls back, kinematic": (1.56, 0.78, 0.15, 5.0, 0),
    "5 deg uphill, rolls back, literal": (1.56, 0.78, 0.15, 5.0, 1),
}


@pytest.fixture(scope="module", params=list(CASES))
def case(request, fmu3):
    w_in, w_out, pause, deg, reading = CASES[request.param]
    slope = math.radians(deg)
    t, y = drive_gait(
        fmu3,
        w_in=w_in,
        w_out=w_out,
        pause=pause,
        duration=8.0,
        outputs=OUT,
        parameters={"slope": slope, "eq11_reverse": reading},
    )
    return request.param, t, y, slope, ("kinematic", "literal")[reading]


def test_every_logged_state_matches_the_equations(case):
    """beta (11), N (4), F_forward (3) and a (8) at each of 8000 states, to 1e-9."""
    name, t, y, slope, reading = case
    v, phi, phi_dot, beta, N, F_fwd, a = y.T
    worst = 0.0
    n_back = n_cos = 0
    for k in range(len(t)):
        b, n, _, f, _ = oracle.contact(phi[k], phi_dot[k], v[k], slope, reading)
        acc = oracle.acceleration(phi[k], phi_dot[k], v[k], slope, reading)
        worst = max(worst, abs(b - beta[k]), abs(n - N[k]) / n, abs(2 * f - F_fwd[k]), abs(acc - a[k]))
        n_back += v[k] < 0
        n_cos += math.cos(phi[k] + b) < 0
    assert worst < 1e-9, name
    assert n_cos > 50  # the states where eq. (5) read literally would push, not resist
    if slope > 0:
        assert n_back > 1000  # it does roll back: the V < 0 branch is exercised


def test_whole_trajectory_matches_the_oracle(case):
    """The oracle integrates the speed from rest with the FMU's logged leg motion (1 ms samples,
    interpolated, 0.1 ms steps): mean speed over 4-8 s within 1 % (or 1 mm/s), and every sample
    within 1 mm/s (measured: 0.3 mm/s at most). Not sample by sample with the kinematic reading
    on the slope: there V = 0 is a switch (a kick at V > 0 gets +pi/4, at V < 0 a negative beta),
    so where the robot stops at the start of a kick a substep's difference sends the FMU and
    the oracle to either side, and the trajectories part (from 0.76 s here); the means agree."""
    name, t, y, slope, reading = case
    v, phi, phi_dot = y[:, 0], y[:, 1], y[:, 2]
    t0 = np.concatenate([[0.0], t])
    gait = oracle.replayed_gait(t0, np.concatenate([[oracle.PHI_MAX], phi]), np.concatenate([[0.0], phi_dot]))
    ts, vs = oracle.integrate(gait, duration=t[-1], slope=slope, reading=reading)
    vo = np.interp(t, ts, vs)
    late = t > 4
    assert v[late].mean() == pytest.approx(vo[late].mean(), rel=0.01, abs=1e-3), name
    if not (slope > 0 and reading == "kinematic"):
        assert np.abs(v - vo).max() < 1e-3, name


def test_literal_and_kinematic_readings_differ_only_backward(fmu3):
    """Positive control for the reading parameter: forward the two readings give the same bits;
    rolling back they differ (the literal kick is +pi/4, the kinematic one negative)."""
    runs = {}
    for deg in (0.0, 5.0):
        for reading in (0, 1):
            t, y = drive_gait(
                fmu3,
                w_in=1.56,
                w_out=0.78,
                duration=4.0,
                outputs=("v", "beta_l"),
                parameters={"slope": math.radians(deg), "eq11_reverse": reading},
            )
            runs[deg, reading] = y
    assert np.array_equal(runs[0.0, 0], runs[0.0, 1])
    assert not np.array_equal(runs[5.0, 0], runs[5.0, 1])


SWEEPS = [(w, 0.78) for w in (0.78, 1.17, 1.56, 1.95, 2.34)] + [(0.78, w) for w in (1.0, 1.17, 1.4, 1.56, 1.755)]


@pytest.mark.parametrize("w_in,w_out", SWEEPS)
def test_ideal_gait_oracle_against_the_simulation_fit(w_in, w_out):
    """The paper's equations with its ideal gait (no pause) against its own simulation fit (12):
    every point of both sweeps within 10.5 % (measured: omega_in -2.0, -3.2, -4.5, -7.1, -10.1 %;
    omega_out -3.4 .. -8.3 %; against the experiment fit -6.2 .. +2.2 %). A check of the paper
    against itself, and of the oracle."""
    ts, vs = oracle.integrate(oracle.ideal_gait(w_in, w_out), duration=12.0, dt=2e-4)
    ts, vs = np.array(ts), np.array(vs)
    steady = vs[ts > 6].mean()
    assert steady == pytest.approx(eq12("eq12_sim", w_in, w_out), rel=0.105)


@pytest.mark.parametrize("w_in,w_out", SWEEPS)
def test_steady_speed_matches_the_oracle_across_both_sweeps(fmu3, w_in, w_out):
    """Every point of Figs. 14 and 15 (no pause): the FMU's steady speed over 4-8 s within 1 %
    of the oracle's, given the same leg motion (measured: within 0.02 %, every sample within
    0.2 mm/s)."""
    t, y = drive_gait(fmu3, w_in=w_in, w_out=w_out, pause=0.0, duration=8.0, outputs=("v", "phi_l", "omega_l"))
    v, phi, phi_dot = y.T
    gait = oracle.replayed_gait(
        np.concatenate([[0.0], t]), np.concatenate([[oracle.PHI_MAX], phi]), np.concatenate([[0.0], phi_dot])
    )
    ts, vs = oracle.integrate(gait, duration=t[-1])
    vo = np.interp(t, ts, vs)
    late = t > 4
    assert v[late].mean() == pytest.approx(vo[late].mean(), rel=0.01)


def period_mean(t, v, rate, t_from: float) -> float:
    """Mean of v over the whole gait periods after t_from: from the first kick's start (the leg
    rate turning from outward to inward) to the last one, so no part-period biases it."""
    starts = np.flatnonzero((rate[:-1] > 0) & (rate[1:] <= 0)) + 1
    starts = starts[t[starts] >= t_from]
    assert len(starts) >= 3, "fewer than two whole periods in the window"
    return float(v[starts[0] : starts[-1]].mean())


_IDEAL: dict[tuple[float, float], float] = {}


def ideal_steady_speed(w_in: float, w_out: float, duration: float = 8.0) -> float:
    """The oracle with the ideal triangular gait (no pause): the period mean over 4 s to the end."""
    if (w_in, w_out) not in _IDEAL:
        gait = oracle.ideal_gait(w_in, w_out)
        ts, vs = oracle.integrate(gait, duration=duration)
        t = np.array(ts)
        rate = np.array([gait(s)[1] for s in t])
        _IDEAL[w_in, w_out] = period_mean(t, np.array(vs), rate, 4.0)
    return _IDEAL[w_in, w_out]


def run_with_motor(tmp_path, impl: str, w_in: float, w_out: float, duration: float = 8.0):
    """The whole stack in one process: the bridge steps the FMU at 1 ms, the motor role's `impl`
    generates the gait (no pause) and drives the legs. Returns the 1 ms timeseries."""
    sc = parse(
        {
            "duration": duration,
            "controllers": {"motor": {"impl": impl, "params": {"pause": 0.0}}},
            "setpoints": {"omega_in": w_in, "omega_out": w_out},
            "log": ["v", "phi_l", "phi_r", "omega_l"],
            "log_interval": 0.001,
        },
        "ideal_gait.yaml",
    )
    run_inproc(sc, tmp_path, quiet=True, mcap=False)
    return np.genfromtxt(tmp_path / "timeseries.csv", delimiter=",", names=True)


def _tight_loop_against_the_ideal_gait(tmp_path, w_in, w_out):
    d = run_with_motor(tmp_path, "ff_pd", w_in, w_out)
    fmu = period_mean(d["time"], d["v"], d["omega_l"], 4.0)
    assert fmu == pytest.approx(ideal_steady_speed(w_in, w_out), rel=0.01), (w_in, w_out)
    late = d["time"] > 1.0  # the legs follow the gait: its range, its rates
    assert oracle.PHI_MIN - 1e-3 < d["phi_l"][late].min() and d["phi_l"][late].max() < oracle.PHI_MAX + 1e-3
    assert -d["omega_l"][late].min() < 1.08 * w_in and d["omega_l"][late].max() < 1.08 * w_out
    assert np.array_equal(d["phi_l"], d["phi_r"])


ENDS = [(0.78, 0.78), (2.34, 0.78), (0.78, 1.755)]  # both sweeps' ends: the hardest reversals


@pytest.mark.parametrize("w_in,w_out", ENDS)
def test_tight_leg_loop_gives_the_ideal_gaits_steady_speed(tmp_path, w_in, w_out):
    """With the tight leg loop (`ff_pd`: supply-limited reversals, the model's inverse as
    feed-forward) the FMU, motors and leg inertia included, reaches the oracle's steady speed
    with the ideal triangular gait within 1 % (period means from 4 s to 8 s; measured: -0.15,
    -0.76, -0.04 %; what is left is the reversals' few ms at 30 V). Its legs stay within 1 mrad
    of the swing range, and their rates within 8 % of the commanded ones (measured: at most
    +6.9 %, for a few ms after a reversal while the loop takes up its lag; `pid`: +16 %)."""
    _tight_loop_against_the_ideal_gait(tmp_path, w_in, w_out)


@pytest.mark.slow
@pytest.mark.parametrize("w_in,w_out", SWEEPS)
def test_tight_leg_loop_gives_the_ideal_gaits_steady_speed_across_both_sweeps(tmp_path, w_in, w_out):
    """The same at every point of both eq. (12) sweeps (measured: omega_in 0.78..2.34: -0.15,
    -0.25, -0.35, -0.55, -0.76 %; omega_out 1.0..1.755: -0.11 .. +0.00 %)."""
    _tight_loop_against_the_ideal_gait(tmp_path, w_in, w_out)


def test_the_ideal_gait_comparison_can_fail(tmp_path):
    """Positive control of the 1 % check: the paper's soft PID loop overshoots the swing range at
    each reversal (0.469-0.874 rad at omega_out 1.755), and its steady speed is then more than
    1 % off the ideal gait's (measured +6.3 %), where the tight loop's is not."""
    d = run_with_motor(tmp_path, "pid", 0.78, 1.755)
    fmu = period_mean(d["time"], d["v"], d["omega_l"], 4.0)
    assert fmu != pytest.approx(ideal_steady_speed(0.78, 1.755), rel=0.01)
