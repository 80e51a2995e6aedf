"""The plant never says OK with a wrong state: over the whole input box it stays finite (land,
water, shoreline); a diverged model or a step it cannot take is an FMI error with a logged reason
(FMI 3 and FMI 2, through fmpy and through our Plant); the bridge's Plant turns both, and a
non-finite output, into a PlantFault; inputs declare and enforce the roles' ranges."""

from __future__ import annotations

import ctypes
import itertools
import math
import re
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException

from frobot.bridge.plant import Plant, PlantError, PlantFault
from frobot.bridge.run import run_inproc
from frobot.bridge.scenario import load
from frobot.controllers.roles import FMU_INPUTS, ROLES
from frobot.plant.variables import VARIABLES, by_name

ROOT = Path(__file__).resolve().parents[1]
OUTPUTS = [v.name for v in VARIABLES if v.causality == "output"]
INPUTS = list(FMU_INPUTS)
BOX = {n: (by_name()[n].min, by_name()[n].max) for n in INPUTS}
MEDIA = {
    "land": {},
    "water": {"medium": 1, "G_p": 112.7, "displaced_mass": 13.0, "z0": -0.5},
    "shoreline": {"medium": 2, "shore_x": 0.1, "shore_band": 0.5},
}
# a legal but stiff model: explicit substeps of 10 ms against 1e9 N.m/rad stops blow up
DIVERGING = {"k_stop": 1e9, "max_substep": 0.01}


def _port_limits() -> dict[str, tuple[float, float]]:
    return {p.name: (p.min, p.max) for r in ROLES.values() for p in r.outputs if p.name in INPUTS}


# --- the input box ------------------------------------------------------------------------------


