"""The pass/fail engine (bridge/checks.py): every check kind gives a verdict with its value, or
value None and a note, for any signal (hypothesis); known answers for each kind; the step
metrics agree with python-control's step_info wherever step_info answers; and the runs that
crashed in step_info (a step never reaching 90 % of its target) now end with every check."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from frobot.bridge import cli
from frobot.bridge.checks import LARGEST, circle_radius, evaluate, step_metrics
from frobot.bridge.run import run_inproc
from frobot.bridge.scenario import Check, load
from frobot.bridge.scenario_schema import CHECK_KINDS, PAPER_FITS, STEP_METRICS, SWING_METRICS
from frobot.controllers import Controller, register
from frobot.plant.paper import SWING_RANGE, eq12

ROOT = Path(__file__).resolve().parents[1]
KEYS = {"name", "passed", "value", "limit", "kind", "signal", "window"}


def check(kind: str, window=(0.0, 10.0), **kw) -> Check:
    return Check(name=f"{kind} test", kind=kind, signal="y", window=window, **kw)


def run(c: Check, t, y, setpoints=None, columns=None) -> dict:
    """evaluate, plus what every result must be: plain JSON, and a value or a note."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    r = evaluate(c, t, y, setpoints or {}, columns or {"x": y, "y": y})
    assert KEYS <= set(r) and isinstance(r["passed"], bool)
    json.dumps(r, allow_nan=False)
    if r["value"] is None:
        assert not r["passed"] and r["note"]
    return r


def first_order(t, t0, start, target, tau):
    return np.where(t < t0, start, start + (target - start) * (1 - np.exp(-(t - t0) / tau)))


T = np.round(np.arange(0, 10001) * 1e-3, 12)  # 10 s at 1 ms


# --- known answers -----------------------------------------------------------------------------------


def test_mean_std_final_band_of_a_sine():
    y = 2.0 + np.sin(2 * np.pi * T)  # ten whole periods
    assert run(check("mean", min=1.99, max=2.01), T, y)["value"] == pytest.approx(2.0, abs=1e-12)
    assert run(check("std", max=1.0), T, y)["value"] == pytest.approx(1 / math.sqrt(2), rel=1e-4)
    assert run(check("final", window=(0.0, 2.25), min=0), T, y)["value"] == pytest.approx(3.0)
    band = run(check("band", min=0.99, max=3.01), T, y)
    assert band["value"] == pytest.approx([1.0, 3.0]) and band["passed"]
    assert not run(check("band", min=1.5, max=3.01), T, y)["passed"]  # the same signal, a tighter band
    assert not run(check("mean", min=2.1), T, y)["passed"]


def test_rms_against_numpy():
    """rms: sqrt(mean(y^2)) of the samples in the window, numpy's; a sine of amplitude A about 0
    has A / sqrt(2), a square wave of +-A has A; the limits judge it and the unit is the signal's.
    `average` is not rms's: a value set on the Check (as the loader never does) changes nothing."""
    rng = np.random.default_rng(7)
    y = rng.normal(0.5, 2.0, len(T))
    r = run(check("rms", window=(2.0, 7.0), max=3.0), T, y)
    w = (T >= 2.0) & (T <= 7.0)
    assert r["value"] == pytest.approx(float(np.sqrt(np.mean(y[w] ** 2))), rel=1e-12) and r["passed"]
    assert r["value"] == pytest.approx(float(np.linalg.norm(y[w]) / np.sqrt(w.sum())), rel=1e-12)
    sine = run(check("rms", max=1), T, 3.0 * np.sin(2 * np.pi * T))
    assert sine["value"] == pytest.approx(3 / math.sqrt(2), rel=1e-4)
    square = np.where(np.arange(len(T)) % 2, 20.0, -20.0)  # (+-20 V alternating every tick: noisy's)
    r = run(check("rms", max=5.0), T, square)
    assert r["value"] == pytest.approx(20.0) and not r["passed"] and r["unit"] == "m"  # (y: in m)
    assert run(check("rms", max=5.0, average=1.0), T, square)["value"] == pytest.approx(20.0)


