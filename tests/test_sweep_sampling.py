"""The sweep spec (bridge/sampling.py) and the sweep plan: points from grid, zip and seeded
samples, every bad field named. Units: no FMU runs here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from frobot.bridge import sampling
from frobot.bridge.scenario import ScenarioError, load
from frobot.bridge.sweep import plan, point_name, sweep_folder

ROOT = Path(__file__).resolve().parents[1]
LAND = ROOT / "scenarios" / "land"
BASE = {
    "name": "s",
    "duration": 2.0,
    "controllers": {"motor": {"impl": "pid"}},
    "setpoints": {"omega_in": 1.56, "omega_out": 0.78},
    "checks": [{"name": "v", "kind": "mean", "signal": "v", "window": [1, 2], "min": 0, "max": 1}],
}


def scenario(tmp_path: Path, sweep) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({**BASE, "sweep": sweep}))
    return path


def test_plain_form_is_zipped_as_before(tmp_path):
    p = plan(scenario(tmp_path, {"setpoints.omega_in": [1.0, 2.0], "setpoints.omega_out": [0.5, 0.6]}), [])
    assert p.points == [
        {"setpoints.omega_in": 1.0, "setpoints.omega_out": 0.5},
        {"setpoints.omega_in": 2.0, "setpoints.omega_out": 0.6},
    ]


def test_a_set_into_a_block_keyed_by_dotted_paths_sets_that_key(tmp_path):
    """`--set sweep.lhs.ranges.plant.G_p=[40, 50]` is the range of plant.G_p, not a range named
    plant holding G_p (before: "sweep.lhs.ranges.plant: {relative: FRACTION}...", exit 2); the
    same for a grid's list, the plain form's, and a range added beside the file's. A sampler's
    own field (`sweep.lhs.n`) is still a field (the control)."""
    path = scenario(tmp_path, {"lhs": {"n": 4, "seed": 1, "ranges": {"plant.G_p": {"relative": 0.1}}}})
    p = plan(path, ["sweep.lhs.ranges.plant.G_p=[40, 50]", "sweep.lhs.ranges.plant.mu_roll=[0.01, 0.03]"])
    assert len(p.points) == 4 and all(
        40 <= q["plant.G_p"] <= 50 and 0.01 <= q["plant.mu_roll"] <= 0.03 for q in p.points
    )
    assert len(plan(path, ["sweep.lhs.n=6"]).points) == 6
    path = scenario(tmp_path, {"grid": {"setpoints.omega_in": [1.0, 2.0]}})
    assert [q["setpoints.omega_in"] for q in plan(path, ["sweep.grid.setpoints.omega_in=[1.5]"]).points] == [1.5]
    path = scenario(tmp_path, {"setpoints.omega_in": [1.0, 2.0]})
    assert [q["setpoints.omega_in"] for q in plan(path, ["sweep.setpoints.omega_in=[1.2, 1.3, 1.4]"]).points] == [
        1.2, 1.3, 1.4,
    ]  # fmt: skip


def test_blocks_combine_as_a_product_in_the_order_written(tmp_path):
    p = plan(
        scenario(
            tmp_path,
            {
                "grid": {"setpoints.omega_in": [1.0, 2.0], "controllers.motor.impl": ["pid", "ff_pd"]},
                "zip": {"setpoints.omega_out": [0.5, 0.6], "duration": [2.5, 3.0]},
            },
        ),
        [],
    )
    assert len(p.points) == 8
    assert p.points[0] == {
        "setpoints.omega_in": 1.0,
        "controllers.motor.impl": "pid",
        "setpoints.omega_out": 0.5,
        "duration": 2.5,
    }
    assert p.points[1] == {
        "setpoints.omega_in": 1.0,
        "controllers.motor.impl": "pid",
        "setpoints.omega_out": 0.6,
        "duration": 3.0,
    }
    assert {(q["setpoints.omega_in"], q["controllers.motor.impl"]) for q in p.points} == {
        (1.0, "pid"),
        (1.0, "ff_pd"),
        (2.0, "pid"),
        (2.0, "ff_pd"),
    }
    assert len(set(p.names)) == 8


def test_latin_hypercube_is_seeded_stratified_and_within_relative_ranges(tmp_path):
    spec = {"lhs": {"n": 10, "seed": 7, "ranges": {"plant.G_p": {"relative": 0.1}, "plant.mu_roll": [0.01, 0.03]}}}
    a = plan(scenario(tmp_path, spec), []).points
    b = plan(scenario(tmp_path, spec), []).points
    assert a == b  # reproducible from the seed
    g = np.array([q["plant.G_p"] for q in a])
    assert g.min() >= 44.1 * 0.9 and g.max() <= 44.1 * 1.1  # the FMU's default G_p, the scenario sets none
    # Latin hypercube: exactly one sample in each tenth of each range (independent samples rarely are)
    assert sorted(np.floor((g - 44.1 * 0.9) / (44.1 * 0.2) * 10).astype(int)) == list(range(10))
    mu = np.array([q["plant.mu_roll"] for q in a])
    assert sorted(np.floor((mu - 0.01) / 0.02 * 10).astype(int)) == list(range(10))
    other = plan(scenario(tmp_path, {"lhs": {**spec["lhs"], "seed": 8}}), []).points
    assert other != a


def test_random_samples_take_the_scenarios_own_value_as_the_base(tmp_path):
    path = scenario(tmp_path, {"random": {"n": 50, "seed": 1, "ranges": {"setpoints.omega_in": {"relative": 0.2}}}})
    xs = [q["setpoints.omega_in"] for q in plan(path, []).points]
    assert 1.56 * 0.8 <= min(xs) and max(xs) <= 1.56 * 1.2 and len(set(xs)) == 50
    xs2 = [q["setpoints.omega_in"] for q in plan(path, ["setpoints.omega_in=2.0"]).points]  # an override moves the base
    assert 1.6 <= min(xs2) and max(xs2) <= 2.4


def test_set_axes_replace_the_scenarios_points(tmp_path):
    p = plan(
        scenario(tmp_path, {"lhs": {"n": 3, "seed": 1, "ranges": {"plant.G": [7, 8]}}}),
        ["setpoints.omega_in=1,2,3", "duration=2.5"],
    )
    assert p.points == [{"setpoints.omega_in": v} for v in (1, 2, 3)] and p.fixed == ["duration=2.5"]


def test_set_can_change_the_sample_count(tmp_path):
    path = scenario(tmp_path, {"lhs": {"n": 3, "seed": 1, "ranges": {"plant.G": [7, 8]}}})
    assert len(plan(path, ["sweep.lhs.n=5"]).points) == 5


@pytest.mark.parametrize(
    "sweep, field",
    [
        ({"setpoints.omega_in": [1, 2], "duration": [1]}, "sweep"),
        ({"grid": {"setpoints.omega_in": []}}, "sweep.grid.setpoints.omega_in"),
        ({"zip": {"setpoints.omega_in": [1, 2], "duration": [1]}}, "sweep.zip"),
        ({"lhs": {"n": 0, "seed": 1, "ranges": {"plant.G": [7, 8]}}}, "sweep.lhs.n"),
        ({"lhs": {"n": 4, "ranges": {"plant.G": [7, 8]}}}, "sweep.lhs.seed"),
        ({"lhs": {"n": 4, "seed": 1, "ranges": {"plant.G": [8, 7]}}}, "sweep.lhs.ranges.plant.G"),
        ({"random": {"n": 4, "seed": 1, "ranges": {"plant.G": {"relative": 1.5}}}}, "sweep.random.ranges.plant.G"),
        ({"random": {"n": 4, "seed": 1, "size": 3, "ranges": {"plant.G": [7, 8]}}}, "sweep.random.size"),
        ({"grid": {"duration": [2.5]}, "sobol": {}}, "sweep.sobol"),
        ({"metrics": {"e": {"check": 0}}}, "sweep"),
        ({"grid": {"duration": [2.5]}, "metrics": {"e": {"check": "0"}}}, "sweep.metrics.e.check"),
        ({"grid": {"duration": [2.5]}, "plot": 3}, "sweep.plot"),
    ],
)
def test_bad_spec_names_the_field(tmp_path, sweep, field):
    with pytest.raises(ScenarioError) as e:
        load(scenario(tmp_path, sweep))
    assert e.value.field == field
    load(scenario(tmp_path, {"grid": {"duration": [2.5, 3.0]}}))  # positive control: a good spec loads


@pytest.mark.parametrize(
    "sweep, field",
    [
        ({"grid": {"duration": [2.5]}, "metrics": {"e": {"check": 1}}}, "sweep.metrics.e.check"),
        ({"grid": {"duration": [2.5]}, "metrics": {"e": {"check": 0, "minus": "v_target"}}}, "sweep.metrics.e.minus"),
        ({"grid": {"duration": [2.5]}, "metrics": {"check_0": {"check": 0}}}, "sweep.metrics.check_0"),
        ({"grid": {"duration": [2.5]}, "plot": "nope"}, "sweep.plot"),
        ({"lhs": {"n": 2, "seed": 1, "ranges": {"plant.nope": {"relative": 0.1}}}}, "sweep.lhs.ranges.plant.nope"),
        # every point validated before anything runs, named by where its value came from
        ({"grid": {"plant.G": [7.0, -1.0]}}, "sweep.grid.plant.G"),
        ({"lhs": {"n": 2, "seed": 1, "ranges": {"plant.mu_roll": [0.5, 1.5]}}}, "sweep.lhs.ranges.plant.mu_roll"),
    ],
)
def test_bad_report_or_point_is_found_before_anything_runs(tmp_path, sweep, field):
    with pytest.raises(ScenarioError) as e:
        plan(scenario(tmp_path, sweep), [])
    assert e.value.field == field
    assert "--set" not in str(e.value)  # (a sample's value was blamed on a --set nobody typed)
    good = {"grid": {"duration": [2.5]}, "metrics": {"e": {"check": 0, "minus": "omega_in"}}, "plot": ["e", "check_0"]}
    assert len(plan(scenario(tmp_path, good), []).points) == 1


def test_metric_columns_subtract_the_setpoint_at_the_windows_end():
    spec = {
        "metrics": {"err": {"check": 0, "minus": "v_target"}, "raw": {"check": 1}, "off": {"check": 0, "minus": 0.25}}
    }
    checks = [{"value": 0.52, "window": [14, 20]}, {"value": None, "window": [0, 20]}]
    out = sampling.metric_columns(spec, checks, {"v_target": [(0, 0.3), (8, 0.5), (30, 0.9)]})
    assert out["err"] == pytest.approx(0.02) and out["raw"] is None and out["off"] == pytest.approx(0.27)


def test_names_and_folder():
    assert point_name(3, {"plant.G_p": 44.123456789, "controllers.speed.impl": "pid"}) == "03_G_p=44.12_impl=pid"
    assert point_name(0, {"setpoints.omega_in": 0.78}) == "00_omega_in=0.78"
    assert sweep_folder("omega_in_sweep") == Path("results/omega_in_sweep")
    assert sweep_folder("slope_climb") == Path("results/slope_climb_sweep")


def test_the_robustness_scenario_samples_mass_and_rolling_friction_within_10_percent():
    p = plan(LAND / "robust_speed_steps.yaml", [])
    assert len(p.points) == 16
    for key, nominal in (("plant.G_p", 44.1), ("plant.G", 7.35), ("plant.mu_roll", 0.02)):
        xs = [q[key] for q in p.points]
        assert nominal * 0.9 <= min(xs) < nominal * 0.95 and nominal * 1.05 < max(xs) <= nominal * 1.1


def test_a_bad_value_of_a_set_axis_names_that_option():
    with pytest.raises(ScenarioError) as e:
        plan(LAND / "omega_in_sweep.yaml", ["plant.mu_roll=0.5,1.5"])
    assert e.value.path == "--set plant.mu_roll=0.5,1.5" and e.value.field == "plant.mu_roll"
    assert "a number in [0, 1], got 1.5 (point 01_mu_roll=1.5)" in str(e.value)


@pytest.mark.parametrize(
    "sets",
    [["duration=1,2", "duration=3,4"], ["duration=1,2", "duration=3"], ["duration=3", "duration=1,2"]],
)
def test_two_sets_of_one_swept_path_are_refused(sets):
    """Each point took one of them and the other's values never ran (1,2 then 3,4 ran 3, 4, 3, 4).
    Positive controls: two paths swept together, and one fixed value set twice (the last wins, as
    in frobot run)."""
    with pytest.raises(ScenarioError) as e:
        plan(LAND / "omega_in_sweep.yaml", sets)
    assert e.value.field == "duration" and "one --set per swept path" in str(e.value)
    p = plan(LAND / "omega_in_sweep.yaml", ["duration=1,2", "setpoints.omega_in=1,2"])
    assert [tuple(pt.values()) for pt in p.points] == [(1, 1), (1, 2), (2, 1), (2, 2)]
    assert plan(LAND / "omega_in_sweep.yaml", ["duration=3", "duration=1"]).fixed == ["duration=3", "duration=1"]


def test_a_set_the_sweep_would_replace_is_refused():
    """A path and a part of it swept together (setpoints.omega_in, setpoints), or one value of a
    path the scenario's own sweep sets at every point: each point took the other's value, and the
    --set never ran. Positive controls: the scenario's sweep with a --set of another path; and a
    relative range, which takes the --set as its base (test_random_samples_take_...)."""
    sets = ["setpoints.omega_in=1,2", "setpoints={omega_in: 3, omega_out: 1},{omega_in: 4, omega_out: 1}"]
    with pytest.raises(ScenarioError, match="one --set per swept path"):
        plan(LAND / "omega_in_sweep.yaml", sets)
    with pytest.raises(ScenarioError, match="a path the scenario's sweep does not set at every point") as e:
        plan(LAND / "omega_in_sweep.yaml", ["setpoints.omega_in =2.0"])
    assert e.value.field == "setpoints.omega_in"
    p = plan(LAND / "omega_in_sweep.yaml", ["setpoints.omega_out=1.0"])
    assert [pt["setpoints.omega_in"] for pt in p.points] == [0.78, 1.17, 1.56, 1.95, 2.34]
