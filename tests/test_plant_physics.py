"""The FMU against the paper's equations (Section III, Table 1), computed here independently."""

from __future__ import annotations

import math

import numpy as np
import pytest

from frobot.bridge.plant import Plant, PlantError
from helpers import drive_gait

# Table 1 and Section III values, typed in again on purpose
G_p, G, L_1, L_2, L_G, h = 44.1, 7.35, 0.25, 0.30, 0.12, 0.1
psi_2, lam, mu_roll, K_air, g = math.pi / 9, 39 * math.pi / 360, 0.02, 0.1, 9.8
tl = math.tan(lam)


def beta_paper(phi, omega, V, inward):
    """Eq. (11) exactly as printed."""
    L = L_2
    if inward:
        if omega * L > math.sqrt(2) * V * math.sin(phi + math.pi / 4):
            return math.pi / 4
        return math.atan((omega * L - V * math.sin(phi)) / (V * math.cos(phi)))
    if omega * L > math.sqrt(2) * V * math.cos(phi + math.pi / 4):
        return -math.pi / 4
    return -math.atan((omega * L + V * math.sin(phi)) / (V * math.cos(phi)))


def N_paper(phi, beta):  # eq. (4)
    return (G_p * L_G + 2 * G * L_1 * math.cos(psi_2) + 2 * G * L_2 * math.cos(phi)) / (
        2 * L_1 * math.cos(psi_2) + 2 * L_2 * math.cos(phi) - 2 * tl * math.sin(beta) * math.sin(phi + beta) * h
    )


def F_forward_paper(phi, beta):  # eq. (3)
    return 2 * N_paper(phi, beta) * tl * math.sin(beta) * math.sin(phi + beta)


def a_paper(phi, beta, V):  # eq. (8)
    num = (G_p * L_G + 2 * G * L_1 * math.cos(psi_2) + 2 * G * L_2 * math.cos(phi)) * (
        2 * mu_roll - 2 * math.cos(phi + beta) * mu_roll + 2 * tl * math.sin(beta) * math.sin(phi + beta)
    )
    den = (2 * L_1 * math.cos(psi_2) + 2 * L_2 * math.cos(phi) - 2 * tl * math.sin(beta) * math.sin(phi + beta) * h) * (
        G_p + 2 * G
    )
    return (num / den - K_air * V / (G_p + 2 * G) - mu_roll) * g


# (phi, omega, V, inward): saturated and unsaturated wheels, both swing directions
POINTS = [
    (0.50, 1.17, 0.30, True),
    (0.80, 2.00, 0.50, True),
    (0.47, 0.50, 0.80, True),
    (0.86, 0.78, 0.45, True),
    (0.60, 0.78, 0.60, False),
    (0.70, 1.50, 0.20, False),
    (0.55, 0.30, 1.00, False),
]


@pytest.mark.parametrize("phi,omega,V,inward", POINTS)
def test_forces_and_acceleration_match_equations_3_4_8(fmu3, phi, omega, V, inward):
    rate = -omega if inward else omega  # inward swing makes phi smaller
    params = {"phi_l0": phi, "phi_r0": phi, "omega_l0": rate, "omega_r0": rate, "v0": V}
    with Plant(fmu3, inputs=[], outputs=["beta_l", "beta_r", "N", "F_forward", "a"], parameters=params) as p:
        beta_l, beta_r, N, F, a = p.read()
    beta = beta_paper(phi, omega, V, inward)
    assert beta_l == pytest.approx(beta, abs=1e-12) and beta_r == beta_l
    assert N == pytest.approx(N_paper(phi, beta), rel=1e-12)
    assert F == pytest.approx(F_forward_paper(phi, beta), rel=1e-12, abs=1e-12)
    assert a == pytest.approx(a_paper(phi, beta, V), rel=1e-12, abs=1e-12)


