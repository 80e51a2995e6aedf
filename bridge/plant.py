"""The FroBot FMU stepped by fmpy, with value references resolved once and get/set batched.

fmpy's `getFloat64` builds ctypes arrays on every call (about 7 us a step for a few
variables); here the arrays are built once and the FMI functions fmpy loaded are called
directly, so one tick costs a set, a doStep and a get. Where plant/build.py has built
`plant_tick.so` beside the FMU (it does for ours), the set is one C call and the doStep, the get
and the finiteness test another (bridge/plant_tick.c): ctypes converts every argument of every
call, and that cost more than the FMU's step. Otherwise the hot path calls the FMI functions
through prototypes without `argtypes`, passing ready ctypes objects.
"""

from __future__ import annotations

import ctypes
import shutil
import warnings
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

# fmpy reads a model description with lxml, importing it on first use: imported here, as the
# bridge starts, not between its controllers' start and its first tick, where lxml's start
# swallowed a Ctrl-C (the run went on as if none had come)
import lxml.etree  # noqa: F401
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback

# step()'s finiteness test multiplies an inf by 0 on purpose: that is the fault it reports
warnings.filterwarnings("ignore", "invalid value encountered in dot", RuntimeWarning, __name__)


def _unchecked(function) -> Callable[..., int]:
    """The same C function with no argument conversion: every argument must be a ctypes object
    of the exact C type (c_size_t, c_double, c_bool, pointers)."""
    address = ctypes.cast(function, ctypes.c_void_p).value
    if address is None:
        raise ValueError(f"{function!r}: a NULL function pointer")
    return ctypes.CFUNCTYPE(ctypes.c_int)(address)


class PlantCalls(ctypes.Structure):
    """bridge/plant_tick.c's PlantCalls: one Plant's FMI functions and arguments, filled in once."""

    _fields_ = [
        ("instance", ctypes.c_void_p),
        ("set", ctypes.c_void_p),
        ("step", ctypes.c_void_p),
        ("get", ctypes.c_void_p),
        ("fmi_version", ctypes.c_int),
        ("in_vr", ctypes.c_void_p),
        ("n_in", ctypes.c_size_t),
        ("in_values", ctypes.c_void_p),
        ("out_vr", ctypes.c_void_p),
        ("n_out_vr", ctypes.c_size_t),
        ("out_values", ctypes.c_void_p),
        ("n_out", ctypes.c_size_t),
        ("t", ctypes.c_double),
        ("h", ctypes.c_double),
        ("flags", ctypes.c_bool * 3),
        ("last_time", ctypes.c_double),
    ]


CALL_SET, CALL_STEP, CALL_GET, CALL_NOT_FINITE = 1, 2, 3, 4  # plant_tick.c's return codes
TICK_NAME = "plant_tick.so"  # plant/build.py's


def _tick_library(fmu: Path) -> ctypes.CDLL | None:
    """plant_tick.so beside the FMU, when plant/build.py built it there from this version of
    plant_tick.c; None (a warning) when one is there but cannot be used."""
    path = fmu.resolve().parent / TICK_NAME
    if not path.exists():
        return None
    try:
        lib = ctypes.CDLL(str(path))
        size_fn = lib.plant_calls_size
        size_fn.restype, size_fn.argtypes = ctypes.c_size_t, []
        size = size_fn()
    except (OSError, AttributeError) as e:
        warnings.warn(
            f"{path}: not usable ({e}); the plant is called from Python (rebuild: frobot plant build)", stacklevel=3
        )
        return None
    if size != ctypes.sizeof(PlantCalls):
        warnings.warn(
            f"{path}: built from another plant_tick.c; the plant is called from Python (rebuild: frobot plant build)",
            stacklevel=3,
        )
        return None
    return lib


class PlantError(RuntimeError):
    """The FMU refused a call; the message carries what the FMU logged."""


class PlantFault(PlantError):
    """The plant failed during the run, not a controller: its doStep returned an error (the
    model diverged, or refused the step) or an output it gave is not finite.

    time: start of the failed step, s; kind: "step_failed" or "non_finite_output"; detail: what
    the FMU logged, or which outputs are not finite. str(fault) is one plain sentence."""

    def __init__(self, time: float, kind: str, detail: str):
        super().__init__(f"plant fault at t = {time:.6f} s: {detail}")
        self.time, self.kind, self.detail = time, kind, detail