def test_rms_of_a_motor_current_is_taken_from_its_square_integral():
    """rms of i_l with the FMU's i2t_l among the columns: sqrt of i2t's rise over the window
    over its length, whatever the samples of i_l say (here 0 at every sample, while i2t rises
    100 A^2 s a second: 10 A, where the samples give 0, as without i2t). A window of one sample,
    an i2t that falls (no square's integral) or is not finite: no value, a note, a fail."""
    quiet, rising = np.zeros(len(T)), 100.0 * T
    c = Check(name="rms i_l", kind="rms", signal="i_l", window=(2.0, 7.0), max=3.0)
    r = run(c, T, quiet, columns={"i_l": quiet, "i2t_l": rising})
    assert r["value"] == pytest.approx(10.0, rel=1e-12) and r["from"] == "i2t_l" and not r["passed"]
    assert r["unit"] == "A"
    plain = run(c, T, quiet, columns={"i_l": quiet})  # (no i2t_l logged: the samples, as any signal)
    assert plain["value"] == 0.0 and plain["passed"] and "from" not in plain
    dt = T[1] - T[0]
    one = Check(name="rms i_l", kind="rms", signal="i_l", window=(2.0, 2.0 + dt / 3), max=3.0)
    r = run(one, T, quiet, columns={"i_l": quiet, "i2t_l": rising})
    assert r["value"] is None and "needs two" in r["note"]
    falling = rising.copy()
    falling[3000:] -= 50.0
    r = run(c, T, quiet, columns={"i_l": quiet, "i2t_l": falling})
    assert r["value"] is None and "falls" in r["note"]
    broken = rising.copy()
    broken[4000] = np.nan
    r = run(c, T, quiet, columns={"i_l": quiet, "i2t_l": broken})
    assert r["value"] is None and "i2t_l" in r["note"]


def test_period_mean_removes_the_ripple():
    y = 0.5 + 0.2 * np.sin(2 * np.pi * T / 0.8)
    assert run(check("std", window=(2.0, 10.0), average=0.8), T, y)["value"] < 1e-12
    assert run(check("std", window=(2.0, 10.0)), T, y)["value"] == pytest.approx(0.2 / math.sqrt(2), rel=1e-3)


def test_settling_of_a_first_order_response():
    """1 - exp(-t / tau) is within 5 % of its final value from tau ln 20 on."""
    y = first_order(T, 0.0, 0.0, 1.0, 0.5)
    r = run(check("settling", average=1e-3, tolerance=0.05, max=2.0), T, y)
    assert r["value"] == pytest.approx(0.5 * math.log(20), abs=2e-3) and r["passed"]
    # a sine about a constant is settled from the start when averaged over its period
    assert (
        run(check("settling", average=0.8, tolerance=0.01, max=1), T, 1 + 0.3 * np.sin(2 * np.pi * T / 0.8))["value"]
        == 0.0
    )


def test_settling_in_a_window_shorter_than_the_averaging():
    r = run(check("settling", window=(5.0, 5.5), average=1.0, max=10), T, np.ones_like(T))
    assert r["value"] is None and "no longer than the averaging" in r["note"]


def test_settling_needs_the_average_to_stay_in_the_band_for_hold_seconds():
    """A run cut short has not shown that it settles: its last average is its own final value.
    1 - exp(-t / 2) over 3 s, averaged over 1 s, is 'in the band' only near the end."""
    y = first_order(T, 0.0, 0.0, 1.0, 2.0)
    short = run(check("settling", window=(0.0, 3.0), average=1.0, max=10), T, y)
    assert short["value"] is None and not short["passed"] and "hold" in short["note"]
    assert 0 < short["settling_time"] < 2.0  # what it would have said
    # positive controls: the whole 10 s does settle (5 %: tau ln 20 = 6.0 s; the value is the
    # start of the averaging window, so up to 1 s earlier); and a hold shorter than what the
    # short run gives passes
    full = run(check("settling", average=1.0, max=10), T, y)
    assert full["passed"] and 2.0 * math.log(20) - 1.0 <= full["value"] <= 2.0 * math.log(20)
    held = 3.0 - 1.0 - short["settling_time"]
    assert run(check("settling", window=(0.0, 3.0), average=1.0, max=10, hold=held / 2), T, y)["passed"]


def test_a_cut_short_run_of_constant_swing_does_not_pass_the_settling_check(tmp_path):
    short = cli.main(
        [
            "run",
            str(ROOT / "scenarios/land/constant_swing.yaml"),
            "--transport",
            "inproc",
            "--set",
            "duration=2.2",
            "--quiet",
            "--out",
            str(tmp_path / "short"),
        ]
    )
    s = json.loads((tmp_path / "short" / "summary.json").read_text())
    settle = next(c for c in s["checks"] if c["kind"] == "settling")
    assert short == 1 and not settle["passed"] and "hold" in settle["note"]
    cli.main(  # other checks of the scenario may want the whole 20 s
        [
            "run",
            str(ROOT / "scenarios/land/constant_swing.yaml"),
            "--transport",
            "inproc",
            "--set",
            "duration=6",
            "--quiet",
            "--out",
            str(tmp_path / "whole"),
        ]
    )
    s = json.loads((tmp_path / "whole" / "summary.json").read_text())
    settle = next(c for c in s["checks"] if c["kind"] == "settling")
    assert settle["passed"] and settle["value"] < 1.778, settle


def test_reach():
    r = run(check("reach", window=(2.0, 10.0), level=4.5, max=3.0), T, T)
    assert r["value"] == pytest.approx(2.5, abs=1e-9) and r["passed"]
    assert run(check("reach", window=(0.0, 10.0), level=-1.0, max=3.0), T, 5 - T)["value"] == pytest.approx(6.0)
    never = run(check("reach", window=(0.0, 2.0), level=4.5, max=3.0), T, T)
    assert never["value"] is None and never["note"] == "never reached 4.5"


