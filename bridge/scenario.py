"""Scenario files: loading, `--set` overrides, validation and the objects the bridge uses.

Loading is in three stages: the YAML is read within budgets (scenario_yaml.py), its fields are
checked against the schema (scenario_schema.py: types, ranges, choices, unknown fields), then
against each other here (signals exist and have one writer, windows lie inside the run, periods
are whole multiples of the step, the controllers accept their parameters) and the objects are
built. No controller is constructed. Every error is a ScenarioError naming the file, the field
(as a dotted path) and what was expected; `frobot` turns it into exit code 2 before anything
runs. The format is documented in docs/scenarios.md.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from frobot.bridge import scenario_schema as schema
from frobot.bridge.scenario_yaml import UnsafeYaml, decode, safe_load, short_repr
from frobot.controllers import roles as roles_mod
from frobot.controllers.sdk import implementation
from frobot.plant.variables import SQUARE_INTEGRALS, VARIABLES

PARAMS_MAX_BYTES = 30000  # a controller's parameters travel as one Zenoh message (controllers/protocol.py)

PLANT_SIGNALS = {v.name for v in VARIABLES if v.causality in ("output", "input")}
ARRAYS = {v.name: v.count for v in VARIABLES if v.count > 1}  # the CCD: logged as ccd_0 .. ccd_127
DEFAULT_LOG = ["v", "x", "y", "psi", "phi_l", "phi_r", "omega_l", "omega_r", "u_motor_l", "u_motor_r"]


class ScenarioError(ValueError):
    """`path` is the scenario file, or the `--set` option whose value is wrong."""

    def __init__(self, path: Path | str, field_name: str, expected: str):
        super().__init__(f"{path}: {field_name}: {expected}" if field_name else f"{path}: {expected}")
        self.path, self.field, self.expected = str(path), field_name, expected

    def __reduce__(self):  # (pickled from a sweep's worker process: rebuilt with its three arguments)
        return ScenarioError, (self.path, self.field, self.expected)


def _set_error(assignment: str, field_name: str, expected: str, path: Path | str) -> ScenarioError:
    """An error of a --set override: named by the option and the field, the file it overrides
    after."""
    return ScenarioError(f"--set {assignment}", field_name, f"{expected} (overriding {path})")


def _blame_override(e: ScenarioError, overrides: Sequence[str], path: Path | str) -> ScenarioError:
    """A field's error after overrides: the --set that wrote the field (or one inside it, or
    the mapping around it) is named; an error elsewhere is the file's with those overrides."""
    for assignment in reversed(overrides):  # the last --set of a field is the one in force
        dotted = assignment.partition("=")[0].strip()
        if e.field == dotted or e.field.startswith(dotted + ".") or dotted.startswith(e.field + "."):
            return _set_error(assignment, e.field, e.expected, path)
    if overrides:
        given = ", ".join(f"--set {a}" for a in overrides)
        return ScenarioError(e.path, e.field, f"{e.expected} (with {given})")
    return e


@dataclass
class ControllerSpec:
    role: str
    impl: str
    period: float
    params: dict[str, Any]
    period_ticks: int
    host: str | None = None  # the controller host serving it with others (None: a process of its own)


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
    setpoint: str = ""  # steps: the setpoint whose changes are the steps; swing: the rate's, or ""
    metric: str = "settling_time"  # steps: the step-response metric (worst step); swing: its metric
    fit: str = "eq12_sim"  # paper_fit: which of the paper's fits
    hold: float | None = None  # settling: s in the band before the window ends (None: `average`)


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
    reply_timeout: float = 5.0  # lockstep: a controller silent this long (wall s) is a fault
    start_timeout: float = 60.0  # wall s to wait for every controller before tick 0
    max_wait: float = 60.0  # policy wait: wall s to wait for a controller to be back, then the run ends
    late_limit: int = 0  # real time: this many replies late in a row is a deadline fault (0: off)
    miss_limit: float = 0.1  # real time: the largest share of a role's requests answered late
    inject: list[Injection] = field(default_factory=list)


