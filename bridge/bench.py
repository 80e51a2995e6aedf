"""Benchmarks that print figures measured side by side in one run (`frobot bench`)."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

INPUTS = ["u_motor_l", "u_motor_r", "rudder", "brake"]
OUTPUTS = ["hall_l", "hall_r", "encoder_v", "gyro_z", "x", "y", "psi", "v", "phi_l", "phi_r"]


def _per_step_us(fn, steps: int, repeats: int = 5) -> float:
    """Best of `repeats` of the mean cost of fn() over `steps` calls, microseconds."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(steps)
        best = min(best, (time.perf_counter() - t0) / steps)
    return best * 1e6


def plant_step_costs(fmu: str | Path, steps: int = 20000) -> dict[str, float]:
    """Cost of one 1 ms step of the FMU through fmpy, microseconds:
    - `bare_do_step_us`: fmpy's doStep alone
    - `fmpy_get_set_step_us`: fmpy's setFloat64 + doStep + getFloat64 (arrays built per call)
    - `plant_step_us`: our Plant (prebuilt arrays): set_inputs + step + read, CCD included
    - `plant_step_no_ccd_us`: the same without reading the 128 CCD pixels
    """
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    from bridge.plant import Plant

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(str(fmu))
    slave = FMU3Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="FroBot", instanceName="bench")
    slave.instantiate()
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    in_vr = [vr[n] for n in INPUTS]
    out_vr = [vr[n] for n in OUTPUTS] + [vr["ccd"]]
    clock = {"t": 0.0}

    def bare(n):
        t = clock["t"]
        for _ in range(n):
            slave.doStep(t, 1e-3)
            t += 1e-3
        clock["t"] = t

    def fmpy_get_set(n):
        t = clock["t"]
        u = [1.0, 1.0, 0.0, 0.0]
        for _ in range(n):
            slave.setFloat64(in_vr, u)
            slave.doStep(t, 1e-3)
            slave.getFloat64(out_vr, len(OUTPUTS) + 128)
            t += 1e-3
        clock["t"] = t

    results = {"bare_do_step_us": _per_step_us(bare, steps),
               "fmpy_get_set_step_us": _per_step_us(fmpy_get_set, steps)}
    slave.terminate()
    slave.freeInstance()

    for key, outs in (("plant_step_us", OUTPUTS + ["ccd"]), ("plant_step_no_ccd_us", OUTPUTS)):
        with Plant(fmu, inputs=INPUTS, outputs=outs) as plant:
            u = np.array([1.0, 1.0, 0.0, 0.0])

            def ours(n):
                for _ in range(n):
                    plant.set_inputs(u)
                    plant.step()
                    plant.read()

            results[key] = _per_step_us(ours, steps)
    return results


def print_plant_costs(r: dict[str, float]) -> None:
    print("Plant: one 1 ms communication step of FroBot.fmu through fmpy (best of 5)")
    print(f"  fmpy doStep alone                          {r['bare_do_step_us']:8.2f} us")
    print(f"  fmpy setFloat64 + doStep + getFloat64      {r['fmpy_get_set_step_us']:8.2f} us"
          f"  ({r['fmpy_get_set_step_us'] / r['bare_do_step_us']:.1f}x bare)")
    print(f"  bridge Plant set + step + read (with CCD)  {r['plant_step_us']:8.2f} us"
          f"  ({r['plant_step_us'] / r['bare_do_step_us']:.1f}x bare)")
    print(f"  bridge Plant set + step + read (no CCD)    {r['plant_step_no_ccd_us']:8.2f} us"
          f"  ({r['plant_step_no_ccd_us'] / r['bare_do_step_us']:.1f}x bare)")