def _gait(
    omega_in: float, omega_out: float, pause: float, lo=3 * math.pi / 20, hi=11 * math.pi / 40, seconds=10.0, dt=0.005
):
    """The motor's reference as a leg angle: down from hi to lo at omega_in, up at omega_out, a
    pause at hi; sampled every dt (the pieces are straight: interpolated crossings are exact)."""
    down, up = (hi - lo) / omega_in, (hi - lo) / omega_out
    period = down + up + pause
    t = np.arange(0.0, seconds, dt)
    s = t % period
    y = np.where(s < down, hi - omega_in * s, np.where(s < down + up, lo + omega_out * (s - down), hi))
    return t, y, period


def test_swing_rates_and_period_of_the_gait():
    """Known answers: the gait of Fig. 13 (1.17 rad/s in, 0.975 out, 0.15 s pause: 0.888 s),
    and a sine, whose middle 60 % (between -0.6 A and 0.6 A) takes 2 asin(0.6) / w."""
    t, y, period = _gait(1.17, 0.975, 0.15)
    assert period == pytest.approx(0.8884, abs=1e-4)
    for metric, want in (("inward_rate", 1.17), ("outward_rate", 0.975), ("period", period)):
        r = run(check("swing", metric=metric, min=0.0), t, y)
        assert r["value"] == pytest.approx(want, rel=1e-9), r
        assert r["unit"] == ("s" if metric == "period" else "m/s") and r["inward_strokes"] >= 10  # (y: in m)
    A, T = 0.2, 0.8
    t = np.arange(0.0, 10.0, 1e-4)
    y = A * np.sin(2 * np.pi * t / T)
    rate = 1.2 * A / (2 * math.asin(0.6) / (2 * math.pi / T))
    for metric, want in (("inward_rate", rate), ("outward_rate", rate), ("period", T)):
        assert run(check("swing", metric=metric, min=0.0), t, y)["value"] == pytest.approx(want, rel=1e-5)


def test_swing_rate_against_its_setpoint():
    """With `setpoint`: the rate relative to the setpoint in force at the window's start, in the
    unit 1 (the console's %); a setpoint of 0 there gives no value."""
    t, y, _ = _gait(1.17, 0.8, 0.15)
    sp = {"omega_out": [(0.0, 0.0), (2.0, 1.0)]}
    r = run(check("swing", window=(2.0, 10.0), metric="outward_rate", setpoint="omega_out", min=-0.1), t, y, sp)
    assert r["value"] == pytest.approx(-0.2) and (r["rate"], r["reference"]) == (pytest.approx(0.8), 1.0)
    assert r["unit"] == "1" and not r["passed"]  # (-20 % against a min of -10 %)
    r = run(check("swing", window=(0.0, 10.0), metric="outward_rate", setpoint="omega_out", min=-0.1), t, y, sp)
    assert r["value"] is None and r["note"] == "omega_out is 0 at the window's start: no relative deviation"


def test_swing_tells_a_slower_return_and_a_missing_pause():
    """The same strokes but the return at 0.8 rad/s, or no pause: the metric that differs moves
    and the others do not; a constant signal and less than one stroke have no value."""
    t, y, _ = _gait(1.17, 0.8, 0.15)
    assert run(check("swing", metric="outward_rate", min=0.0), t, y)["value"] == pytest.approx(0.8)
    assert run(check("swing", metric="inward_rate", min=0.0), t, y)["value"] == pytest.approx(1.17)
    t, y, period = _gait(1.17, 0.975, 0.0)
    assert run(check("swing", metric="period", min=0.0), t, y)["value"] == pytest.approx(period) != 0.889
    flat = run(check("swing", metric="inward_rate", min=0.0), t, np.full_like(t, 0.5))
    assert flat["value"] is None
    assert flat["note"] == "no whole swing in the window (falling strokes: 0, rising: 0) (y from 0.5 to 0.5)"
    t, y, _ = _gait(1.17, 0.975, 0.15, seconds=0.3)  # (half a kick: its own range's 20-80 % once)
    assert run(check("swing", metric="inward_rate", min=0.0), t, y)["value"] is None
    ramp = np.linspace(0.0, 1.0, len(t))
    assert run(check("swing", metric="outward_rate", min=0.0), t, ramp)["value"] is None  # (no swing at all)