def _run_from_start(p: Plant, start, schedule, seconds: float) -> None:
    """Restore the initial state, then hold each row of `schedule` for an equal share of `seconds`;
    every step's outputs (all of them, the CCD too) are checked by Plant.step."""
    p.slave.setFMUState(start)
    p.tick = 0
    steps = int(round(seconds / p.step_size))
    per_row = max(1, steps // len(schedule))
    for k in range(steps):
        if k % per_row == 0:
            p.set_inputs(schedule[min(k // per_row, len(schedule) - 1)])
        p.step()
    assert np.isfinite(p.read()).all()


@pytest.mark.parametrize("medium", ["land", "water"])
def test_every_corner_of_the_input_box_stays_finite(fmu3, medium):
    """Every input at its min, zero and max (the brake's min is 0: 3^5 x 2 = 486 corners), held
    for 1 s: the state stays finite. Before the water moment's sign was fixed, a third of them
    went NaN in water within 30 ms."""
    corners = list(itertools.product(*(sorted({lo, 0.0, hi}) for lo, hi in BOX.values())))
    assert len(corners) == 486
    with Plant(fmu3, inputs=INPUTS, outputs=OUTPUTS, parameters=MEDIA[medium], step_size=0.01) as p:
        start = p.slave.getFMUState()
        for corner in corners:
            _run_from_start(p, start, [corner], 1.0)


@pytest.mark.parametrize("medium", list(MEDIA))
def test_random_inputs_in_the_box_stay_finite(fmu3, medium):
    """Inputs drawn anywhere in the box and switched every 50 ms (bang-bang motors included), 5 s."""
    rng = np.random.default_rng(20)
    lo, hi = np.array([b[0] for b in BOX.values()]), np.array([b[1] for b in BOX.values()])
    with Plant(fmu3, inputs=INPUTS, outputs=OUTPUTS, parameters=MEDIA[medium], step_size=0.01) as p:
        start = p.slave.getFMUState()
        for _ in range(20):
            _run_from_start(p, start, list(lo + (hi - lo) * rng.random((100, len(INPUTS)))), 5.0)


def _leg_rate_after(fmu, fin_area: float, omega0: float, seconds: float = 0.02) -> float:
    """The left leg's rate after coasting from omega0 in water, the motor all but decoupled."""
    params = {**MEDIA["water"], "fin_area": fin_area, "phi_l0": 0.6, "omega_l0": omega0, "k_t": 1e-5, "k_e": 1e-5}
    with Plant(fmu, inputs=[], outputs=["omega_l"], parameters=params) as p:
        for _ in range(int(round(seconds / p.step_size))):
            p.step()
        return float(p.read()[0])


@pytest.mark.parametrize("omega0", [-2.0, 2.0])
def test_the_water_moment_opposes_the_leg_swing(fmu3, omega0):
    """A leg coasting in water (no motor torque): its fin slows it, on the power stroke (inward,
    omega < 0) most. The cause of the NaN was the opposite: the fin's moment had the sign of
    the swing and sped it up. fin_area = 0 is the same leg without the water's moment; it
    coasts on, slowed by the joint's friction only."""
    bare, finned = _leg_rate_after(fmu3, 0.0, omega0), _leg_rate_after(fmu3, 0.03, omega0)
    assert abs(omega0) * 0.99 < abs(bare) < abs(omega0)
    assert np.sign(finned) == np.sign(omega0) and abs(finned) < abs(bare) - (0.5 if omega0 < 0 else 0.05)


def test_the_fast_swing_in_water_stays_finite(tmp_path):
    """frobot run scenarios/water/straight.yaml --set setpoints.omega_in=6 --set setpoints.omega_out=6
    went NaN at 0.031 s and blamed the motor controller; now it swims all 30 s, faster than at
    the nominal swing."""
    sc = load(ROOT / "scenarios" / "water" / "straight.yaml", ["setpoints.omega_in=6", "setpoints.omega_out=6"])
    s = run_inproc(sc, tmp_path, quiet=True)
    assert s["faults"] == [] and s["timing"]["steps"] == sc.steps
    data = np.loadtxt(tmp_path / "timeseries.csv", delimiter=",", skiprows=1)
    assert np.isfinite(data).all()
    assert s["checks"][0]["value"] > 0.6  # mean speed over 15..30 s, m/s (0.40 at the nominal swing)


# --- the FMU's error status and message ---------------------------------------------------------


def _fmpy_run(fmu: Path, stop_time: float, step_size: float, start_values: dict, u: float):
    """simulate_fmu (fmpy as a third-party master) with the log captured: (result or exception, log)."""
    log: list[str] = []
    fmi3 = read_model_description(str(fmu)).fmiVersion.startswith("3")
    logger = (
        (lambda env, status, category, message: log.append(message.decode()))
        if fmi3
        else (lambda env, instance, status, category, message: log.append(message.decode()))
    )
    inputs = np.array([(0.0, u)], dtype=[("time", float), ("u_motor_l", float)])
    try:
        result = simulate_fmu(
            str(fmu),
            stop_time=stop_time,
            step_size=step_size,
            output_interval=step_size,
            start_values=start_values,
            input=inputs,
            output=["phi_l"],
            logger=logger,
        )
    except FMICallException as e:
        return e, log
    return result, log


@pytest.mark.parametrize("which", ["fmu3", "fmu2"])
def test_fmpy_gets_an_error_status_when_the_model_diverges(request, which):
    fmu = request.getfixturevalue(which)
    failed, log = _fmpy_run(fmu, 1.0, 0.01, DIVERGING, 30.0)
    assert isinstance(failed, FMICallException) and failed.status == 3  # fmi3Error / fmi2Error
    # (the current's square integral, i2t_l, overflows first: at 0.31 s, before phi_l at 0.5 s)
    diverged = r"doStep from t = 0\.[3-5]\d* s .*: the model diverged, \d+ outputs not finite: .*(i2t_l|phi_l)"
    assert re.search(diverged, log[-1]), log[-1]
    assert "u_motor_l 30 V" in log[-1]
    ok, log = _fmpy_run(fmu, 1.0, 0.01, {"max_substep": 0.01}, 30.0)  # positive control: the usual stops
    assert not isinstance(ok, Exception) and np.isfinite(ok["phi_l"]).all() and log == []


@pytest.mark.parametrize("c_calls", [True, False], ids=["c_calls", "python_calls"])
@pytest.mark.parametrize("which", ["fmu3", "fmu2"])
def test_plant_raises_a_plant_fault_when_the_model_diverges(request, which, c_calls):
    fmu = request.getfixturevalue(which)
    with Plant(
        fmu, inputs=["u_motor_l"], outputs=["v", "phi_l"], parameters=DIVERGING, step_size=0.01, c_calls=c_calls
    ) as p:
        assert (p.calls is not None) == c_calls  # the path this case is about
        p.set_inputs([30.0])
        with pytest.raises(PlantFault) as fault:
            for _ in range(100):
                p.step()
        assert fault.value.kind == "step_failed" and 0.2 < fault.value.time < 1.0
        assert re.match(
            r"plant fault at t = 0\.\d+ s: doStep from .*the model diverged, \d+ outputs not finite: ", str(fault.value)
        )
        with pytest.raises(PlantFault, match="refused, the state went non-finite in an earlier step"):
            p.step()  # it stays failed until a reset or a restored state
    with Plant(
        fmu, inputs=["u_motor_l"], outputs=["v", "phi_l"], parameters={"max_substep": 0.01}, step_size=0.01
    ) as p:  # positive control
        p.set_inputs([30.0])
        for _ in range(100):
            p.step()
        assert np.isfinite(p.read()).all()


def test_a_restored_state_clears_the_failure(fmu3):
    with Plant(fmu3, inputs=["u_motor_l"], outputs=["phi_l"], parameters=DIVERGING, step_size=0.01) as p:
        good = p.slave.getFMUState()
        p.set_inputs([30.0])
        with pytest.raises(PlantFault):
            for _ in range(100):
                p.step()
        p.slave.setFMUState(good)
        p.tick = 0
        p.set_inputs([0.0])
        p.step()
        assert np.isfinite(p.read()).all()


@pytest.mark.parametrize("which", ["fmu3", "fmu2"])
@pytest.mark.parametrize("step, max_substep", [(1e6, 1e-4), (300.0, 1e-7)])
def test_a_step_too_large_for_the_substep_count_is_refused(request, which, step, max_substep):
    """Before: the count overflowed an int, no substep ran, time advanced, status OK."""
    fmu = request.getfixturevalue(which)
    params = {"max_substep": max_substep, "omega_l0": 0.5}
    with Plant(fmu, inputs=[], outputs=["phi_l", "omega_l"], parameters=params, step_size=step) as p:
        before = p.read().copy()
        message = re.escape(
            f"doStep: a step of {step:g} s needs {step / max_substep:.3g} substeps of "
            f"max_substep = {max_substep:g} s, more than the 1e+08 one doStep takes"
        )
        with pytest.raises(PlantFault, match=message):
            p.step()
        assert np.array_equal(p.read(), before)  # nothing moved
    with Plant(fmu, inputs=[], outputs=["phi_l"], parameters=params, step_size=0.01) as p:  # control
        p.step()
        assert p.read()[0] != before[0]


def test_a_tiny_step_still_integrates(fmu3):
    """A step below 1e-9 max_substep gave zero substeps: time moved, the state did not."""
    with Plant(fmu3, inputs=[], outputs=["phi_l"], parameters={"omega_l0": 1.0}, step_size=1e-14) as p:
        before = p.read()[0]
        p.step()
        assert p.read()[0] - before == pytest.approx(1e-14, rel=0.05)


# --- the bridge's check of the outputs --------------------------------------------------------------


@pytest.mark.filterwarnings("ignore:invalid value encountered in dot")  # plant.py's filter, which pytest resets
def replace_get(p: Plant, get):
    """The get Plant calls (fmi3GetFloat64 or fmi2GetReal), from Python or through plant_tick.c,
    replaced by `get`; returns the C callback to keep alive (None on the Python path)."""
    if p.calls is None:
        p._get = get
        return None
    args = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]  # FMI 3 adds the values' count
    get_type = ctypes.CFUNCTYPE(ctypes.c_int, *args, *([ctypes.c_size_t] if p.fmi_version == 3 else []))
    keep = get_type(get)
    p.calls.get = ctypes.cast(keep, ctypes.c_void_p).value
    return keep


@pytest.mark.parametrize("which", ["fmu3", "fmu2"])
@pytest.mark.parametrize("c_calls", [True, False], ids=["c_calls", "python_calls"])
def test_a_failed_read_after_the_step_is_a_plant_error(request, which, c_calls):
    """The FMU's get returning an error after a good step (stubbed: the real get, then an error
    status) is a PlantError naming it, from Python and in C, FMI 3 and 2; the step was taken."""
    fmu = request.getfixturevalue(which)
    with Plant(fmu, inputs=["u_motor_l"], outputs=["v", "phi_l"], c_calls=c_calls) as p:
        assert (p.calls is not None) == c_calls
        p.set_inputs([3.0])
        p.step()  # positive control
        real_get = p._get

        def get_failing(*args):
            real_get(*p._get_args)
            return 3  # fmi3Error, fmi2Error

        keep = replace_get(p, get_failing)  # noqa: F841  # the C callback lives while p may call it
        with pytest.raises(PlantError, match=f"{fmu.name}: reading outputs failed"):
            p.step()
        assert p.tick == 2


@pytest.mark.parametrize("which", ["fmu3", "fmu2"])
@pytest.mark.parametrize("c_calls", [True, False], ids=["c_calls", "python_calls"])
def test_plant_step_faults_on_a_non_finite_output(request, which, c_calls):
    """Our FMU checks its own state; Plant.step checks the outputs it reads as well, for any FMU.
    Here a NaN is written into what the real FMU returned, standing in for an FMU that does not
    check itself; without it the same steps pass. From Python and in C (plant_tick.c calls a
    get that does this), FMI 3 and 2."""
    outputs = ["v", "phi_l", "ccd"]
    with Plant(request.getfixturevalue(which), inputs=["u_motor_l"], outputs=outputs, c_calls=c_calls) as p:
        assert (p.calls is not None) == c_calls
        p.set_inputs([3.0])
        for _ in range(10):
            p.step()  # positive control
        real_get = p._get

        def get_with_nan(*args):
            status = real_get(*p._get_args)
            p.values[1] = math.nan
            p.values[50] = math.inf
            return status

        keep = replace_get(p, get_with_nan)  # noqa: F841  # the C callback lives while p may call it
        with pytest.raises(PlantFault) as fault:
            p.step()
    assert fault.value.kind == "non_finite_output" and fault.value.time == pytest.approx(0.01)
    assert (
        str(fault.value) == "plant fault at t = 0.010000 s: output not finite after the step: phi_l = nan, ccd_48 = inf"
    )
    assert isinstance(fault.value, PlantError)  # what the CLI already reports with exit 1


@pytest.mark.parametrize("which", ["fmu3", "fmu2"])
def test_the_c_calls_give_the_numbers_of_the_python_calls(request, which):
    """bridge/plant_tick.c makes the same FMI calls as Plant's Python path: figure8's track,
    varying inputs, every output (the CCD too) the same, bit for bit, after every step."""
    fmu = request.getfixturevalue(which)
    params = load(ROOT / "scenarios/land/figure8.yaml").plant
    plants = [Plant(fmu, inputs=INPUTS, outputs=OUTPUTS, parameters=params, c_calls=c) for c in (True, False)]
    try:
        assert plants[0].calls is not None and plants[1].calls is None
        rng = np.random.default_rng(7)
        for k in range(3000):
            if k % 50 == 0:
                u = [rng.uniform(*BOX[n]) for n in INPUTS]
            for p in plants:
                p.set_inputs(u)
                p.step()
            assert plants[0].values.tobytes() == plants[1].values.tobytes(), k
        assert plants[0].tick == plants[1].tick == 3000
        assert plants[0].get("x") != plants[0].get("x0")  # it moved
    finally:
        for p in plants:
            p.close()


# --- declared and enforced input ranges -----------------------------------------------------------


@pytest.mark.parametrize("which", ["fmu3", "fmu2"])
def test_inputs_declare_the_roles_port_limits(request, which):
    md = read_model_description(str(request.getfixturevalue(which)))
    declared = {v.name: (float(v.min), float(v.max)) for v in md.modelVariables if v.causality == "input"}
    assert declared == _port_limits()
    assert declared["u_motor_l"] == (-30.0, 30.0) and declared["rudder"] == (-0.75, 0.75)
    assert declared["fin_l"] == (-math.pi / 4, math.pi / 4) and declared["brake"] == (0.0, 1.0)


@pytest.mark.parametrize("which", ["fmu3", "fmu2"])
@pytest.mark.parametrize("name", INPUTS)
def test_an_input_outside_its_range_is_refused(request, which, name):
    lo, hi = BOX[name]
    with Plant(request.getfixturevalue(which), inputs=[name], outputs=["v"]) as p:
        p.set_inputs([hi])  # positive control: the limits themselves are fine
        p.set_inputs([lo])
        for bad in (np.nextafter(hi, math.inf), np.nextafter(lo, -math.inf)):
            with pytest.raises(PlantError, match=rf"setting inputs failed: {name}: value \S+ outside \["):
                p.set_inputs([bad])
        p.step()
        assert np.isfinite(p.read()).all()
