"""Speed role units: the fuzzy inference against scikit-fuzzy, the feed-forward, the brake."""

from __future__ import annotations

import numpy as np
import pytest

from frobot.controllers.speed import RULES, FuzzyPidSpeed, PidSpeed, centroid, feedforward_omega_in, fuzzy_gains

TERMS = ["NB", "NM", "NS", "ZO", "PS", "PM", "PB"]
UNIVERSE = np.linspace(-3.0, 3.0, 601)


@pytest.fixture(scope="module")
def oracle():
    """The same Mamdani system built with scikit-fuzzy (slow, but an independent implementation)."""
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    def terms(var):
        for k, name in enumerate(TERMS):
            var[name] = fuzz.trimf(var.universe, [k - 4, k - 3, k - 2])

    e = ctrl.Antecedent(UNIVERSE, "e")
    ec = ctrl.Antecedent(UNIVERSE, "ec")
    outs = [ctrl.Consequent(UNIVERSE, n, defuzzify_method="centroid") for n in ("dkp", "dki", "dkd")]
    for v in (e, ec, *outs):
        terms(v)
    rules = [
        ctrl.Rule(e[TERMS[i]] & ec[TERMS[j]], tuple(o[TERMS[RULES[k, i, j]]] for k, o in enumerate(outs)))
        for i in range(7)
        for j in range(7)
    ]
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # inside scikit-fuzzy
def test_fuzzy_inference_matches_scikit_fuzzy(oracle):
    rng = np.random.default_rng(1)
    worst = 0.0
    for e_n, ec_n in rng.uniform(-3, 3, size=(60, 2)):
        oracle.input["e"], oracle.input["ec"] = e_n, ec_n
        oracle.compute()
        ref = np.array([oracle.output["dkp"], oracle.output["dki"], oracle.output["dkd"]])
        worst = max(worst, float(np.abs(np.array(fuzzy_gains(e_n, ec_n)) - ref).max()))
    # scikit-fuzzy integrates the set sampled at 601 points (its kinks fall between samples),
    # we integrate it exactly: they agree to 1e-4 (measured 2.7e-5; the old 601-point sum: 7e-3)
    assert worst < 1e-4


def test_centroid_is_exact():
    """Against the trapezoid rule on 600001 points, for random strengths of random terms."""
    x = np.linspace(-3.0, 3.0, 600001)
    triangles = np.maximum(0.0, 1.0 - np.abs(x[None, :] - np.arange(-3, 4)[:, None]))
    rng = np.random.default_rng(2)
    for _ in range(40):
        strength = np.where(rng.random(7) < 0.5, rng.random(7), 0.0)
        strength[rng.integers(7)] = rng.random()  # at least one term fires
        agg = np.minimum(triangles, strength[:, None]).max(axis=0)
        reference = np.trapezoid(agg * x, x) / np.trapezoid(agg, x)
        assert centroid(strength.tolist()) == pytest.approx(reference, abs=1e-9)
    assert centroid([0.0] * 7) == 0.0
    assert centroid([0, 0, 0, 0, 0, 0, 1.0]) == pytest.approx(3.0 - 1.0 / 3.0)  # the half triangle at 3


def test_fuzzy_rules_at_the_corners():
    # large positive error, error not changing: raise Kp (PM), lower Ki (NM)... per the table
    dkp, dki, dkd = fuzzy_gains(3.0, 0.0)
    assert dkp < -1.5 and dki > 0.0  # row PB, column ZO: dKp NM, dKi PM
    dkp, dki, dkd = fuzzy_gains(0.0, 0.0)
    assert abs(dkp) < 1e-9 and abs(dki) < 1e-9  # ZO, ZO


def test_feedforward_inverts_eq_12():
    for v in (0.3, 0.5, 0.8):
        w = feedforward_omega_in(v, 0.78)
        assert 0.4017 * w - 0.01561 * w**2 + 0.01339 * 0.78 + 0.004193 * 0.78**2 == pytest.approx(v)


PHI_MIN, PHI_MAX = 3 * np.pi / 20, 11 * np.pi / 40


def _hall(k: int, period: float = 0.9) -> float:
    """A triangular leg angle, one stroke every `period` s (sampled every 20 ms)."""
    u = (0.02 * k / period) % 1.0
    return PHI_MAX - (PHI_MAX - PHI_MIN) * (2 * u if u < 0.5 else 2 - 2 * u)