def test_no_single_rate_both_ways_passes_constant_swings_rate_checks():
    """constant_swing's bands, each stroke -3..+10 % of its setpoint (1.17 in, 0.975 out): a
    motor at one rate r both ways needs r >= 1.135 for the kick and r <= 1.0725 for the return,
    so none passes both (the reviewer's 1.07 rad/s passed the first version's +-10 %). Tried at
    r from 0.8 to 1.5 rad/s in 5 mrad/s steps; the control: the commanded rates pass."""
    sc = load(ROOT / "scenarios" / "land" / "constant_swing.yaml")
    kick, ret = (
        next(c for c in sc.checks if c.metric == m and c.kind == "swing") for m in ("inward_rate", "outward_rate")
    )
    sp = {"omega_in": [(0.0, 1.17)], "omega_out": [(0.0, 0.975)]}

    def passes(w_in: float, w_out: float) -> bool:
        t, y, _ = _gait(w_in, w_out, 0.15)
        both = [Check(**{**c.__dict__, "window": (0.0, 10.0)}) for c in (kick, ret)]
        return all(run(c, t, y, sp)["passed"] for c in both)

    assert passes(1.17, 0.975) and passes(1.17 * 1.05, 0.975 * 1.07)
    assert not any(passes(r, r) for r in np.arange(0.8, 1.5, 0.005))


def test_swing_of_a_range_of_one_ulp_has_no_value_not_a_crash():
    """A signal swinging by one ulp around 1e10: its 20 % and 80 % levels round to its bounds,
    so no sample passes below the lower one: no stroke, no value, with the note. (The check's
    guards against a stroke of no time, a < b and left < at, are for ranges no float splits.)"""
    t = np.arange(0.0, 10.0, 0.005)
    y = 1e10 + np.where(np.sin(2 * np.pi * t) > 0, np.spacing(1e10), 0.0)
    r = run(check("swing", metric="inward_rate", min=0.0), t, y)
    assert r["value"] is None and r["note"].startswith("no whole swing in the window"), r


def test_swing_is_not_fooled_by_noise_a_stop_or_strokes_that_average_out():
    """5 mrad of noise on the gait: the same rates and period within 2 % (before: the middle's
    crossings chattered and the period halved). Legs that stop after 2 s of a 10 s window: no
    value, the note says from when. Strokes alternating at 0.7 and 1.3 times the rate average to
    the rate, but against the setpoint the worst stroke is the value (30 % off)."""
    t, y, period = _gait(1.17, 0.975, 0.15)
    noisy = y + np.random.default_rng(1).normal(0.0, 0.005, len(y))
    for metric, want in (("inward_rate", 1.17), ("outward_rate", 0.975), ("period", period)):
        assert run(check("swing", metric=metric, min=0.0), t, noisy)["value"] == pytest.approx(want, rel=0.02)
    stopped = np.where(t < 2.0, y, y[np.argmax(t >= 2.0)])
    r = run(check("swing", metric="period", min=0.0), t, stopped)
    assert r["value"] is None and r["note"].startswith("the swing stops: no stroke from t = 1."), r
    down = [1.17 * 0.7, 1.17 * 1.3]
    pieces, t0 = [], 0.0
    for k in range(12):  # strokes alternating in rate, the return and pause as commanded
        w = down[k % 2]
        seg_t, seg_y, _ = _gait(w, 0.975, 0.15, seconds=(0.3927 / w + 0.3927 / 0.975 + 0.15))
        pieces.append((seg_t + t0, seg_y))
        t0 += seg_t[-1] + 0.005
    t, y = np.concatenate([p[0] for p in pieces]), np.concatenate([p[1] for p in pieces])
    mean = run(check("swing", metric="inward_rate", min=0.0), t, y)
    assert mean["value"] == pytest.approx(1.17, rel=0.05)  # (the mean alone would pass a 10 % band)
    sp = {"omega_in": [(0.0, 1.17)]}
    worst = run(check("swing", metric="inward_rate", setpoint="omega_in", min=-0.1, max=0.1), t, y, sp)
    assert abs(worst["value"]) == pytest.approx(0.3, abs=0.01) and not worst["passed"]


def test_turn_radius_of_an_arc():
    a = np.linspace(0, np.pi / 2, len(T))
    cols = {"x": 1 + 0.5 * np.cos(a), "y": 2 + 0.5 * np.sin(a)}
    r = run(check("turn_radius", min=0.45, max=0.55), T, cols["x"], columns=cols)
    assert r["value"] == pytest.approx(0.5, abs=1e-9) and r["passed"]
    line = run(check("turn_radius", max=1.0), T, T, columns={"x": T, "y": 2 * T})
    assert line["value"] is None and "fits no circle" in line["note"]
    assert circle_radius(np.array([1.0, 1.0, 1.0]), np.array([2.0, 2.0, 2.0])) == math.inf  # standing still


