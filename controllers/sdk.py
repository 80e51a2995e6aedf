"""The controller SDK: a role is a set of ports and a period; an implementation is a class with
a `step` method, registered by name.

A whole controller, mosaik-sized:

    from frobot.controllers import Controller, Param, register

    @register("speed", "bang_bang")
    class BangBang(Controller):
        params = {"fast": Param(2.0, min=0, max=6, unit="rad/s", doc="inward swing rate when too slow"),
                  "slow": 0.78}                     # a plain default: a number, any finite value
        def step(self, t, inputs):                  # t: simulated time, s
            error = inputs["v_target"] - inputs["encoder_v"]
            return {"omega_in": self.p["fast"] if error > 0 else self.p["slow"], "omega_out": 0.78, "brake": 0.0}

The scenario's params are checked against the declarations before anything runs
(`BangBang.check_params({"fast": 9})` raises ValueError: expected a number in [0, 6] rad/s).

Another package adds one without touching ours through the entry-point group
`frobot.controllers`, e.g. in its pyproject.toml:

    [project.entry-points."frobot.controllers"]
    "speed.bang_bang" = "mypackage.speed:BangBang"
"""

from __future__ import annotations

import builtins
import copy
import math
import numbers
import re
import sys
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any, ClassVar

import numpy as np

from frobot.plant.variables import VARIABLES

ENTRY_POINT_GROUP = "frobot.controllers"


@dataclass(frozen=True)
class Port:
    name: str
    unit: str
    min: float = -np.inf
    max: float = np.inf
    size: int = 1  # > 1: an array (the CCD's 128 pixels)
    description: str = ""
    default: float | None = None  # an input with a default needs no source: the bus holds it


@dataclass(frozen=True)
class Role:
    name: str
    inputs: tuple[Port, ...]
    outputs: tuple[Port, ...]
    period: float  # default period, s
    description: str = ""
    # precomputed for the hot path
    input_slices: dict[str, slice] = field(init=False, repr=False, compare=False)
    output_names: tuple[str, ...] = field(init=False, repr=False, compare=False)
    # the range the bridge checks each output against: the port's, and finite even where the port
    # is unbounded (no controller's ±inf reaches the plant: a `non_finite` rejection)
    output_min: tuple[float, ...] = field(init=False, repr=False, compare=False)
    output_max: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        slices, k = {}, 0
        for p in self.inputs:
            slices[p.name] = slice(k, k + p.size)
            k += p.size
        object.__setattr__(self, "input_slices", slices)
        object.__setattr__(self, "output_names", tuple(p.name for p in self.outputs))
        big = sys.float_info.max
        object.__setattr__(self, "output_min", tuple(max(float(p.min), -big) for p in self.outputs))
        object.__setattr__(self, "output_max", tuple(min(float(p.max), big) for p in self.outputs))

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.inputs)

    @property
    def input_size(self) -> int:
        return sum(p.size for p in self.inputs)

    def unpack_inputs(self, values: Sequence[float]) -> dict[str, Any]:
        """Input vector -> {port: float, or a numpy array for an array port}."""
        out: dict[str, Any] = {}
        for p in self.inputs:
            s = self.input_slices[p.name]
            out[p.name] = float(values[s.start]) if p.size == 1 else np.asarray(values[s], dtype=float)
        return out

    def pack_outputs(self, outputs: dict[str, float]) -> list[float]:
        """{port: value} -> output vector; every output port without a default must be given (a
        ValueError says which), each a real number: a str, None or a mapping is BadOutputs, as
        a step_vector's are rejected (float("1.5") would have taken a string), and so is a name
        that is no output of the role (a misspelt one would leave its port at the default)."""
        try:
            values = [outputs[n] for n in self.output_names]
            given = len(values)
        except KeyError as e:
            defaults = {p.name: p.default for p in self.outputs if p.default is not None}
            if any(n not in outputs and n not in defaults for n in self.output_names):
                raise ValueError(f"role {self.name}: step() returned no value for output {e.args[0]!r}") from None
            values = [outputs[n] if n in outputs else defaults[n] for n in self.output_names]
            given = sum(n in outputs for n in self.output_names)
        except (TypeError, IndexError):  # (a list, a str, None)
            raise BadOutputs(f"step() returned a {type(outputs).__name__}, not its outputs by name") from None
        if len(outputs) > given:  # a name of no output ('Pause' for pause: its default was taken)
            unknown = ", ".join(repr(k) for k in outputs if k not in self.output_names)
            raise BadOutputs(
                f"step() returned {unknown}, not an output of role {self.name} (its outputs: "
                f"{', '.join(self.output_names)})"
            )
        for n, v in zip(self.output_names, values):
            if type(v) is not float and not isinstance(v, numbers.Real) and not _real_scalar_array(v):
                raise BadOutputs(f"outputs that are not numbers: {n} = {_short(v)}")
        try:
            return [float(v) for v in values]
        except OverflowError:  # (an int no float holds: out of every range)
            n, v = next((n, v) for n, v in zip(self.output_names, values) if abs(v) > sys.float_info.max)
            raise BadOutputs(f"{n} = an integer of {int(v).bit_length()} bits, beyond any float") from None


