"""The controller SDK and the motor role (gains by python-control, gait on the real FMU)."""

from __future__ import annotations

import csv
import warnings
from pathlib import Path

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

    sc = parse(
        {
            "duration": 1.0,
            "controllers": {"motor": {"impl": "bang_bang_test", "params": {"volts": 6}}},
            "setpoints": {"omega_in": 1.0, "omega_out": 1.0},
            "log": ["u_motor_l", "phi_l"],
        },
        "t.yaml",
    )
    summary = run_inproc(sc, tmp_path, quiet=True)
    assert summary["incomplete"] is False
    data = np.genfromtxt(tmp_path / "timeseries.csv", delimiter=",", names=True)
    assert set(np.unique(data["u_motor_l"])) == {6.0, -6.0}


def test_an_in_process_run_names_its_host_as_a_host_process_does(tmp_path, monkeypatch):
    """summary.json's hosts in process, and a sweep point's worker: FROBOT_HOST (a container's
    name for itself) where set, as `frobot controller` and the bridge report it, else the
    system's name."""
    import socket

    from frobot.bridge import sweep

    omega = Path(__file__).resolve().parents[1] / "scenarios" / "land" / "omega_in_sweep.yaml"
    (point,) = sweep.point_calls(sweep.plan(omega, ["duration=0.01"], []))[:1]

    setpoints = {"omega_in": 1.0, "omega_out": 1.0}
    sc = parse({"duration": 0.01, "controllers": {"motor": {"impl": "pid"}}, "setpoints": setpoints}, "t.yaml")
    monkeypatch.delenv("FROBOT_HOST", raising=False)
    hosts = run_inproc(sc, tmp_path / "plain", quiet=True)["hosts"]
    assert hosts["motor"]["host"] == hosts["plant"]["host"] == socket.gethostname()
    assert sweep.run_point(**point)["worker"].startswith(f"{socket.gethostname()}:")
    monkeypatch.setenv("FROBOT_HOST", "robot-box")
    hosts = run_inproc(sc, tmp_path / "named", quiet=True)["hosts"]
    assert hosts["motor"]["host"] == hosts["plant"]["host"] == "robot-box"
    assert sweep.run_point(**point)["worker"].startswith("robot-box:")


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


def test_an_output_under_a_name_of_no_port_is_rejected_not_dropped():
    """A speed controller that returned `Pause` for `pause` ran with the default pause and no
    word (the review's `typo`): now a name that is no output of the role is BadOutputs (a
    `rejected` fault), naming it and the role's outputs; the same dict spelt right packs."""
    from frobot.controllers.roles import SPEED
    from frobot.controllers.sdk import BadOutputs

    right = {"omega_in": 1.2, "omega_out": 0.8, "brake": 0.0, "pause": 0.1}
    assert SPEED.pack_outputs(right)[SPEED.output_names.index("pause")] == 0.1
    typo = {"omega_in": 1.2, "omega_out": 0.8, "brake": 0.0, "Pause": 0.1}
    with pytest.raises(BadOutputs, match=r"step\(\) returned 'Pause', not an output of role speed \(its outputs: "):
        SPEED.pack_outputs(typo)
    with pytest.raises(BadOutputs, match="returned 'debug', not an output of role motor"):  # (every port given too)
        MOTOR.pack_outputs({"u_motor_l": 1.0, "u_motor_r": 1.0, "debug": 3.0})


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
        gains = PidMotor.check_params({})
        m = motor_design.margins(gains["kp"], gains["ki"], gains["kd"])
    for k in ("kp", "ki", "kd"):
        assert gains[k] == pytest.approx(design[k], rel=0.05)
    assert m["phase_margin_deg"] >= 60 and m["gain_margin_db"] >= 12
    assert 40 <= m["crossover_rad_s"] <= 120 and m["overshoot_pct"] < 15