def test_paper_fit():
    ref = eq12("eq12_sim", 1.17, 0.975)
    sp = {"omega_in": [(0.0, 1.17)], "omega_out": [(0.0, 0.975)]}
    r = run(check("paper_fit", window=(5.0, 10.0), min=-0.15, max=0.15), T, np.full(len(T), 1.1 * ref), sp)
    assert r["value"] == pytest.approx(0.1, abs=1e-12) and r["passed"]
    assert r["reference"] == ref and r["omega_in"] == 1.17 and r["omega_out"] == 0.975
    late = {"omega_in": [(6.0, 1.17)], "omega_out": [(6.0, 0.975)]}  # nothing set at the window's start
    r = run(check("paper_fit", window=(5.0, 10.0), min=-0.15, max=0.15), T, np.ones(len(T)), late)
    assert r["value"] is None and "gives 0 m/s" in r["note"]


def test_steps_of_first_order_responses():
    """Rise (10 to 90 %) tau ln 9, settling (5 %) tau ln 20, no overshoot, for steps up and down."""
    tau = 0.4
    y = first_order(T, 2.0, 0.2, 0.6, tau)
    y = np.where(T >= 6.0, first_order(T, 6.0, y[6000], 0.3, tau), y)
    sp = {"v_target": [(0.0, 0.2), (2.0, 0.6), (6.0, 0.3)]}
    for metric, expected in (
        ("rise_time", tau * math.log(9)),
        ("settling_time", tau * math.log(20)),
        ("overshoot", 0.0),
    ):
        r = run(check("steps", window=(1.0, 10.0), setpoint="v_target", tolerance=0.05, metric=metric, max=5), T, y, sp)
        assert [s["to"] for s in r["steps"]] == [0.6, 0.3]
        assert r["value"] == pytest.approx(expected, abs=2e-3) and r["passed"]
        for s in r["steps"]:
            assert s[metric] == pytest.approx(expected, abs=2e-3)


def test_steps_average_from_the_runs_start_not_the_windows():
    """A step at 5 s on a ripple of period 1 s, averaged over that period: a window that begins
    0.1 s before the step gives the step the same "from" (the period mean, 0.3) and the same
    metrics as one that begins 3 s before. Before, the average began at the window: its "from"
    was the mean of a tenth of a ripple."""
    y = np.where(T < 5.0, 0.3, first_order(T, 5.0, 0.3, 0.5, 0.3)) + 0.05 * np.sin(2 * np.pi * T)
    sp = {"v": [(0.0, 0.3), (5.0, 0.5)]}
    late, early = (
        run(check("steps", window=(w0, 10.0), setpoint="v", average=1.0, tolerance=0.05, max=6), T, y, sp)
        for w0 in (4.9, 2.0)
    )
    assert late["steps"][0]["from"] == pytest.approx(0.3, abs=1e-9)
    assert late["steps"] == early["steps"] and late["value"] == early["value"]


def test_steps_overshoot_of_an_underdamped_response():
    """A second-order step response, zeta 0.3: overshoot 100 exp(-zeta pi / sqrt(1 - zeta^2)) = 37.2 %."""
    zeta, wn = 0.3, 4.0
    wd, s = wn * math.sqrt(1 - zeta**2), T - 1.0
    y = np.where(
        s < 0, 0.0, 1 - np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * s))
    )
    r = run(check("steps", window=(0.5, 10.0), setpoint="u", metric="overshoot", max=40), T, y, {"u": [(1.0, 1.0)]})
    assert r["value"] == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), abs=0.01)
    assert r["passed"]


def test_a_spread_of_one_sample_is_no_value():
    """A std check whose window holds one sample gave 0 and passed any limit; two samples give
    their spread (the control)."""
    y = np.sin(T)
    one = run(check("std", window=(9.9995, 10.0), max=0.01), T, y)
    assert one["value"] is None and not one["passed"] and "1 sample in the window" in one["note"], one
    two = run(check("std", window=(9.999, 10.0), max=0.01), T, y)
    assert two["value"] == pytest.approx(abs(y[-1] - y[-2]) / 2) and two["passed"], two


def test_a_step_that_never_reaches_90_percent_gives_a_verdict():
    """It raised IndexError inside step_info: traceback, `checks: []`. Not reached, it has no
    rise time, and no overshoot either."""
    y = first_order(T, 2.0, 0.0, 0.8, 0.3)  # gets to 80 % of the step to 1.0
    sp = {"v": [(2.0, 1.0)]}
    settling = run(check("steps", window=(1.0, 10.0), setpoint="v", tolerance=0.1, max=6), T, y, sp)
    assert settling["value"] is None and not settling["passed"]
    assert settling["note"] == (
        "the step at t = 2 s: never reached 90 % of the step; not within 10 % of the target at the end"
    )
    assert settling["steps"][0]["rise_time"] is None and settling["steps"][0]["settling_time"] is None
    # nor an overshoot: "0 %" passed a step a controller never made (a fixed gait on speed_steps)
    overshoot = run(check("steps", window=(1.0, 10.0), setpoint="v", metric="overshoot", max=10), T, y, sp)
    assert overshoot["value"] is None and not overshoot["passed"]
    assert overshoot["note"].startswith("the step at t = 2 s: never reached 90 % of the step")
    reached = first_order(T, 2.0, 0.0, 0.95, 0.3)  # the control: at 95 % it rose, and never went over
    overshoot = run(check("steps", window=(1.0, 10.0), setpoint="v", metric="overshoot", max=10), T, reached, sp)
    assert overshoot["value"] == 0.0 and overshoot["passed"]
    # within a 25 % band it does settle, though it never rises to 90 %
    wide = run(check("steps", window=(1.0, 10.0), setpoint="v", tolerance=0.25, max=6), T, y, sp)
    assert wide["value"] == pytest.approx(0.3 * math.log(0.8 / 0.05), abs=2e-3)