def _run(ctrl, speeds, target, k0=0):
    return [
        ctrl.step(
            0.02 * (k0 + k), {"encoder_v": v, "v_target": target, "hall_l": _hall(k0 + k), "hall_r": _hall(k0 + k)}
        )
        for k, v in enumerate(speeds)
    ]


def test_brake_only_when_clearly_too_fast_and_released_after():
    c = FuzzyPidSpeed(0.02)
    ripple = 0.5 + 0.05 * np.sin(np.arange(200) * 2 * np.pi * 0.02 / 0.9)  # the stroke's own ripple
    assert max(o["brake"] for o in _run(c, ripple, 0.5)) == 0.0
    fast = _run(c, [0.8] * 100, 0.5, k0=200)
    assert fast[-1]["brake"] > 0.5 and fast[-1]["omega_in"] == c.p["omega_min"]
    slow = _run(c, [0.4] * 100, 0.5, k0=300)
    assert slow[-1]["brake"] == 0.0 and c.braking is False


def test_acts_once_a_stroke_on_the_strokes_mean_speed():
    """Commands change only where a kick ends (the legs leave phi_min), and then by the mean
    speed of the stroke: a speed that swings about 0.5 gives the same command as a flat 0.5."""
    c, flat = PidSpeed(0.02), PidSpeed(0.02)
    swing = 0.5 + 0.05 * np.sin(np.arange(225) * 2 * np.pi * 0.02 / 0.9)
    out = _run(c, swing, 0.5)
    changes = [k for k in range(1, len(out)) if out[k]["omega_in"] != out[k - 1]["omega_in"]]
    ends = [k for k in range(1, 225) if _hall(k - 1) < PHI_MIN + 0.04 <= _hall(k)]
    assert changes and set(changes) <= set(ends)
    a, b = out[-1]["omega_in"], _run(flat, [0.5] * 225, 0.5)[-1]["omega_in"]
    assert a == pytest.approx(b, abs=0.02)


def test_far_below_the_target_the_gait_accelerates_within_the_papers_ranges():
    """From rest: a slow first kick (omega_start), the fastest return the paper tested (1.755)
    and no pause; near the target the paper's nominal gait (0.78 rad/s, 150 ms)."""
    c = FuzzyPidSpeed(0.02)
    first = _run(c, [0.0], 0.5)[0]
    assert first["omega_in"] == c.p["omega_start"]
    assert first["omega_out"] == 1.755 and first["pause"] == 0.0
    near = FuzzyPidSpeed(0.02)
    out = _run(near, [0.5] * 100, 0.5)[-1]
    assert out["omega_out"] == 0.78 and out["pause"] == 0.15
    for o in _run(FuzzyPidSpeed(0.02), np.linspace(0, 0.6, 300), 0.5):
        assert 0.78 <= o["omega_in"] <= 2.34 and 0.78 <= o["omega_out"] <= 1.755 and 0.0 <= o["pause"] <= 0.15


def test_kick_rate_capped_where_the_wheels_slide():
    """A faster kick than slide_gain * V only slides (eqs. 10, 11): at 0.2 m/s, far below the
    target, omega_in stops at 4.7 * 0.2 = 0.94, raised to omega_start 1.17."""
    c = PidSpeed(0.02)
    out = _run(c, [0.2] * 100, 0.8)[-1]
    assert out["omega_in"] == pytest.approx(max(c.p["omega_start"], c.p["slide_gain"] * 0.2))
    out = _run(PidSpeed(0.02), [0.4] * 100, 1.2)[-1]
    assert out["omega_in"] == pytest.approx(c.p["slide_gain"] * 0.4)


def test_reversed_direction_mirrors_the_loop():
    fwd, back = PidSpeed(0.02), PidSpeed(0.02, direction=-1)
    speeds = np.linspace(0.0, 0.45, 100)
    a = _run(fwd, speeds, 0.4)
    b = _run(back, -speeds, -0.4)
    assert a == b


def test_bad_direction_is_refused():
    with pytest.raises(ValueError, match="direction"):
        PidSpeed(0.02, direction=0.5)
    PidSpeed(0.02, direction=-1)  # positive control
