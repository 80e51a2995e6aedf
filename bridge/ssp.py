"""`frobot export-ssp`: the plant as an SSP package for FMI tools (libcosim, FMPy, OMSimulator):
SSP 1.0 with FroBot-fmi2.fmu (FMI 2.0), or SSP 2.0 with FroBot.fmu (FMI 3.0, arrays as array
connectors); a SystemStructure.ssd with one component and its connectors, and the scenario's
plant parameters as an SSV bound to that component. (SSP 2.0 keeps SSP 1.0's namespaces.)

The controllers stay ours (they are processes on Zenoh): the package holds the plant alone,
with its inputs open, so a tool runs it open loop or connects its own controllers.
"""

from __future__ import annotations

import errno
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
    return str(int(value)) if kind in ("Integer", "Int32") else repr(float(value))


def parameter_values(name: str, parameters: dict[str, float], types: dict[str, str], *, version: str = "1.0") -> bytes:
    """An SSV parameter set: one ssv:Real / ssv:Integer (SSP 2.0: ssv:Float64 / ssv:Int32) per
    parameter, named as in the FMU; types: FMU variable name -> its FMI type name."""
    root = ET.Element(_q(SSV, "ParameterSet"), {"version": version, "name": name})
    params = ET.SubElement(root, _q(SSV, "Parameters"))
    for pname, value in parameters.items():
        kind = types[pname]
        p = ET.SubElement(params, _q(SSV, "Parameter"), {"name": pname})
        ET.SubElement(p, _q(SSV, kind), {"value": _number(value, kind)})
    return _xml(root)


def system_description(
    *,
    name: str,
    fmu_entry: str,
    ssv_entry: str,
    variables: list[tuple[str, str, str, list[int]]],
    duration: float,
    description: str = "",
    version: str = "1.0",
) -> bytes:
    """The SSD: one system with one component (the FMU), its inputs and outputs as connectors
    (variables: (name, causality, type, array sizes)), the parameter set bound to it, the scenario's length
    as the default experiment. No system-level connectors: libcosim reads only connections
    between components, so a tool wires the component's own connectors."""
    root = ET.Element(_q(SSD, "SystemStructureDescription"), {"version": version, "name": name})
    system = ET.SubElement(
        root, _q(SSD, "System"), {"name": name, **({"description": description} if description else {})}
    )
    elements = ET.SubElement(system, _q(SSD, "Elements"))
    comp = ET.SubElement(
        elements,
        _q(SSD, "Component"),
        {"name": COMPONENT, "type": "application/x-fmu-sharedlibrary", "source": fmu_entry},
    )
    connectors = ET.SubElement(comp, _q(SSD, "Connectors"))
    for vname, causality, kind, sizes in variables:
        c = ET.SubElement(connectors, _q(SSD, "Connector"), {"name": vname, "kind": causality})
        ET.SubElement(c, _q(SSC, kind))
        for size in sizes:  # SSP 2.0's array connectors (the CCD frame)
            ET.SubElement(c, _q(SSC, "Dimension"), {"size": str(size)})
    bindings = ET.SubElement(comp, _q(SSD, "ParameterBindings"))
    ET.SubElement(bindings, _q(SSD, "ParameterBinding"), {"source": ssv_entry})
    ET.SubElement(root, _q(SSD, "DefaultExperiment"), {"startTime": "0", "stopTime": repr(float(duration))})
    return _xml(root)


def _xml(root: ET.Element) -> bytes:
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


VERSIONS = {"1.0": "2.0", "2.0": "3.0"}  # SSP version -> the FMI version of its FMU


def export_ssp(scenario, out: Path, *, version: str = "1.0", fmu: Path | None = None) -> Path:
    """Write the SSP package for `scenario` (a loaded Scenario) to `out` (a .ssp file).
    version: "1.0" (FMI 2.0 FMU) or "2.0" (FMI 3.0 FMU); fmu: that FMU (default: the one built
    from our source)."""
    from fmpy import read_model_description

    from frobot.bridge.scenario import ScenarioError

    if version not in VERSIONS:
        raise ValueError(f"SSP version {version!r}: expected one of {', '.join(VERSIONS)}")
    if fmu is None:
        from frobot.plant.build import ensure_fmus

        fmu3, fmu2 = ensure_fmus()
        fmu = fmu2 if version == "1.0" else fmu3
    md = read_model_description(str(fmu))
    if md.fmiVersion != VERSIONS[version]:
        raise ValueError(f"{fmu}: SSP {version} takes an FMI {VERSIONS[version]} FMU, got FMI {md.fmiVersion}")
    types = {v.name: v.type for v in md.modelVariables}
    for pname in scenario.plant:
        if pname not in types:  # the scenario loader checks names; this guards another FMU
            raise ScenarioError(scenario.path, f"plant.{pname}", f"a parameter of {Path(fmu).name}")
    variables = [
        (v.name, v.causality, v.type, [int(d.start) for d in v.dimensions])
        for v in md.modelVariables
        if v.causality in ("input", "output")
    ]
    fmu_entry, ssv_entry = f"resources/{Path(fmu).name}", f"resources/{scenario.name}.ssv"
    ssd = system_description(
        name=scenario.name,
        fmu_entry=fmu_entry,
        ssv_entry=ssv_entry,
        variables=variables,
        duration=scenario.duration,
        description=scenario.description.strip(),
        version=version,
    )
    ssv = parameter_values(scenario.name, scenario.plant, types, version=version)
    out = Path(out)
    if out.is_dir():  # (its .part would be written beside it, outside the folder)
        raise IsADirectoryError(errno.EISDIR, "Is a directory", str(out))
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(out.suffix + ".part")
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            for entry, data in (("SystemStructure.ssd", ssd), (ssv_entry, ssv), (fmu_entry, Path(fmu).read_bytes())):
                info = zipfile.ZipInfo(entry, date_time=ZIP_TIME)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                z.writestr(info, data)
        tmp.replace(out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return out