def test_steps_without_a_step_in_the_window():
    r = run(check("steps", window=(3.0, 10.0), setpoint="v", max=6), T, T, {"v": [(1.0, 1.0)]})
    assert r["value"] is None and r["note"] == "no step of v in the window" and r["steps"] == []


def test_no_samples_and_non_finite_samples():
    y = np.ones(len(T))
    assert run(check("mean", window=(20.0, 30.0), max=2), T, y)["note"] == "no samples in the window"
    y[3000] = math.nan
    r = run(check("mean", window=(2.0, 4.0), max=2), T, y)
    assert r["value"] is None and r["note"] == "y is not finite (or beyond 1e+150) at 1 samples from t = 3 s"
    assert run(check("mean", window=(4.0, 6.0), max=2), T, y)["value"] == 1.0  # positive control
    # a period mean sums from the start: a NaN before the window is in it
    assert run(check("mean", window=(4.0, 6.0), average=0.5, max=2), T, y)["value"] is None
    y[3000] = 2 * LARGEST
    assert run(check("final", window=(2.0, 4.0), max=2), T, y)["value"] is None


# --- step metrics against python-control -------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(
    y=st.lists(st.floats(-3, 3), min_size=2, max_size=200),
    threshold=st.floats(0.01, 0.5),
    dt=st.sampled_from([1e-3, 0.005, 0.1]),
)
def test_step_metrics_equal_step_info_where_it_answers(y, threshold, dt):
    import control as ct

    unit = np.array([0.0] + y)  # a unit step response starts at 0
    t = np.arange(len(unit)) * dt
    ours = step_metrics(t, unit, threshold)
    if not (unit >= 0.9).any():  # step_info raises IndexError here; we give None and a note
        with pytest.raises(IndexError):
            ct.step_info(unit, T=t, yfinal=1.0, SettlingTimeThreshold=threshold)
        assert ours["rise_time"] is None and "never reached 90 %" in ours["note"]
        return
    info = ct.step_info(unit, T=t, yfinal=1.0, SettlingTimeThreshold=threshold)
    assert ours["rise_time"] == info["RiseTime"] and ours["overshoot"] == info["Overshoot"]
    if math.isnan(info["SettlingTime"]):
        assert ours["settling_time"] is None and "not within" in ours["note"]
    else:
        assert ours["settling_time"] == info["SettlingTime"]


# --- every kind, any signal -------------------------------------------------------------------------

any_float = st.floats(allow_nan=True, allow_infinity=True)
signals = st.one_of(
    st.lists(any_float, max_size=120),  # anything
    st.tuples(any_float, st.integers(0, 120)).map(lambda c: [c[0]] * c[1]),  # constant
    st.tuples(st.floats(-2, 2), st.floats(0.01, 3), st.integers(0, 400)).map(  # a step response
        lambda c: list(first_order(np.arange(c[2]) * 0.01, 0.5, 0.0, c[0], c[1]))
    ),
)
limit = st.one_of(st.floats(-10, 10), st.just(-math.inf), st.just(math.inf))


