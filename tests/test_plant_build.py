"""The FMUs build from source, validate, and run in fmpy and in a third-party master."""

from __future__ import annotations

import shutil
import subprocess
import zipfile

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from frobot.bridge.plant import Plant, PlantError
from frobot.plant.build import source_hash
from frobot.plant.variables import VARIABLES

CONTRACT = [
    "u_motor_l",
    "u_motor_r",
    "rudder",
    "fin_l",
    "fin_r",
    "brake",
    "x",
    "y",
    "z",
    "psi",
    "roll",
    "pitch",
    "v",
    "phi_l",
    "phi_r",
    "omega_l",
    "omega_r",
    "beta_l",
    "beta_r",
    "N",
    "F_forward",
    "i_l",
    "i_r",
    "hall_l",
    "hall_r",
    "encoder_v",
    "gyro_z",
    "depth",
    "imu_roll",
    "imu_pitch",
    "imu_yaw",
    "G_p",
    "G",
    "L_1",
    "L_2",
    "L_G",
    "h",
    "psi_2",
    "lambda",
    "mu_roll",
    "mu_slide",
    "K_air",
    "slope",
    "wheel_direction",
]


def test_fmi3_validates(fmu3):
    assert validate_fmu(str(fmu3)) == []


def test_fmi2_validates(fmu2):
    assert validate_fmu(str(fmu2)) == []


def test_contract_names_present(fmu3, fmu2):
    from fmpy import read_model_description

    names3 = {v.name for v in read_model_description(str(fmu3)).modelVariables}
    names2 = {v.name for v in read_model_description(str(fmu2)).modelVariables}
    missing = [n for n in CONTRACT + ["ccd"] if n not in names3]
    assert missing == []
    assert [n for n in CONTRACT if n not in names2] == []
    assert {f"ccd_{i}" for i in range(128)} <= names2
    # every variable has a description and a unit
    assert all(v.description and v.unit for v in VARIABLES)


def test_fmu_carries_its_sources_and_stamp(fmus):
    with zipfile.ZipFile(fmus[0]) as z:
        names = z.namelist()
    assert "sources/model.c" in names and "binaries/x86_64-linux/FroBot.so" in names
    assert (fmus[0].parent / "source.sha256").read_text().strip() == source_hash()


def test_plant_tick_is_built_beside_the_fmus_and_checked_before_use(fmus, tmp_path):
    """ensure_fmus rebuilds when plant_tick.so is missing, and Plant then calls through it;
    a plant_tick.so that cannot be loaded, or one built from another plant_tick.c, is not used (a
    warning, the Python calls)."""
    from frobot.bridge.plant import Plant
    from frobot.plant.build import TICK_NAME, ensure_fmus

    for f in (*fmus, fmus[0].parent / "source.sha256"):
        shutil.copy(f, tmp_path / f.name)
    assert not (tmp_path / TICK_NAME).exists()
    fmu3 = ensure_fmus(tmp_path)[0]
    assert (tmp_path / TICK_NAME).exists()
    with Plant(fmu3, inputs=["u_motor_l"], outputs=["v"]) as p:
        assert p.calls is not None  # the control
    bad = tmp_path / "bad"  # elsewhere: the loaded library's file must stay as it is
    bad.mkdir()
    shutil.copy(fmu3, bad / fmu3.name)
    (bad / TICK_NAME).write_bytes(b"not a library")
    with pytest.warns(UserWarning, match=r"plant_tick.so: not usable .*called from Python"):
        with Plant(bad / fmu3.name, inputs=["u_motor_l"], outputs=["v"]) as p:
            assert p.calls is None
            p.set_inputs([1.0])
            p.step()
    # a real library from another plant_tick.c (its PlantCalls of another size): not used either
    other = tmp_path / "other"
    other.mkdir()
    shutil.copy(fmu3, other / fmu3.name)
    (other / "other.c").write_text("#include <stddef.h>\nsize_t plant_calls_size(void) { return 8; }\n")
    cc = ["cc", "-shared", "-fPIC", "-o", str(other / TICK_NAME), str(other / "other.c")]
    subprocess.run(cc, check=True, capture_output=True)
    with pytest.warns(UserWarning, match=r"plant_tick.so: built from another plant_tick.c; .*called from Python"):
        with Plant(other / fmu3.name, inputs=["u_motor_l"], outputs=["v"]) as p:
            assert p.calls is None
            p.set_inputs([1.0])
            p.step()