def test_ff_pd_reference_reverses_within_the_supply_and_stops_at_the_limits():
    """The tight loop's gait: the swing range and the commanded rates exactly, never beyond; a
    reversal takes a few ms (not none: the supply bounds the acceleration); the pause input holds."""
    from frobot.controllers.motor import FeedforwardPdMotor

    ff = FeedforwardPdMotor(0.001)
    refs, rates, accels = [], [], []
    for k in range(3000):
        pause = 0.1 if k >= 2000 else 0.0  # the speed role's pause, read at the next reversal
        ref, rate, accel = ff.supply_gait.step(0.001, 2.34, 0.78, PHI_MAX, pause)
        refs.append(ref)
        rates.append(rate)
        accels.append(accel)
    refs, rates, accels = np.array(refs), np.array(rates), np.array(accels)
    assert PHI_MIN - 1e-12 <= refs.min() < PHI_MIN + 1e-5 and PHI_MAX - 1e-5 < refs.max() <= PHI_MAX + 1e-12
    assert rates.min() >= -2.34 - 1e-9 and rates.max() <= 0.78 + 1e-9
    assert np.abs(accels).max() < 1000 and np.abs(accels).max() > 500  # rad/s2: 95 % of 30 V, at the leg
    early = rates[:2000]
    reversals = np.count_nonzero(np.sign(early[1:]) != np.sign(early[:-1]))
    reversing = np.count_nonzero((np.abs(early) > 0.01) & (np.abs(early) < 0.77))
    assert reversals >= 5 and 1 <= reversing / reversals <= 8  # ms per reversal
    paused = np.concatenate([[0], (rates[2000:] == 0.0).astype(int), [0]])
    edges = np.flatnonzero(np.diff(paused))
    runs = edges[1::2] - edges[::2]
    assert len(runs) >= 1 and all(99 <= r <= 101 for r in runs)  # 100 ms pauses


def test_ff_pd_gains_have_the_margins_its_docstring_states():
    from frobot.controllers.motor import FeedforwardPdMotor

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control's numerical-method notice
        gains = FeedforwardPdMotor.check_params({})
        m = motor_design.margins(gains["kp"], 0.0, gains["kd"])  # the PD: no integral
    assert m["phase_margin_deg"] >= 70 and m["gain_margin_db"] >= 18
    assert 140 <= m["crossover_rad_s"] <= 170 and m["overshoot_pct"] < 5


@pytest.mark.parametrize("impl", ["pid", "ff_pd"])
def test_motor_tracks_the_gait_on_the_real_fmu(tmp_path, impl):
    sc = parse(
        {
            "duration": 4.0,
            "controllers": {"motor": {"impl": impl}},
            "setpoints": {"omega_in": 1.56, "omega_out": 0.78},
            "log": ["phi_l", "phi_r", "omega_l", "v", "u_motor_l"],
            "log_interval": 0.001,
        },
        "t.yaml",
    )
    run_inproc(sc, tmp_path, quiet=True)
    d = np.genfromtxt(tmp_path / "timeseries.csv", delimiter=",", names=True)
    steady = d["time"] > 1.0
    assert d["phi_l"][steady].min() > PHI_MIN - 0.04 and d["phi_l"][steady].max() < PHI_MAX + 0.04
    assert np.array_equal(d["phi_l"], d["phi_r"])  # symmetric legs
    inward = d["omega_l"][steady] < -0.5
    assert np.median(d["omega_l"][steady][inward]) == pytest.approx(-1.56, rel=0.05)
    assert np.abs(d["u_motor_l"]).max() <= 30.0
    assert d["v"][steady].mean() > 0.3


def test_check_params_refuses_nan_negative_and_wrong_types_naming_what_was_expected():
    assert PidMotor.check_params({"kp": 300})["kp"] == 300.0  # positive control: an int is a number
    for params, expected in (
        ({"kp": float("nan")}, "parameter 'kp' of motor/pid: expected a number >= 0 V/rad, got nan"),
        ({"u_max": -5}, "parameter 'u_max' of motor/pid: expected a number > 0 V, got -5"),
        ({"kd": "four"}, "parameter 'kd' of motor/pid: expected a number >= 0 V.s/rad, got 'four'"),
        ({"kd": "nan"}, "got 'nan'"),
        ({"ki": True}, "got True"),
        ({"hold_angle": 2.0}, "expected a number in [0, 1.5708] rad, or null, got 2.0"),
        ({"phi_min": 0.9}, "phi_min (0.9) must be below phi_max"),
        ({"plant": {"U_max": -1}}, "parameter 'plant' of motor/pid: U_max: expected a number >= 0.1 V, got -1"),
        ({"plant": {"warp": 1}}, "'warp' is not a FroBot plant parameter"),
    ):
        with pytest.raises(ValueError) as e:
            PidMotor.check_params(params)
        assert expected in str(e.value)
        with pytest.raises(ValueError):  # the constructor checks the same way
            PidMotor(0.001, **params)
    assert PidMotor.check_params({"hold_angle": None})["hold_angle"] is None
    # a string that is a number is the number, as in the scenario's own fields (docs/scenarios.md)
    assert PidMotor.check_params({"kd": "4", "kp": " 1.5e2 "})["kd"] == 4.0
    assert PidMotor.check_params({"kp": " 1.5e2 "})["kp"] == 150.0