@st.composite
def cases(draw):
    y = np.array(draw(signals), dtype=float)
    n = len(y)
    dt = draw(st.sampled_from([1e-3, 0.01, 0.5]))
    t = draw(st.floats(0, 5)) + np.arange(n) * dt
    span = (t[-1] if n else 1.0) + 1.0
    w0 = draw(st.floats(-1.0, span))
    w1 = w0 + draw(st.floats(1e-3, span + 1.0))
    kind = draw(st.sampled_from(CHECK_KINDS))
    lo, hi = sorted([draw(limit), draw(limit)])
    signal = draw(st.sampled_from(["y", "i_l"]))  # (i_l: an rms takes the FMU's i2t_l, drawn below)
    c = Check(
        name="any",
        kind=kind,
        signal=signal,
        window=(w0, w1),
        min=lo,
        max=hi,
        tolerance=draw(st.floats(1e-3, 1.0)),
        average=draw(st.sampled_from([0.0, dt, 0.3, 2.0])),
        level=draw(st.floats(-3, 3)),
        setpoint="sp",
        metric=draw(st.sampled_from(SWING_METRICS if kind == "swing" else STEP_METRICS)),
        fit=draw(st.sampled_from(PAPER_FITS)),
    )
    times = sorted(draw(st.lists(st.floats(-1.0, span), max_size=4)))
    sp = [(a, draw(st.floats(-3, 3))) for a in times]
    setpoints = {"sp": sp, "omega_in": sp, "omega_out": [(0.0, draw(st.floats(0, 6)))]}
    columns = {"x": y, "y": np.array(draw(st.lists(any_float, min_size=n, max_size=n)) if n else [], dtype=float)}
    if n and draw(st.booleans()):  # x, y on a circle of radius 2 where x allows
        with np.errstate(all="ignore"):
            columns["y"] = np.sqrt(np.clip(4 - columns["x"] ** 2, 0, None))
    if signal == "i_l":
        columns["i_l"] = y
        if draw(st.booleans()):  # the running integral of its square, as the FMU's
            with np.errstate(all="ignore"):
                columns["i2t_l"] = np.cumsum(np.square(y) * dt)
        else:  # anything
            columns["i2t_l"] = np.array(draw(st.lists(any_float, min_size=n, max_size=n)) if n else [], dtype=float)
    return c, t, y, setpoints, columns


@settings(max_examples=800, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=cases())
def test_every_kind_gives_a_verdict_for_any_signal(case):
    c, t, y, setpoints, columns = case
    with np.errstate(all="ignore"):
        r = run(c, t, y, setpoints, columns)
    assert r["kind"] == c.kind and r["window"] == list(c.window)
    v = r["value"]
    if v is None:
        return
    if c.kind == "band":
        assert len(v) == 2 and v[0] <= v[1] and r["passed"] == (c.min <= v[0] and v[1] <= c.max)
    else:
        assert math.isfinite(v) and r["passed"] == (c.min <= v <= c.max)
    for s in r.get("steps", []):
        assert {"time", "from", "to", "rise_time", "overshoot", "settling_time"} <= set(s)
        assert all(s[m] is not None for m in STEP_METRICS) or s["note"]


def test_every_kind_is_exercised():
    assert set(CHECK_KINDS) == {
        "mean",
        "band",
        "final",
        "std",
        "rms",
        "settling",
        "reach",
        "steps",
        "swing",
        "paper_fit",
        "turn_radius",
    }


# --- the runs that crashed ------------------------------------------------------------------------------


def _strict_json(path: Path) -> dict:
    def refuse(name):
        raise ValueError(f"{path} holds {name}")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_speed_steps_with_an_under_performing_controller(tmp_path, capsys):
    """Fixed swing rates instead of the fuzzy PID: no step reaches 90 % of its target. The run ends
    with every check and exit 1; the console says why the settling check has no value."""
    code = cli.main(
        [
            "run",
            str(ROOT / "scenarios" / "land" / "speed_steps.yaml"),
            "--transport",
            "inproc",
            "--out",
            str(tmp_path),
            "--set",
            "controllers.speed.impl=constant",
            "--set",
            "controllers.speed.params.omega_in=1.0",
            "--set",
            "controllers.speed.params.omega_out=0.975",
        ]
    )
    assert code == 1
    s = _strict_json(tmp_path / "summary.json")
    assert not s["incomplete"] and len(s["checks"]) == 9 and not s["passed"]
    settle, overshoot = s["checks"][0], s["checks"][1]
    assert settle["value"] is None and settle["note"].startswith("the step at t = 12 s: never reached 90 % of the step")
    assert [st["time"] for st in settle["steps"]] == [12.0, 24.0, 36.0]
    assert overshoot["value"] is None and not overshoot["passed"]  # (it said PASS 0 %: no step, no overshoot)
    assert "never reached 90 % of the step" in capsys.readouterr().out


def test_pid_vs_fuzzy_with_a_weak_speed_controller(tmp_path):
    """No feed-forward and kicks capped at 0.8 rad/s: the steps up are never reached."""
    sc = load(
        ROOT / "scenarios" / "land" / "pid_vs_fuzzy.yaml",
        [
            "controllers.speed.params.feedforward=false",
            "controllers.speed.params.omega_max=0.8",
            "controllers.speed.params.omega_start=0.8",
        ],
    )
    s = run_inproc(sc, tmp_path, quiet=True)
    assert not s["incomplete"] and len(s["checks"]) == len(sc.checks) == 9
    steps = [c for c in s["checks"] if c["kind"] == "steps"]
    assert steps[0]["value"] is None and "never reached 90 % of the step" in steps[0]["note"]
    assert _strict_json(tmp_path / "summary.json")["checks"] == s["checks"]