def _real_scalar_array(v: Any) -> bool:
    """A numpy array of one real number (np.asarray(x), np.squeeze of one value): a number to
    float(), as step_vector's values may be."""
    return isinstance(v, np.ndarray) and v.ndim == 0 and v.dtype.kind in "biuf"


class BadOutputs(ValueError):
    """A dict step's outputs that are not its ports' numbers: a `rejected` fault, not a crash."""


_TYPE_NAMES = {float: "a number", bool: "true or false", str: "a string", dict: "a mapping", list: "a list"}


def _short(value: Any) -> str:
    """repr, cut short: an error message never prints a huge value whole."""
    try:
        text = repr(value)
    except ValueError:  # an int past Python's digit limit
        text = f"<an int of {value.bit_length()} bits>"
    return text if len(text) <= 80 else text[:77] + "..."


# a decimal number written as a string ("400", "1.5e3"): taken as the number, as pydantic takes
# the scenario's own numeric fields ("nan", "inf" and the like are not numbers here)
_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def _finite(x: float) -> bool:
    try:
        return math.isfinite(x)
    except OverflowError:  # an int too large for a float
        return False


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _range(lo: float | None, hi: float | None, open_low: bool = False) -> str:
    """' in [0, 30]', ' >= 0', ' > 0', ' <= 1' or ''."""
    if lo is not None and hi is not None:
        return f" in {'(' if open_low else '['}{_fmt(lo)}, {_fmt(hi)}]"
    if lo is not None:
        return f" {'>' if open_low else '>='} {_fmt(lo)}"
    return f" <= {_fmt(hi)}" if hi is not None else ""


@dataclass(frozen=True)
class Param:
    """A parameter's declaration: default, type, range, unit and meaning.

    type: taken from the default unless given (an int default declares a number, so 300 and
    300.0 are both accepted; True/False declare a bool); with a None default and no type anything
    goes. optional: None is accepted as well. min, max: inclusive bounds; positive: greater than 0.
    choices: the allowed values. check: a further test of the value, returning what is wrong
    with it (else None). model: the default is computed from the controller's
    nominal plant (`nominal_plant`: plant/variables.py's defaults with the controller's `plant`
    parameter over them), e.g. the supply limit from `U_max`.
    """

    default: Any = None
    min: float | None = None
    max: float | None = None
    unit: str = ""
    doc: str = ""
    positive: bool = False
    choices: tuple[Any, ...] | None = None
    optional: bool = False
    type: type | None = None
    check: Callable[[Any], str | None] | None = None
    model: Callable[[dict[str, float]], Any] | None = None

    @property
    def kind(self) -> builtins.type | None:  # (`type` here is the field above)
        if self.type is not None:
            return self.type
        if self.model is not None or self.min is not None or self.max is not None or self.positive:
            return float
        d = self.default
        if isinstance(d, bool):
            return bool
        if isinstance(d, (int, float)):
            return float
        for t in (str, dict, list, tuple):
            if isinstance(d, t):
                return list if t is tuple else t
        return None

    def expected(self) -> str:
        """What a value must be, in words, with the unit: 'a number in [0, 30] V'."""
        kind = self.kind
        if self.choices is not None:
            text = "one of " + ", ".join(_short(c) for c in self.choices)
        else:
            text = _TYPE_NAMES.get(kind, "any value") if kind is not None else "any value"
            if kind is float:
                text += _range(0.0 if self.positive else self.min, self.max, open_low=self.positive)
                if self.unit and self.unit != "1":
                    text += f" {self.unit}"
        if self.optional:
            text += ", or null"
        return text

    def validate(self, value: Any) -> Any:
        """The value as the controller gets it (an int as a float), or ValueError saying what was expected."""
        if value is None and self.optional:
            return None
        given, kind, ok = value, self.kind, True
        if kind is float and isinstance(value, str) and _NUMBER.fullmatch(value.strip()):
            value = float(value)  # a string that is a number, as the scenario's own fields take it
        if kind is float:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and _finite(value)
            if ok:
                value = float(value)
                ok = (
                    (self.min is None or value >= self.min)
                    and (self.max is None or value <= self.max)
                    and (not self.positive or value > 0)
                )
        elif kind is list:
            ok = isinstance(value, (list, tuple))
        elif kind is not None:
            ok = isinstance(value, kind)
        if ok and self.choices is not None:
            ok = value in self.choices
        if not ok:
            raise ValueError(f"expected {self.expected()}, got {_short(given)}")
        if self.check is not None:
            problem = self.check(value)
            if problem:
                raise ValueError(problem)
        return value