def test_check_params_of_other_roles():
    from frobot.controllers.constant import ConstantMotor
    from frobot.controllers.speed import FuzzyPidSpeed

    with pytest.raises(ValueError, match=r"'direction' of speed/fuzzy_pid: expected one of 1.0, -1.0, got 2"):
        FuzzyPidSpeed.check_params({"direction": 2})
    with pytest.raises(ValueError, match=r"'omega_min' .* expected a number in \(0, 6\] rad/s, got 0"):
        FuzzyPidSpeed.check_params({"omega_min": 0})
    assert FuzzyPidSpeed.check_params({"direction": -1})["direction"] == -1.0
    with pytest.raises(ValueError, match=r"'u_motor_l' of .*: expected a number in \[-30, 30\] V, got 100"):
        ConstantMotor.check_params({"u_motor_l": 100})
    assert ConstantMotor.check_params({"u_motor_l": 12})["u_motor_l"] == 12.0


def test_plain_defaults_are_typed_by_their_value():
    class Plain(Controller):
        params = {"volts": 8.0, "on": True, "mode": "a", "anything": None}

        def step(self, t, inputs):
            return {}

    assert Plain.check_params({"volts": 6, "anything": [1]}) == {"volts": 6.0, "on": True, "mode": "a", "anything": [1]}
    assert Plain.check_params({"volts": "8"})["volts"] == 8.0  # a number as a string, as the scenario reads one
    for bad in ({"volts": float("inf")}, {"volts": "eight"}, {"on": 1}, {"mode": 2}):
        with pytest.raises(ValueError, match=f"parameter '{next(iter(bad))}' of Plain: expected"):
            Plain.check_params(bad)


def test_every_builtin_implementation_declares_its_parameters():
    """A Param each, with a meaning, a unit or a range for every number; the defaults pass their own checks."""
    from frobot.controllers.roles import ROLES
    from frobot.controllers.sdk import Param

    for role in ROLES:
        for impl in available(role):
            cls = implementation(role, impl)
            if not cls.__module__.startswith("frobot."):
                continue  # a test's own
            defaults = cls.check_params({})
            for name, decl in cls.params.items():
                assert isinstance(decl, Param), (role, impl, name)
                assert decl.doc, (role, impl, name)
                if decl.kind is float:
                    assert decl.unit or decl.min is not None or decl.choices, (role, impl, name)
                    assert decl.validate(defaults[name]) == defaults[name]


def test_nominal_models_follow_the_plant_parameter():
    """The controllers' plant numbers are plant/variables.py's defaults, and their `plant` parameter
    moves the model and the designs."""
    from frobot.controllers.fins import LqrFins
    from frobot.controllers.motor import FeedforwardPdMotor
    from frobot.controllers.steering import PurePursuit

    ff = FeedforwardPdMotor.check_params({})
    assert ff["k_emf"] == pytest.approx(0.0388 * 150)
    assert ff["J_R"] == pytest.approx((0.03 + 150**2 * 6.81e-6) * 1.2 / (0.8 * 150 * 0.0389))
    assert FeedforwardPdMotor.check_params({"plant": {"gear_ratio": 100}})["k_emf"] == pytest.approx(0.0388 * 100)
    assert PidMotor.check_params({"plant": {"U_max": 24}})["u_max"] == 24.0
    assert PidMotor.check_params({"plant": {"U_max": 24}, "u_max": 12})["u_max"] == 12.0  # given wins
    pp = PurePursuit.check_params({})
    assert (
        pp["wheelbase"] == 0.47 and pp["rudder_max"] == 0.75 and pp["pixel_width"] == pytest.approx(0.00402, abs=1e-5)
    )
    steeper = PurePursuit.check_params({"plant": {"ccd_tilt": 0.7}})
    assert steeper["pixel_width"] < pp["pixel_width"] and steeper["lookahead"] < pp["lookahead"]
    light, heavy = LqrFins(0.02), LqrFins(0.02, plant={"G_p": 112.7})  # 6 kg, the water scenarios' 13 kg
    assert not np.allclose(light.K_hp, heavy.K_hp)
    assert np.allclose(LqrFins(0.02, plant={"G_p": 44.1}).K_hp, light.K_hp)  # the default, given


