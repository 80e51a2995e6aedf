"""`frobot export-ssp`: the plant as an SSP 1.0 package for FMI tools (libcosim, FMPy,
OMSimulator): FroBot-fmi2.fmu, a SystemStructure.ssd with one component and its connectors,
and the scenario's plant parameters as an SSV bound to that component.

The controllers stay ours (they are processes on Zenoh): the package holds the plant alone,
with its inputs open, so a tool runs it open loop or connects its own controllers.
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
COMPONENT = "frobot"  # the FMU's instance name in the system
ZIP_TIME = (1980, 1, 1, 0, 0, 0)  # fixed: the same scenario gives the same package, byte for byte

for prefix, uri in (("ssd", SSD), ("ssc", SSC), ("ssv", SSV)):
    ET.register_namespace(prefix, uri)


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


def _number(value: float, kind: str) -> str:
    return str(int(value)) if kind == "Integer" else repr(float(value))


def parameter_values(name: str, parameters: dict[str, float], types: dict[str, str]) -> bytes:
    """An SSV parameter set: one ssv:Real / ssv:Integer per parameter, named as in the FMU."""
    root = ET.Element(_q(SSV, "ParameterSet"), {"version": "1.0", "name": name})
    params = ET.SubElement(root, _q(SSV, "Parameters"))
    for pname, value in parameters.items():
        kind = types[pname]
        p = ET.SubElement(params, _q(SSV, "Parameter"), {"name": pname})
        ET.SubElement(p, _q(SSV, kind), {"value": _number(value, kind)})
    return _xml(root)


def system_description(*, name: str, fmu_entry: str, ssv_entry: str, variables: list[tuple[str, str, str]],
                       duration: float, description: str = "") -> bytes:
    """The SSD: one system with one component (the FMU), its inputs and outputs as connectors
    (variables: (name, causality, type)), the parameter set bound to it, the scenario's length
    as the default experiment. No system-level connectors: libcosim reads only connections
    between components, so a tool wires the component's own connectors."""
    root = ET.Element(_q(SSD, "SystemStructureDescription"), {"version": "1.0", "name": name})
    system = ET.SubElement(root, _q(SSD, "System"), {"name": name, **({"description": description} if description else {})})
    elements = ET.SubElement(system, _q(SSD, "Elements"))
    comp = ET.SubElement(elements, _q(SSD, "Component"), {
        "name": COMPONENT, "type": "application/x-fmu-sharedlibrary", "source": fmu_entry})
    connectors = ET.SubElement(comp, _q(SSD, "Connectors"))
    for vname, causality, kind in variables:
        c = ET.SubElement(connectors, _q(SSD, "Connector"), {"name": vname, "kind": causality})
        ET.SubElement(c, _q(SSC, kind))
    bindings = ET.SubElement(comp, _q(SSD, "ParameterBindings"))
    ET.SubElement(bindings, _q(SSD, "ParameterBinding"), {"source": ssv_entry})
    ET.SubElement(root, _q(SSD, "DefaultExperiment"), {"startTime": "0", "stopTime": repr(float(duration))})
    return _xml(root)


def _xml(root: ET.Element) -> bytes:
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def export_ssp(scenario, out: Path, *, fmu: Path | None = None) -> Path:
    """Write the SSP 1.0 package for `scenario` (a loaded Scenario) to `out` (a .ssp file);
    fmu: the FMI 2.0 FroBot FMU (default: the one built from our source)."""
    from fmpy import read_model_description

    from frobot.bridge.scenario import ScenarioError

    if fmu is None:
        from frobot.plant.build import ensure_fmus

        fmu = ensure_fmus()[1]
    md = read_model_description(str(fmu))
    if md.fmiVersion != "2.0":
        raise ValueError(f"{fmu}: an FMI 2.0 FMU is needed for SSP 1.0, got FMI {md.fmiVersion}")
    types = {v.name: v.type for v in md.modelVariables}
    for pname in scenario.plant:
        if pname not in types:  # the scenario loader checks names; this guards another FMU
            raise ScenarioError(scenario.path, f"plant.{pname}", f"a parameter of {Path(fmu).name}")
    variables = [(v.name, v.causality, v.type) for v in md.modelVariables if v.causality in ("input", "output")]
    fmu_entry, ssv_entry = f"resources/{Path(fmu).name}", f"resources/{scenario.name}.ssv"
    ssd = system_description(name=scenario.name, fmu_entry=fmu_entry, ssv_entry=ssv_entry, variables=variables,
                             duration=scenario.duration, description=scenario.description.strip())
    ssv = parameter_values(scenario.name, scenario.plant, types)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(out.suffix + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for entry, data in (("SystemStructure.ssd", ssd), (ssv_entry, ssv), (fmu_entry, Path(fmu).read_bytes())):
            info = zipfile.ZipInfo(entry, date_time=ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, data)
    tmp.replace(out)
    return out