@register("motor", "_bang_bang")
class BangBang(Controller):
    """`volts` one way, then the other, reversing at the swing limits: the commanded rates
    never read (a motor the swing checks must fail)."""

    params = {"volts": 6.0}

    def reset(self):
        self.sign = 1.0

    def step(self, t, inputs):
        if inputs["hall_l"] >= SWING_RANGE[1]:
            self.sign = -1.0
        elif inputs["hall_l"] <= SWING_RANGE[0]:
            self.sign = 1.0
        return {"u_motor_l": self.sign * self.p["volts"], "u_motor_r": self.sign * self.p["volts"]}


def test_constant_swing_fails_a_motor_that_ignores_the_commanded_rates(tmp_path):
    """A bang-bang motor (6 V, reversing at the swing limits) gave a steady speed of 0.39 m/s
    in Fig. 13's band and passed constant_swing without swinging at omega_in, omega_out or
    pausing. Now the swing checks fail it (its kick 1.02 rad/s, period 0.81 s), with the speed
    checks still passing; the paper's PID and the tight ff_pd loop pass every check (ff_pd at
    the commanded rates to 0.2 %: the metric measures what it says)."""

    def checks(impl: str) -> dict[str, dict]:
        sc = load(ROOT / "scenarios" / "land" / "constant_swing.yaml", [f"controllers.motor.impl={impl}", "plots=[]"])
        s = run_inproc(sc, tmp_path / impl, quiet=True, mcap=False)
        return {" ".join(c["name"].split(" ")[:2]): c for c in s["checks"]}  # ("kick at", "swing period", ...)

    bang = checks("_bang_bang")
    failed = [n for n, c in bang.items() if not c["passed"]]
    assert failed == ["kick at", "swing period", "right leg's"], bang  # (its return 1.0 rad/s, its range the paper's)
    assert bang["steady speed"]["passed"] and bang["speed settles"]["passed"]  # (what passed it before)
    assert bang["kick at"]["rate"] < 1.05 and bang["kick at"]["value"] < -0.1 and bang["swing period"]["value"] < 0.82
    for impl in ("pid", "ff_pd"):
        ok = checks(impl)
        assert all(c["passed"] for c in ok.values()), ok
    assert (ok["kick at"]["reference"], ok["return at"]["reference"]) == (1.17, 0.975)
    assert ok["kick at"]["value"] == pytest.approx(0, abs=2e-3) and ok["return at"]["value"] == pytest.approx(
        0, abs=2e-3
    )


def test_top_speed_fails_a_motor_that_reaches_1_m_s_at_other_rates(tmp_path):
    """top_speed checked the mean speed and the supply only: a bang-bang at 16 V (reversing at
    the swing limits) and a square wave in time that reads no input (20 V, 0.15 s in, 0.2 s out)
    reached 1 m/s and passed (a helper found both). The swing checks fail them now, with their
    speed still in the band; the PID and ff_pd pass every check (the controls)."""

    @register("motor", "_square_wave")
    class SquareWave(Controller):
        def step(self, t, inputs):
            u = -20.0 if t % 0.35 < 0.15 else 20.0
            return {"u_motor_l": u, "u_motor_r": u}

    def checks(impl: str) -> dict[str, dict]:
        params = "{pause: 0.0}" if impl in ("pid", "ff_pd") else "{volts: 16}" if impl == "_bang_bang" else "{}"
        sets = [f"controllers.motor={{impl: {impl}, params: {params}}}", "plots=[]"]
        s = run_inproc(
            load(ROOT / "scenarios" / "land" / "top_speed.yaml", sets), tmp_path / impl, quiet=True, mcap=False
        )
        return {c["name"].split(" (")[0].split(" ")[0]: c for c in s["checks"]}  # top, kick, return, swing, left, right

    for impl, wrong in (("_bang_bang", {"kick", "return"}), ("_square_wave", {"return", "swing"})):
        got = checks(impl)
        assert {n for n, c in got.items() if not c["passed"]} == wrong, got
        assert got["top"]["passed"] and 0.9 < got["top"]["value"] < 1.1  # (what passed it before)
    for impl in ("pid", "ff_pd"):
        ok = checks(impl)
        assert all(c["passed"] for c in ok.values()), ok


def test_a_fixed_gait_fails_the_speed_loops_own_scenarios(tmp_path):
    """figure8's speed checks are the paper's, and a fixed gait tuned to 0.47 m/s passes them
    on its flat floor (figure8.yaml says so). The speed loop's own scenarios fail that gait
    (two checks or more each); the fuzzy PID passes them (their own tests, and the hashes)."""
    gait = "controllers.speed={impl: constant, params: {omega_in: 1.38, omega_out: 0.78, pause: 0.15}}"
    for name in ("speed_steps", "pid_vs_fuzzy", "fuzzy_pid_target", "robust_speed_steps"):
        sc = load(ROOT / "scenarios" / "land" / f"{name}.yaml", [gait, "plots=[]"])
        s = run_inproc(sc, tmp_path / name, quiet=True, mcap=False)
        assert not s["passed"] and sum(not c["passed"] for c in s["checks"]) >= 2, (name, s["checks"])
