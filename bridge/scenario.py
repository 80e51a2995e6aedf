"""Scenario files: loading, `--set` overrides and validation.

Every error is a ScenarioError naming the file, the field (as a dotted path) and what was
expected; `frobot` turns it into exit code 2 before anything runs. The schema is documented
in docs/scenarios.md.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from frobot.controllers import roles as roles_mod
from frobot.controllers.sdk import implementation
from frobot.plant.paper import EQ12_FITS
from frobot.plant.variables import VARIABLES

PARAMS_MAX_BYTES = 30000  # a controller's parameters travel as one Zenoh message (bridge.protocol)

CHECK_KINDS = ("mean", "band", "final", "std", "settling", "reach", "steps", "paper_fit", "turn_radius")
STEP_METRICS = ("settling_time", "overshoot", "rise_time")
PAPER_FITS = tuple(EQ12_FITS)  # ("eq12_sim", "eq12_exp")
FAULT_POLICIES = ("stop", "wait")
PLANT_PARAMETERS = {v.name: v for v in VARIABLES if v.causality == "parameter"}
PLANT_SIGNALS = {v.name for v in VARIABLES if v.causality in ("output", "input")}
DEFAULT_LOG = ["v", "x", "y", "psi", "phi_l", "phi_r", "omega_l", "omega_r", "u_motor_l", "u_motor_r"]


class ScenarioError(ValueError):
    def __init__(self, path: Path | str, field_name: str, expected: str):
        super().__init__(f"{path}: {field_name}: {expected}")
        self.path, self.field, self.expected = str(path), field_name, expected


@dataclass
class ControllerSpec:
    role: str
    impl: str
    period: float
    params: dict[str, Any]
    period_ticks: int


@dataclass
class Check:
    name: str
    kind: str
    signal: str
    window: tuple[float, float]
    min: float = -math.inf
    max: float = math.inf
    tolerance: float = 0.05
    average: float = 0.0
    level: float = 0.0
    setpoint: str = ""          # steps: the setpoint whose changes are the steps
    metric: str = "settling_time"  # steps: which step-response metric is checked (worst step)
    fit: str = "eq12_sim"       # paper_fit: which of the paper's fits


INJECTIONS = ("kill", "drop", "corrupt", "delay", "cut")


@dataclass
class Injection:
    """A fault the run injects at simulated time `at` into `role`'s process or its commands:
    kill (SIGKILL; restarted `restart_after` wall seconds later if given), drop or corrupt the
    next `count` commands, delay every command by `delay` s for `duration` simulated seconds,
    cut the link of the role's host for `duration` wall seconds (`frobot run --netns`)."""
    action: str
    role: str
    at: float
    count: int = 1
    duration: float = 0.0
    delay: float = 0.0
    restart_after: float | None = None


@dataclass
class Faults:
    policy: str = "stop"
    reply_timeout: float = 5.0   # lockstep: a controller silent this long (wall s) is a fault
    start_timeout: float = 60.0  # wall s to wait for every controller before tick 0
    max_wait: float = 60.0       # policy wait: wall s to wait for a controller to be back, then the run ends
    late_limit: int = 0          # real time: this many replies late in a row is a deadline fault (0: off)
    inject: list[Injection] = field(default_factory=list)


@dataclass
class Plot:
    title: str
    signals: list[str]
    kind: str = "time"  # "time": signals against time; "xy": the path (x, y) over the track


@dataclass
class Scenario:
    path: Path
    name: str
    description: str
    duration: float
    step: float
    fmi_version: int
    plant: dict[str, float]
    controllers: dict[str, ControllerSpec]
    setpoints: dict[str, list[tuple[float, float]]]
    log: list[str]
    log_interval: float
    checks: list[Check]
    faults: Faults
    plots: list[Plot]
    sweep: dict[str, Any] = field(default_factory=dict)  # the points of `frobot sweep` (bridge/sampling.py)
    raw: dict[str, Any] = field(repr=False, default_factory=dict)

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.step))

    @property
    def log_every(self) -> int:
        return max(1, int(round(self.log_interval / self.step)))


# --- overrides --------------------------------------------------------------------------------