def nominal_plant(overrides: dict[str, float] | None = None) -> dict[str, float]:
    """A controller's nominal plant: plant/variables.py's parameter defaults, with `overrides`
    (FMU parameter names) over them. What the controller knows of the plant, no more."""
    return {**_PLANT_DEFAULTS, **(overrides or {})}


def _check_plant(values: dict[str, Any]) -> str | None:
    for name, value in values.items():
        var = _PLANT_VARS.get(name)
        if var is None:
            return f"{_short(name)} is not a FroBot plant parameter (plant/variables.py)"
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and _finite(value)
        whole = var.type != "Int32" or (ok and float(value).is_integer())
        if (
            not ok
            or not whole
            or (var.min is not None and value < var.min)
            or (var.max is not None and value > var.max)
        ):
            kind = "a whole number" if var.type == "Int32" else "a number"
            unit = f" {var.unit}" if var.unit != "1" else ""
            return f"{name}: expected {kind}{_range(var.min, var.max)}{unit}, got {_short(value)}"
    return None


_PLANT_VARS = {v.name: v for v in VARIABLES if v.causality == "parameter"}
_PLANT_DEFAULTS: dict[str, float] = {v.name: v.start for v in _PLANT_VARS.values() if v.start is not None}  # all

PLANT_PARAM = Param(
    {},
    doc="the plant this controller's model assumes: FMU parameter names and values (e.g. "
    "the scenario's `plant`); the rest at the plant's defaults",
    check=_check_plant,
)


class Controller(ABC):
    """Base class of every implementation.

    params: the parameters' declarations, name -> Param, or a plain default value (typed by it:
    `{"volts": 8.0}` declares a number). The scenario's `params` override the defaults; an unknown
    name, a wrong type or a value out of range is an error (`check_params`). `self.p` holds the
    values, `self.period` the period in seconds.
    """

    role: ClassVar[str] = ""
    name: ClassVar[str] = ""
    params: ClassVar[dict[str, Any]] = {}

    def __init__(self, period: float, **params: Any):
        self.period = float(period)
        self.p = self.check_params(params)

    @classmethod
    def declarations(cls) -> dict[str, Param]:
        """Every parameter as a Param (plain defaults wrapped)."""
        return {k: v if isinstance(v, Param) else Param(v) for k, v in cls.params.items()}

    @classmethod
    def check_params(cls, params: dict[str, Any]) -> dict[str, Any]:
        """The parameters merged over the defaults, checked (names, types, ranges) without
        constructing a controller; ValueError names the parameter, what was expected and what
        was given. Defaults declared with `model` come from the nominal plant (the `plant` parameter)."""
        decls = cls.declarations()
        unknown = sorted(map(str, set(params) - set(decls)))
        if unknown:
            raise ValueError(
                f"unknown parameter(s) {', '.join(unknown)}; {cls.__name__} takes {', '.join(decls) or 'none'}"
            )
        who = f"{cls.role}/{cls.name}" if cls.name else cls.__name__
        merged: dict[str, Any] = {}
        for name, d in decls.items():
            if name in params:
                try:
                    merged[name] = d.validate(params[name])
                except ValueError as e:
                    raise ValueError(f"parameter {name!r} of {who}: {e}") from None
            elif d.model is None:
                merged[name] = copy.deepcopy(d.default)
        missing = [name for name, d in decls.items() if name not in merged]
        if missing:
            plant = nominal_plant(merged.get("plant"))
            for name in missing:
                model = decls[name].model
                assert model is not None  # a parameter without a model took its default above
                merged[name] = model(plant)
            merged = {name: merged[name] for name in decls}  # declaration order
        try:
            cls.check_together(merged)
        except ValueError as e:
            raise ValueError(f"parameters of {who}: {e}") from None
        return merged

    @classmethod
    def check_together(cls, p: dict[str, Any]) -> None:
        """Constraints between parameters (e.g. a lower limit below the upper): ValueError if not met."""

    def reset(self) -> None:
        """Back to the initial state (called before tick 0)."""

    @abstractmethod
    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, float]:
        """One period: inputs by port name -> outputs by port name. t: simulated time, s."""

    def step_vector(self, t: float, x: Sequence[float]) -> Sequence[float]:
        """Optional fast path of `step`: x holds the inputs in the role's port order (an array
        port's values in place, e.g. the CCD's 128 pixels), the result the outputs in the role's
        output order, every one given, as floats. It must give exactly what `step` gives, bit for
        bit (tests/test_controllers.py checks the built-in ones): where a controller has it, the
        bridge's in-process link and the controller host (`frobot controller`) call it instead
        of building dictionaries, so it decides the controller's numbers on either transport.
        This default is `step` through the role's ports (the same numbers, no faster): the link
        steps a controller that keeps it through `step` directly (`has_step_vector`), and one
        that overrides `step` below the class that gave its step_vector too."""
        from frobot.controllers.roles import role  # (roles.py imports this module)

        r = role(self.role)
        return r.pack_outputs(self.step(t, r.unpack_inputs(x)))