def column_names(names: Iterable[str], fmi_version: int = 3) -> list[str]:
    """Scalar column names: the CCD array becomes ccd_0 .. ccd_127 (as in FMI 2)."""
    from frobot.plant.variables import by_name

    table = by_name()
    out: list[str] = []
    for name in names:
        var = table.get(name)
        if var is not None and var.count > 1:
            out += [f"{name}_{i}" for i in range(var.count)]
        else:
            out.append(name)
    return out


class Plant:
    """One FMU instance. Inputs and outputs are fixed at construction, in the order given.

    fmu: path to FroBot.fmu (FMI 3) or FroBot-fmi2.fmu (FMI 2)
    inputs: input variable names, set together by `set_inputs`
    outputs: output names read together by `read` (`ccd` expands to 128 values)
    parameters: name -> value, applied in initialization mode
    step_size: communication step, s
    input_buffer, output_buffer: optional float64 arrays (e.g. views into the bridge's bus) that
        the FMU reads its inputs from and writes its outputs into, with no copy
    c_calls: set and step through plant_tick.so when it is beside the FMU (False: always from
        Python; the numbers are the same, bit for bit)
    """

    def __init__(
        self,
        fmu: str | Path,
        *,
        inputs: Sequence[str],
        outputs: Sequence[str],
        parameters: dict[str, float] | None = None,
        step_size: float = 1e-3,
        start_time: float = 0.0,
        instance_name: str = "frobot",
        input_buffer: np.ndarray | None = None,
        output_buffer: np.ndarray | None = None,
        c_calls: bool = True,
    ):
        self.path = Path(fmu)
        self.md = read_model_description(str(self.path))
        self.fmi_version = int(self.md.fmiVersion[0])
        self.unzip_dir = extract(str(self.path))
        self.messages: list[str] = []
        self._reported = 0  # messages up to here are in an exception already
        self.step_size = float(step_size)
        self.start_time = float(start_time)
        self.tick = 0
        self._vars = {v.name: v for v in self.md.modelVariables}
        self.input_names = list(inputs)
        self.output_names = column_names(outputs, self.fmi_version)

        if self.fmi_version == 3:
            self.slave = FMU3Slave(
                guid=self.md.guid,
                unzipDirectory=self.unzip_dir,
                modelIdentifier=self.md.coSimulation.modelIdentifier,
                instanceName=instance_name,
            )
            self._log_cb = fmi3LogMessageCallback(self._log3)
            self.slave.instantiate(logMessage=self._log_cb)
            f = self.slave._functions
            self._get, self._set = f["fmi3GetFloat64"], f["fmi3SetFloat64"]
            self._do_step = f["fmi3DoStep"]
            self._flags = [ctypes.c_bool() for _ in range(3)]
            self._last_time = ctypes.c_double()
            step_out: list[ctypes.c_bool | ctypes.c_double] = [*self._flags, self._last_time]
            self._step_refs = tuple(ctypes.byref(x) for x in step_out)
        else:
            self.slave = FMU2Slave(
                guid=self.md.guid,
                unzipDirectory=self.unzip_dir,
                modelIdentifier=self.md.coSimulation.modelIdentifier,
                instanceName=instance_name,
            )
            self._callbacks = fmi2CallbackFunctions()
            self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log2)
            self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(ctypes.CDLL(None).calloc)
            self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(ctypes.CDLL(None).free)
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(self._callbacks))
            self.slave.instantiate(callbacks=self._callbacks)
            f = self.slave._functions
            self._get, self._set = f["fmi2GetReal"], f["fmi2SetReal"]
            self._do_step = f["fmi2DoStep"]
        self._component = self.slave.component

        in_vrs = [self._vr(n, "input") for n in self.input_names]
        out_vrs = self._output_vrs(outputs)
        self._in_vr = (ctypes.c_uint32 * len(in_vrs))(*in_vrs)
        self._in_view = self._buffer(input_buffer, len(in_vrs), "input_buffer")
        self._out_vr = (ctypes.c_uint32 * len(out_vrs))(*out_vrs)
        self.values = self._buffer(output_buffer, len(self.output_names), "output_buffer")  # updated by read()
        # step()'s finiteness test, the buffer's own bound dot: 0.5 us less a step than np.dot's dispatch
        self._zeros, self._dot_values = np.zeros(len(self.output_names)), self.values.dot
        # the hot path's calls, arguments prepared once (FMI 3 passes the values' count too)
        c_in = ctypes.c_void_p(self._component)
        in_ptr = self._in_view.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        out_ptr = self.values.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        n_in, n_out_vr, n_out = (
            ctypes.c_size_t(len(in_vrs)),
            ctypes.c_size_t(len(out_vrs)),
            ctypes.c_size_t(len(self.output_names)),
        )
        self._h = ctypes.c_double(self.step_size)
        self._t = ctypes.c_double()  # the step's start time, updated in place: no allocation a step
        if self.fmi_version == 3:
            # (instance, value references, their count, values[, value count]): FMI 3 adds the last
            self._set_args: tuple[object, ...] = (c_in, self._in_vr, n_in, in_ptr, n_in)
            self._get_args: tuple[object, ...] = (c_in, self._out_vr, n_out_vr, out_ptr, n_out)
            self._step_tail = (ctypes.c_bool(True), *self._step_refs)
        else:
            self._set_args = (c_in, self._in_vr, n_in, in_ptr)
            self._get_args = (c_in, self._out_vr, n_out_vr, out_ptr)
            self._step_tail = (ctypes.c_int(1),)
        self._c_component = c_in
        fmi = (self._set, self._do_step, self._get)
        self._set, self._get, self._do_step = _unchecked(self._set), _unchecked(self._get), _unchecked(self._do_step)
        lib = _tick_library(self.path) if c_calls else None
        self.calls: PlantCalls | None = None  # the C path's arguments, when it is taken
        if lib is not None:
            set_fn, step_fn, get_fn = (ctypes.cast(f, ctypes.c_void_p).value for f in fmi)
            self.calls = PlantCalls(
                instance=self._component,
                set=set_fn,
                step=step_fn,
                get=get_fn,
                fmi_version=self.fmi_version,
                in_vr=ctypes.addressof(self._in_vr),
                n_in=len(in_vrs),
                in_values=self._in_view.ctypes.data,
                out_vr=ctypes.addressof(self._out_vr),
                n_out_vr=len(out_vrs),
                out_values=self.values.ctypes.data,
                n_out=len(self.output_names),
                h=self.step_size,
            )
            self._calls_ref = ctypes.byref(self.calls)
            self._lib = lib  # kept loaded while its functions are in use
            self._c_set, self._c_step = _unchecked(lib.plant_set), _unchecked(lib.plant_step)

        self._initialize(parameters or {})

    @staticmethod
    def _buffer(given: np.ndarray | None, n: int, what: str) -> np.ndarray:
        if given is None:
            return np.zeros(n)
        if given.dtype != np.float64 or given.shape != (n,) or not given.flags.c_contiguous:
            raise ValueError(f"{what} must be a contiguous float64 array of {n} values")
        return given

    # --- logging -----------------------------------------------------------------------------
    def _log3(self, env, status, category, message):
        self.messages.append(message.decode(errors="replace"))

    def _log2(self, env, instance, status, category, message):
        self.messages.append(message.decode(errors="replace"))

    def _logged(self) -> str:
        """What the FMU logged since the last failure (it logs nothing else unless debugging)."""
        new, self._reported = self.messages[self._reported :], len(self.messages)
        return "; ".join(new[-3:]) or "no message from the FMU"

    def _fail(self, what: str) -> PlantError:
        return PlantError(f"{self.path.name}: {what} failed: {self._logged()}")

    # --- variables ---------------------------------------------------------------------------
    def _vr(self, name: str, causality: str | None = None) -> int:
        var = self._vars.get(name)
        if var is None:
            raise KeyError(f"{self.path.name} has no variable {name!r}")
        if causality and var.causality != causality:
            raise KeyError(f"{name!r} is a {var.causality}, not an {causality}")
        return var.valueReference

    def _output_vrs(self, names: Sequence[str]) -> list[int]:
        vrs: list[int] = []
        for name in names:
            if self.fmi_version == 2 and name not in self._vars and f"{name}_0" in self._vars:
                i = 0
                while f"{name}_{i}" in self._vars:
                    vrs.append(self._vr(f"{name}_{i}"))
                    i += 1
            else:
                vrs.append(self._vr(name))
        return vrs

    def _set_parameter(self, name: str, value: float) -> None:
        var = self._vars.get(name)
        if var is None or var.causality != "parameter":
            raise KeyError(f"{self.path.name} has no parameter {name!r}")
        try:
            if var.type in ("Int32", "Integer"):
                if float(value) != int(value):
                    raise PlantError(f"parameter {name} expects a whole number, got {value!r}")
                (self.slave.setInt32 if self.fmi_version == 3 else self.slave.setInteger)(
                    [var.valueReference], [int(value)]
                )
            else:
                (self.slave.setFloat64 if self.fmi_version == 3 else self.slave.setReal)(
                    [var.valueReference], [float(value)]
                )
        except PlantError:
            raise
        except Exception:
            raise self._fail(f"setting parameter {name} = {value!r}") from None

    def _initialize(self, parameters: dict[str, float]) -> None:
        try:
            if self.fmi_version == 3:
                self.slave.enterInitializationMode(startTime=self.start_time)
            else:
                self.slave.setupExperiment(startTime=self.start_time)
                self.slave.enterInitializationMode()
            for name, value in parameters.items():
                self._set_parameter(name, value)
            self.slave.exitInitializationMode()
        except PlantError:
            raise
        except Exception:
            raise self._fail("initialization") from None

    # --- the hot path ------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self.start_time + self.tick * self.step_size

    def set_inputs(self, values: Sequence[float] | np.ndarray | None = None) -> None:
        """Send the inputs to the FMU: `values`, or what is in the input buffer already. The
        FMU refuses a value outside the input's range in the model description (PlantError)."""
        if values is not None:
            self._in_view[:] = values
        if self.calls is not None:
            if self._c_set(self._calls_ref):
                raise self._fail("setting inputs")
        elif self._set(*self._set_args):
            raise self._fail("setting inputs")

    def step(self) -> None:
        """doStep to the next communication point, then read the outputs there into `values`
        (a read() before the next set_inputs gives the same numbers) and check them.

        Raises PlantFault when the FMU returns an error status (our FMU checks its whole state
        after every step, and refuses a step it cannot take), or when an output just read is
        not finite (in C, or from Python one dot product of the outputs with zeros: any finite
        values give 0, a NaN or an inf makes it NaN)."""
        t = self.start_time + self.tick * self.step_size  # self.time, without the property call
        if self.calls is not None:
            self.calls.t = t
            failed = self._c_step(self._calls_ref)
            if failed != CALL_STEP:
                self.tick += 1
            if not failed:
                return
            if failed == CALL_STEP:
                raise PlantFault(t, "step_failed", self._logged())
            if failed == CALL_GET:
                raise self._fail("reading outputs")
            raise self._not_finite(t)
        self._t.value = t
        if self._do_step(self._c_component, self._t, self._h, *self._step_tail):
            raise PlantFault(t, "step_failed", self._logged())
        self.tick += 1
        if self._get(*self._get_args):
            raise self._fail("reading outputs")
        if self._dot_values(self._zeros) != 0.0:
            raise self._not_finite(t)

    def _not_finite(self, t: float) -> PlantFault:
        bad = [f"{name} = {v}" for name, v in zip(self.output_names, self.values) if not np.isfinite(v)]
        more = f" and {len(bad) - 5} more" if len(bad) > 5 else ""
        return PlantFault(t, "non_finite_output", f"output not finite after the step: {', '.join(bad[:5])}{more}")

    def read(self) -> np.ndarray:
        """Outputs in `output_names` order, in a buffer reused by the next read. Not checked
        for finiteness (step() checks what it reads)."""
        if self._get(*self._get_args):
            raise self._fail("reading outputs")
        return self.values

    def get(self, name: str) -> float:
        """One value by name (slow path, for tests and set-up)."""
        vr = self._vr(name)
        return (self.slave.getFloat64 if self.fmi_version == 3 else self.slave.getReal)([vr])[0]

    def close(self) -> None:
        try:
            self.slave.terminate()
        finally:
            self.slave.freeInstance()
            shutil.rmtree(self.unzip_dir, ignore_errors=True)

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