def test_frobot_list_prints_ports_and_parameters(capsys):
    import re

    from frobot.bridge.cli import main

    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for line in (
        r"motor \(period 1 ms\): gait generator",
        r"    u_motor_l +V +\[-30, 30\] +left motor voltage; positive swings the leg outward",
        r"    hall_l +rad +left leg angle to the heading",
        r"    ccd x128 +1 +linear CCD pixel intensities",
        r"  pid: The paper's inner loop",
        r"      kp +400 +a number >= 0 V/rad +proportional gain",
        r"      u_max +30 \(plant\) +a number > 0 V +output limit",
        r"      direction +1 +one of 1.0, -1.0",
        r"      depth_control +true +true or false",
    ):
        assert re.search("^" + line, out, flags=re.M), line
    assert main(["list", "wheels"]) == 2
    assert "unknown role 'wheels'" in capsys.readouterr().err


def test_frobot_list_into_a_reader_that_stops_early_is_quiet():
    """`frobot list | head -1`: the reader closes the pipe before the list is all written (here
    before any of it is: no race). No error on stderr and the exit status of a process ended by
    SIGPIPE, as `ls | head`; the control is the whole list read to the end (exit 0)."""
    import subprocess
    import sys
    from pathlib import Path

    frobot = [sys.executable, "-m", "frobot.bridge.cli", "list"]
    cwd = Path(__file__).resolve().parents[1]
    for command in (frobot, frobot + ["motor"]):  # over stdout's 8 kB buffer (written in main), under it (at exit)
        closed = subprocess.Popen(command, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        closed.stdout.close()  # type: ignore[union-attr]
        assert closed.wait(timeout=60) == 141, command
        assert closed.stderr.read() == b""  # type: ignore[union-attr]
        closed.stderr.close()  # type: ignore[union-attr]
    whole = subprocess.run(frobot, cwd=cwd, capture_output=True, text=True, timeout=60)
    assert whole.returncode == 0 and len(whole.stdout.splitlines()) > 50, whole.stderr


# --- the SDK's fast path: step_vector gives the dict step's bits --------------------------------


def _motor_inputs(n: int = 6000):
    """Hall angles swinging past the limits, a jump that saturates the supply, changing rates
    and pauses: every branch of the gait and of the law."""
    rng = np.random.default_rng(1)
    for k in range(n):
        hall = 0.65 + 0.3 * np.sin(k * 0.004) + (0.5 if 2000 <= k < 2100 else 0.0)
        yield {
            "hall_l": float(hall + 1e-3 * rng.standard_normal()),
            "hall_r": float(hall),
            "omega_in": 1.17 if k < 3000 else 2.0,
            "omega_out": 0.975,
            "pause": -1.0 if k < 4000 else 0.05,
        }


def _speed_inputs(n: int = 3000):
    """Strokes marked by the hall angles, speeds below, at and far above the target (the brake)."""
    rng = np.random.default_rng(2)
    for k in range(n):
        hall = 0.65 + 0.25 * np.sin(k * 0.02 * 2 * np.pi / 0.9)
        v = 0.3 + 0.2 * np.sin(k * 0.003) + (0.5 if 1500 <= k < 1800 else 0.0)
        yield {
            "encoder_v": float(v + 0.01 * rng.standard_normal()),
            "v_target": 0.5 if k < 1000 else (0.3 if k < 2000 else 0.45),
            "hall_l": float(hall),
            "hall_r": float(hall),
        }


def _steering_inputs(n: int = 1500):
    """A dark line moving across the view, two lines, bright frames (lost) and dark frames (a
    crossing line along the row)."""
    j = np.arange(128)
    for k in range(n):
        centre = 64 + 50 * np.sin(k * 0.01)
        px = 0.9 - 0.7 * np.exp(-(((j - centre) / 3.0) ** 2))
        if 300 <= k < 340:
            px = np.minimum(px, 0.9 - 0.7 * np.exp(-(((j - centre - 30) / 3.0) ** 2)))
        elif 600 <= k < 700:
            px = np.full(128, 0.9)
        elif 900 <= k < 920:
            px = np.full(128, 0.15)
        yield {"ccd": px, "encoder_v": 0.4}


@pytest.mark.parametrize(
    "role, impl, inputs",
    [
        ("motor", "pid", _motor_inputs),
        ("speed", "pid", _speed_inputs),
        ("speed", "fuzzy_pid", _speed_inputs),
        ("steering", "ccd_pd", _steering_inputs),
        ("steering", "pure_pursuit", _steering_inputs),
    ],
)
def test_step_vector_gives_the_dict_step_bit_for_bit(role, impl, inputs):
    from frobot.controllers.roles import ROLES
    from frobot.controllers.sdk import has_step_vector

    cls, r = implementation(role, impl), ROLES[role]
    assert has_step_vector(cls)
    by_dict, by_vector = cls(r.period), cls(r.period)
    by_dict.reset(), by_vector.reset()
    a, b = [], []
    for k, given in enumerate(inputs()):
        t = k * r.period
        a.append(r.pack_outputs(by_dict.step(t, dict(given))))
        x = tuple(float(v) for p in r.inputs for v in np.atleast_1d(given[p.name]))  # as the bus gives them
        b.append(by_vector.step_vector(t, x))
    a, b = np.array(a), np.array(b, dtype=float)
    assert a.tobytes() == b.tobytes()
    for column in a.T:  # the sequence moved every output that it can: not a trivial match
        assert len(set(column)) > 1 or role == "speed", column[:5]
    if role == "motor":
        assert np.abs(a).max() == by_dict.u_max  # the clamp was reached
    if role == "steering":
        assert set(a[:, 1]) == {0.0, 1.0}  # the line was seen and lost
    if role == "speed":
        assert len(set(a[:, 0])) > 5 and a[:, 2].max() > 0  # a new omega_in each stroke; the brake acted


@pytest.mark.parametrize("role", ["motor", "speed", "steering", "fins"])
def test_constant_step_vector_gives_its_dict_step(role):
    """`constant` has the fast path too (the host steps it so): its parameters in output order,
    as floats, exactly what `step` gives through the role's ports."""
    from frobot.controllers.roles import ROLES
    from frobot.controllers.sdk import has_step_vector

    cls, r = implementation(role, "constant"), ROLES[role]
    assert has_step_vector(cls)
    first = r.outputs[0]
    given = {first.name: 0.5 * (max(first.min, -1.0) + min(first.max, 1.0)) + 0.25}  # not the default
    c = cls(r.period, **given)
    x = tuple(0.0 for _ in range(r.input_size))
    assert list(c.step_vector(0.0, x)) == r.pack_outputs(c.step(0.0, {}))
    assert c.step_vector(0.0, x)[0] == given[first.name] != cls(r.period).step_vector(0.0, x)[0]  # positive control
    assert all(type(v) is float for v in c.step_vector(0.0, x))


def test_a_controller_without_the_fast_path_is_stepped_through_its_dicts():
    from frobot.controllers.sdk import has_step_vector

    assert not has_step_vector(implementation("motor", "ff_pd"))
    assert has_step_vector(implementation("motor", "pid"))  # positive control
    # its step_vector is the SDK's default, `step` through the role's ports: the same bits
    from frobot.controllers.roles import ROLES

    cls, r = implementation("motor", "ff_pd"), ROLES["motor"]
    by_dict, by_vector = cls(r.period), cls(r.period)
    a, b = [], []
    for k, given in enumerate(_motor_inputs()):
        a.append(r.pack_outputs(by_dict.step(k * r.period, dict(given))))
        b.append(by_vector.step_vector(k * r.period, tuple(float(given[p.name]) for p in r.inputs)))
    assert np.array(a).tobytes() == np.array(b, dtype=float).tobytes() and len({tuple(x) for x in a}) > 1


def test_a_subclass_that_overrides_step_alone_is_stepped_through_it(tmp_path):
    """A user's subclass of PidMotor that overrides the documented `step` (here: 0 V always)
    is stepped through it, not through PidMotor's inherited step_vector (which ran PidMotor's
    law: the user's code never ran, and the run passed). One that overrides step_vector keeps
    the fast path (the positive control)."""
    from frobot.bridge.scenario import load
    from frobot.controllers.sdk import has_step_vector

    class StepOnly(PidMotor):
        def step(self, t, inputs):
            return {"u_motor_l": 0.0, "u_motor_r": 0.0}

    class VectorOnly(PidMotor):
        def step_vector(self, t, x):
            return (0.0, 0.0)

    assert not has_step_vector(StepOnly) and has_step_vector(VectorOnly) and has_step_vector(PidMotor)
    own = PidMotor(0.001)  # a step set on the object itself (in its reset, say)
    assert has_step_vector(own)
    own.step = lambda t, inputs: {"u_motor_l": 0.0, "u_motor_r": 0.0}
    assert not has_step_vector(own)
    register("motor", "step_only_zero")(StepOnly)
    root = Path(__file__).resolve().parents[1]
    sets = ["controllers.motor.impl=step_only_zero", "duration=0.5", "checks=[]", "plots=[]"]
    run_inproc(load(root / "scenarios/land/constant_swing.yaml", sets), tmp_path / "zero", quiet=True, mcap=False)
    with open(tmp_path / "zero" / "timeseries.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) > 10 and {float(row["u_motor_l"]) for row in rows} == {0.0}, rows[:3]


def test_inproc_runs_the_fast_path_and_gives_the_dict_paths_bits(tmp_path):
    """figure8 in-process (motor pid, speed fuzzy_pid, steering ccd_pd) through step_vector and
    through the dict steps: the same timeseries, byte for byte; and the link takes the fast path
    only where there is one (a controller whose dict step fails runs through its step_vector)."""
    from pathlib import Path

    from frobot.bridge.cosim import Bridge
    from frobot.bridge.links import InprocLink
    from frobot.bridge.run import _fmu_for
    from frobot.bridge.scenario import load

    root = Path(__file__).resolve().parents[1]
    sc = load(root / "scenarios" / "land" / "figure8.yaml", ["duration=3", "checks=[]", "plots=[]"])
    csv = {}
    for vectors in (True, False):
        link = InprocLink(sc.controllers, vectors=vectors)
        Bridge(sc, _fmu_for(sc), link, tmp_path / str(vectors), run_id="v", quiet=True, mcap=False).run()
        csv[vectors] = (tmp_path / str(vectors) / "timeseries.csv").read_bytes()
    assert csv[True] == csv[False] and len(csv[True].splitlines()) > 100

    @register("motor", "_vector_only")
    class VectorOnly(PidMotor):
        def step(self, t, inputs):
            raise AssertionError("the dict step was called")

        def step_vector(self, t, x):  # (given here too: a step overridden below it would be taken)
            return super().step_vector(t, x)

    spec = parse(
        {
            "duration": 0.2,
            "controllers": {"motor": {"impl": "_vector_only"}},
            "setpoints": {"omega_in": 1.2, "omega_out": 0.9},
        },
        "t.yaml",
    )
    assert run_inproc(spec, tmp_path / "fast", quiet=True, mcap=False)["passed"]
    # negative control: the dict path calls it (a controller that raises: a crashed fault)
    link = InprocLink(spec.controllers, vectors=False, quiet=True)
    s = Bridge(spec, _fmu_for(spec), link, tmp_path / "slow", run_id="s", quiet=True, mcap=False).run()
    assert [(f["kind"], f["detail"]) for f in s["faults"]] == [("crashed", "AssertionError: the dict step was called")]


def test_the_fast_path_checks_outputs_as_the_dict_path_does(tmp_path):
    """A step_vector beyond the motor's 30 V, or with too few values, is a `rejected` fault that
    ends the run in the safe state; the same controller in range runs through (positive control)."""

    @register("motor", "_vector_volts")
    class Volts(PidMotor):
        params = {**PidMotor.params, "volts": 5.0, "short": False}

        def step_vector(self, t, x):
            return (self.p["volts"],) if self.p["short"] else (self.p["volts"], 0.0)

    def run(**params):
        spec = parse(
            {
                "duration": 0.05,
                "controllers": {"motor": {"impl": "_vector_volts", "params": params}},
                "setpoints": {"omega_in": 1.2, "omega_out": 0.9},
                "log": ["u_motor_l"],
            },
            "t.yaml",
        )
        return run_inproc(spec, tmp_path / str(params), quiet=True, mcap=False)

    assert run()["faults"] == []
    for params, says in (({"volts": 99.0}, "u_motor_l"), ({"short": True}, "1 values, expected 2")):
        (fault,) = run(**params)["faults"]
        assert fault["kind"] == "rejected" and says in fault["detail"] and fault["tick"] == 0


def test_a_crash_keeps_every_row_taken_before_it(tmp_path, monkeypatch):
    """The bridge raising (a bug of ours, planted in the in-process link's exchange from t = 0.0305 s
    on) crashes the run: the summary says where, and timeseries.csv keeps every row logged before
    it, the last one included (a row is written while the next exchange waits, so the crash path
    writes it). A controller raising there is a crashed fault, and keeps the same rows. The run
    without either runs to the end (positive control)."""
    import json

    from frobot.bridge.links import InprocLink

    @register("motor", "_crash_at")
    class CrashAt(PidMotor):
        params = {**PidMotor.params, "at": 1.0, "bridge": False}

        def step_vector(self, t, x):
            if t >= self.p["at"] and not self.p["bridge"]:
                raise RuntimeError("a bug")
            return super().step_vector(t, x)

    exchange = InprocLink.exchange

    def buggy_exchange(self, due, tick, t, timeout, meanwhile=None):
        motor = self.controllers["motor"]
        if motor.p["bridge"] and t >= motor.p["at"]:
            raise RuntimeError("a bug")
        return exchange(self, due, tick, t, timeout, meanwhile)

    monkeypatch.setattr(InprocLink, "exchange", buggy_exchange)

    def spec(at, bridge=True):
        return parse(
            {
                "duration": 0.05,
                "log_interval": 0.01,
                "controllers": {"motor": {"impl": "_crash_at", "params": {"at": at, "bridge": bridge}}},
                "setpoints": {"omega_in": 1.2, "omega_out": 0.9},
                "log": ["u_motor_l", "phi_l"],
                "checks": [],
                "plots": [],
            },
            "t.yaml",
        )

    whole = run_inproc(spec(1.0), tmp_path / "whole", quiet=True)
    assert whole["faults"] == [] and whole["timing"]["steps"] == 50  # positive control
    with pytest.raises(RuntimeError, match="a bug"):
        run_inproc(spec(0.0305), tmp_path / "crash", quiet=True)
    s = json.loads((tmp_path / "crash" / "summary.json").read_text())
    assert "crashed at t = 0.031 s: RuntimeError: a bug" in s["error"]
    times = np.genfromtxt(tmp_path / "crash" / "timeseries.csv", delimiter=",", names=True)["time"]
    assert times.tolist() == [0.0, 0.01, 0.02, 0.03]  # the row of 0.03 s was still waiting to be written
    full = np.genfromtxt(tmp_path / "whole" / "timeseries.csv", delimiter=",", names=True)
    got = np.genfromtxt(tmp_path / "crash" / "timeseries.csv", delimiter=",", names=True)
    assert got.tobytes() == full[:4].tobytes()
    fault = run_inproc(spec(0.0305, bridge=False), tmp_path / "fault", quiet=True)
    assert [(f["kind"], f["time"]) for f in fault["faults"]] == [("crashed", 0.031)] and "error" not in fault
    got = np.genfromtxt(tmp_path / "fault" / "timeseries.csv", delimiter=",", names=True)
    assert got[:4].tobytes() == full[:4].tobytes() and all(got["u_motor_l"][4:] == 0.0)  # then the safe state
    # run.mcap finished too (its rows are written in batches): the rows written, in a whole file
    from mcap.reader import make_reader

    def mcap_rows(folder: str) -> list[int]:
        with open(tmp_path / folder / "run.mcap", "rb") as f:
            reader = make_reader(f)
            assert reader.get_summary() is not None  # the file was finished
            return [m.log_time for _, c, m in reader.iter_messages() if c.topic == "/plant/outputs"]

    assert mcap_rows("whole") == [round(t * 1e9) for t in full["time"]]  # positive control
    assert mcap_rows("crash") == [round(t * 1e9) for t in times]