def has_step_vector(controller: Controller | type[Controller]) -> bool:
    """The controller implements the fast path `step_vector`, and `step` is not overridden
    below the class that gave it: a subclass of PidMotor that overrides `step` alone is stepped
    through its own `step` (the inherited step_vector is PidMotor's law, not the subclass's)."""
    cls = controller if isinstance(controller, type) else type(controller)
    if cls.step_vector is Controller.step_vector or (
        cls is not controller and "step" in getattr(controller, "__dict__", {})
    ):
        return False  # (no fast path of its own, or a `step` set on the object itself)
    mro = cls.__mro__
    return _defined_at(mro, "step_vector") <= _defined_at(mro, "step")


def _defined_at(mro: tuple[type, ...], name: str) -> int:
    """Where in the class order `name` is first defined."""
    return next(i for i, c in enumerate(mro) if name in c.__dict__)


_REGISTRY: dict[tuple[str, str], type[Controller]] = {}


def described(e: BaseException) -> str:
    """'RuntimeError: what it says', also for an exception whose str() itself raises."""
    try:
        return f"{type(e).__name__}: {e}"
    except Exception:
        return f"{type(e).__name__} (its message could not be read)"


def register(role: str, name: str):
    """Class decorator: make an implementation available as ROLE / NAME."""

    def deco(cls: type[Controller]) -> type[Controller]:
        cls.role, cls.name = role, name
        _REGISTRY[(role, name)] = cls
        return cls

    return deco


def _entry_points() -> dict[tuple[str, str], Any]:
    found = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        role, _, name = ep.name.partition(".")
        found[(role, name)] = ep
    return found


def implementation(role: str, name: str) -> type[Controller]:
    """The class registered as ROLE / NAME, by decorator or entry point."""
    if (role, name) in _REGISTRY:
        return _REGISTRY[(role, name)]
    eps = _entry_points()
    if (role, name) in eps:
        try:
            cls = eps[(role, name)].load()
        except (Exception, SystemExit) as e:  # (its package is broken or half installed: say which entry point)
            raise KeyError(
                f"{name!r} for role {role!r}: its entry point {eps[(role, name)].value!r} does not import "
                f"({described(e)})"
            ) from None
        cls.role, cls.name = role, name
        _REGISTRY[(role, name)] = cls
        return cls
    known = ", ".join(available(role)) or "none"
    raise KeyError(f"no implementation {name!r} for role {role!r} (available: {known})")


def available(role: str) -> list[str]:
    names = {n for (r, n) in _REGISTRY if r == role} | {n for (r, n) in _entry_points() if r == role}
    return sorted(names)
