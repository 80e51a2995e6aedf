"""The controller SDK and the motor role (gains by python-control, gait on the real FMU)."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from frobot.bridge.run import run_inproc
from frobot.bridge.scenario import parse
from frobot.controllers import motor_design
from frobot.controllers.motor import PHI_MAX, PHI_MIN, Gait, PidMotor
from frobot.controllers.roles import MOTOR
from frobot.controllers.sdk import Controller, available, implementation, register


def test_builtin_implementations_come_through_entry_points():
    from importlib.metadata import entry_points

    names = {ep.name for ep in entry_points(group="frobot.controllers")}
    assert {"motor.pid", "motor.ff_pd"} <= names
    assert implementation("motor", "pid") is PidMotor
    assert {"pid", "ff_pd"} <= set(available("motor"))


def test_unknown_implementation_lists_the_available_ones():
    with pytest.raises(KeyError, match=r"no implementation 'nope' for role 'motor' \(available: .*pid"):
        implementation("motor", "nope")


def test_unknown_parameter_is_refused():
    with pytest.raises(ValueError, match="unknown parameter"):
        PidMotor(0.001, kq=1.0)


def test_a_new_implementation_plugs_into_a_scenario(tmp_path):
    @register("motor", "bang_bang_test")
    class BangBang(Controller):
        params = {"volts": 8.0}

        def step(self, t, inputs):
            u = self.p["volts"] if inputs["hall_l"] < 0.7 else -self.p["volts"]
            return {"u_motor_l": u, "u_motor_r": u}

    sc = parse({"duration": 1.0, "controllers": {"motor": {"impl": "bang_bang_test", "params": {"volts": 6}}},
                "setpoints": {"omega_in": 1.0, "omega_out": 1.0}, "log": ["u_motor_l", "phi_l"]}, "t.yaml")
    summary = run_inproc(sc, tmp_path, quiet=True)
    assert summary["incomplete"] is False
    data = np.genfromtxt(tmp_path / "timeseries.csv", delimiter=",", names=True)
    assert set(np.unique(data["u_motor_l"])) == {6.0, -6.0}


def test_role_packing_checks_every_output():
    with pytest.raises(ValueError, match="no value for output 'u_motor_r'"):
        MOTOR.pack_outputs({"u_motor_l": 1.0})


def test_an_output_with_a_default_may_be_left_out():
    """The speed role's `pause` has a default (not commanded): a controller that returns no
    pause still packs; one that leaves out an output without a default does not (above)."""
    from frobot.controllers.roles import NO_PAUSE_COMMAND, SPEED

    packed = SPEED.pack_outputs({"omega_in": 1.2, "omega_out": 0.8, "brake": 0.0})
    assert packed[SPEED.output_names.index("pause")] == NO_PAUSE_COMMAND
    with pytest.raises(ValueError, match="no value for output 'brake'"):
        SPEED.pack_outputs({"omega_in": 1.2, "omega_out": 0.8})


def test_gait_takes_the_commanded_pause_and_its_own_by_default():
    def pauses(commanded: float) -> set[int]:
        g = Gait(PHI_MIN, PHI_MAX, 0.15)
        rates = np.array([g.step(0.001, 1.17, 0.975, PHI_MAX, commanded)[1] for _ in range(4000)])
        paused = np.concatenate([[0], (rates == 0).astype(int), [0]])
        edges = np.flatnonzero(np.diff(paused))
        return set(edges[1::2] - edges[::2])
    assert pauses(-1.0) == {150} and pauses(0.05) == {50}
    assert pauses(0.0) == {1}  # no pause: the one tick of the reversal, as with the pause parameter 0


def test_gait_reverses_at_the_limits_and_pauses():
    g = Gait(PHI_MIN, PHI_MAX, 0.15)
    refs, rates = [], []
    for _ in range(3000):
        r, w = g.step(0.001, 1.17, 0.975, PHI_MAX)
        refs.append(r)
        rates.append(w)
    refs, rates = np.array(refs), np.array(rates)
    assert refs.min() == pytest.approx(PHI_MIN) and refs.max() == pytest.approx(PHI_MAX)
    # one period: inward (pi/8) / 1.17 + outward / 0.975 + 0.15 s pause
    period = (PHI_MAX - PHI_MIN) / 1.17 + (PHI_MAX - PHI_MIN) / 0.975 + 0.15
    starts = np.flatnonzero((rates[1:] < 0) & (rates[:-1] >= 0)) + 1
    assert np.diff(starts).mean() * 0.001 == pytest.approx(period, abs=0.003)
    # every pause lasts 150 ticks of 1 ms
    paused = np.concatenate([[0], (rates == 0).astype(int), [0]])
    edges = np.flatnonzero(np.diff(paused))
    runs = edges[1::2] - edges[::2]
    assert len(runs) >= 3 and set(runs) == {150}


def test_pid_gains_are_the_python_control_design_with_margins():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control's numerical-method notice
        design = motor_design.design_pid(crossover=60.0)
        m = motor_design.margins(PidMotor.params["kp"], PidMotor.params["ki"], PidMotor.params["kd"])
    for k in ("kp", "ki", "kd"):
        assert PidMotor.params[k] == pytest.approx(design[k], rel=0.05)
    assert m["phase_margin_deg"] >= 60 and m["gain_margin_db"] >= 12
    assert 40 <= m["crossover_rad_s"] <= 120 and m["overshoot_pct"] < 15


@pytest.mark.parametrize("impl", ["pid", "ff_pd"])
def test_motor_tracks_the_gait_on_the_real_fmu(tmp_path, impl):
    sc = parse({"duration": 4.0, "controllers": {"motor": {"impl": impl}},
                "setpoints": {"omega_in": 1.56, "omega_out": 0.78},
                "log": ["phi_l", "phi_r", "omega_l", "v", "u_motor_l"], "log_interval": 0.001}, "t.yaml")
    run_inproc(sc, tmp_path, quiet=True)
    d = np.genfromtxt(tmp_path / "timeseries.csv", delimiter=",", names=True)
    steady = d["time"] > 1.0
    assert d["phi_l"][steady].min() > PHI_MIN - 0.04 and d["phi_l"][steady].max() < PHI_MAX + 0.04
    assert np.array_equal(d["phi_l"], d["phi_r"])  # symmetric legs
    inward = d["omega_l"][steady] < -0.5
    assert np.median(d["omega_l"][steady][inward]) == pytest.approx(-1.56, rel=0.05)
    assert np.abs(d["u_motor_l"]).max() <= 30.0
    assert d["v"][steady].mean() > 0.3
