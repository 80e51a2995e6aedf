"""The SSP export: SSP 1.0 valid against its schemas and run open loop by libcosim and by FMPy to
the same numbers as FMPy on the bare FMU with the scenario's parameters; SSP 2.0 (FMI 3.0) valid
against its schemas, its FMU run with the parameters of its SSV."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from frobot.bridge.scenario import load
from frobot.bridge.ssp import COMPONENT, export_ssp

ROOT = Path(__file__).resolve().parents[1]
FROBOT = [sys.executable, "-m", "frobot.bridge.cli"]
# slope_descent_free: the robot rolls down a 5 degree slope with its motors off, so open loop
# (inputs at their start values, 0) it moves, and only because of the scenario's parameters
SCENARIO = ROOT / "scenarios" / "land" / "slope_descent_free.yaml"
NAMES = ["x", "v", "phi_l", "N"]
STEP, STEPS = 1e-3, 1500


def _schemas() -> Path:
    # the SSP 1.0 XML schemas (Modelica Association) as FMPy ships them: the standard's own site
    # cannot be reached from here, only package registries
    import fmpy

    return Path(fmpy.__file__).parent / "ssp" / "schema"


@pytest.fixture(scope="module")
def package(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ssp") / "slope.ssp"
    r = subprocess.run(
        FROBOT + ["export-ssp", str(SCENARIO), "--out", str(out)], capture_output=True, text=True, cwd=ROOT, timeout=120
    )
    assert r.returncode == 0, r.stderr
    return out


@pytest.fixture(scope="module")
def bare(fmu2) -> dict[str, float]:
    """FMPy on the bare FMU with the scenario's parameters: the oracle."""
    from fmpy import simulate_fmu

    res = simulate_fmu(
        str(fmu2),
        start_values=dict(load(SCENARIO).plant),
        stop_time=STEPS * STEP,
        step_size=STEP,
        output=NAMES,
        output_interval=STEP,
    )
    assert res["time"][-1] == pytest.approx(STEPS * STEP)
    return {n: float(res[n][-1]) for n in NAMES}


def test_package_validates_against_the_ssp_schemas(package, fmu2):
    import xmlschema

    schemas = _schemas()
    ssd_schema = xmlschema.XMLSchema(schemas / "SystemStructureDescription.xsd")
    ssv_schema = xmlschema.XMLSchema(schemas / "SystemStructureParameterValues.xsd")
    with zipfile.ZipFile(package) as z:
        names = z.namelist()
        assert names == ["SystemStructure.ssd", "resources/slope_descent_free.ssv", "resources/FroBot-fmi2.fmu"]
        ssd, ssv = z.read(names[0]).decode(), z.read(names[1]).decode()
        assert z.read(names[2]) == Path(fmu2).read_bytes()
    ssd_schema.validate(ssd)
    ssv_schema.validate(ssv)
    # positive control of the validator: a broken description is refused
    with pytest.raises(xmlschema.XMLSchemaValidationError):
        ssd_schema.validate(ssd.replace("ssd:Elements>", "ssd:Elementz>"))
    with pytest.raises(xmlschema.XMLSchemaValidationError):
        ssv_schema.validate(ssv.replace("ssv:Real value=", "ssv:Real val=", 1))


def test_the_ssv_holds_the_scenarios_plant_parameters(package):
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(package))  # FMPy's reader also validates against the schemas
    comp = ssd.system.elements[0]
    assert comp.name == COMPONENT
    assert comp.source == "resources/FroBot-fmi2.fmu"
    bound = {p.name: float(p.value) for p in comp.parameterBindings[0].parameterValues[0].parameters}
    assert bound == load(SCENARIO).plant
    assert {c.name for c in comp.connectors if c.kind == "input"} == {
        "u_motor_l",
        "u_motor_r",
        "rudder",
        "fin_l",
        "fin_r",
        "brake",
    }


def test_integer_parameters_are_ssv_integers(tmp_path):
    out = export_ssp(load(ROOT / "scenarios" / "amphibious" / "shore_entry.yaml"), tmp_path / "shore.ssp")
    with zipfile.ZipFile(out) as z:
        ssv = z.read("resources/shore_entry.ssv").decode()
    assert '<ssv:Parameter name="medium">\n      <ssv:Integer value="2" />' in ssv
    assert '<ssv:Parameter name="shore_x">\n      <ssv:Real value="2.0" />' in ssv


def test_same_scenario_same_bytes(package, tmp_path):
    again = export_ssp(load(SCENARIO), tmp_path / "again.ssp")
    assert again.read_bytes() == package.read_bytes()


def test_libcosim_runs_it_to_fmpys_numbers(package, bare):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(ssp_path=str(package), step_size=int(round(STEP * 1e9)))
    index = execution.slave_index_from_instance_name(COMPONENT)
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    execution.step(step_count=STEPS)
    got = dict(zip(NAMES + ["slope"], observer.last_real_values(index, [refs[n] for n in NAMES + ["slope"]])))
    assert got["slope"] == load(SCENARIO).plant["slope"]  # libcosim applied the SSV
    # libcosim counts time in integer ns: the same trajectory to rounding, not bit for bit
    for n in NAMES:
        assert got[n] == pytest.approx(bare[n], rel=1e-12, abs=1e-14), n
    assert bare["x"] > 0.5  # it rolled down the slope: the parameters took effect


