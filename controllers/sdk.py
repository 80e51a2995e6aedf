"""The controller SDK: a role is a set of ports and a period; an implementation is a class with
a `step` method, registered by name.

A whole controller, mosaik-sized:

    from frobot.controllers import Controller, register

    @register("speed", "bang_bang")
    class BangBang(Controller):
        params = {"gain": 1.0}                      # defaults; the scenario may override
        def step(self, t, inputs):                  # t: simulated time, s
            error = inputs["v_target"] - inputs["encoder_v"]
            return {"omega_in": 2.0 if error > 0 else 0.78, "omega_out": 0.78, "brake": 0.0}

Another package adds one without touching ours through the entry-point group
`frobot.controllers`, e.g. in its pyproject.toml:

    [project.entry-points."frobot.controllers"]
    "speed.bang_bang" = "mypackage.speed:BangBang"
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any, ClassVar, Sequence

import numpy as np

ENTRY_POINT_GROUP = "frobot.controllers"


@dataclass(frozen=True)
class Port:
    name: str
    unit: str
    min: float = -np.inf
    max: float = np.inf
    size: int = 1  # > 1: an array (the CCD's 128 pixels)
    description: str = ""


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
    output_min: tuple[float, ...] = field(init=False, repr=False, compare=False)
    output_max: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        slices, k = {}, 0
        for p in self.inputs:
            slices[p.name] = slice(k, k + p.size)
            k += p.size
        object.__setattr__(self, "input_slices", slices)
        object.__setattr__(self, "output_names", tuple(p.name for p in self.outputs))
        object.__setattr__(self, "output_min", tuple(float(p.min) for p in self.outputs))
        object.__setattr__(self, "output_max", tuple(float(p.max) for p in self.outputs))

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
        """{port: value} -> output vector; every output port must be given."""
        try:
            return [float(outputs[n]) for n in self.output_names]
        except KeyError as e:
            raise ValueError(f"role {self.name}: step() returned no value for output {e.args[0]!r}") from None


class Controller(ABC):
    """Base class of every implementation.

    params: default parameters (name -> value); the scenario's `params` override them and an
    unknown name is an error. `self.period` is the period in seconds.
    """

    role: ClassVar[str] = ""
    name: ClassVar[str] = ""
    params: ClassVar[dict[str, Any]] = {}

    def __init__(self, period: float, **params: Any):
        unknown = sorted(set(params) - set(self.params))
        if unknown:
            raise ValueError(f"unknown parameter(s) {', '.join(unknown)}; "
                             f"{type(self).__name__} takes {', '.join(sorted(self.params)) or 'none'}")
        self.period = float(period)
        self.p = {**self.params, **params}

    @classmethod
    def check_params(cls, params: dict[str, Any]) -> dict[str, Any]:
        """A scenario's parameters checked without constructing the controller (the loader calls
        this once per load; some designs are costly). ValueError naming the parameter."""
        unknown = sorted(set(params) - set(cls.params))
        if unknown:
            raise ValueError(f"unknown parameter(s) {', '.join(unknown)}; "
                             f"{cls.__name__} takes {', '.join(sorted(cls.params)) or 'none'}")
        return params

    def reset(self) -> None:
        """Back to the initial state (called before tick 0)."""

    @abstractmethod
    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, float]:
        """One period: inputs by port name -> outputs by port name. t: simulated time, s."""


_REGISTRY: dict[tuple[str, str], type[Controller]] = {}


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
        cls = eps[(role, name)].load()
        cls.role, cls.name = role, name
        _REGISTRY[(role, name)] = cls
        return cls
    known = ", ".join(available(role)) or "none"
    raise KeyError(f"no implementation {name!r} for role {role!r} (available: {known})")


def available(role: str) -> list[str]:
    names = {n for (r, n) in _REGISTRY if r == role} | {n for (r, n) in _entry_points() if r == role}
    return sorted(names)
