"""Units and meanings of the run's signals, for plots, the console and summary.json: the FMU's
variables from plant/variables.py, setpoints and controller outputs from the roles' ports."""

from __future__ import annotations

import re
from typing import Any

from frobot.controllers.roles import ROLES
from frobot.plant.variables import VARIABLES

_FMU = {v.name: v for v in VARIABLES}
# a role's outputs first: a port that is an output of one role and an input of another
# (omega_in: speed -> motor) is described where it is produced
_PORTS = {p.name: (p, role.name, "output") for role in ROLES.values() for p in role.outputs}
for _role in ROLES.values():
    for _p in _role.inputs:
        _PORTS.setdefault(_p.name, (_p, _role.name, "input"))
_ARRAY_COLUMN = re.compile(r"^(.+)_([0-9]+)$")  # ccd_12: pixel 12 of the ccd array


def _base(name: str) -> str:
    m = _ARRAY_COLUMN.match(name)
    if name not in _FMU and name not in _PORTS and m and m.group(1) in _FMU and _FMU[m.group(1)].count > 1:
        return m.group(1)
    return name


def unit(name: str) -> str:
    """The unit of a signal or timeseries.csv column ("m/s", "rad", "1" dimensionless), "" if unknown."""
    return describe(name)["unit"]


def describe(name: str, setpoints: Any = (), controllers: Any = ()) -> dict[str, str]:
    """{unit, description, source} of a signal or column: source is "fmu <causality>",
    "setpoint" (a name in `setpoints`), "<role> output" or "<role> input"; an FMU input that
    a setpoint or one of `controllers` (role names) writes says so ("steering output, fmu input")."""
    base = _base(name)
    if base in _FMU:
        v = _FMU[base]
        source = f"fmu {v.causality}"
        if v.causality == "input":
            writers = [r for r in controllers if base in ROLES[r].output_names]
            source = (
                f"setpoint, {source}" if base in setpoints else f"{writers[0]} output, {source}" if writers else source
            )
        return {"unit": v.unit, "description": v.description, "source": source}
    if base in _PORTS:
        port, role, direction = _PORTS[base]
        source = "setpoint" if base in setpoints else f"{role} {direction}"
        return {"unit": port.unit, "description": port.description, "source": source}
    return {"unit": "", "description": "", "source": "setpoint" if base in setpoints else ""}


def label(names: list[str]) -> str:
    """A y-axis label: the signals and their unit, "v, v_target (m/s)"."""
    u = unit(names[0]) if names else ""
    shown = {"1": "dimensionless", "": "unit unknown"}.get(u, u)
    return f"{', '.join(names)} ({shown})"


def fmu_variables(plant: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Every FMU variable with causality, unit and description; a parameter with the value of
    the run (`plant`: the scenario's, else the FMU's default), an array with its size."""
    out: dict[str, dict[str, Any]] = {}
    for v in VARIABLES:
        entry: dict[str, Any] = {"causality": v.causality, "unit": v.unit, "description": v.description}
        if v.causality == "parameter":
            value = plant.get(v.name, v.start)
            entry["value"] = int(value) if v.type == "Int32" and value is not None else value
        if v.count > 1:
            entry["size"] = v.count
        out[v.name] = entry
    return out