def test_fmi3_and_fmi2_give_identical_numbers(fmu3, fmu2):
    outputs = ["x", "y", "psi", "v", "phi_l", "i_l", "N"]
    runs = []
    for fmu in (fmu3, fmu2):
        r = simulate_fmu(
            str(fmu),
            stop_time=1.0,
            step_size=1e-3,
            output_interval=1e-3,
            start_values={"v0": 0.4},
            input=np.array(
                [(0.0, 3.0, -2.0, 0.3)],
                dtype=[("time", float), ("u_motor_l", float), ("u_motor_r", float), ("rudder", float)],
            ),
            output=outputs,
        )
        runs.append(np.array([r[n] for n in outputs]))
    assert runs[0].shape[1] >= 1000
    assert np.array_equal(runs[0], runs[1])
    assert np.all(np.isfinite(runs[0]))


def test_libcosim_steps_fmi2_with_same_numbers_as_fmpy(fmu2):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)

    names = ["x", "v", "phi_l", "i_l", "N"]
    step, steps = 1e-3, 500
    execution = CosimExecution.from_step_size(step_size=int(step * 1e9))
    slave = CosimLocalSlave(fmu_path=str(fmu2), instance_name="frobot")
    index = execution.add_local_slave(local_slave=slave)
    info = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    execution.real_initial_value(index, info["v0"], 0.4)
    execution.real_initial_value(index, info["u_motor_l"], 3.0)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    execution.step(step_count=steps)
    cosim = observer.last_real_values(index, [info[n] for n in names])

    with Plant(fmu2, inputs=["u_motor_l"], outputs=names, parameters={"v0": 0.4}, step_size=step) as p:
        p.set_inputs([3.0])
        for _ in range(steps):
            p.step()
        ours = p.read().tolist()
    # libcosim counts time in integer nanoseconds, so its step size may differ from ours in the
    # last bit; the trajectories then agree to rounding, not bit for bit.
    np.testing.assert_allclose(cosim, ours, rtol=1e-12, atol=1e-15)
    assert cosim[1] > 0.1  # it really moved


def test_invalid_parameter_is_an_fmi_error_with_reason(fmu3, fmu2):
    for fmu in (fmu3, fmu2):
        with pytest.raises(PlantError, match=r"G_p = -1 is invalid: expected a finite value in"):
            Plant(fmu, inputs=[], outputs=["v"], parameters={"G_p": -1.0})
        with pytest.raises(PlantError, match="wheel_direction"):
            Plant(fmu, inputs=[], outputs=["v"], parameters={"wheel_direction": 0.5})
        with pytest.raises(PlantError, match="phi_r0 = 1.1 is invalid: .* and between phi_stop_min and phi_stop_max"):
            Plant(fmu, inputs=[], outputs=["v"], parameters={"phi_r0": 1.1})
        with Plant(fmu, inputs=[], outputs=["v"], parameters={"phi_r0": 1.0}):  # within it: accepted
            pass


def test_non_finite_input_is_rejected(fmu3):
    with Plant(fmu3, inputs=["u_motor_l"], outputs=["v"]) as p:
        with pytest.raises(PlantError, match="not finite"):
            p.set_inputs([float("nan")])
        p.step()
        assert np.isfinite(p.read()).all()


@pytest.mark.parametrize("which", ["fmu3", "fmu2"])
def test_fmu_state_roundtrip_continues_identically(request, which):
    """Get, set and serialize the FMU state: stepping on from a restored state gives the same bits."""
    fmu = request.getfixturevalue(which)
    with Plant(fmu, inputs=["u_motor_l", "u_motor_r"], outputs=["x", "v", "phi_l"], parameters={"v0": 0.3}) as p:
        p.set_inputs([2.0, 2.0])
        for _ in range(100):
            p.step()
        state = p.slave.getFMUState() if which == "fmu3" else p.slave.getFMUstate()
        if which == "fmu3":
            state = p.slave.deserializeFMUState(p.slave.serializeFMUState(state))
        else:
            state = p.slave.deSerializeFMUstate(p.slave.serializeFMUstate(state))
        tick = p.tick
        for _ in range(200):
            p.step()
        first = p.read().copy()
        (p.slave.setFMUState if which == "fmu3" else p.slave.setFMUstate)(state)
        p.tick = tick
        for _ in range(200):
            p.step()
        assert np.array_equal(first, p.read())
        (p.slave.freeFMUState if which == "fmu3" else p.slave.freeFMUstate)(state)
