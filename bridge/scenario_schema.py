"""The scenario file's shape as pydantic models: types, ranges, choices, a model per check kind
and per injected fault (discriminated on `kind` / `action`), unknown fields refused. From these
`frobot schema` publishes the JSON Schema editors use (docs/scenarios.md).

Rules between fields (a signal exists, a window lies inside the run, a period is a whole
multiple of the step, one writer per signal) and building the objects the bridge uses are in
scenario.py. Every message here is written for a user ("a positive number, got -1"); `to_error`
turns pydantic's first error into (dotted field path, expected).
"""

import math
import re
from typing import TYPE_CHECKING, Annotated, Any, ClassVar, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    ValidationError,
    WithJsonSchema,
    create_model,
    model_validator,
)
from pydantic_core import PydanticCustomError

from frobot.bridge.scenario_yaml import short_repr
from frobot.controllers.roles import ROLES
from frobot.plant.paper import EQ12_FITS
from frobot.plant.variables import VARIABLES

MAX_DURATION = 86400.0  # s: one simulated day (memory and wall time grow with it)
MIN_STEP, MAX_STEP = 1e-6, 0.1  # s
MAX_STEPS = 100_000_000  # base steps in one run (a day at 1 ms is 86.4 million)
NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$"
NAME_RULE = "an identifier: ASCII letters, digits, _ and -, starting with a letter or digit, at most 64 characters"
END_PATTERN = r"^end(\s*-\s*([0-9]+\.?[0-9]*|\.[0-9]+)([eE][-+]?[0-9]+)?)?$"
CHECK_KINDS = (
    "mean",
    "band",
    "final",
    "std",
    "rms",
    "settling",
    "reach",
    "steps",
    "swing",
    "paper_fit",
    "turn_radius",
)
STEP_METRICS = ("settling_time", "overshoot", "rise_time")
SWING_METRICS = ("inward_rate", "outward_rate", "period", "amplitude")
PAPER_FITS = tuple(EQ12_FITS)  # ("eq12_sim", "eq12_exp")
FAULT_POLICIES = ("stop", "wait")
INJECTIONS = ("kill", "drop", "corrupt", "delay", "cut")
SWEEP_SAMPLERS = ("lhs", "random")  # the sweep's blocks (bridge/sampling.py), and what it reports
SWEEP_BLOCKS = ("grid", "zip") + SWEEP_SAMPLERS
SWEEP_REPORT = ("metrics", "plot")
PLANT_PARAMETERS = {v.name: v for v in VARIABLES if v.causality == "parameter"}

_NUMBER = re.compile(r"^[-+]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][-+]?[0-9]+)?$")


def fail(expected: str, at: str | int | None = None) -> PydanticCustomError:
    """An error whose text is ours; `at` a sub-field below the one being validated."""
    return PydanticCustomError("scenario", "{expected}", {"expected": expected, "at": at})


# --- value types ----------------------------------------------------------------------------------