def test_sliding_limit_of_the_fmu_is_eq_10(fmu3):
    """The FMU's declared beta_max solves eq. (10), tan(lambda) sin(beta_max) = mu_slide, with its
    own lambda and mu_slide (to the paper's rounding, 2e-3 rad), and a wheel pushed far past it
    (slow robot, fast kick) sits at beta_max exactly, while a milder one is below it."""
    from fmpy import read_model_description

    start = {
        v.name: float(v.start)
        for v in read_model_description(str(fmu3)).modelVariables
        if v.name in ("beta_max", "lambda", "mu_slide")
    }
    assert math.asin(start["mu_slide"] / math.tan(start["lambda"])) == pytest.approx(start["beta_max"], abs=2e-3)
    for V, rate, saturated in ((0.05, -2.0, True), (0.8, -0.5, False)):
        with Plant(
            fmu3,
            inputs=[],
            outputs=["beta_l"],
            parameters={"phi_l0": 0.6, "phi_r0": 0.6, "omega_l0": rate, "omega_r0": rate, "v0": V},
        ) as p:
            beta = p.read()[0]
        assert bool(beta == start["beta_max"]) is saturated and abs(beta) <= start["beta_max"]


def test_beta_never_exceeds_pi_over_4(fmu3):
    t, y = drive_gait(fmu3, w_in=2.34, w_out=1.755, duration=6.0)
    beta = y[:, 3:5]
    assert np.abs(beta).max() <= math.pi / 4 + 1e-12
    assert np.abs(beta).max() > 0.7  # the limit is actually reached at this swing rate


def test_coasts_to_rest_with_zero_voltage(fmu3):
    with Plant(fmu3, inputs=["u_motor_l", "u_motor_r"], outputs=["v", "x"], parameters={"v0": 0.5}) as p:
        p.set_inputs([0.0, 0.0])
        v = []
        for _ in range(4000):
            p.step()
            v.append(p.read()[0])
        x_end = p.read()[1]
    v = np.array(v)
    assert np.all(np.diff(v[:1500]) < 0)  # decelerates while moving
    assert v[-1] == 0.0 and np.all(v[-500:] == 0.0)  # then stops and stays
    assert 0.2 < x_end < 1.0


def chatter(k: int) -> float:
    """V at tick k: +-20 V alternating, but 0 on every tick before a multiple of 5 (so the
    current has decayed at each sample a 5 ms log takes)."""
    return 0.0 if k % 5 == 4 else (20.0 if k % 2 == 0 else -20.0)