def apply_override(data: dict[str, Any], assignment: str, path: Path | str) -> None:
    """`dotted.path=value` (value parsed as YAML) into the raw scenario dict."""
    if "=" not in assignment:
        raise ScenarioError(path, f"--set {assignment}", "expected dotted.path=value")
    dotted, _, text = assignment.partition("=")
    keys = dotted.strip().split(".")
    if not all(keys):
        raise ScenarioError(path, f"--set {assignment}", "expected dotted.path=value")
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ScenarioError(path, dotted, f"a YAML value, got {text!r} ({e.problem})") from None
    node: Any = data
    for i, key in enumerate(keys[:-1]):
        where = ".".join(keys[: i + 1])
        if isinstance(node, list):
            if not key.isdigit() or int(key) >= len(node):
                raise ScenarioError(path, where, f"an index below {len(node)}")
            node = node[int(key)]
        elif isinstance(node, dict):
            node = node.setdefault(key, {})
        else:
            raise ScenarioError(path, where, "a mapping to set a field in")
    last = keys[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise ScenarioError(path, dotted, f"an index below {len(node)}")
        node[int(last)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ScenarioError(path, dotted, "a mapping to set a field in")


# --- field readers ------------------------------------------------------------------------------

class _Reader:
    def __init__(self, path: Path):
        self.path = path

    def fail(self, field_name: str, expected: str) -> ScenarioError:
        return ScenarioError(self.path, field_name, expected)

    def number(self, value: Any, name: str, *, positive: bool = False, lo: float | None = None,
               hi: float | None = None, infinite: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value) \
                or (not infinite and math.isinf(value)):
            raise self.fail(name, f"a {'' if infinite else 'finite '}number, got {value!r}")
        if positive and value <= 0:
            raise self.fail(name, f"a positive number, got {value!r}")
        if lo is not None and value < lo or hi is not None and value > hi:
            raise self.fail(name, f"a number in [{lo}, {hi}], got {value!r}")
        return float(value)

    def mapping(self, value: Any, name: str) -> dict[str, Any]:
        if value is None:
            return {}
        if not isinstance(value, dict):
            raise self.fail(name, f"a mapping, got {type(value).__name__}")
        return value

    def names(self, value: Any, name: str) -> list[str]:
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise self.fail(name, f"a list of signal names, got {value!r}")
        return value

    def unknown(self, data: dict[str, Any], allowed: set[str], where: str) -> None:
        extra = sorted(set(data) - allowed)
        if extra:
            prefix = f"{where}." if where else ""
            raise self.fail(f"{prefix}{extra[0]}", f"a known field ({', '.join(sorted(allowed))})")


def _schedule(r: _Reader, value: Any, name: str) -> list[tuple[float, float]]:
    """A constant, or [[t0, v0], [t1, v1], ...] held piecewise constant from each time on."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return [(0.0, r.number(value, name))]
    if not isinstance(value, list) or not value:
        raise r.fail(name, f"a number or a list of [time, value] pairs, got {value!r}")
    out = []
    for i, pair in enumerate(value):
        if not isinstance(pair, list) or len(pair) != 2:
            raise r.fail(f"{name}.{i}", f"a [time, value] pair, got {pair!r}")
        t = r.number(pair[0], f"{name}.{i}", lo=0.0)
        if out and t <= out[-1][0]:
            raise r.fail(f"{name}.{i}", f"times in increasing order, got {t} after {out[-1][0]}")
        out.append((t, r.number(pair[1], f"{name}.{i}")))
    if out[0][0] != 0.0:
        out.insert(0, (0.0, out[0][1]))
    return out


def _controllers(r: _Reader, data: dict[str, Any], step: float) -> dict[str, ControllerSpec]:
    out = {}
    for role_name, spec in r.mapping(data, "controllers").items():
        where = f"controllers.{role_name}"
        if role_name not in roles_mod.ROLES:
            raise r.fail(where, f"a role ({', '.join(roles_mod.ROLES)})")
        role = roles_mod.ROLES[role_name]
        spec = r.mapping(spec, where)
        r.unknown(spec, {"impl", "period", "params"}, where)
        impl = spec.get("impl")
        if not isinstance(impl, str):
            raise r.fail(f"{where}.impl", f"an implementation name, got {impl!r}")
        try:
            cls = implementation(role_name, impl)
        except KeyError as e:
            raise r.fail(f"{where}.impl", str(e.args[0])) from None
        period = r.number(spec.get("period", role.period), f"{where}.period", positive=True)
        ticks = period / step
        if abs(ticks - round(ticks)) > 1e-9 * max(1.0, ticks) or round(ticks) < 1:
            raise r.fail(f"{where}.period", f"a whole multiple of the base step {step} s, got {period}")
        params = r.mapping(spec.get("params"), f"{where}.params")
        try:
            cls(period, **params)
        except (ValueError, TypeError) as e:
            raise r.fail(f"{where}.params", str(e)) from None
        if len(json.dumps(params, default=str)) > PARAMS_MAX_BYTES:  # they reach the controller in one message
            raise r.fail(f"{where}.params", f"parameters under {PARAMS_MAX_BYTES // 1000} kB as JSON")
        out[role_name] = ControllerSpec(role_name, impl, period, params, int(round(ticks)))
    return out


def _checks(r: _Reader, value: Any, duration: float) -> list[Check]:
    if value is None:
        return []
    if not isinstance(value, list):
        raise r.fail("checks", "a list of checks")
    out = []
    for i, c in enumerate(value):
        where = f"checks.{i}"
        c = r.mapping(c, where)
        r.unknown(c, {"name", "kind", "signal", "window", "min", "max", "tolerance", "average", "level",
                      "setpoint", "metric", "fit"}, where)
        kind = c.get("kind")
        if kind not in CHECK_KINDS:
            raise r.fail(f"{where}.kind", f"one of {', '.join(CHECK_KINDS)}, got {kind!r}")
        signal = c.get("signal")
        if not isinstance(signal, str):
            raise r.fail(f"{where}.signal", f"a signal name, got {signal!r}")
        window = c.get("window", [0.0, duration])
        if (not isinstance(window, list) or len(window) != 2):
            raise r.fail(f"{where}.window", f"[start, end] in seconds, got {window!r}")
        t0 = r.number(window[0], f"{where}.window", lo=0.0, hi=duration)
        t1 = r.number(window[1], f"{where}.window", lo=0.0, hi=duration)
        if t1 <= t0:
            raise r.fail(f"{where}.window", f"start before end, got {window!r}")
        check = Check(name=str(c.get("name", f"{kind} {signal}")), kind=kind, signal=signal, window=(t0, t1))
        for key in ("min", "max"):
            if key in c:
                setattr(check, key, r.number(c[key], f"{where}.{key}", infinite=True))
        if "min" not in c and "max" not in c:
            raise r.fail(where, "a limit: min, max or both")
        if "tolerance" in c:
            check.tolerance = r.number(c["tolerance"], f"{where}.tolerance", positive=True)
        if kind == "settling":
            check.average = r.number(c.get("average"), f"{where}.average", positive=True)
        elif "average" in c:
            check.average = r.number(c["average"], f"{where}.average", lo=0.0)
        if kind == "reach":
            check.level = r.number(c.get("level"), f"{where}.level")
        if kind == "steps":
            check.setpoint = c.get("setpoint")
            if not isinstance(check.setpoint, str):
                raise r.fail(f"{where}.setpoint", f"the name of a setpoint, got {check.setpoint!r}")
            check.metric = c.get("metric", "settling_time")
            if check.metric not in STEP_METRICS:
                raise r.fail(f"{where}.metric", f"one of {', '.join(STEP_METRICS)}, got {check.metric!r}")
            check.average = r.number(c.get("average", 0.0), f"{where}.average", lo=0.0)
        if kind == "paper_fit":
            check.fit = c.get("fit", "eq12_sim")
            if check.fit not in PAPER_FITS:
                raise r.fail(f"{where}.fit", f"one of {', '.join(PAPER_FITS)}, got {check.fit!r}")
        out.append(check)
    return out


def parse(data: Any, path: Path | str) -> Scenario:
    path = Path(path)
    r = _Reader(path)
    data = r.mapping(data, "(top level)")
    r.unknown(data, {"name", "description", "duration", "step", "fmi_version", "plant", "controllers",
                     "setpoints", "log", "log_interval", "checks", "faults", "plots", "sweep"}, "")
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise r.fail("name", "a non-empty string")
    duration = r.number(data.get("duration"), "duration", positive=True)
    step = r.number(data.get("step", 0.001), "step", positive=True, hi=0.1)
    fmi_version = data.get("fmi_version", 3)
    if fmi_version not in (2, 3):
        raise r.fail("fmi_version", f"2 or 3, got {fmi_version!r}")

    plant = {}
    for key, value in r.mapping(data.get("plant"), "plant").items():
        var = PLANT_PARAMETERS.get(key)
        if var is None:
            raise r.fail(f"plant.{key}", "a parameter of the FroBot FMU (see docs/plant.md)")
        value = r.number(value, f"plant.{key}")
        if var.min is not None and value < var.min or var.max is not None and value > var.max:
            raise r.fail(f"plant.{key}", f"a value in [{var.min}, {var.max}], got {value}")
        if var.type == "Int32" and value != int(value):
            raise r.fail(f"plant.{key}", f"a whole number, got {value}")
        plant[key] = value

    controllers = _controllers(r, data.get("controllers"), step)
    setpoints = {k: _schedule(r, v, f"setpoints.{k}")
                 for k, v in r.mapping(data.get("setpoints"), "setpoints").items()}
    for k in setpoints:
        if k in PLANT_SIGNALS and k not in roles_mod.FMU_INPUTS:
            raise r.fail(f"setpoints.{k}", "a setpoint or FMU input, not an FMU output")

    # every input of every controller must come from somewhere
    produced = set(PLANT_SIGNALS) | set(setpoints)
    for spec in controllers.values():
        produced |= set(roles_mod.ROLES[spec.role].output_names)
    for spec in controllers.values():
        for port in roles_mod.ROLES[spec.role].input_names:
            if port not in produced:
                raise r.fail(f"controllers.{spec.role}",
                             f"a source for its input {port!r}: a setpoint or a controller that writes it")

    known = produced
    log = r.names(data.get("log", DEFAULT_LOG), "log")
    for i, s in enumerate(log):
        if s not in known:
            raise r.fail(f"log.{i}", f"a plant variable, setpoint or controller output, got {s!r}")
    log_interval = r.number(data.get("log_interval", 0.01), "log_interval", positive=True)
    if abs(log_interval / step - round(log_interval / step)) > 1e-9 * max(1.0, log_interval / step):
        raise r.fail("log_interval", f"a whole multiple of the base step {step} s, got {log_interval}")
    checks = _checks(r, data.get("checks"), duration)
    for i, c in enumerate(checks):
        if c.signal not in known:
            raise r.fail(f"checks.{i}.signal", f"a logged signal, got {c.signal!r}")
        if c.kind == "steps" and c.setpoint not in setpoints:
            raise r.fail(f"checks.{i}.setpoint", f"a setpoint of this scenario, got {c.setpoint!r}")
        if c.kind == "turn_radius":
            for s in ("x", "y"):
                if s not in log:
                    log.append(s)
        if c.kind == "paper_fit" and not {"omega_in", "omega_out"} <= set(setpoints):
            raise r.fail(f"checks.{i}", "setpoints omega_in and omega_out (eq. 12 is a function of them)")
        if c.signal not in log:
            log.append(c.signal)

    f = r.mapping(data.get("faults"), "faults")
    r.unknown(f, {"policy", "reply_timeout", "start_timeout", "max_wait", "late_limit", "inject"}, "faults")
    faults = Faults()
    if "policy" in f:
        if f["policy"] not in FAULT_POLICIES:
            raise r.fail("faults.policy", f"one of {', '.join(FAULT_POLICIES)}, got {f['policy']!r}")
        faults.policy = f["policy"]
    for key in ("reply_timeout", "start_timeout", "max_wait"):
        if key in f:
            setattr(faults, key, r.number(f[key], f"faults.{key}", positive=True))
    if "late_limit" in f:
        late = f["late_limit"]
        if isinstance(late, bool) or not isinstance(late, int) or late < 0:
            raise r.fail("faults.late_limit", f"a whole number of replies, 0 (off) or more, got {late!r}")
        faults.late_limit = late
    inject = f.get("inject", [])
    if not isinstance(inject, list):
        raise r.fail("faults.inject", "a list of injected faults")
    for i, item in enumerate(inject):
        where = f"faults.inject.{i}"
        item = r.mapping(item, where)
        r.unknown(item, {"action", "role", "at", "count", "duration", "delay", "restart_after"}, where)
        action = item.get("action")
        if action not in INJECTIONS:
            raise r.fail(f"{where}.action", f"one of {', '.join(INJECTIONS)}, got {action!r}")
        role_name = item.get("role")
        if not isinstance(role_name, str) or role_name not in controllers:
            raise r.fail(f"{where}.role", f"a controller of this scenario ({', '.join(controllers)}), got {role_name!r}")
        inj = Injection(action, role_name, r.number(item.get("at"), f"{where}.at", lo=0.0, hi=duration))
        if "count" in item:
            count = item["count"]
            if isinstance(count, bool) or not isinstance(count, int) or count < 1:
                raise r.fail(f"{where}.count", f"a whole number of commands, at least 1, got {count!r}")
            inj.count = count
        if "duration" in item:
            inj.duration = r.number(item["duration"], f"{where}.duration", positive=True)
        if "delay" in item:
            inj.delay = r.number(item["delay"], f"{where}.delay", positive=True, hi=10.0)
        if "restart_after" in item:
            inj.restart_after = r.number(item["restart_after"], f"{where}.restart_after", lo=0.0)
        if action == "delay" and not (inj.delay and inj.duration):
            raise r.fail(where, "delay and duration for a delay injection")
        if action == "cut" and not inj.duration:
            raise r.fail(where, "duration (wall seconds the link stays down) for a cut")
        faults.inject.append(inj)

    plots = []
    raw_plots = data.get("plots", [{"title": "speed", "signals": ["v"]}])
    if not isinstance(raw_plots, list):
        raise r.fail("plots", "a list of {title, signals}")
    for i, p in enumerate(raw_plots):
        p = r.mapping(p, f"plots.{i}")
        r.unknown(p, {"title", "signals", "kind"}, f"plots.{i}")
        kind = p.get("kind", "time")
        if kind not in ("time", "xy"):
            raise r.fail(f"plots.{i}.kind", f"time or xy, got {kind!r}")
        signals = r.names(p.get("signals", ["x", "y"] if kind == "xy" else None), f"plots.{i}.signals")
        if kind == "xy" and len(signals) != 2:
            raise r.fail(f"plots.{i}.signals", "two signals (x and y) for an xy plot")
        for s in signals:
            if s not in known:
                raise r.fail(f"plots.{i}.signals", f"a plant variable, setpoint or controller output, got {s!r}")
            if s not in log:
                log.append(s)
        plots.append(Plot(str(p.get("title", ", ".join(signals))), signals, kind))

    from frobot.bridge.sampling import check_spec  # the sweep's own module owns its spec

    sweep = check_spec(data.get("sweep"), path)

    return Scenario(path=path, name=name, sweep=sweep, description=str(data.get("description", "")), duration=duration,
                    step=step, fmi_version=int(fmi_version), plant=plant, controllers=controllers,
                    setpoints=setpoints, log=log, log_interval=log_interval, checks=checks, faults=faults,
                    plots=plots, raw=data)


def load(path: Path | str, overrides: list[str] = ()) -> Scenario:
    """Read, override and validate a scenario file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ScenarioError(path, "(file)", f"a readable scenario file ({e.strerror})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark else "(file)"
        raise ScenarioError(path, where, f"valid YAML ({getattr(e, 'problem', e)})") from None
    if not isinstance(data, dict):
        raise ScenarioError(path, "(top level)", "a mapping of scenario fields")
    for assignment in overrides:
        apply_override(data, assignment, path)
    return parse(data, path)
