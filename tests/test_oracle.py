"""The FMU against an independent oracle of the paper's equations (tests/oracle.py), over whole
trajectories: forward, on slopes rolling back (V < 0, both readings of eq. 11), and through the
states where cos(phi + beta) < 0. The legs' logged trajectory drives the oracle, so the platform's
equations are compared alone; the ideal triangular gait shows what the leg loop adds."""

from __future__ import annotations

import math

import numpy as np
import pytest

import oracle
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