def test_i2t_is_the_current_squared_integrated_whatever_the_chatter(fmu3):
    """i2t_l against an independent sum: the chatter above for 0.5 s, the current read every
    10 us (10 us steps, 1 us substeps) and its square summed by the trapezoid rule. i2t_l at
    1 ms steps (the default 0.1 ms substeps: the closed form per substep, back-EMF frozen over
    it) within 0.2 % of that sum (0.06 % here), 0 at the start, never falling. The RMS of the
    current's samples at every 5th tick, as a log of 5 ms sees it, is a small part of it: what
    an `rms` check on i_l takes i2t_l for."""
    ticks, outputs = 500, ["i_l", "i2t_l"]
    with Plant(fmu3, inputs=["u_motor_l", "u_motor_r"], outputs=outputs, step_size=1e-5,
               parameters={"max_substep": 1e-6}) as p:  # fmt: skip
        i = [p.read()[0]]
        for k in range(ticks * 100):
            p.set_inputs([chatter(k // 100)] * 2)
            p.step()
            i.append(p.read()[0])
    oracle = float(np.trapezoid(np.square(i), dx=1e-5))
    with Plant(fmu3, inputs=["u_motor_l", "u_motor_r"], outputs=outputs) as p:
        assert p.read()[1] == 0.0
        logged, rising = [], []
        for k in range(ticks):
            if k % 5 == 0:
                logged.append(p.read()[0])
            p.set_inputs([chatter(k)] * 2)
            p.step()
            rising.append(p.read()[1])
        i2t = float(p.read()[1])
    assert i2t == pytest.approx(oracle, rel=2e-3)
    assert np.all(np.diff(rising) >= 0.0)  # never falls, as no square's integral does
    rms = math.sqrt(i2t / (ticks * 1e-3))
    assert rms > 8.0  # +-20 V across 1.2 Ohm four ticks in five
    assert math.sqrt(np.mean(np.square(logged))) < 0.1 * rms


def test_halving_the_substep_converges(fmu3):
    """Semi-implicit Euler is first order: the change from h to h/2 must be about half the change
    from 2h to h, and small in absolute terms (speed within 2 mm/s after 4 s)."""
    results = []
    for sub in (2e-4, 1e-4, 5e-5):
        t, y = drive_gait(fmu3, duration=4.0, parameters={"max_substep": sub})
        results.append(y[:, :2])
    d1 = np.abs(results[0] - results[1]).max(axis=0)
    d2 = np.abs(results[1] - results[2]).max(axis=0)
    assert d2[0] < 2e-3 and d2[1] < 5e-3
    assert np.all(d2 < 0.75 * d1)


def test_communication_step_does_not_change_the_integration(fmu3):
    """The substeps (max_substep) set the integration, not the communication step: held inputs
    over 1 s give the same result at 1 ms and 10 ms steps (the same substeps, so to 1e-9)."""
    finals = []
    for step in (1e-3, 1e-2):
        with Plant(
            fmu3,
            inputs=["u_motor_l", "u_motor_r", "rudder"],
            outputs=["x", "y", "v", "phi_l", "i_l"],
            parameters={"v0": 0.4},
            step_size=step,
        ) as p:
            p.set_inputs([4.0, 4.0, 0.2])
            for _ in range(int(round(1.0 / step))):
                p.step()
            finals.append(p.read().copy())
    np.testing.assert_allclose(finals[0], finals[1], rtol=1e-9, atol=1e-12)


# the legs start at the outer stop, moving into it at 5 rad/s (a start beyond a stop is refused)
STOPS = {"phi_stop_max": 0.85, "phi_stop_min": 0.48}
INTO_THE_STOP = {"phi_l0": 0.85, "phi_r0": 0.85, "omega_l0": 5.0, "omega_r0": 5.0}


def test_stable_with_a_ten_times_coarser_substep(fmu3):
    """Stability margin of the integrator: the gait driven into the mechanical stops (the
    stiffest part, k_stop = 2000 N.m/rad on J = 0.18 kg.m2: omega = 105 rad/s) stays bounded and
    close to the fine result with max_substep 1 ms, ten times the default. Positive control,
    that the test sees instability: stops 2000 times stiffer (omega = 4700 rad/s, past
    semi-implicit Euler's limit 2 / dt at 1 ms) blow up at 1 ms and hold at 0.1 ms."""

    def run(sub: float, k_stop: float = 2000.0) -> np.ndarray | None:
        """The speed and leg angle, or None if they left all bounds (the FMU refuses the
        driver's non-finite volts then)."""
        try:
            t, y = drive_gait(
                fmu3,
                w_in=2.34,
                w_out=1.755,
                pause=0.0,
                duration=3.0,
                outputs=("v", "phi_l"),
                parameters={"max_substep": sub, "k_stop": k_stop, **STOPS, **INTO_THE_STOP},
            )
        except PlantError:
            return None
        return y if np.all(np.isfinite(y)) and np.abs(y[:, 1]).max() < 1.2 else None

    fine, coarse = run(1e-4), run(1e-3)
    assert fine is not None and coarse is not None
    assert abs(coarse[1000:, 0].mean() - fine[1000:, 0].mean()) < 0.02 * fine[1000:, 0].mean()
    assert run(1e-4, k_stop=4e6) is not None and run(1e-3, k_stop=4e6) is None


def test_positive_slope_and_brake_slow_it(fmu3):
    def mean_speed(**params):
        brake = params.pop("brake", 0.0)
        t, y = drive_gait(fmu3, duration=6.0, parameters=params, brake=brake)
        return y[t > 3, 0].mean()

    flat = mean_speed()
    assert mean_speed(slope=math.radians(2)) < flat - 0.02
    assert mean_speed(slope=math.radians(-2)) > flat + 0.02
    assert mean_speed(brake=0.3) < flat - 0.02


def test_reversed_wheels_move_backward(fmu3):
    t, y = drive_gait(fmu3, duration=6.0, parameters={"wheel_direction": -1.0})
    forward_t, forward_y = drive_gait(fmu3, duration=6.0)
    assert y[-1, 1] < -0.5  # x went backward
    assert y[t > 3, 0].mean() == pytest.approx(-forward_y[forward_t > 3, 0].mean(), rel=0.05)


def test_rudder_turns_left_with_radius_near_half_metre(fmu3):
    with Plant(fmu3, inputs=["rudder"], outputs=["yaw_rate", "v", "gyro_z"], parameters={"v0": 0.5}) as p:
        p.set_inputs([0.75])
        p.step()
        r, v, gyro = p.read()
    assert r > 0 and gyro == r
    assert v / r == pytest.approx(0.5, rel=0.05)


def test_legs_stop_at_mechanical_limits(fmu3):
    with Plant(fmu3, inputs=["u_motor_l"], outputs=["phi_l"]) as p:
        p.set_inputs([12.0])
        for _ in range(3000):
            p.step()
        assert p.read()[0] == pytest.approx(math.pi / 3, abs=0.05)


def test_asymmetric_legs_turn_towards_the_weaker_side(fmu3):
    """Only the right leg swings: the right pushes, so the robot yaws left (positive)."""
    with Plant(fmu3, inputs=["u_motor_r"], outputs=["psi", "F_forward"], parameters={"v0": 0.3}) as p:
        p.set_inputs([-6.0])  # inward swing of the right leg, the power stroke
        for _ in range(150):
            p.step()
        psi, F = p.read()
    assert F > 0 and psi > 0


def _ccd(fmu, **params):
    with Plant(fmu, inputs=[], outputs=["ccd"], parameters={"track": 1, **params}) as p:
        return p.read().copy()


def _darkness_centroid(pixels, floor=0.9):
    dark = floor - pixels
    return float((np.arange(128) * dark).sum() / dark.sum())


def test_ccd_sees_a_straight_line_where_geometry_puts_it(fmu3):
    # hand computation with the defaults: row width 2 (0.12 / sin 0.5) tan 0.4, 128 pixels,
    # pixel 0 on the left; a line d to the robot's left is at pixel (W/2 - d) / pw - 1/2
    W = 2 * (0.12 / math.sin(0.5)) * math.tan(0.8)
    pw = W / 128
    centred = _ccd(fmu3)
    assert _darkness_centroid(centred) == pytest.approx(63.5, abs=1e-9)
    # the 25 mm line covers 25 / 4.03 = 6.2 pixels, fully or partly, at line brightness 0.1
    assert centred.min() == pytest.approx(0.1) and (centred < 0.5).sum() in (6, 7)
    for d in (0.03, -0.05):
        pixels = _ccd(fmu3, y0=-d)  # robot to the right of the line by d: line on its left
        # the centroid of a box sampled by pixels is off its centre by < 1/(8 * 6) pixel
        assert _darkness_centroid(pixels) == pytest.approx((W / 2 - d) / pw - 0.5, abs=0.025)
    lost = _ccd(fmu3, y0=-0.4)
    assert np.all(lost == 0.9)


def test_ccd_noise_and_quantisation_are_seeded(fmu3):
    a = _ccd(fmu3, ccd_noise=0.05, ccd_levels=256, noise_seed=7)
    b = _ccd(fmu3, ccd_noise=0.05, ccd_levels=256, noise_seed=7)
    c = _ccd(fmu3, ccd_noise=0.05, ccd_levels=256, noise_seed=8)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.allclose(a * 255, np.round(a * 255))