@dataclass
class Plot:
    title: str
    signals: list[str]
    kind: str = "time"  # "time": signals against time; "xy": the path (x, y) over the track

    @property
    def file_name(self) -> str:
        """plots/<this>: the title, each character not a letter or digit as _, cut to 100 (a
        file name's limit is 255 bytes)."""
        return "".join(ch if ch.isalnum() else "_" for ch in self.title)[:100] + ".png"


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
    realtime_priority: int = 0  # SCHED_FIFO priority in a --realtime run (controllers/scheduling.py); 0: normal
    sweep: dict[str, Any] = field(default_factory=dict)  # the points of `frobot sweep` (bridge/sampling.py)
    raw: dict[str, Any] = field(repr=False, default_factory=dict)

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.step))

    @property
    def log_every(self) -> int:
        return max(1, int(round(self.log_interval / self.step)))


# --- overrides --------------------------------------------------------------------------------


def _sweep_keys(keys: list[str]) -> list[str]:
    """A path's keys, where a sweep's mapping keyed by dotted paths (sweep.grid, sweep.zip,
    sweep.lhs.ranges, sweep.random.ranges, and the plain form's sweep) takes the rest of the
    path as one key: sweep.lhs.ranges.plant.G_p is the range of plant.G_p."""
    if keys[0] != "sweep" or len(keys) < 3:
        return keys
    if keys[1] in ("grid", "zip"):
        return [*keys[:2], ".".join(keys[2:])]
    if keys[1] in schema.SWEEP_SAMPLERS:
        return [*keys[:3], ".".join(keys[3:])] if keys[2] == "ranges" and len(keys) > 3 else keys
    if keys[1] in schema.SWEEP_REPORT:
        return keys
    return [keys[0], ".".join(keys[1:])]  # the plain form: sweep.PATH, a list of values