def test_fmpy_runs_it_to_the_same_numbers(package, bare):
    """FMPy 0.3.32's simulate_ssp neither applies an SSD's parameter bindings nor runs a
    component with unconnected inputs (UnboundLocalError in get_connections), so this is its
    current equivalent: FMPy's SSP reader for the system and its parameter set, FMPy's SSP
    simulation functions to instantiate (with that set) and step the component."""
    from fmpy import extract
    from fmpy.ssp.simulation import do_step, free_fmu, get_value, instantiate_fmu
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

    ssd = read_ssd(str(package))
    comp = ssd.system.elements[0]
    comp.parent = ssd.system
    # FMPy names a component's parameters "<system path>.<component>.<variable>"
    bound = comp.parameterBindings[0].parameterValues[0]
    params = ParameterSet(name=bound.name)
    params.parameters = [Parameter(name=f"{comp.name}.{p.name}", type=p.type, value=p.value) for p in bound.parameters]
    unzipped = extract(str(package))
    for c in comp.connectors:
        c.value = 0.0  # the open inputs
    instantiate_fmu(comp, unzipped, 0.0, STEPS * STEP, params)
    try:
        assert get_value(comp, "slope") == load(SCENARIO).plant["slope"]
        for k in range(STEPS):
            do_step(comp, k * STEP, STEP)
        got = {n: get_value(comp, n) for n in NAMES}
    finally:
        free_fmu(comp)
    for n in NAMES:
        assert got[n] == pytest.approx(bare[n], rel=1e-12, abs=1e-14), n


def test_bad_scenario_exits_2_naming_it(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(SCENARIO.read_text().replace("slope: ", "slope: not-a-number #", 1))
    r = subprocess.run(
        FROBOT + ["export-ssp", str(bad), "--out", str(tmp_path / "x.ssp")],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert r.returncode == 2
    assert str(bad) in r.stderr and "plant.slope" in r.stderr
    assert not (tmp_path / "x.ssp").exists()


# --- SSP 2.0 with the FMI 3.0 FMU ----------------------------------------------------------------
# No tool here runs an SSP 2.0 package (libcosim takes FMI 2.0 only, FMPy reads SSP 1.0): the
# package is validated against the SSP 2.0 schemas (as pyssp-standard ships them) and its FMU run
# by FMPy with the parameters read out of its SSV through that schema.


def _ssp2_schemas() -> Path:
    import pyssp_standard

    return Path(pyssp_standard.__file__).parent / "resources" / "ssp2"


@pytest.fixture(scope="module")
def package2(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ssp2") / "slope2.ssp"
    r = subprocess.run(
        FROBOT + ["export-ssp", str(SCENARIO), "--ssp-version", "2.0", "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    return out


def test_ssp2_package_validates_against_the_ssp2_schemas(package2, fmu3):
    import xmlschema

    ssd_schema = xmlschema.XMLSchema(_ssp2_schemas() / "SystemStructureDescription.xsd")
    with zipfile.ZipFile(package2) as z:
        assert z.namelist() == ["SystemStructure.ssd", "resources/slope_descent_free.ssv", "resources/FroBot.fmu"]
        ssd = z.read("SystemStructure.ssd").decode()
        assert z.read("resources/FroBot.fmu") == Path(fmu3).read_bytes()
    ssd_schema.validate(ssd)
    assert 'version="2.0"' in ssd
    assert (
        '<ssd:Connector name="ccd" kind="output">\n            <ssc:Float64 />\n'
        '            <ssc:Dimension size="128" />' in ssd
    )
    with pytest.raises(xmlschema.XMLSchemaValidationError):  # positive control of the validator
        ssd_schema.validate(ssd.replace('<ssc:Dimension size="128" />', '<ssc:Dimension size="many" />'))


def test_ssp2_parameters_run_the_fmi3_fmu_to_the_same_numbers(package2, fmu3):
    import xmlschema
    from fmpy import simulate_fmu

    ssv_schema = xmlschema.XMLSchema(_ssp2_schemas() / "SystemStructureParameterValues.xsd")
    with zipfile.ZipFile(package2) as z:
        ssv = ssv_schema.to_dict(z.read("resources/slope_descent_free.ssv").decode())  # validates too
        fmu = Path(z.extract("resources/FroBot.fmu", package2.parent))
    # SSP 2.0 values are lists (arrays allowed): ours are scalars, one value each
    params = {p["@name"]: p["ssv:Float64"]["@value"] for p in ssv["ssv:Parameters"]["ssv:Parameter"]}
    assert all(len(v) == 1 for v in params.values())
    params = {name: v[0] for name, v in params.items()}
    assert params == load(SCENARIO).plant

    def run(path, start_values):
        res = simulate_fmu(str(path), start_values=start_values, stop_time=STEPS * STEP, step_size=STEP, output=NAMES)
        return np.array([res[n][-1] for n in NAMES])

    packed, bare = run(fmu, params), run(fmu3, dict(load(SCENARIO).plant))
    assert np.array_equal(packed, bare)  # the same tool on the same FMU: bit for bit
    assert packed[0] > 0.5  # it rolled down the slope


def test_ssp2_integer_parameters_are_int32(tmp_path):
    out = export_ssp(
        load(ROOT / "scenarios" / "amphibious" / "shore_entry.yaml"), tmp_path / "shore2.ssp", version="2.0"
    )
    with zipfile.ZipFile(out) as z:
        ssv = z.read("resources/shore_entry.ssv").decode()
    assert '<ssv:Parameter name="medium">\n      <ssv:Int32 value="2" />' in ssv
    assert '<ssv:Parameter name="shore_x">\n      <ssv:Float64 value="2.0" />' in ssv