def as_number(value: Any, *, infinite: bool = False) -> float:
    """A YAML number, or a string that is one (YAML 1.1 reads 1e12, without a dot, as a string)."""
    finite = "" if infinite else "finite "
    if isinstance(value, str) and _NUMBER.match(value.strip()):
        value = float(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise fail(f"a {finite}number, got {short_repr(value)}")
    try:
        x = float(value)
    except OverflowError:  # an int beyond a float's range
        x = math.inf if value > 0 else -math.inf
    if math.isnan(x) or (not infinite and math.isinf(x)):
        raise fail(f"a {finite}number, got {short_repr(value)}")
    return x


# units a message spells out ("slope: radians in [-0.6, 0.6]"); others are shown as symbols
UNIT_WORDS = {
    "rad": "radians",
    "m": "metres",
    "s": "seconds",
    "N": "newtons",
    "V": "volts",
    "A": "amperes",
    "Ohm": "ohms",
    "H": "henries",
}


def range_text(gt: float | None, ge: float | None, le: float | None, unit: str = "", whole: bool = False) -> str:
    """What a number must be, in words, with its unit: "radians in [-0.6, 0.6]", "a positive
    number of seconds", "a number at least 0 (N.m/rad)"; no unit for "" and "1". whole: "a
    whole number in [-2147483648, 2147483647]", its limits in full."""
    above, least, most = (None if x is None else f"{int(x)}" if whole else f"{x:g}" for x in (gt, ge, le))
    lo = f"({above}" if above is not None else f"[{least}" if least is not None else None
    word = UNIT_WORDS.get(unit)
    if whole and lo and most is not None:
        text = f"a whole number in {lo}, {most}]"
    elif lo and most is not None:
        text = f"{word or 'a number'} in {lo}, {most}]"
    elif above == "0":
        text = f"a positive number of {word}" if word else "a positive number"
    elif lo:
        text = f"{word or 'a number'} {'above' if above is not None else 'at least'} {lo[1:]}"
    elif most is not None:
        text = f"{word or 'a number'} at most {most}"
    else:
        text = f"a finite number of {word}" if word else "a finite number"
    return f"{text} ({unit})" if unit and unit != "1" and not word else text


def number(
    *,
    gt: float | None = None,
    ge: float | None = None,
    le: float | None = None,
    infinite: bool = False,
    whole: bool = False,
    unit: str = "",
) -> Any:
    """A float field with its range (in the JSON Schema too) and our messages, which name the
    unit (plant/variables.py's symbols: "rad", "m/s"; "1" dimensionless)."""

    def check(value: Any) -> float:
        try:
            x = as_number(value, infinite=infinite)
        except PydanticCustomError:
            if not unit or unit == "1":
                raise
            raise fail(f"{range_text(gt, ge, le, unit, whole)}, got {short_repr(value)}") from None
        if (gt is not None and not x > gt) or (ge is not None and x < ge) or (le is not None and x > le):
            raise fail(f"{range_text(gt, ge, le, unit, whole)}, got {short_repr(value)}")
        if whole and x != int(x):
            raise fail(f"a whole number, got {short_repr(value)}")
        return x

    bounds = {"exclusiveMinimum": gt, "minimum": ge, "maximum": le}
    schema = {"type": "integer" if whole else "number", **{k: v for k, v in bounds.items() if v is not None}}
    return Annotated[float, BeforeValidator(check), WithJsonSchema(schema)]


def whole_number(*, ge: int, le: int | None = None) -> Any:
    def check(value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < ge or (le is not None and value > le):
            text = f" in [{ge}, {le}]" if le is not None else f", at least {ge}"
            raise fail(f"a whole number{text}, got {short_repr(value)}")
        return value

    schema = {"type": "integer", "minimum": ge, **({"maximum": le} if le is not None else {})}
    return Annotated[int, BeforeValidator(check), WithJsonSchema(schema)]


def choice(values: tuple, what: str = "") -> Any:
    """One of `values` (same type: 2.0 is not the fmi_version 2, True not 1)."""
    text = what or f"one of {', '.join(map(str, values))}"

    def check(value: Any) -> Any:
        if not any(type(value) is type(v) and value == v for v in values):
            raise fail(f"{text}, got {short_repr(value)}")
        return value

    return Annotated[Literal[values], BeforeValidator(check)]


def is_identifier(value: Any) -> bool:
    return isinstance(value, str) and re.fullmatch(NAME_PATTERN[1:-1], value, re.ASCII) is not None


def _identifier(value: Any) -> str:
    if not is_identifier(value):
        raise fail(f"{NAME_RULE}, got {short_repr(value)}")
    return value


Identifier = Annotated[str, BeforeValidator(_identifier), WithJsonSchema({"type": "string", "pattern": NAME_PATTERN})]


def _time(value: Any) -> float | str:
    """Seconds from the start (>= 0), or `end` / `end-N`: N seconds before the end of the run."""
    if isinstance(value, str) and re.match(END_PATTERN, value.strip()):
        offset = value.strip()[3:].strip().lstrip("-").strip()
        return f"end-{float(offset)!r}" if offset else "end"
    try:
        x = as_number(value)
    except PydanticCustomError:
        x = -1.0
    if x < 0:
        raise fail(f"a time: seconds from the start (>= 0), end or end-N (N s before the end), got {short_repr(value)}")
    return x


Time = Annotated[
    float | str,
    BeforeValidator(_time),
    WithJsonSchema(
        {
            "anyOf": [{"type": "number", "minimum": 0}, {"type": "string", "pattern": END_PATTERN}],
            "description": "seconds from the start, or end / end-N:"
            " N seconds before the end of the run (its start if shorter)",
        }
    ),
]


def resolve_time(t: float | str, duration: float) -> float:
    """A Time in seconds from the start of a run of `duration` s; end-N in a run shorter than N
    s is its start (like a slice [-N:] of a shorter list)."""
    if isinstance(t, str):
        return max(0.0, duration - float(t[4:])) if t.startswith("end-") else duration
    return t


def _window(value: Any) -> Any:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise fail(f"[start, end] in seconds (or end, end-N), got {short_repr(value)}")
    return value


Window = Annotated[tuple[Time, Time], BeforeValidator(_window)]


def _schedule(value: Any) -> list[tuple[float, float]]:
    """A constant, or [[t0, v0], [t1, v1], ...] held piecewise constant from each time on."""
    if not isinstance(value, list):
        try:
            return [(0.0, as_number(value))]
        except Exception:
            raise fail(f"a number or a list of [time, value] pairs, got {short_repr(value)}") from None
    if not value:
        raise fail("a number or a list of [time, value] pairs, got []")
    out: list[tuple[float, float]] = []
    for i, pair in enumerate(value):
        if not isinstance(pair, list) or len(pair) != 2:
            raise fail(f"a [time, value] pair, got {short_repr(pair)}", at=i)
        try:
            t, v = as_number(pair[0]), as_number(pair[1])
        except PydanticCustomError as e:
            raise fail((e.context or {})["expected"], at=i) from None  # as_number's errors have a context
        if t < 0:
            raise fail(f"a time >= 0, got {short_repr(pair[0])}", at=i)
        if out and t <= out[-1][0]:
            raise fail(f"times in increasing order, got {t} after {out[-1][0]}", at=i)
        out.append((t, v))
    if out[0][0] != 0.0:
        out.insert(0, (0.0, out[0][1]))
    return out


Schedule = Annotated[
    list[tuple[float, float]],
    BeforeValidator(_schedule),
    WithJsonSchema(
        {
            "anyOf": [
                {"type": "number"},
                {
                    "type": "array",
                    "minItems": 1,
                    "items": {
                        "type": "array",
                        "items": [{"type": "number", "minimum": 0}, {"type": "number"}],
                        "minItems": 2,
                        "maxItems": 2,
                    },
                },
            ],
            "description": "a constant, or [time, value] pairs held from each time on",
        }
    ),
]


def _none_is(empty: Any):
    return BeforeValidator(lambda v: type(empty)() if v is None else v)


Positive = number(gt=0)
Seconds = number(gt=0, unit="s")
Signals = list[str]


# --- sections ------------------------------------------------------------------------------------


class Section(BaseModel):
    """A mapping of known fields: an unknown or missing one is named in the message."""

    model_config = ConfigDict(extra="forbid")
    unknown_is: ClassVar[str] = "a known field"

    @model_validator(mode="before")
    @classmethod
    def _known_fields(cls, data: Any) -> Any:
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise fail(f"a mapping, got {type(data).__name__}")
        for key in data:
            if key not in cls.model_fields:
                known = f" ({', '.join(cls.model_fields)})" if len(cls.model_fields) <= 20 else ""
                raise fail(f"{cls.unknown_is}{known}", at=str(key))
        for name, f in cls.model_fields.items():
            if f.is_required() and name not in data:
                raise fail(f"{f.description or 'a value'} (required)", at=name)
        return data


def _plant_model() -> type[Section]:
    fields: dict[str, Any] = {}
    for v in PLANT_PARAMETERS.values():
        kind = number(ge=v.min, le=v.max, whole=v.type == "Int32", unit=v.unit)
        fields[v.name] = (kind | None, Field(None, description=f"{v.description}, {v.unit} (default {v.start})"))
    model = create_model("Plant", __base__=Section, **fields)
    model.unknown_is = "a parameter of the FroBot FMU (see docs/plant.md)"
    model.__doc__ = "FMU parameters by name (docs/plant.md), range-checked"
    return model


if TYPE_CHECKING:  # a Section whose fields are the FMU's parameters, made when imported
    Plant = Section
else:
    Plant = _plant_model()


class ControllerModel(Section):
    """One role's implementation, its period and its parameters."""

    impl: str = Field(description="an implementation registered for the role (frobot list)")
    period: Seconds | None = Field(None, description="s, a whole multiple of step (default: the role's)")
    params: Annotated[dict[str, Any], _none_is({})] = Field(
        default_factory=dict, description="the implementation's parameters; unknown names are errors"
    )
    host: Identifier | None = Field(
        None,
        description="the controller host (one process, one Zenoh session) serving this role: roles with the same "
        "host share one process and one message a tick (docs/cosim.md); default: a process of its own. Not a role name",
    )


class Controllers(Section):
    """role -> implementation"""

    unknown_is: ClassVar[str] = "a role"
    motor: ControllerModel | None = Field(None, description=ROLES["motor"].description)
    speed: ControllerModel | None = Field(None, description=ROLES["speed"].description)
    steering: ControllerModel | None = Field(None, description=ROLES["steering"].description)
    fins: ControllerModel | None = Field(None, description=ROLES["fins"].description)

    @model_validator(mode="before")
    @classmethod
    def _no_empty_role(cls, data: Any) -> Any:
        for role, spec in (data or {}).items() if isinstance(data, dict) else ():
            if spec is None:
                raise fail("a mapping with impl (and period, params), got nothing", at=role)
        return data


Average = number(ge=0)


class CheckBase(Section):
    name: str | None = Field(None, description="what summary.json calls it (default: kind and signal)")
    signal: str = Field(description="the signal checked, a signal name")
    window: Window | None = Field(
        None,
        description="[start, end]: seconds from the start, or end / end-N (N s before the end); default the whole run",
    )
    min: number(infinite=True) | None = Field(None, description="lower limit of the value")
    max: number(infinite=True) | None = Field(None, description="upper limit of the value")

    @model_validator(mode="after")
    def _a_limit(self):
        """At least one limit, and limits some value can meet: a check that can never pass is
        a mistake in the file, not a verdict on the run."""
        if self.min is None and self.max is None:
            raise fail("a limit: min, max or both")
        if self.min is not None and self.max is not None and self.min > self.max:
            raise fail(f"min at most max, got min {self.min:g} and max {self.max:g}")
        if self.min == math.inf or self.max == -math.inf:
            raise fail("limits a finite value can meet (min below .inf, max above -.inf)")
        return self


class Averaged(CheckBase):
    average: Average = Field(0.0, description="s: take the statistic of the signal's trailing mean over this long")


class Statistic(Averaged):
    """mean, std, final: the statistic in the window within [min, max]; band: every sample."""

    kind: Literal["mean", "band", "final", "std"]


class Rms(CheckBase):
    """The root mean square of the signal in the window, sqrt(mean(y^2)): a motor current's
    RMS is its winding's heating (I^2 R), what a chattering command shows in. For i_l and i_r it
    is exact, from the FMU's integral of their square (i2t_l, i2t_r), not of the samples."""

    kind: Literal["rms"]


class Reach(Averaged):
    """The time from the window's start the signal first gets to `level`."""

    kind: Literal["reach"]
    level: number() = Field(description="the level to get to, a finite number")


class Settling(CheckBase):
    """The time from which the moving average stays within `tolerance` of its final value."""

    kind: Literal["settling"]
    average: Seconds = Field(description="moving-average window, s, a positive number")
    tolerance: Positive = Field(0.05, description="relative band around the final value")
    hold: Positive | None = Field(
        None,
        description="s the average must stay in the band before the window ends to count as settled "
        "(default: the averaging window)",
    )


class Steps(Averaged):
    """python-control's step_info for every change of `setpoint`; `metric` of the worst step."""

    kind: Literal["steps"]
    setpoint: str = Field(description="the name of the setpoint whose changes are the steps")
    metric: choice(STEP_METRICS) = Field("settling_time", description="the metric checked (worst step)")
    tolerance: Positive = Field(0.05, description="settling band, relative")


class Swing(CheckBase):
    """A swinging signal's strokes (checks.swing_metrics, with hysteresis between 20 and 80 % of
    its range): inward_rate of the falling ones, outward_rate of the rising ones, over the middle
    60 % of the range; period between falling strokes; amplitude, the range's width. No value
    without a whole swing in the window, or when it stops."""

    kind: Literal["swing"]
    metric: choice(SWING_METRICS) = Field(
        description="inward_rate, outward_rate (unit/s), period (s) or amplitude (the range's width)"
    )
    setpoint: str | None = Field(
        None,
        description="a rate's setpoint (omega_in, omega_out): the value is then the stroke farthest from it, "
        "rate / setpoint - 1, at the setpoint in force at the window's start",
    )

    @model_validator(mode="after")
    def _a_rate_for_a_setpoint(self):
        if self.setpoint is not None and self.metric in ("period", "amplitude"):
            raise fail(f"no setpoint for the {self.metric} (only the rates have one)", at="setpoint")
        return self


class PaperFit(CheckBase):
    """The mean in the window relative to the paper's eq. (12): value = mean / fit - 1."""

    kind: Literal["paper_fit"]
    fit: choice(PAPER_FITS) = Field("eq12_sim", description="which of the paper's fits")


class TurnRadius(CheckBase):
    """The radius of the least-squares circle through the path (x, y) in the window."""

    kind: Literal["turn_radius"]


CheckModel = Annotated[
    Statistic | Rms | Reach | Settling | Steps | Swing | PaperFit | TurnRadius,
    Discriminator("kind"),
]


class InjectBase(Section):
    role: choice(tuple(ROLES), "a role") = Field(description="a controller of this scenario")
    at: Time = Field(description="when, simulated s from the start (or end-N), before the run's last step")


class Kill(InjectBase):
    """SIGKILL the role's process; restarted `restart_after` wall seconds later if given."""

    action: Literal["kill"]
    restart_after: number(ge=0) | None = Field(None, description="wall s until a new process starts")


class Lose(InjectBase):
    """Drop or corrupt the next `count` commands."""

    action: Literal["drop", "corrupt"]
    count: whole_number(ge=1) = Field(1, description="commands, at least 1")


class Delay(InjectBase):
    """Every command `delay` s late for `duration` simulated seconds."""

    action: Literal["delay"]
    delay: number(gt=0, le=10.0) = Field(description="s each command is late, in (0, 10]")
    duration: Seconds = Field(description="simulated s")


class Cut(InjectBase):
    """The role's host link down for `duration` wall seconds (frobot run --netns)."""

    action: Literal["cut"]
    duration: Seconds = Field(description="wall s the link stays down")


InjectionModel = Annotated[
    Kill | Lose | Delay | Cut,
    Discriminator("action"),
]


class FaultsModel(Section):
    policy: choice(FAULT_POLICIES) = Field("stop", description="stop: the run ends; wait: until the controller is back")
    reply_timeout: Seconds = Field(
        5.0,
        description="wall s a due controller may stay silent (a deadline fault); in the bridge's process, "
        "a step running this long is cut short",
    )
    start_timeout: Seconds = Field(
        60.0,
        description="wall s to wait for every controller before tick 0; in the bridge's process, "
        "for each one to be made and reset",
    )
    max_wait: Seconds = Field(
        60.0, description="policy wait: wall s to wait for a controller to be back, then the run ends"
    )
    late_limit: whole_number(ge=0) = Field(
        0, description="real time: this many replies late in a row is a deadline fault (0: off)"
    )
    miss_limit: number(ge=0, le=1) = Field(
        0.1,
        description="real time: the largest share of a controller's requests answered late before the run "
        "fails (its numbers are then not what an on-time controller gives), and of the plant's ticks started "
        "over 5 ms late (an overrun); 1: never",
    )
    inject: Annotated[list[InjectionModel], _none_is([])] = Field(
        default_factory=list, description="faults injected into the run (docs/faults.md)"
    )


class PlotModel(Section):
    title: str | None = Field(None, description="default: the signals")
    signals: Signals | None = Field(None, description="signals against time; xy: [x, y] (the default)")
    kind: choice(("time", "xy")) = Field("time", description="time: against time; xy: the path over the track")

    @model_validator(mode="after")
    def _signals(self):
        if self.kind == "time" and self.signals is None:
            raise fail("a list of signal names (required for a time plot)", at="signals")
        if self.kind == "xy" and self.signals is not None and len(self.signals) != 2:
            raise fail("two signals (x and y) for an xy plot", at="signals")
        return self


class ScenarioFile(Section):
    """A FroBot co-simulation scenario (docs/scenarios.md)."""

    model_config = ConfigDict(extra="forbid", title="FroBot scenario")

    name: Identifier | None = Field(None, description=f"default: the file name; {NAME_RULE}")
    description: str = Field("", description="free text")
    duration: number(gt=0, le=MAX_DURATION, unit="s") = Field(
        description=f"simulated seconds, a number in (0, {MAX_DURATION:g}]"
    )
    step: number(ge=MIN_STEP, le=MAX_STEP, unit="s") = Field(0.001, description="base step, s")
    fmi_version: choice((2, 3), "2 or 3") = Field(3, description="3: FroBot.fmu, 2: FroBot-fmi2.fmu")
    plant: Plant = Field(default_factory=Plant, description=Plant.__doc__)
    controllers: Controllers = Field(default_factory=Controllers, description=Controllers.__doc__)
    setpoints: Annotated[dict[str, Schedule], _none_is({})] = Field(
        default_factory=dict, description="signals given by the scenario"
    )
    log: Signals | None = Field(None, description="columns of timeseries.csv (check and plot signals are added)")
    log_interval: Seconds = Field(0.01, description="s, a whole multiple of step")
    realtime_priority: whole_number(ge=0, le=99) = Field(
        10,
        description="--realtime: the SCHED_FIFO priority of the bridge and its controllers (1-99, a controller "
        "at most its --max-priority), where the system allows it; 0: scheduling left alone",
    )
    checks: Annotated[list[CheckModel], _none_is([])] = Field(default_factory=list)
    faults: FaultsModel = Field(default_factory=FaultsModel)
    plots: list[PlotModel] | None = Field(None, description="one PNG each in plots/ (default: speed)")
    sweep: Annotated[dict[str, Any], _none_is({})] = Field(
        default_factory=dict,
        description="the points of frobot sweep: dotted paths to lists of values (zipped), "
        "or the blocks grid, zip, lhs, random, metrics, plot (docs/scenarios.md); "
        "checked by bridge/sampling.py",
    )


# --- errors --------------------------------------------------------------------------------------

_TAGS = {"kind": CHECK_KINDS, "action": INJECTIONS}
_PHRASES = {
    "string_type": "a string",
    "list_type": "a list",
    "dict_type": "a mapping",
    "tuple_type": "a list",
    "model_type": "a mapping",
    "model_attributes_type": "a mapping",
}


def to_error(e: ValidationError, data: Any) -> tuple[str, str]:
    """(dotted field path as written in the file, expected ... got ...) of the first error."""
    err = e.errors(include_url=False)[0]
    parts: list[str] = []
    node = data
    tagged = None  # the node whose union tag was passed (once: a delay's tag, then its field `delay`)
    for item in err["loc"]:  # keep what is in the file; skip union tags, '[key]' and the like
        if isinstance(node, dict) and node is not tagged and any(node.get(tag) == item for tag in _TAGS):
            tagged = node
            continue
        if isinstance(node, dict) and not isinstance(item, int) and item in node:
            node = node[item]
        elif isinstance(node, list) and isinstance(item, int) and 0 <= item < len(node):
            node = node[item]
        else:
            continue
        parts.append(str(item))
    ctx = err.get("ctx") or {}
    if err["type"] == "scenario":
        if ctx.get("at") is not None:
            parts.append(str(ctx["at"]))
        expected = ctx["expected"]
    elif err["type"] in ("union_tag_invalid", "union_tag_not_found"):
        tag = ctx["discriminator"].strip("'")
        parts.append(tag)
        got = short_repr(node[tag]) if isinstance(node, dict) and tag in node else "nothing"
        expected = f"one of {', '.join(_TAGS[tag])}, got {got}"
    else:
        expected = f"{_PHRASES.get(err['type'], err['msg'])}, got {short_repr(err.get('input'))}"
    return ".".join(parts) or "(top level)", expected


def json_schema() -> dict[str, Any]:
    """The JSON Schema of a scenario file, in draft 7: what the YAML language server (and VS
    Code's JSON service under it) support fully. Pydantic writes 2020-12; the one keyword of it
    we use, prefixItems (a [start, end] pair), is draft 7's array form of items."""

    def draft7(node: Any) -> Any:
        if isinstance(node, dict):
            node = {k: draft7(v) for k, v in node.items()}
            if "prefixItems" in node:
                node["items"] = node.pop("prefixItems")
            return node
        return [draft7(v) for v in node] if isinstance(node, list) else node

    return {"$schema": "http://json-schema.org/draft-07/schema#", **draft7(ScenarioFile.model_json_schema())}
