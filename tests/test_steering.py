"""Steering: the line estimator on the FMU's own CCD frames, and the trajectory experiments."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from frobot.bridge.plant import Plant
from frobot.bridge.run import run_inproc
from frobot.bridge.scenario import load
from frobot.controllers.sdk import nominal_plant
from frobot.controllers.steering import CcdPd, line_offset, pixel_width

LAND = Path(__file__).resolve().parents[1] / "scenarios" / "land"
PIXEL_WIDTH = pixel_width(nominal_plant())


def frame(fmu, d, **params):
    """The CCD frame of the robot d metres to the right of the straight line (line on its left)."""
    with Plant(fmu, inputs=[], outputs=["ccd"], parameters={"track": 1, "y0": -d, **params}) as p:
        return p.read().copy()


@pytest.mark.parametrize("d", [0.0, 0.02, -0.05, 0.12, -0.2])
def test_offset_estimate_on_clean_frames(fmu3, d):
    assert line_offset(frame(fmu3, d), None, PIXEL_WIDTH, 0.2) == pytest.approx(d, abs=0.5e-3)


def test_offset_estimate_on_noisy_quantised_frames(fmu3):
    errors = []
    for seed, d in enumerate(np.linspace(-0.2, 0.2, 21)):
        pixels = frame(fmu3, d, ccd_noise=0.05, ccd_levels=256, noise_seed=seed + 1)
        errors.append(line_offset(pixels, None, PIXEL_WIDTH, 0.2) - d)
    # 5 % noise on a 0.8 contrast and 8-bit levels: within 3 mm (under one pixel, 4 mm)
    assert np.abs(errors).max() < 3e-3


def test_no_line_in_view_is_none_and_two_lines_pick_the_nearer(fmu3):
    assert line_offset(frame(fmu3, 0.4), None, PIXEL_WIDTH, 0.2) is None
    a, b = frame(fmu3, 0.1), frame(fmu3, -0.1)
    two = np.minimum(a, b)
    assert line_offset(two, 0.09, PIXEL_WIDTH, 0.2) == pytest.approx(0.1, abs=1e-3)
    assert line_offset(two, -0.08, PIXEL_WIDTH, 0.2) == pytest.approx(-0.1, abs=1e-3)


def test_lost_line_holds_then_searches_toward_where_it_was(fmu3):
    c = CcdPd(0.01)
    seen = c.step(0.0, {"ccd": frame(fmu3, 0.05), "encoder_v": 0.4})
    assert seen["line_lost"] == 0.0 and seen["rudder"] > 0
    bright = np.full(128, 0.9)
    outs = [c.step(0.01 * k, {"ccd": bright, "encoder_v": 0.4}) for k in range(1, 80)]
    assert all(o["line_lost"] == 1.0 for o in outs)
    assert outs[10]["rudder"] == pytest.approx(seen["rudder"])  # held for lost_hold = 0.3 s
    assert outs[-1]["rudder"] == pytest.approx(c.p["search_rudder"])  # then turns left, where it was
    dark = np.full(128, 0.1)  # a crossing line fills the view: not lost
    assert c.step(1.0, {"ccd": dark, "encoder_v": 0.4})["line_lost"] == 0.0


@pytest.mark.parametrize("impl", ["ccd_pd", "pure_pursuit"])
def test_figure8_two_laps(tmp_path, impl):
    sc = load(LAND / "figure8.yaml", [f"controllers.steering.impl={impl}"])
    s = run_inproc(sc, tmp_path, quiet=True)
    assert s["passed"], [(c["name"], c["value"]) for c in s["checks"] if not c["passed"]]
    assert (tmp_path / "plots" / "path.png").exists()


def test_figure8s_two_laps_are_two_laps_of_its_track():
    """The scenario's "at least two laps" asks for two laps of the Gerono curve it drives, whose
    length is integrated here (scipy's quad, an oracle of its own): 18.29 m a lap at a = 3 m, not
    the 17.8 m it said before (its check then asked for 97 % of two laps)."""
    from scipy.integrate import quad

    sc = load(LAND / "figure8.yaml")
    a = sc.plant.get("track_size", 1.5)  # (plant/variables.py's default)
    assert sc.plant["track"] == 3 and a == 3.0
    lap = quad(lambda t: a * np.hypot(np.cos(t), np.cos(2 * t)), 0, 2 * np.pi, limit=200)[0]
    assert lap == pytest.approx(18.2917, abs=1e-4)
    (laps,) = [c for c in sc.checks if c.name.startswith("at least two laps")]
    assert 2 * lap <= laps.min <= 2 * lap + 0.05


def test_turning_radius_and_top_speed(tmp_path):
    for name, expected in (("turning_radius", 0.5), ("top_speed", 1.0)):
        s = run_inproc(load(LAND / f"{name}.yaml"), tmp_path / name, quiet=True)
        assert s["passed"]
        assert s["checks"][0]["value"] == pytest.approx(expected, rel=0.1)
