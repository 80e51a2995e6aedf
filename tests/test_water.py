"""Under water and the shoreline (Section VI): signs of every effect, trim, the transition, and
the water scenarios with both fin controllers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from frobot.bridge.plant import Plant
from frobot.bridge.run import run_inproc
from frobot.bridge.scenario import load
from frobot.controllers.fins import design_lqr, linear_models

ROOT = Path(__file__).resolve().parents[1]
WATER = {"medium": 1, "G_p": 112.7, "displaced_mass": 13.0, "z0": -0.5, "v0": 0.4}
OUT = ["z", "roll", "pitch", "psi", "v", "yaw_rate", "depth", "imu_roll", "imu_pitch"]


def glide(fmu, seconds=2.0, **inputs):
    """Coast at 0.4 m/s, legs still, with the given fin and rudder angles held."""
    names = ["fin_l", "fin_r", "rudder"]
    with Plant(fmu, inputs=names, outputs=OUT, parameters=WATER) as p:
        p.set_inputs([inputs.get(n, 0.0) for n in names])
        for _ in range(int(seconds / 1e-3)):
            p.step()
        return dict(zip(OUT, p.read()))


def test_equal_fin_angles_pitch_and_lift(fmu3):
    up, down = glide(fmu3, fin_l=0.2, fin_r=0.2), glide(fmu3, fin_l=-0.2, fin_r=-0.2)
    assert up["pitch"] > 0.02 and up["z"] > -0.5 and abs(up["roll"]) < 1e-12
    assert down["pitch"] < -0.02 and down["z"] < -0.5
    assert up["depth"] == -up["z"] and up["imu_pitch"] == up["pitch"]


def test_opposite_fin_angles_roll(fmu3):
    right_down = glide(fmu3, fin_l=0.2, fin_r=-0.2)
    left_down = glide(fmu3, fin_l=-0.2, fin_r=0.2)
    assert right_down["roll"] > 0.02 and left_down["roll"] < -0.02
    assert abs(right_down["pitch"]) < 1e-9  # equal and opposite lift: no net pitch


def test_rudder_yaws_the_right_way(fmu3):
    assert glide(fmu3, rudder=0.3)["yaw_rate"] > 0.02 and glide(fmu3, rudder=-0.3)["yaw_rate"] < -0.02


def test_neutral_fins_and_no_thrust_stay_near_trim(fmu3):
    g = glide(fmu3, seconds=10.0)
    assert abs(g["z"] + 0.5) < 1e-6 and abs(g["roll"]) < 1e-9 and abs(g["pitch"]) < 1e-9
    assert 0.0 < g["v"] < 0.2  # quadratic drag slows it, nothing pushes


def test_stall_limits_the_lift(fmu3):
    pitch = [glide(fmu3, fin_l=a, fin_r=a)["pitch"] for a in (0.2, 0.35, 0.6)]
    assert pitch[1] > pitch[0] and pitch[2] < pitch[1]  # past the stall angle (0.35 rad) lift falls


def test_shoreline_is_continuous(fmu3):
    """Across the band the forward acceleration changes smoothly (no jump) at a steady gait."""
    accel = []
    for x in np.linspace(1.9, 2.6, 36):
        with Plant(
            fmu3,
            inputs=[],
            outputs=["a", "water"],
            parameters={
                "medium": 2,
                "shore_x": 2.0,
                "shore_band": 0.5,
                "x0": x,
                "v0": 0.4,
                "G_p": 112.7,
                "displaced_mass": 13.2,
                "omega_l0": -1.17,
                "omega_r0": -1.17,
                "phi_l0": 0.7,
                "phi_r0": 0.7,
            },
        ) as p:
            accel.append(p.read().copy())
    accel = np.array(accel)
    assert accel[0, 1] == 0.0 and accel[-1, 1] == 1.0
    assert np.abs(np.diff(accel[:, 0])).max() < 0.25 * np.ptp(accel[:, 0]) + 1e-9


def test_lqr_design_is_stable():
    """Closed loop of each linear model with its LQR gains: every eigenvalue in the left half-plane."""
    models = linear_models()
    for (A, B), K in zip(models.values(), design_lqr()):
        eig = np.linalg.eigvals(A - B @ K[None, :])
        assert np.all(eig.real < 0), eig


def test_the_depth_pid_is_stable_and_damped_on_the_linear_model():
    """The fin PID's depth and pitch loops closed around the heave-pitch model linearised at
    0.2, 0.4 and 0.8 m/s (fins.linear_models, the plant's water.c in small signals; the second
    generation robot, 13 kg): every eigenvalue in the left half-plane with damping >= 0.4, the
    slowest faster than 1/(2 s) at cruise (-0.68). A regression test of the tuning: the earlier
    gains 1.5, 0.3, 1.5 were stable too but slow (-0.37 at cruise: 14 cm off against 2 N of
    trim for 10 s, water/trim)."""
    from frobot.controllers.fins import PidFins

    p = PidFins(0.01).p
    # the PID on [depth, depth rate, pitch, pitch rate, integral of depth] (targets 0): fins.py's step
    K = np.array([[p["kp_depth"], p["kd_depth"], -p["kp_pitch"], -p["kd_pitch"], p["ki_depth"]]])
    for speed in (0.2, 0.4, 0.8):
        A, B = linear_models({"G_p": 112.7}, speed=speed)["heave_pitch"]
        eig = np.linalg.eigvals(A + B @ K)
        damping = -eig.real / np.abs(eig)
        assert eig.real.max() < 0 and damping.min() >= 0.4, (speed, eig)
        if speed == 0.4:
            assert eig.real.max() < -0.5, eig


def test_the_fins_hold_depth_against_a_trim_error_that_fins_at_0_do_not(tmp_path):
    """water/trim: the robot 2 N light passes with the fin PID, and 2 N heavy too (the same
    checks); with the fins held at 0 it floats up to the surface and the depth checks fail (the
    negative control that water/straight, neutral, cannot give)."""
    trim = ROOT / "scenarios" / "water" / "trim.yaml"
    heavy = run_inproc(load(trim, ["plant.displaced_mass=12.8", "plots=[]"]), tmp_path / "heavy", quiet=True)
    assert heavy["passed"], heavy["checks"]
    s = run_inproc(load(trim, ["controllers.fins.impl=constant", "plots=[]"]), tmp_path / "zero", quiet=True)
    failed = [c["name"] for c in s["checks"] if not c["passed"]]
    assert failed == ["never more than 8 cm off the depth (the release)", "depth held within 3 cm from 5 s"], failed
    assert s["checks"][1]["value"][0] < 0.2  # (near the surface)


@pytest.mark.parametrize("name", ["straight", "s_route"])
def test_fins_that_do_nothing_fail_straight_and_s_route(tmp_path, name):
    """Both robots are neutral: released at their target depth, fins held at 0 passed "depth
    held" (a helper found it). Released 10 cm above it, they stay there and fail; the fin PID
    passes the same file (test_water_scenarios)."""
    sc = load(ROOT / "scenarios" / "water" / f"{name}.yaml", ["controllers.fins.impl=constant", "plots=[]"])
    s = run_inproc(sc, tmp_path, quiet=True)
    (depth,) = [c for c in s["checks"] if c["signal"] == "depth" and c.get("window", [0])[0] > 0]
    lo, hi = depth["value"]  # (where it was released, all the way)
    assert not s["passed"] and not depth["passed"] and hi - lo < 0.01, depth


def test_no_fins_blind_to_the_imu_pass_both_roll_and_roll_soft(tmp_path):
    """Fins set from the targets alone (no IMU, no depth read) give the same angles on the
    nominal robot and on roll_soft's and pitch_soft's, of half its restoring moment, where the
    settled angle comes out about twice as large. A gain tuned to either robot passes its own
    file and fails the other (a search over 0.3-2.5 found none passing both: docs/fidelity.md);
    the fin PID and LQR pass all four (test_water_scenarios). Before, with a quarter less,
    one gain pair passed all four (a review found it)."""
    from frobot.controllers import Controller, register

    @register("fins", "_imu_blind")
    class ImuBlind(Controller):
        params = {"k_roll": 1.0, "k_pitch": 1.0}

        def step(self, t, inputs):
            common, diff = self.p["k_pitch"] * inputs["pitch_target"], self.p["k_roll"] * inputs["roll_target"]
            return {"fin_l": common + diff, "fin_r": common - diff}

    def passes(name: str, gain: str) -> dict[str, bool]:
        sets = [f"controllers.fins={{impl: _imu_blind, params: {{{gain}}}}}", "plots=[]"]
        return {
            f: run_inproc(load(ROOT / "scenarios" / "water" / f"{f}.yaml", sets), tmp_path / f"{f}-{gain}", quiet=True)[
                "passed"
            ]
            for f in (name, f"{name}_soft")
        }

    # tuned to the nominal robot, then to the soft one
    assert passes("roll", "k_roll: 1.25") == {"roll": True, "roll_soft": False}
    assert passes("roll", "k_roll: 0.6") == {"roll": False, "roll_soft": True}
    assert passes("pitch", "k_pitch: 1.0") == {"pitch": True, "pitch_soft": False}
    assert passes("pitch", "k_pitch: 0.4") == {"pitch": False, "pitch_soft": True}


@pytest.mark.parametrize("name", ["straight", "trim", "descend", "s_route", "roll", "pitch", "roll_soft", "pitch_soft"])
@pytest.mark.parametrize("impl", ["pid", "lqr"])
def test_water_scenarios(tmp_path, name, impl):
    sc = load(ROOT / "scenarios" / "water" / f"{name}.yaml", [f"controllers.fins.impl={impl}"])
    s = run_inproc(sc, tmp_path, quiet=True)
    assert s["passed"], [(c["name"], c["value"]) for c in s["checks"] if not c["passed"]]


def test_regression_calibrated_surge_drag_gives_the_papers_0_4_m_s(tmp_path):
    """A regression test of a calibration, not a fidelity check: drag_surge was chosen so that
    the nominal swing gives the paper's 0.4 m/s (docs/plant.md)."""
    s = run_inproc(load(ROOT / "scenarios" / "water" / "straight.yaml"), tmp_path, quiet=True)
    assert s["checks"][0]["value"] == pytest.approx(0.4, abs=0.05)


def test_swimming_speed_follows_thrust_and_drag(tmp_path):
    """Physics, whatever the calibration: with quadratic drag and a thrust that grows with the
    fin's speed through the water, a faster swing swims faster, and four times the drag
    coefficient slows it, by less than the half a fixed thrust would give (the thrust grows as
    the robot slows)."""

    def speed(*sets: str) -> float:
        sc = load(ROOT / "scenarios" / "water" / "straight.yaml", ["plots=[]", *sets])
        return run_inproc(sc, tmp_path / "_".join(sets).replace("=", "-"), quiet=True)["checks"][0]["value"]

    nominal = speed()
    assert speed("setpoints.omega_in=1.56") > nominal + 0.03
    slow = speed("plant.drag_surge=1.0")
    assert 0.5 * nominal < slow < 0.9 * nominal


def test_shore_entry(tmp_path):
    s = run_inproc(load(ROOT / "scenarios" / "amphibious" / "shore_entry.yaml"), tmp_path, quiet=True)
    assert s["passed"], [(c["name"], c["value"]) for c in s["checks"] if not c["passed"]]