def apply_override(data: dict[str, Any], assignment: str, path: Path | str) -> None:
    """`dotted.path=value` (value parsed as YAML) into the raw scenario dict."""
    if "=" not in assignment:
        raise ScenarioError(f"--set {assignment}", "", "expected dotted.path=value")
    dotted, _, text = assignment.partition("=")
    keys = dotted.strip().split(".")
    if not all(keys):
        raise ScenarioError(f"--set {assignment}", "", "expected dotted.path=value")
    keys = _sweep_keys(keys)
    try:
        value = safe_load(text)
    except (yaml.YAMLError, UnsafeYaml) as e:
        raise _set_error(
            assignment,
            dotted,
            f"a YAML value, got {short_repr(text)} ({getattr(e, 'problem', None) or getattr(e, 'expected', e)})",
            path,
        ) from None
    node: Any = data
    for i, key in enumerate(keys[:-1]):
        where = ".".join(keys[: i + 1])
        if isinstance(node, list):
            if not key.isdigit() or int(key) >= len(node):
                raise _set_error(assignment, where, f"an index below {len(node)}", path)
            node = node[int(key)]
        elif isinstance(node, dict):
            node = node.setdefault(key, {})
        else:
            raise _set_error(assignment, where, "a mapping to set a field in", path)
    last = keys[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise _set_error(assignment, dotted, f"an index below {len(node)}", path)
        node[int(last)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise _set_error(assignment, dotted, "a mapping to set a field in", path)


# --- rules between fields, and the objects ----------------------------------------------------------


def _whole_multiple(value: float, step: float) -> bool:
    """At least one step and a whole number of them (within rounding)."""
    ticks = value / step
    return round(ticks) >= 1 and abs(ticks - round(ticks)) <= 1e-9 * max(1.0, ticks)


def _plant(fail, m: schema.ScenarioFile) -> dict[str, Any]:
    """The parameters given, with the FMU's rules between them (plant/src/model.c refuses them
    at initialization: after the folder is made, with exit 1)."""
    plant = {k: v for k, v in m.plant if v is not None}
    if plant.get("wheel_direction", 1.0) not in (1.0, -1.0):
        raise fail(
            "plant.wheel_direction", f"+1 (wheels mounted as usual) or -1 (reversed), got {plant['wheel_direction']}"
        )
    lo, hi = (float(plant.get(n, schema.PLANT_PARAMETERS[n].start) or 0.0) for n in ("phi_stop_min", "phi_stop_max"))
    if lo >= hi:
        name = "phi_stop_min" if "phi_stop_min" in plant else "phi_stop_max"
        raise fail(
            f"plant.{name}", f"phi_stop_min below phi_stop_max (the leg's two stops), got {lo:.7g} and {hi:.7g} rad"
        )
    for name in ("phi_l0", "phi_r0"):  # (outside, the stops' stiff springs would fling the leg back)
        phi = float(plant.get(name, schema.PLANT_PARAMETERS[name].start) or 0.0)
        if not lo <= phi <= hi:
            given = "" if name in plant else " (its default)"
            expected = f"a leg angle between the stops, {lo:.7g} to {hi:.7g} rad, got {phi:.7g}{given}"
            raise fail(f"plant.{name}", expected)
    return plant


def _setpoint_times(
    fail, m: schema.ScenarioFile, raw: dict[str, Any], overrides: Sequence[str] = (), file_duration: Any = None
) -> None:
    """Every change of a setpoint at a tick: a time between two would be moved to the nearer one
    (two changes then on one tick), while the checks read the schedule as written. And before
    the run's end, where it takes effect: unless a --set made the run shorter than the file's
    `file_duration` under the file's own schedule (`--set duration=5`: the rest of it is left
    out, as intended)."""
    keys = [a.partition("=")[0].strip() for a in overrides]
    shortened = isinstance(file_duration, (int, float)) and m.duration < file_duration
    for name, schedule in m.setpoints.items():
        mine = ("setpoints", f"setpoints.{name}")  # (a --set of the schedule, or of one of its changes)
        cut = shortened and not any(k in mine or k.startswith(f"setpoints.{name}.") for k in keys)
        given = raw.get(name)
        first = len(schedule) - len(given) if isinstance(given, list) else 0  # (the pair at 0 s added)
        ticks = [round(t / m.step) for t, _ in schedule]
        for i, (t, _) in enumerate(schedule[first:]):
            if t != 0.0 and not _whole_multiple(t, m.step):
                raise fail(
                    f"setpoints.{name}.{i}",
                    f"a time on the base step's grid (a whole multiple of {m.step} s: a change takes effect at "
                    f"a tick), got {t}",
                )
            if t >= m.duration and not cut:  # (as a check's window and an injection's time: within the run)
                raise fail(
                    f"setpoints.{name}.{i}",
                    f"a time before the run's end at {m.duration:g} s (a change then never takes effect), got {t}",
                )
            if i + first and ticks[i + first] == ticks[i + first - 1]:  # (within the grid's rounding)
                raise fail(
                    f"setpoints.{name}.{i}", f"a time at least a step ({m.step} s) after the one before, got {t}"
                )


def _controllers(fail, m: schema.ScenarioFile, order: list[str]) -> dict[str, ControllerSpec]:
    """In the file's order (`order`: its role names)."""
    out = {}
    for role_name in order:
        spec = getattr(m.controllers, role_name)
        where = f"controllers.{role_name}"
        try:
            cls = implementation(role_name, spec.impl)
        except KeyError as e:
            raise fail(f"{where}.impl", str(e.args[0])) from None
        period = spec.period if spec.period is not None else roles_mod.ROLES[role_name].period
        if not _whole_multiple(period, m.step):
            raise fail(f"{where}.period", f"a whole multiple of the base step {m.step} s, got {period}")
        try:  # names, types and ranges, without constructing (an LQR design, say)
            cls.check_params(spec.params)
        except (ValueError, TypeError) as e:
            raise fail(f"{where}.params", str(e)[:300]) from None
        if len(json.dumps(spec.params, default=str)) > PARAMS_MAX_BYTES:  # they reach the controller in one message
            raise fail(f"{where}.params", f"parameters under {PARAMS_MAX_BYTES // 1000} kB as JSON")
        if spec.host in roles_mod.ROLES:
            raise fail(
                f"{where}.host", f"a host name that is not a role's ({', '.join(roles_mod.ROLES)}), got {spec.host}"
            )
        out[role_name] = ControllerSpec(
            role_name, spec.impl, period, spec.params, int(round(period / m.step)), spec.host
        )
    return out


def _signals(fail, controllers: dict[str, ControllerSpec], setpoints: dict[str, Any]) -> set[str]:
    """One writer per signal, a source for every controller input; returns every known signal."""
    writers: dict[str, str] = {}
    for role_name in controllers:
        for port in roles_mod.ROLES[role_name].output_names:
            if port in writers:
                raise fail(
                    f"controllers.{role_name}",
                    f"one writer per signal: {port} is written by the {writers[port]} controller too",
                )
            writers[port] = role_name
    for name in setpoints:
        if name in PLANT_SIGNALS and name not in roles_mod.FMU_INPUTS:
            raise fail(f"setpoints.{name}", "a setpoint or FMU input, not an FMU output")
        if name in writers:
            raise fail(
                f"setpoints.{name}",
                f"a signal no controller writes: the {writers[name]} controller writes "
                f"{name} (one writer per signal: drop the setpoint or that controller)",
            )
    read = set(roles_mod.FMU_INPUTS) | {p.name for r in controllers for p in roles_mod.ROLES[r].inputs}
    for name in setpoints:
        if name not in read:
            raise fail(
                f"setpoints.{name}",
                f"a signal an FMU input or a controller of this scenario reads "
                f"({', '.join(sorted(n for n in read if n not in PLANT_SIGNALS or n in roles_mod.FMU_INPUTS))}): "
                "nothing reads this one (a typo, or a controller missing?)",
            )
    _setpoints_in_range(fail, controllers, setpoints)
    produced = PLANT_SIGNALS | set(setpoints) | set(writers)
    for role_name in controllers:
        for port in (p.name for p in roles_mod.ROLES[role_name].inputs if p.default is None):  # a default needs none
            if port not in produced:
                raise fail(
                    f"controllers.{role_name}",
                    f"a source for its input {port!r}: a setpoint or a controller that writes it",
                )
    return produced


def _setpoints_in_range(fail, controllers: dict[str, ControllerSpec], setpoints: dict[str, Any]) -> None:
    """Every scheduled value within the range of what reads it: an FMU input's, or a controller
    input port's (the same range as the controller output it stands in for)."""
    readers: dict[str, list[tuple[str, float, float, str]]] = {}
    for v in VARIABLES:
        if v.name in roles_mod.FMU_INPUTS and (v.min is not None or v.max is not None):
            lo, hi = (-math.inf if v.min is None else v.min), (math.inf if v.max is None else v.max)
            readers.setdefault(v.name, []).append(("the FMU", lo, hi, v.unit))
    for role_name in controllers:
        for port in roles_mod.ROLES[role_name].inputs:
            if math.isfinite(port.min) or math.isfinite(port.max):
                readers.setdefault(port.name, []).append((f"the {role_name} controller", port.min, port.max, port.unit))
    for name, schedule in setpoints.items():
        for k, (_, value) in enumerate(schedule):
            for who, lo, hi, unit in readers.get(name, []):
                if not lo <= value <= hi:
                    raise fail(
                        f"setpoints.{name}" + (f".{k}" if len(schedule) > 1 else ""),
                        f"{name} in [{lo:g}, {hi:g}] {unit} (what {who} takes), got {value:g}",
                    )


def _window(fail, where: str, window: tuple | None, duration: float) -> tuple[float, float]:
    if window is None:
        return (0.0, duration)
    t0, t1 = (schema.resolve_time(t, duration) for t in window)
    for t in (t0, t1):
        if not 0.0 <= t <= duration:
            raise fail(
                where,
                f"times in [0.0, {duration}] (the run), got {list(window)}; "
                f"for the last N seconds of a run of any length write [end-N, end]",
            )
    if t1 <= t0:
        raise fail(where, f"start before end, got {list(window)}")
    return (t0, t1)


def _check(fail, i: int, c: Any, duration: float) -> Check:
    where = f"checks.{i}"
    check = Check(
        name=c.name if c.name is not None else f"{c.kind} {c.signal}",
        kind=c.kind,
        signal=c.signal,
        window=_window(fail, f"{where}.window", c.window, duration),
    )
    for key in ("min", "max", "tolerance", "average", "level", "setpoint", "metric", "fit", "hold"):
        value = getattr(c, key, None)
        if value is not None:
            setattr(check, key, value)
    return check


def _checks(fail, m: schema.ScenarioFile, known: set[str], setpoints: dict[str, Any], log: list[str]) -> list[Check]:
    out = []
    for i, c in enumerate(m.checks):
        check = _check(fail, i, c, m.duration)
        if check.signal not in known:
            raise fail(f"checks.{i}.signal", f"a logged signal, got {short_repr(check.signal)}")
        if check.signal in ARRAYS:
            raise fail(
                f"checks.{i}.signal",
                f"a signal of one value (a check measures one number), got {check.signal}, an array of "
                f"{ARRAYS[check.signal]}",
            )
        if (check.kind == "steps" or check.setpoint) and check.setpoint not in setpoints:  # (steps, swing)
            raise fail(f"checks.{i}.setpoint", f"a setpoint of this scenario, got {short_repr(check.setpoint)}")
        if check.kind == "paper_fit" and not {"omega_in", "omega_out"} <= set(setpoints):
            raise fail(f"checks.{i}", "setpoints omega_in and omega_out (eq. 12 is a function of them)")
        needed = ["x", "y"] if check.kind == "turn_radius" else []
        if check.kind == "rms" and check.signal in SQUARE_INTEGRALS:  # (its exact RMS: bridge/checks.py)
            needed = [SQUARE_INTEGRALS[check.signal]]
        log.extend(s for s in needed + [check.signal] if s not in log)
        out.append(check)
    return out


def _faults(fail, m: schema.ScenarioFile, controllers: dict[str, ControllerSpec]) -> Faults:
    faults = Faults(
        policy=m.faults.policy,
        reply_timeout=m.faults.reply_timeout,
        start_timeout=m.faults.start_timeout,
        max_wait=m.faults.max_wait,
        late_limit=m.faults.late_limit,
        miss_limit=m.faults.miss_limit,
    )
    for i, item in enumerate(m.faults.inject):
        where = f"faults.inject.{i}"
        if item.role not in controllers:
            raise fail(
                f"{where}.role",
                f"a controller of this scenario ({', '.join(controllers) or 'none'}), got {short_repr(item.role)}",
            )
        at = schema.resolve_time(item.at, m.duration)
        if not 0.0 <= at or round(at / m.step) >= round(m.duration / m.step):
            # (at the end no tick is left for it to act on, or to be seen in: it would do nothing)
            last = (round(m.duration / m.step) - 1) * m.step
            expected = f"a time before the run's last step, in [0.0, {last:g}] s"
            raise fail(f"{where}.at", f"{expected}, got {short_repr(item.at)}")
        extra = {k: getattr(item, k) for k in ("count", "duration", "delay", "restart_after") if hasattr(item, k)}
        faults.inject.append(Injection(item.action, item.role, at, **extra))
    return faults


def _plots(fail, m: schema.ScenarioFile, known: set[str], log: list[str]) -> list[Plot]:
    raw = m.plots if m.plots is not None else [schema.PlotModel(title="speed", signals=["v"])]
    plots: list[Plot] = []
    for i, p in enumerate(raw):
        signals = p.signals if p.signals is not None else ["x", "y"]
        if not signals:
            raise fail(f"plots.{i}.signals", "at least one signal to draw, got []")
        for s in signals:
            if s not in known:
                raise fail(
                    f"plots.{i}.signals", f"a plant variable, setpoint or controller output, got {short_repr(s)}"
                )
            if s in ARRAYS:
                raise fail(f"plots.{i}.signals", f"signals of one value each, got {s}, an array of {ARRAYS[s]}")
        log.extend(s for s in signals if s not in log)
        plot = Plot(p.title if p.title is not None else ", ".join(signals), list(signals), p.kind)
        same = [j for j, q in enumerate(plots) if q.file_name == plot.file_name]
        if same:  # (the second picture would replace the first)
            raise fail(
                f"plots.{i}.title",
                f"a title whose file differs from plots.{same[0]}'s ({short_repr(plots[same[0]].title)}): both "
                f"give plots/{plot.file_name}, got {short_repr(plot.title)}",
            )
        plots.append(plot)
    return plots


def parse(data: Any, path: Path | str, overrides: Sequence[str] = (), file_duration: Any = None) -> Scenario:
    """Validate a scenario's fields (the YAML as Python data, `overrides` applied to it; the
    file's own `duration` before them) and build the Scenario."""
    path = Path(path)

    def fail(field_name: str, expected: str) -> ScenarioError:
        return ScenarioError(path, field_name, expected)

    try:
        m = schema.ScenarioFile.model_validate(data)
    except ValidationError as e:
        raise fail(*schema.to_error(e, data)) from None
    name = m.name if m.name is not None else path.stem
    if m.name is None and not schema.is_identifier(name):
        raise fail("name", f"{schema.NAME_RULE}: the default, the file name {name!r}, is not one: give a name")
    if m.duration / m.step > schema.MAX_STEPS:
        raise fail(
            "duration", f"at most {schema.MAX_STEPS:.0e} base steps of {m.step} s, got {m.duration / m.step:.3g}"
        )
    if not _whole_multiple(m.duration, m.step):  # (else rounded silently, to none at all below a step)
        raise fail("duration", f"a whole multiple of the base step {m.step} s, got {m.duration}")
    if not _whole_multiple(m.log_interval, m.step):
        raise fail("log_interval", f"a whole multiple of the base step {m.step} s, got {m.log_interval}")
    plant = _plant(fail, m)
    _setpoint_times(fail, m, data.get("setpoints") or {}, overrides, file_duration)
    controllers = _controllers(fail, m, list(data.get("controllers") or {}))
    known = _signals(fail, controllers, m.setpoints)
    log = list(m.log if m.log is not None else DEFAULT_LOG)
    for i, s in enumerate(log):
        if s not in known:
            raise fail(f"log.{i}", f"a plant variable, setpoint or controller output, got {short_repr(s)}")
        if s in log[:i]:  # (timeseries.csv would have the column twice)
            raise fail(f"log.{i}", f"each signal once, got {s} again")
    checks = _checks(fail, m, known, m.setpoints, log)
    faults = _faults(fail, m, controllers)
    plots = _plots(fail, m, known, log)
    from frobot.bridge.sampling import check_spec  # the sweep's own module owns its spec (it imports this one)

    return Scenario(
        path=path,
        name=name,
        description=m.description,
        duration=m.duration,
        step=m.step,
        fmi_version=m.fmi_version,
        plant=plant,
        controllers=controllers,
        setpoints=m.setpoints,
        log=log,
        log_interval=m.log_interval,
        checks=checks,
        faults=faults,
        plots=plots,
        realtime_priority=m.realtime_priority,
        sweep=check_spec(m.sweep, path),
        raw=data,
    )


def read(path: Path | str) -> dict[str, Any]:
    """A scenario file's YAML as Python data, read within budgets (scenario_yaml.py)."""
    path = Path(path)
    try:
        data = safe_load(decode(path.read_bytes()))
    except OSError as e:
        raise ScenarioError(path, "(file)", f"a readable scenario file ({e.strerror})") from None
    except UnsafeYaml as e:
        raise ScenarioError(path, e.where, e.expected) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark else "(file)"
        raise ScenarioError(path, where, f"valid YAML ({getattr(e, 'problem', None) or e})") from None
    if not isinstance(data, dict):
        raise ScenarioError(path, "(top level)", "a mapping of scenario fields")
    return data


def load(path: Path | str, overrides: Sequence[str] = ()) -> Scenario:
    """Read, override and validate a scenario file."""
    return overridden(read(path), path, overrides)


def overridden(data: Any, path: Path | str, overrides: Sequence[str] = ()) -> Scenario:
    """The scenario of `path`'s data (the YAML as Python data, changed in place) with `overrides`
    applied and validated; an error in a field a --set wrote names that --set."""
    file_duration = data.get("duration") if isinstance(data, dict) else None
    for assignment in overrides:
        apply_override(data, assignment, path)
    try:
        return parse(data, path, overrides, file_duration)
    except ScenarioError as e:
        raise _blame_override(e, overrides, path) from None
