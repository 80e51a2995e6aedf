"""How the bridge reaches its controllers: in the same process, or over Zenoh.

Both implement `Link`, and both give the same numbers bit for bit: values cross as float64
either way, and the controllers run the same code on the same inputs. The loop (bridge/cosim.py)
knows links only through that protocol. Faults on the network are played by `inject_faults`,
which wraps a Zenoh link's receiving side.
"""

from __future__ import annotations

import json
import math
import numbers
import os
import sys
import tempfile
import threading
import time
import traceback
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from operator import itemgetter
from typing import IO, Any, Protocol

import numpy as np
import zenoh

from frobot.bridge.scenario import ControllerSpec, Faults
from frobot.bridge.step_watch import StepOverran, StepWatch
from frobot.controllers import protocol
from frobot.controllers.net import ConfigError, asker, host_name, json_replies, process_text, token_held
from frobot.controllers.protocol import keys
from frobot.controllers.roles import ROLES
from frobot.controllers.sdk import BadOutputs, described, has_step_vector, implementation


class ControllerFault(RuntimeError):
    """A controller left, missed its deadline, or sent values that were rejected."""

    def __init__(self, role: str, kind: str, detail: str, detected_after_s: float):
        super().__init__(f"{role}: {kind}: {detail}")
        self.role, self.kind, self.detail, self.detected_after_s = role, kind, detail, detected_after_s
        self.partial: dict[str, tuple[float, ...]] = {}  # valid replies of this tick gathered before the fault
        self.ends_run = False  # not waited out whatever the policy (kinds in cosim.ENDS_THE_RUN are not either)


class StartError(RuntimeError):
    pass


class RunIdBusy(ConfigError):
    """Another bridge holds the run id: bad input (exit 2), nothing has run."""


def bridge_holding(session: zenoh.Session, run_id: str, timeout: float = 1.0) -> str | None:
    """Who holds the run's bridge token on this network ("host H, pid P"), or None."""
    k = keys(run_id)
    if not token_held(session, k["bridge"], timeout):
        return None
    for info in json_replies(session, f"{k['info']}/plant", timeout):
        return protocol.printable(f"host {info.get('host')!s:.64}, pid {info.get('pid')!s:.16}")
    return "a bridge that does not say where"


@dataclass
class Reply:
    role: str
    tick: int
    values: list[float] | tuple[float, ...]


@dataclass
class LinkStats:
    """What a link counted during a run (summary.json reports it)."""

    rejected: Counter[str] = field(default_factory=Counter)  # category -> count
    rejections: list[dict[str, Any]] = field(default_factory=list)  # the first 1000, with reasons
    injected: Counter[str] = field(default_factory=Counter)  # injected faults that took effect
    resends: int = 0  # inputs sent again for a tick whose reply did not come
    duplicates: int = 0  # replies to a resend for a tick already answered
    controller_rejected: dict[str, dict[str, int]] = field(default_factory=dict)  # what each controller refused

    def reject(self, role: str, tick: int, error: protocol.Rejected) -> None:
        self.rejected[error.category] += 1
        if len(self.rejections) < 1000:
            self.rejections.append({"role": role, "tick": tick, "reason": str(error)})


class Link(Protocol):
    """What the loop needs of a transport. Values are float64 vectors in the role's port order.

    Lockstep uses `exchange` (the whole tick: inputs read from and outputs written to the bus
    given to `wire`), and `send` / `gather` / `wait_alive` / `replay` to recover from a fault.
    Real time uses `send` and `poll`, and `lost` / `is_back` to see controllers leave and come
    back; `changed` says whether one that came back runs what the one that left ran. `send`
    reads the roles' inputs from the bus; `peers` are the roles that share a process with a role
    (they leave and come back together). Every call that waits takes a timeout: nothing blocks
    for ever."""

    transport: str
    stats: LinkStats

    def start(self, timeout: float) -> dict[str, dict[str, Any]]: ...
    def wire(self, bus: np.ndarray, i_in: dict[str, np.ndarray], i_out: dict[str, np.ndarray]) -> None: ...
    def exchange(
        self, due: list[str], tick: int, t: float, timeout: float, meanwhile: Callable[[], None] | None = None
    ) -> None: ...
    def send(self, roles: str | list[str], tick: int, t: float, values=None, *, record: bool = False) -> None: ...
    def gather(self, roles: list[str], tick: int, timeout: float) -> dict[str, tuple[float, ...]]: ...
    def poll(self, tick: int) -> list[Reply]: ...
    def lost(self) -> dict[str, float]: ...
    def is_back(self, role: str) -> bool: ...
    def wait_alive(self, role: str, timeout: float) -> bool: ...
    def changed(self, role: str) -> tuple[str | None, dict[str, Any]]: ...
    def replay(self, role: str) -> int: ...
    def peers(self, role: str) -> list[str]: ...
    def collect_controller_rejections(self) -> None: ...
    def close(self) -> None: ...


def host_groups(controllers: dict[str, ControllerSpec]) -> dict[str, list[str]]:
    """Which roles share a process: host name -> its roles, in the scenario's order. A role
    without a `host` is a host of its own, named by the role."""
    groups: dict[str, list[str]] = {}
    for role, spec in controllers.items():
        groups.setdefault(getattr(spec, "host", None) or role, []).append(role)
    return groups


def _check_reply(stats: LinkStats, role: str, tick: int, values) -> None:
    """A reply's values within its ports' ranges, else a `rejected` fault: the controller itself
    computed them (a message the network garbled does not decode and is only counted)."""
    r = ROLES[role]
    try:
        protocol.check_values(values, r.output_names, r.output_min, r.output_max)
    except protocol.Rejected as e:
        stats.reject(role, tick, e)
        raise ControllerFault(role, "rejected", str(e), 0.0) from None


def _numbers_in_range(stats: LinkStats, role: str, tick: int, values: Sequence[Any]) -> list[float]:
    """The values of a step_vector that failed the range test, as floats when they are numbers
    within their ports' ranges after all; else a `rejected` fault saying why (as its own host)."""
    if not all(isinstance(v, numbers.Real) for v in values):  # (a dict gives its keys)
        raise ControllerFault(role, "rejected", "outputs that are not numbers", 0.0)
    _check_reply(stats, role, tick, values)
    return [float(v) for v in values]


def _differs(role: str, was: dict[str, Any], now: dict[str, Any], session: int) -> str | None:
    """What differs between two info replies of `role` (the host at the start, the one back in
    its place): its implementation, or its parameters with their defaults (pid given ki=4000,
    its default, is pid given none); None when nothing."""
    if now.get("session") != session:
        return f"{role} did not say what it runs within 3 s"
    if now.get("impl") != was.get("impl"):
        return f"{role} runs impl {json.dumps(now.get('impl'))}, not {json.dumps(was.get('impl'))}"
    key = "params_in_effect" if "params_in_effect" in was and "params_in_effect" in now else "params"
    if now.get(key) == was.get(key):
        return None
    new, old = now.get(key) or {}, was.get(key) or {}
    differ = [k for k in sorted(set(new) | set(old)) if new.get(k) != old.get(k)]
    return f"{role} runs " + ", ".join(f"{k}={json.dumps(new.get(k))} (not {json.dumps(old.get(k))})" for k in differ)


def _printable_json(x: Any, depth: int = 4) -> Any:
    """A JSON value a remote process sent, its strings made safe to print and to write
    (protocol.printable); nesting past `depth` is cut ("...")."""
    if isinstance(x, str):
        return protocol.printable(x)
    if depth <= 0 and isinstance(x, (dict, list)):
        return "..."
    if isinstance(x, dict):
        return {protocol.printable(str(k)): _printable_json(v, depth - 1) for k, v in x.items()}
    if isinstance(x, list):
        return [_printable_json(v, depth - 1) for v in x]
    return x


def _picker(indices: list[int]) -> Callable[[memoryview], tuple[float, ...]]:
    """The values at `indices` of the bus's memoryview as one tuple of Python floats: one C call
    (itemgetter) for several."""
    if len(indices) > 1:
        return itemgetter(*indices)
    return lambda view: tuple(view[i] for i in indices)


class InprocLink:
    """Controllers as objects in the bridge's process: no network, for tests and sweeps."""

    transport = "inproc"

    def __init__(
        self,
        controllers: dict[str, ControllerSpec],
        *,
        vectors: bool = True,
        quiet: bool = False,
        faults: Faults | None = None,
    ):
        """vectors: step the controllers that have the SDK's fast path (`step_vector`) through
        it; False steps every one through its dict `step` (the same numbers, slower). quiet: a
        controller that raises is a `crashed` fault without its traceback on stderr.
        faults: the scenario's (default Faults()): a step that takes `reply_timeout` is a
        `deadline` fault once it returns, as a late reply over Zenoh, and under policy `wait`
        recovered; one that goes on past `reply_timeout` (policy stop) or `reply_timeout` +
        `max_wait` (wait) is cut short, which ends the run (bridge/step_watch.py; from start() to
        close()). The controllers are made by start(), as a host makes them on its config."""
        self.specs = controllers
        self.classes = {name: implementation(name, spec.impl) for name, spec in controllers.items()}
        self.params = {name: dict(spec.params) for name, spec in controllers.items()}
        self.controllers: dict[str, Any] = {}
        self.vectors = vectors
        self.quiet = quiet
        self.faults = faults or Faults()
        self.reply_timeout = self.faults.reply_timeout
        self.replies: dict[str, Reply] = {}
        self.stats = LinkStats()
        self.watch = StepWatch(
            {InprocLink.start.__code__, InprocLink.send.__code__, InprocLink.exchange.__code__},
            {__file__, protocol.__file__, "<string>"},  # (the link's helpers; the range tests are eval's)
        )

    def _crashed(self, role: str, e: BaseException) -> ControllerFault:
        """A controller that raised: the fault its own process's host would report, with the
        traceback on stderr as that host prints it (the bridge's own code did not fail). One
        that ran past reply_timeout and was cut short: a `deadline` fault, which ends the run
        (its state is unknown after the cut, and asking it again would step it twice), with
        where it was on stderr."""
        if not self.quiet:
            if isinstance(e, StepOverran):
                print(f"frobot: the {role} controller's step was cut short here:", file=sys.stderr)
            traceback.print_exception(e, file=sys.stderr)
        if isinstance(e, StepOverran):
            fault = ControllerFault(role, "deadline", self._cut_detail(), self._take_late()[1])
            fault.ends_run = True
            return fault
        return ControllerFault(role, "crashed", described(e), 0.0)

    def _take_late(self) -> tuple[str, float, bool]:
        """What the watch saw of the late step, taken from it: (role, s it was seen at least,
        whether it was cut short); ("", 0.0, False) when it saw none."""
        (role, seconds), cut = self.watch.late or ("", 0.0), self.watch.cut
        self.watch.late, self.watch.cut = None, False
        return role, seconds, cut

    def _cut_detail(self) -> str:
        limit = self.reply_timeout + (self.faults.max_wait if self.faults.policy == "wait" else 0.0)
        return (
            f"no reply within {self.reply_timeout:g} s: its step, in the bridge's process, was cut short after "
            f"{limit:g} s (not asked again: its state is unknown)"
        )

    def _late(self, due: list[str], outputs: bool) -> None:
        """After the steps of a tick, one of which the watch saw take reply_timeout or more: the
        deadline fault a reply that late is over Zenoh, its values on the bus (`outputs`) or in
        `replies`, all taken (under policy wait recovered: nothing is asked again). One cut short
        that caught it and returned all the same ends the run (its state is unknown)."""
        role, seconds, cut = self._take_late()
        if cut:
            fault = ControllerFault(role, "deadline", self._cut_detail() + "; it caught StepOverran", seconds)
            fault.ends_run = True
        else:
            detail = (
                f"no reply within {self.reply_timeout:g} s: its step, in the bridge's process, ran {seconds:.3g} s "
                "or longer"  # (the watch's last look at it: it reads the stack a few times per reply_timeout)
            )
            fault = ControllerFault(role, "deadline", detail, seconds)
        if outputs:
            fault.partial = {r: tuple(self._bus[self._i_out[r]]) for r in due}
        raise fault

    def start(self, timeout: float) -> dict[str, dict[str, Any]]:
        """As a host that cannot take its config says so over Zenoh: StartError, which the bridge
        records in summary.json ("did not start: ...")."""
        self.watch.set_limits(timeout, timeout)
        self.watch.start()
        for name, spec in self.specs.items():
            try:  # (its design may fail on the scenario's plant: an LQR without control authority)
                self.controllers[name] = c = self.classes[name](spec.period, **spec.params)
            except StepOverran as e:
                raise StartError(f"controller {name} could not take this run's config within {timeout:g} s") from e
            except (Exception, SystemExit) as e:
                raise StartError(f"controller {name} could not take this run's config: {described(e)}") from e
            try:
                c.reset()
            except StepOverran as e:
                raise StartError(f"controller {name}'s reset did not return within {timeout:g} s") from e
            except (Exception, SystemExit) as e:
                raise StartError(f"controller {name}'s reset raised {described(e)}") from e
        wait = self.faults.max_wait if self.faults.policy == "wait" else 0.0
        self.watch.set_limits(self.reply_timeout, self.reply_timeout + wait)
        host = host_name()  # (FROBOT_HOST where set, as a host process reports it)
        return {
            name: {"host": host, "impl": c.name, "params": self.params[name], "transport": "inproc"}
            for name, c in self.controllers.items()
        }

    def send(self, roles: str | list[str], tick: int, t: float, values=None, *, record: bool = False) -> None:
        """Step each role on its inputs from the bus (or on `values`, for one role)."""
        roles = [roles] if isinstance(roles, str) else roles
        for role in roles:
            r = ROLES[role]
            inputs = values if values is not None else self._bus[self._i_in[role]]
            try:
                out = r.pack_outputs(self.controllers[role].step(t, r.unpack_inputs(inputs.tolist())))
            except BadOutputs as e:
                raise ControllerFault(role, "rejected", str(e), 0.0) from e
            except (Exception, SystemExit, StepOverran) as e:  # (a missing output too: pack says which)
                raise self._crashed(role, e) from e
            _check_reply(self.stats, role, tick, out)
            self.replies[role] = Reply(role, tick, out)
        if self.watch.late is not None:
            self._late(roles, False)

    def peers(self, role: str) -> list[str]:
        return [role]

    def gather(self, roles: list[str], tick: int, timeout: float) -> dict[str, tuple[float, ...]]:
        return {r: tuple(self.replies.pop(r).values) for r in roles if r in self.replies}

    def wire(self, bus: np.ndarray, i_in: dict[str, np.ndarray], i_out: dict[str, np.ndarray]) -> None:
        """Where each role's ports are on the bus (indices from the bridge), for `exchange`: scalar
        inputs by index, array inputs as slices, read and written through a memoryview, whose
        items are Python floats (numpy's item access costs twice as much)."""
        # (numpy's stubs give ndarray __buffer__ only from Python 3.12 on; it has the protocol)
        self._bus, self._view = bus, memoryview(bus)  # type: ignore[arg-type]
        self._i_in, self._i_out = i_in, i_out
        self._wiring = {}
        self._vector_wiring: dict[str, tuple] = {}
        for role, controller in self.controllers.items():
            r = ROLES[role]
            if self.vectors and has_step_vector(controller):
                pick = _picker([int(i) for i in i_in[role]])
                outputs = [int(i) for i in i_out[role]]
                in_range = protocol.range_test(r.output_min, r.output_max)
                self._vector_wiring[role] = (controller.step_vector, pick, outputs, in_range)
                continue
            scalars: list[tuple[str, int]] = []
            arrays: list[tuple[str, slice | np.ndarray]] = []
            k = 0
            for port in r.inputs:
                idx = [int(i) for i in i_in[role][k : k + port.size]]
                k += port.size
                if port.size == 1:
                    scalars.append((port.name, idx[0]))
                elif idx == list(range(idx[0], idx[0] + port.size)):
                    arrays.append((port.name, slice(idx[0], idx[0] + port.size)))
                else:
                    arrays.append((port.name, np.array(idx)))
            self._wiring[role] = (
                controller.step,
                scalars,
                arrays,
                r.pack_outputs,
                tuple(zip(r.output_min, r.output_max)),
                [int(i) for i in i_out[role]],
            )

    def exchange(
        self, due: list[str], tick: int, t: float, timeout: float, meanwhile: Callable[[], None] | None = None
    ) -> None:
        """The lockstep exchange of one tick in one go (the hot path of sweeps): each due
        controller steps on its inputs read straight from the bus, and its outputs, checked as
        a remote reply would be, go straight back into it. (Nothing is awaited here: `meanwhile`
        is left to the caller.)"""
        bus, view, vector_wiring = self._bus, self._view, self._vector_wiring
        for role in due:
            if role in vector_wiring:
                step_vector, pick, outputs, in_range = vector_wiring[role]
                try:
                    values = step_vector(t, pick(view))
                except BadOutputs as e:  # (a step_vector that packs a dict itself)
                    raise ControllerFault(role, "rejected", str(e), 0.0) from e
                except (Exception, SystemExit, StepOverran) as e:
                    raise self._crashed(role, e) from e
                try:
                    count = len(values)
                except TypeError:
                    detail = f"step_vector returned a {type(values).__name__}"
                    raise ControllerFault(role, "rejected", detail, 0.0) from None
                if count != len(outputs):
                    detail = f"step_vector returned {len(values)} values, expected {len(outputs)}"
                    raise ControllerFault(role, "rejected", detail, 0.0)
                try:
                    ok = in_range(values)  # every value within its port's range (NaN is not)
                except Exception:  # (not numbers: a str, or a dict's keys)
                    ok = False
                if not ok:  # say why, or go on with them as floats
                    values = _numbers_in_range(self.stats, role, tick, values)
                try:
                    for i, v in zip(outputs, values):
                        view[i] = v  # a float64 view takes floats
                except TypeError:  # an int, say: as the dict path's float()
                    for i, v in zip(outputs, values):
                        view[i] = float(v)  # type: ignore[call-overload]  # typeshed says int
                continue
            step, scalars, arrays, pack, bounds, outputs = self._wiring[role]
            inputs = {name: view[i] for name, i in scalars}
            for name, where in arrays:
                inputs[name] = bus[where].copy()  # the controller may keep it; the bus changes
            try:
                values = pack(step(t, inputs))
            except BadOutputs as e:
                raise ControllerFault(role, "rejected", str(e), 0.0) from e
            except (Exception, SystemExit, StepOverran) as e:  # (a missing output too: pack says which)
                raise self._crashed(role, e) from e
            for v, (lo, hi) in zip(values, bounds):
                if not lo <= v <= hi:
                    _check_reply(self.stats, role, tick, values)
            for i, v in zip(outputs, values):
                view[i] = v  # type: ignore[call-overload]  # a float64 view takes floats; typeshed says int
        if self.watch.late is not None:  # (a step took reply_timeout or more)
            self._late(due, True)

    def poll(self, tick: int) -> list[Reply]:
        out = list(self.replies.values())
        self.replies.clear()
        return out

    def lost(self) -> dict[str, float]:
        return {}

    def is_back(self, role: str) -> bool:
        return True

    def wait_alive(self, role: str, timeout: float) -> bool:
        return True

    def changed(self, role: str) -> tuple[str | None, dict[str, Any]]:
        return None, {}

    def replay(self, role: str) -> int:
        return 0

    def collect_controller_rejections(self) -> None:
        pass  # what reaches an object in this process is the bridge's own: nothing to reject

    def close(self) -> None:
        self.watch.stop()


class InputHistory:
    """Every input message a host answered (lockstep) or was sent (real time), for a restarted
    one to replay: the messages as they went, so keeping one costs a list append. Kept in
    unlinked temporary files, not in memory: a figure-8 run sends about 100 kB of inputs per
    simulated second, which would otherwise grow the bridge by 0.4 GB an hour (and their offsets,
    8 bytes a message, by 33 MB an hour at the motor's 1 kHz). Messages gather until 64 kB
    before they are written."""

    BUFFER_BYTES = 65536

    def __init__(self) -> None:
        self._written = 0  # messages in the file
        self._buffer: list[bytes] = []
        self._buffered = 0
        self._size = 0  # bytes in the file
        self._file = tempfile.TemporaryFile(prefix="frobot-history-")
        self._offsets = tempfile.TemporaryFile(prefix="frobot-history-offsets-")  # int64 each

    def __len__(self) -> int:
        return self._written + len(self._buffer)

    def append(self, message: bytes) -> None:
        """Once per exchange, after the reply: kept in the buffer, which `spare` writes."""
        self._buffer.append(message)
        self._buffered += len(message)

    def spare(self) -> None:
        """Write the buffer once it holds BUFFER_BYTES: called while the bridge waits for the
        controllers (after its puts), so the write is not on the tick's path."""
        if self._buffered >= self.BUFFER_BYTES:
            self._flush()

    def _flush(self) -> None:
        if not self._buffer:
            return
        sizes = np.fromiter(map(len, self._buffer), dtype=np.int64, count=len(self._buffer))
        starts = self._size + np.cumsum(sizes) - sizes
        self._file.write(b"".join(self._buffer))
        self._offsets.write(starts.tobytes())
        self._size += int(sizes.sum())
        self._written += len(self._buffer)
        self._buffer.clear()
        self._buffered = 0

    def rows(self, due: Callable[[int], _Due], role: str, cycle: int = 0) -> np.ndarray:
        """The rows (tick, time, inputs...) of `role` in the messages so far, in order (`due`:
        the roles due at a tick, as the messages were made; `cycle`: its period in ticks, 0 if
        none is known). Read in bulk with numpy: a real-time replay holds the clock meanwhile, and
        an hour of a host's messages is a million of them."""
        self._flush()
        buf, starts = self._read(self._file, np.uint8), self._read(self._offsets, np.int64)
        width = 2 + ROLES[role].input_size
        if len(starts) == 0:
            return np.empty((0, width))
        at = starts[:, None] + protocol.PREFIX.size + np.arange(16)  # tick (u8), time (f8)
        tail = np.ascontiguousarray(buf[at])
        ticks, times = tail[:, :8].view("<u8").ravel(), tail[:, 8:].view("<f8").ravel()
        # the role's slice of each message follows from the roles due at its tick
        keys = ticks % cycle if 0 < cycle <= 100_000 else ticks
        unique, which = np.unique(keys, return_inverse=True)
        span = np.full((len(unique), 2), -1, dtype=np.int64)
        for j, key in enumerate(unique.tolist()):
            for r, a, b in due(int(key)).ins:
                if r == role:
                    span[j] = (a, b)
        a = span[which, 0]
        mine = np.flatnonzero(a >= 0)
        out = np.empty((len(mine), width))
        out[:, 0], out[:, 1] = ticks[mine], times[mine]
        values = starts[mine] + protocol.HEADER.size + 8 * a[mine]
        n = width - 2
        raw = np.ascontiguousarray(buf[values[:, None] + np.arange(8 * n)])
        out[:, 2:] = raw.view("<f8").reshape(len(mine), n)
        return out

    @staticmethod
    def _read(file: IO[bytes], dtype: type) -> np.ndarray:
        file.flush()
        file.seek(0)
        out: np.ndarray = np.frombuffer(file.read(), dtype=dtype)
        file.seek(0, os.SEEK_END)
        return out

    def close(self) -> None:
        self._file.close()
        self._offsets.close()


# A reply or input subscriber's queue, in messages. Small: zenoh-python's FIFO costs more CPU per
# message with a big one (measured side by side on the raw round trip: about 30 us more per side
# and message with 4096 than with 64, 5 pairs of runs in 6); when it is full, the link waits.
FIFO = 64


class _Channel:
    """A role's reply subscriber, as bytes."""

    def __init__(self, handler):
        self.handler = handler

    def recv(self) -> bytes:
        return self.handler.recv().payload.to_bytes()

    def try_recv(self) -> bytes | None:
        sample = self.handler.try_recv()
        return None if sample is None else sample.payload.to_bytes()

    def undeclare(self) -> None:
        self.handler.undeclare()


@dataclass
class _Due:
    """What one host is sent and answers at a tick: its roles due then, in the host's order."""

    roles: list[str]
    i_in: np.ndarray  # bus indices of their inputs, one after the other (the message's values)
    i_out: np.ndarray  # bus indices of their outputs (the reply's values)
    n_out: int
    ins: list[tuple[str, int, int]]  # (role, start, end) of each role's inputs in the message
    outs: list[tuple[str, int, int]]  # (role, start, end) of each role's outputs in the reply
    bounds: tuple[tuple[float, float], ...]  # every output's [min, max], in the reply's order
    i_in_list: list[int] = field(default_factory=list)  # i_in and i_out as Python ints
    i_out_list: list[int] = field(default_factory=list)
    i_in_bytes: bytes = field(init=False)  # i_in and i_out as int64 bytes, for the C codec
    i_out_bytes: bytes = field(init=False)
    bounds_bytes: bytes = field(init=False)  # bounds as float64 bytes (lo, hi per output), for Codec.apply
    pick: Callable[[memoryview], tuple[float, ...]] = field(init=False)  # the inputs from the bus's view
    gathered: np.ndarray = field(init=False)  # where many inputs are gathered from the bus
    byte_runs: list[slice] = field(init=False)  # the inputs as byte ranges of the bus, in order
    in_range: Callable[[Sequence[float]], bool] = field(init=False)  # the reply's values within bounds

    def __post_init__(self) -> None:
        self.i_in_list, self.i_out_list = [int(i) for i in self.i_in], [int(i) for i in self.i_out]
        self.i_in_bytes = np.asarray(self.i_in_list, dtype=np.int64).tobytes()
        self.i_out_bytes = np.asarray(self.i_out_list, dtype=np.int64).tobytes()
        self.bounds_bytes = np.asarray(self.bounds, dtype="<f8").reshape(-1).tobytes()
        self.pick = _picker(self.i_in_list)
        self.gathered = np.empty(len(self.i_in_list))
        self.byte_runs = []
        for i in self.i_in_list:  # consecutive indices, one range
            if self.byte_runs and self.byte_runs[-1].stop == 8 * i:
                self.byte_runs[-1] = slice(self.byte_runs[-1].start, 8 * i + 8)
            else:
                self.byte_runs.append(slice(8 * i, 8 * i + 8))
        self.in_range = protocol.range_test([a for a, _ in self.bounds], [b for _, b in self.bounds])


class _Host:
    """One controller process as the bridge sees it: its roles (in order), their periods, its
    keys, and what it is due at each tick (cached over the hyperperiod)."""

    def __init__(self, name: str, roles: list[str], periods: list[int]):
        self.name, self.roles, self.periods = name, roles, periods
        self.cycle = math.lcm(*periods)
        self._due: dict[int, _Due] = {}
        self.i_in: dict[str, np.ndarray] = {}
        self.i_out: dict[str, np.ndarray] = {}
        self.history = InputHistory()  # the inputs it answered (lockstep) or was sent (real time)
        self.sent: tuple[int, bytes] | None = None  # the tick and message last sent, and when
        self.sent_at = 0.0
        self.answered: tuple[int | None, bytes] = (None, b"")  # the tick it last answered, and how

    def wire(self, i_in: dict[str, np.ndarray], i_out: dict[str, np.ndarray]) -> None:
        self.i_in, self.i_out = i_in, i_out
        self._due.clear()

    def due(self, tick: int) -> _Due:
        key = tick % self.cycle if self.cycle <= 100_000 else tick
        d = self._due.get(key)
        if d is None:
            roles = [r for r, p in zip(self.roles, self.periods) if tick % p == 0]
            ins, outs, a, b = [], [], 0, 0
            for r in roles:
                ins.append((r, a, a + ROLES[r].input_size))
                outs.append((r, b, b + len(ROLES[r].outputs)))
                a, b = ins[-1][2], outs[-1][2]
            empty = np.zeros(0, dtype=int)
            d = _Due(
                roles,
                np.concatenate([self.i_in[r] for r in roles]) if roles and self.i_in else empty,
                np.concatenate([self.i_out[r] for r in roles]) if roles and self.i_out else empty,
                b,
                ins,
                outs,
                tuple(pair for r in roles for pair in zip(ROLES[r].output_min, ROLES[r].output_max)),
            )
            if self.cycle <= 100_000:
                self._due[key] = d
        return d


class ZenohLink:
    """Controllers in other processes (or hosts), reached through a Zenoh session.

    A controller host is one process serving one role or several (the scenario's
    `controllers.<role>.host`). Per host due at a tick, one put of the inputs of all its due
    roles, and one reply with all their outputs; each host's replies arrive on a FIFO
    subscriber of its own, on the exact key (a wildcard subscription costs zenoh-python some
    10-20 us a message). Every role holds a liveliness token of its own (a host's go together).
    A liveliness subscriber and a watchdog thread wake the waiting bridge (a sample local to
    this session, on the key of the host it waits for, carrying a random token) when a
    controller leaves or is late, so it never blocks forever.
    """

    transport = "zenoh"
    RESEND_AFTER = 0.1  # s without a reply before the inputs of the tick are sent again
    STALL = 0.5  # s: a watchdog's 20 ms sleep that took longer was this process not running
    SETTLE = 3.0  # s the start waits for one of two processes answering for a role to stop
    ASK_WAIT = 2.0  # s an info query at the start waits for its last answer

    def __init__(
        self,
        session: zenoh.Session,
        run_id: str,
        controllers: dict[str, ControllerSpec],
        scenario_step: float,
        *,
        realtime: bool = False,
        priority: int = 0,
        endpoints: Sequence[str] = (),
        announce: bool = False,
    ):
        """priority: the SCHED_FIFO priority the controllers take in a real-time run (0: none;
        controllers/scheduling.py); endpoints: where controllers reach this bridge (for the
        commands it prints while it waits for them); announce: print them at once and every few
        seconds until all are there.
        Raises RunIdBusy when another bridge holds the run id on this network."""
        self.session, self.run_id, self.specs = session, run_id, controllers
        self.endpoints, self.announce = list(endpoints), announce
        # set by whoever started the controllers (frobot run): called with the roles not yet
        # there while start() waits; raises StartError when one of them cannot come any more
        self.check_start: Callable[[list[str]], None] | None = None
        self.k = keys(run_id)
        self.run_field = protocol.run_id_field(run_id)
        holder = bridge_holding(session, run_id)
        if holder is not None:
            raise RunIdBusy(
                f"run id {run_id!r} is held by a live bridge ({holder}): stop it, or give this run another --run-id"
            )
        self.session_nonce = protocol.new_session()  # this bridge run's, in every message
        self.stats = LinkStats()
        self.alive: set[str] = set()
        self.left: dict[str, float] = {}  # role -> monotonic time its token went
        self._lock = threading.Lock()
        self.waiting_since: float | None = None
        # wall s this process did not run (SIGSTOP, a suspended VM), which a lockstep reply's
        # deadline does not count: the reply waits in the socket meanwhile (the watchdog's)
        self.stalled_s = 0.0
        self._stalled_before = 0.0  # stalled_s when the wait for the replies began
        self.started: dict[str, dict[str, Any]] = {}  # each role's info at the start
        self.serving: dict[str, dict[str, Any]] = {}  # each role's info now (a restart's after it)
        self._said_served: set[str] = set()  # roles a second process asked for (said once)
        self.timeout = 5.0
        self._closing = False
        groups = host_groups(controllers)
        self.hosts = {
            name: _Host(name, roles, [max(1, controllers[r].period_ticks) for r in roles])
            for name, roles in groups.items()
        }
        self.host_of = {r: h for h in self.hosts.values() for r in h.roles}
        self.codec = protocol.Codec(protocol.INPUTS, protocol.COMMAND, self.run_field, self.session_nonce)
        self._plans: dict[tuple[str, ...], list[_Host]] = {}
        # each tick's (host, what it is due) for the roles due, over the hosts' hyperperiod
        self._cycle = math.lcm(*(h.cycle for h in self.hosts.values()))
        self._due_plans: dict[tuple[tuple[str, ...], int], list[tuple[_Host, _Due]]] = {}
        self._bytes: memoryview | None = None  # the bus's bytes, set by wire
        self._c_bus: memoryview | None = None  # the same, where the C codec is built (controllers/_codec.c)

        self.publishers = {h: session.declare_publisher(f"{self.k['in']}/{h}", express=True) for h in self.hosts}
        self.replies: dict[str, _Channel | FaultyChannel] = {
            h: _Channel(session.declare_subscriber(f"{self.k['cmd']}/{h}", zenoh.handlers.FifoChannel(FIFO)))
            for h in self.hosts
        }
        self._wakers = {
            h: session.declare_publisher(f"{self.k['cmd']}/{h}", allowed_destination=zenoh.Locality.SESSION_LOCAL)
            for h in self.hosts
        }
        self._waiting_for: str | None = None  # the host whose reply channel gather blocks on
        self._wake_token = os.urandom(16)  # a wake's payload: no remote sender can pass for one
        self._config = {
            r: json.dumps(
                {
                    "run_id": run_id,
                    "role": r,
                    "impl": s.impl,
                    "period": s.period,
                    "params": s.params,
                    "step": scenario_step,
                    "session": self.session_nonce,
                    "realtime": realtime,
                    "priority": priority if realtime else 0,
                    "host": self.host_of[r].name,
                    "host_roles": self.host_of[r].roles,
                }
            )
            for r, s in controllers.items()
        }
        # held for the whole run: the controllers end when it goes, a second bridge sees it
        self.bridge_token = session.liveliness().declare_token(self.k["bridge"])
        self._info = json.dumps(
            {
                "host": host_name(),
                "pid": os.getpid(),
                "session": self.session_nonce,
            }
        )
        self.info_queryable = session.declare_queryable(
            f"{self.k['info']}/plant", lambda q: q.reply(q.key_expr, self._info)
        )
        self.queryable = session.declare_queryable(f"{self.k['config']}/*", self._answer_config)
        self.liveliness = session.liveliness().declare_subscriber(
            f"{self.k['alive']}/*", self._on_liveliness, history=True
        )
        self._watchdog = threading.Thread(target=self._watch, name="frobot-watchdog", daemon=True)
        self._watchdog.start()

    # --- callbacks (zenoh threads: never block) ----------------------------------------------
    def _answer_config(self, query: zenoh.Query) -> None:
        role = str(query.key_expr).rsplit("/", 1)[-1]
        if role in self._config:
            query.reply(query.key_expr, self._served_by(role, str(query.parameters)) or self._config[role])

    def _served_by(self, role: str, asked_by: str) -> str | None:
        """Once the run has started, while `role`'s token is held: its config marked `served_by`
        the process serving it, which a second process for the role takes as a refusal (host.py:
        fetch_config). Unrefused, it would hold the role's token too, so that the first one's
        going is never seen, and its restart never replayed. None otherwise. asked_by: the
        query's parameters, who asks (frobot.controllers.net.asker): the one serving asks too (a
        message of another session makes it look for a new bridge run), and is not said to be a
        second."""
        if not self.started:
            return None
        with self._lock:
            if role not in self.alive:
                return None  # (gone: a restarted one is welcome)
        who = {k: self.serving.get(role, {}).get(k) for k in ("host", "pid", "impl")}
        if role not in self._said_served and asked_by != asker(str(who["host"]), who["pid"]):
            self._said_served.add(role)
            print(
                f"  a second process asked to serve {role} while {process_text(who)} serves it: refused",
                file=sys.stderr,
                flush=True,
            )
        return json.dumps({**json.loads(self._config[role]), "served_by": who})

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        role = str(sample.key_expr).rsplit("/", 1)[-1]
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self.alive.add(role)
                self.left.pop(role, None)
            else:
                self.alive.discard(role)
                self.left[role] = time.monotonic()
        self._wake()

    def _wake(self) -> None:
        host = self._waiting_for
        if host is not None and not self._closing:
            self._wakers[host].put(self._wake_token)

    def _watch(self) -> None:
        last = time.monotonic()
        while not self._closing:
            time.sleep(0.02)
            now = time.monotonic()
            if now - last > self.STALL:  # (counted before the wake below, which judges the deadline)
                self.stalled_s += now - last - 0.02
            last = now
            since = self.waiting_since
            if since is not None and time.monotonic() - since > self.RESEND_AFTER:
                self._wake()

    # --- start ----------------------------------------------------------------------------
    def _start_commands(self, missing: list[str]) -> str:
        connect = " ".join(f"--connect {e}" for e in self.endpoints) or "--connect <bridge endpoint>"
        hosts = [h for h in self.hosts.values() if set(h.roles) & set(missing)]
        return "; ".join(
            f"frobot controller {','.join(h.roles)} --impl {','.join(self.specs[r].impl for r in h.roles)} "
            f"--run-id {self.run_id} {connect}"
            for h in hosts
        )

    def start(self, timeout: float) -> dict[str, dict[str, Any]]:
        """Wait until every controller of the scenario is alive; returns where each runs."""
        started = time.monotonic()
        deadline, said = started + timeout, None
        while True:
            with self._lock:
                missing = sorted(set(self.specs) - self.alive)
            if not missing:
                break
            self._raise_refusal()
            if self.check_start is not None:
                try:
                    self.check_start(missing)
                except StartError:  # a host that refused our config says why, then exits: its why wins
                    time.sleep(0.2)
                    self._raise_refusal()
                    raise
            now = time.monotonic()
            if now > deadline:
                raise StartError(
                    f"timed out after {timeout:g} s waiting for controller(s) {', '.join(missing)} "
                    f"on run {self.run_id!r} (start them with: {self._start_commands(missing)})"
                )
            if self.announce and (said is None or now - said >= 5.0):
                said = now
                print(
                    f"  waiting for {', '.join(missing)} ({now - started:.0f} of {timeout:g} s); start "
                    f"{'each' if len(missing) > 1 else 'it'} with: {self._start_commands(missing)}",
                    file=sys.stderr,
                    flush=True,
                )
            time.sleep(0.01)
        deadline = time.monotonic() + 3.0  # for a --stay host to take this run's config, for them all
        info = {}
        for role in self.specs:
            settle, said, contested, clean = time.monotonic() + self.SETTLE, False, False, 0
            while True:
                repliers: dict[tuple[str, str], dict[str, Any]] = {}
                info[role] = self._info_of(role, deadline, repliers)
                contested = contested or len(repliers) > 1
                clean = clean + 1 if len(repliers) <= 1 else 0
                # of two that answered, one gone is one not heard twice running (a stalled one may
                # miss an ask)
                if not contested or clean >= 2 or time.monotonic() >= settle:
                    break
                # two that took the config together: the later one stops once it has seen the
                # other (controllers/host.py: _alone), which takes it about a second at most
                if self.announce and not said and len(repliers) > 1:
                    said = True
                    print(
                        f"  {len(repliers)} processes answer for {role}: "
                        f"waiting up to {self.SETTLE:g} s for one to stop",
                        file=sys.stderr,
                        flush=True,
                    )
                time.sleep(0.1)
            if len(repliers) > 1:  # (a --stay one of a run before, one started twice: which would serve?)
                listed = ", ".join(
                    f"{process_text(r)}{' (took this run)' if r.get('session') == self.session_nonce else ''}"
                    for r in repliers.values()
                )
                raise StartError(
                    f"{len(repliers)} processes answer for {role} on run {self.run_id!r}: {listed}; stop the ones "
                    "you did not mean (a `--stay` controller of a run before, or one started twice) and run again"
                )
        # serving first: a config query between the two would find the run started and not know by whom
        self.serving = {role: dict(i) for role, i in info.items()}
        self.started = {role: dict(i) for role, i in info.items()}  # what a restarted host must run too
        # drop anything that arrived before the start (stale or foreign messages)
        for channel in self.replies.values():
            while channel.try_recv() is not None:
                pass
        return info

    def _raise_refusal(self) -> None:
        """StartError when a host said it cannot take our config (an ERROR "refused", before its
        token or in place of its info); what else has come is dropped, as at the start."""
        for h in self.hosts.values():
            for _, role, report in self._error_reports(h, 0):
                if report["kind"] != "refused":  # (a host reports the others while it runs)
                    why = f"an error report of kind {report['kind']} before the start"
                    self.stats.reject(h.name, 0, protocol.Rejected("malformed", why))
                    continue
                who = f"controller {role}{self._of_host(role)}"
                raise StartError(f"{who} could not take this run's config: {report['detail']}")

    def _info_of(
        self, role: str, deadline: float, repliers: dict[tuple[str, str], dict[str, Any]] | None = None
    ) -> dict[str, Any]:
        """`role`'s info reply, once it is of this bridge run (its `session`): a `--stay` host
        keeps its liveliness token between runs, and answers for the run before until it has
        fetched our config (it polls every 0.1 s; or our first message). Past `deadline` the last
        reply, marked `stale`, or "?" when none came. A reply of this run wins over others (a
        second replier on the key). `repliers`: every process that answered, by host and pid."""
        info: dict[str, Any] = {"host": "?", "impl": "?", "transport": "zenoh"}
        while True:
            # an ask ends with its last answer: this long only for a process answering late, which
            # is there all the same (past `deadline` too: a second replier must not go unseen)
            for got in json_replies(self.session, f"{self.k['info']}/{role}", self.ASK_WAIT):
                if repliers is not None:
                    repliers[(str(got.get("host")), str(got.get("pid")))] = got
                if info.get("session") != self.session_nonce:
                    info = {**_printable_json(got), "transport": "zenoh"}
            if info.get("session") == self.session_nonce:
                return info
            self._raise_refusal()  # (a --stay host that cannot take this run's config)
            if time.monotonic() >= deadline:
                if "session" in info:
                    info["stale"] = "the host had not taken this run's config yet: this is of the run before"
                return info
            time.sleep(0.05)

    # --- the exchange ----------------------------------------------------------------------
    def wire(self, bus: np.ndarray, i_in: dict[str, np.ndarray], i_out: dict[str, np.ndarray]) -> None:
        self._bus, self._i_in, self._i_out = bus, i_in, i_out
        self._view = memoryview(bus)  # type: ignore[arg-type]  # (numpy's stubs before Python 3.12)
        # its bytes, for many inputs at once: the message's doubles are little-endian, as the bus's here
        little = sys.byteorder == "little" and bus.dtype == np.float64 and bus.flags.c_contiguous
        self._bytes = self._view.cast("B") if little else None
        self._c_bus = self._bytes if protocol.C_CODEC else None  # the C codec reads inputs, writes replies there
        self._apply = self.codec.apply if self._c_bus is not None else None  # a valid reply into the bus
        self._due_plans.clear()
        for h in self.hosts.values():
            h.wire(i_in, i_out)

    def _hosts(self, roles: list[str] | tuple[str, ...]) -> list[_Host]:
        """The hosts of `roles`, each once, in the order of their first role."""
        key = tuple(roles)
        hosts = self._plans.get(key)
        if hosts is None:
            hosts = self._plans[key] = list({self.host_of[r].name: self.host_of[r] for r in roles}.values())
        return hosts

    def peers(self, role: str) -> list[str]:
        return list(self.host_of[role].roles)

    @property
    def history(self) -> dict[str, InputHistory]:
        """Each host's replay history, by host name (each host holds its own)."""
        return {name: h.history for name, h in self.hosts.items()}

    def exchange(
        self, due: list[str], tick: int, t: float, timeout: float, meanwhile: Callable[[], None] | None = None
    ) -> None:
        """The lockstep exchange of one tick: each host due sent its roles' inputs from the bus,
        its replies' values written back into it. meanwhile(): work the bridge does once the
        inputs are sent, while the controllers compute (it writes the last logged row then)."""
        key = (tuple(due), tick % self._cycle)
        due_hosts = self._due_plans.get(key)
        if due_hosts is None:
            due_hosts = [(h, h.due(tick)) for h in self._hosts(due)]
            if self._cycle <= 100_000:
                self._due_plans[key] = due_hosts
        now = time.monotonic()
        for h, d in due_hosts:
            self._send(h, d, tick, t, None, False, now)
        for h, _ in due_hosts:
            h.history.spare()
        if meanwhile is not None:
            meanwhile()
        view, c_bus, scatter = self._view, self._c_bus, protocol.scatter
        # the reply deadline runs from here: the work done meanwhile is not the controllers' time
        for (_, d), values in zip(due_hosts, self._gather(due_hosts, tick, timeout, c_bus)):
            if values is None:  # (in the bus already: Codec.apply)
                continue
            if c_bus is not None and scatter is not None:  # (scatter is there where c_bus is)
                scatter(c_bus, d.i_out_bytes, values)
            elif d.n_out <= 16:
                for i, v in zip(d.i_out_list, values):
                    view[i] = v  # type: ignore[call-overload]  # a float64 view takes floats
            else:
                self._bus[d.i_out] = values

    def _send(
        self, h: _Host, d: _Due, tick: int, t: float, values=None, record: bool = False, now: float | None = None
    ) -> None:
        if values is not None:
            message = self.codec.encode(tick, t, values)
        elif self._c_bus is not None:  # the inputs' bytes from the bus, in C
            message = self.codec.encode_from(tick, t, self._c_bus, d.i_in_bytes)
        elif len(d.i_in_list) <= 16:  # a few inputs through the memoryview (Python floats)
            message = self.codec.encode(tick, t, d.pick(self._view))
        elif self._bytes is not None:  # many (the CCD's pixels): their bytes, range by range
            message = self.codec.encode_runs(tick, t, len(d.i_in_list), self._bytes, d.byte_runs)
        else:  # (a big-endian machine: gathered, and converted, by numpy)
            message = self.codec.encode_array(tick, t, np.take(self._bus, d.i_in, out=d.gathered))
        h.sent = (tick, message)
        h.sent_at = time.monotonic() if now is None else now
        if record:
            h.history.append(message)
        self.publishers[h.name].put(message)
        if record:
            h.history.spare()

    def send(self, roles: str | list[str], tick: int, t: float, values=None, *, record: bool = False) -> None:
        """The inputs for `tick` to the hosts of `roles` (every role of a host due then), from
        the bus; `values`: the inputs of one role that is a host of its own. record: keep the
        message for a replay now (real time, where no reply is waited for); in lockstep it is
        kept when its reply comes."""
        roles = [roles] if isinstance(roles, str) else roles
        if values is not None:
            (h,) = self._hosts(roles)
            assert h.roles == roles, "values for one role alone, a host of its own"
            self._send(h, h.due(tick), tick, t, np.asarray(values).tolist(), record)
            return
        for h in self._hosts(roles):
            self._send(h, h.due(tick), tick, t, None, record)

    def replay(self, role: str) -> int:
        """Send a restarted controller every input its predecessor answered; returns how many."""
        h = self.host_of[role]
        rows = h.history.rows(h.due, role, h.cycle)
        parts = protocol.encode_replay(self.run_field, self.session_nonce, rows, h.roles.index(role))
        for part in parts:  # blocking: never dropped
            self.session.put(f"{self.k['in']}/{h.name}", part, congestion_control=zenoh.CongestionControl.BLOCK)
        return len(rows)

    def _check_lost(self, pending: set[str], started: float, tick: int) -> None:
        with self._lock:
            lost = [(r, self.left[r]) for r in sorted(pending) if r in self.left]
        if lost:
            role, when = lost[0]
            seen_after = max(0.0, time.monotonic() - started)  # (not counting the wait for its last word)
            self._last_word(self.host_of[role], tick)
            raise ControllerFault(role, "left", f"liveliness token dropped{self._of_host(role)}", seen_after)
        if time.monotonic() - started - (self.stalled_s - self._stalled_before) > self.timeout:
            role = sorted(pending)[0]
            raise ControllerFault(
                role, "deadline", f"no valid reply within {self.timeout:g} s{self._of_host(role)}", self.timeout
            )

    def _slow_decode(self, h: _Host, payload: bytes) -> tuple[int, float, tuple[float, ...]]:
        """A reply off the codec's fast path: decoded (Rejected says what is wrong), or the host's
        ERROR report raised as the fault it reports (its controller raised, or gave outputs that
        are not its ports'; the host exits after it)."""
        if protocol.kind_of(payload) != protocol.ERROR:
            return self.codec.decode(payload)
        raise self._reported_fault(*self._error_report(h, payload))

    def _error_report(self, h: _Host, payload: bytes) -> tuple[int, str, dict[str, str]]:
        """(tick, role, report) of host `h`'s ERROR message; the role one of the host's (its first
        when the report names another). Rejected when not an error report of this run."""
        tick, report = protocol.decode_error(payload, run_id=self.run_field, session=self.session_nonce)
        return tick, report["role"] if report["role"] in h.roles else h.roles[0], report

    def _error_reports(self, h: _Host, tick: int) -> Iterator[tuple[int, str, dict[str, str]]]:
        """Host `h`'s ERROR messages waiting in its channel (others rejected and counted), which
        is emptied: what else is there is of a host that is gone or not started (every fault is
        followed by a replay or a resend, answered from the host's cache)."""
        channel = self.replies[h.name]
        while (payload := channel.try_recv()) is not None:
            if protocol.kind_of(payload) == protocol.ERROR:
                try:
                    yield self._error_report(h, payload)
                except protocol.Rejected as e:
                    self.stats.reject(h.name, tick, e)

    def _reported_fault(self, tick: int, role: str, report: dict[str, str]) -> ControllerFault:
        """The fault a host's ERROR reports, as the bridge records it."""
        detail = f"{report['detail']} (tick {tick}; reported by its host{self._of_host(role)})"
        return ControllerFault(role, report["kind"], detail, 0.0)

    LAST_WORD_WAIT = 0.2  # s: how long a lockstep run waits for a gone host's ERROR

    def _last_word(self, h: _Host, tick: int) -> None:
        """A host that left after saying why (an ERROR before its token went): raise that fault
        rather than `left`. The token's drop may come before the ERROR put just before it (they
        travel apart), so the host's channel is read for LAST_WORD_WAIT; only lockstep comes
        here, where nothing waits on the clock."""
        until = time.monotonic() + self.LAST_WORD_WAIT
        while True:
            for report in self._error_reports(h, tick):
                raise self._reported_fault(*report)
            if time.monotonic() >= until:
                return
            time.sleep(0.005)

    def _of_host(self, role: str) -> str:
        h = self.host_of[role]
        return f" (host {h.name}: {', '.join(h.roles)})" if len(h.roles) > 1 else ""

    def _resend(self, pending: list[tuple[_Host, _Due]], tick: int) -> None:
        """Ask again for the tick: a message lost on a reconnecting link costs 0.1 s, not a fault.
        Controllers answer a repeated tick from their cache, so nothing is computed twice."""
        now = time.monotonic()
        for h, _ in pending:
            if h.sent is not None and h.sent[0] == tick and now - h.sent_at >= self.RESEND_AFTER:
                self.publishers[h.name].put(h.sent[1])
                h.sent_at = now
                self.stats.resends += 1

    def _valid(self, d: _Due, tick: int, values: tuple[float, ...]) -> None:
        """Rejected when the count is not that of the roles due at `tick`; a `rejected` fault of
        the role whose value is out of its port's range."""
        if len(values) != d.n_out or not d.roles:
            raise protocol.Rejected("count", f"{len(values)} values, expected {d.n_out} (the roles due at {tick})")
        for v, (lo, hi) in zip(values, d.bounds):
            if not lo <= v <= hi:
                for role, a, b in d.outs:
                    _check_reply(self.stats, role, tick, values[a:b])

    def gather(self, roles: list[str], tick: int, timeout: float) -> dict[str, tuple[float, ...]]:
        """Block until every role in `roles` has replied validly for `tick` (see _gather)."""
        due_hosts = [(h, h.due(tick)) for h in self._hosts(roles)]
        out = {}
        for (_, d), values in zip(due_hosts, self._gather(due_hosts, tick, timeout)):
            assert values is not None  # (without `into`, every host's values)
            for role, a, b in d.outs:
                out[role] = values[a:b]
        for h, _ in due_hosts:  # (its messages kept, as exchange does while it waits)
            h.history.spare()
        return out

    def _gather(
        self, hosts: list[tuple[_Host, _Due]], tick: int, timeout: float, into: memoryview | None = None
    ) -> list[tuple[float, ...] | None]:
        """Block until every host in `hosts` has replied validly for `tick` (their values, in
        order), reading each host's channel in turn (all are needed, so the order does not
        matter). `into`: the bus's bytes, where the last host's valid reply is written at once,
        its values None then (Codec.apply, in C: decoded, checked and scattered in one call; the
        last, so that no reply is in the bus before every host has answered: a fault resends the
        tick's inputs from it). The echo of a resend for a tick already answered is a duplicate
        (counted apart), but a different command for that tick is an `integrity` fault: someone
        else speaks for the host (on a plain network anyone can; docs/security.md). Any other reply for another
        tick is rejected (a stale, replayed or foreign one). A reply for the tick whose values
        are out of range is a `rejected` fault of the role whose value it is: the controller
        computed it, asking again gives the same. A fault carries the valid replies gathered
        before it, by role."""
        self.timeout = timeout
        got: list[tuple[float, ...] | None] = []
        started = time.monotonic()
        self.waiting_since, self._stalled_before = started, self.stalled_s
        stats, wake, fast, slow = self.stats, self._wake_token, self.codec.fast, self._slow_decode
        apply, last = (self._apply if into is not None else None), len(hosts) - 1
        try:
            for i, (h, d) in enumerate(hosts):
                recv = self.replies[h.name].recv
                self._waiting_for = h.name
                in_range, n_out = d.in_range, d.n_out
                apply_here = apply if i == last and d.roles else None
                while True:
                    if self.left:
                        self._check_lost({r for _, dd in hosts[i:] for r in dd.roles}, started, tick)
                    payload = recv()
                    if payload == wake:  # a controller left, or the reply is late
                        self._check_lost({r for _, dd in hosts[i:] for r in dd.roles}, started, tick)
                        self._resend(hosts[i:], tick)
                        continue
                    if payload is None:  # lost on the way (an injected drop)
                        continue
                    try:
                        values: tuple[float, ...] | None = None  # (stays None: Codec.apply put them in the bus)
                        if apply_here is None or not apply_here(payload, tick, d.bounds_bytes, into, d.i_out_bytes):
                            reply_tick, _, values = fast(payload) or slow(h, payload)
                            if reply_tick != tick:
                                if reply_tick != h.answered[0]:
                                    self._other_tick(h, reply_tick, values)
                                elif payload != h.answered[1]:
                                    raise ControllerFault(
                                        h.roles[0],
                                        "integrity",
                                        f"two different commands for tick {reply_tick}: another sender speaks for "
                                        f"{'this role' if len(h.roles) == 1 else 'host ' + h.name}",
                                        0.0,
                                    )
                                else:
                                    stats.duplicates += 1  # the echo of a resend
                                continue
                            # every value within its port's range (NaN is not), else _valid says
                            # what is wrong: bad values for this tick are a fault
                            if len(values) != n_out or not d.roles or not in_range(values):
                                self._valid(d, tick, values)
                        got.append(values)
                        h.history.append(h.sent[1])  # type: ignore[index]  # sent before
                        h.answered = (tick, payload)
                        break
                    except protocol.Rejected as e:
                        stats.reject(h.name, tick, e)
        except ControllerFault as fault:
            fault.partial = {
                role: values[a:b] for (_, d), values in zip(hosts, got) if values is not None for role, a, b in d.outs
            }  # (None: the last host's, applied; nothing comes after it)
            raise
        finally:
            self.waiting_since = None
            self._waiting_for = None
        return got

    def _other_tick(self, h: _Host, reply_tick: int, values: tuple[float, ...]) -> None:
        """A reply for a tick not asked for: Rejected, as what is wrong with it first."""
        d = h.due(reply_tick)
        if len(values) != d.n_out or not d.roles:
            raise protocol.Rejected("count", f"{len(values)} values for tick {reply_tick}, expected {d.n_out}")
        for role, a, b in d.outs:
            r = ROLES[role]
            protocol.check_values(values[a:b], r.output_names, r.output_min, r.output_max)
        raise protocol.Rejected("tick", f"reply for tick {reply_tick}, not the tick asked for")

    def lost(self) -> dict[str, float]:
        with self._lock:
            return dict(self.left)

    def collect_controller_rejections(self, timeout: float = 1.0) -> None:
        """Ask each host what it rejected in this bridge run (its info reply, when of our
        session) into stats.controller_rejected, by host name (a host of one role is named by
        its role)."""
        for h in self.hosts.values():
            for got in json_replies(self.session, f"{self.k['info']}/{h.roles[0]}", timeout):
                counts = got.get("rejected", {}) if got.get("session") == self.session_nonce else {}
                if isinstance(counts, dict) and counts:
                    self.stats.controller_rejected[h.name] = {
                        protocol.printable(str(k)): int(v) for k, v in counts.items() if isinstance(v, int)
                    }

    def is_back(self, role: str) -> bool:
        """Every role of `role`'s host has a liveliness token again and the host's input
        subscriber is known here (a put before that would be dropped)."""
        h = self.host_of[role]
        with self._lock:
            back = all(r in self.alive for r in h.roles)
        # a MatchingStatus (the stubs say bool, and bool() of it is always True)
        return back and bool(self.publishers[h.name].matching_status.matching)  # type: ignore[attr-defined]

    def changed(self, role: str) -> tuple[str | None, dict[str, Any]]:
        """Whether the host of `role`, back after it left, runs what the host that started the
        run ran: (what differs: a role's implementation or parameters, or its info not given
        within 3 s; None when nothing), and its info for `role` (its pid, its host). The replay
        gives the numbers of a run without the fault only when it is the same controller."""
        deadline, why, mine = time.monotonic() + 3.0, None, {}
        for r in self.host_of[role].roles:
            was, now = self.started.get(r, {}), self._info_of(r, deadline)
            self.serving[r] = now
            if r == role:
                mine = now
            if why is None and was.get("session") == self.session_nonce:  # (else nothing to compare with)
                why = _differs(r, was, now, self.session_nonce)
        return why, mine

    def wait_alive(self, role: str, timeout: float) -> bool:
        """Block until `role` is back (a restarted controller), at most `timeout` s."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.is_back(role):
                return True
            time.sleep(0.001)
        return False

    def poll(self, tick: int) -> list[Reply]:
        """Real time: every reply that has arrived, decoded and split by role, without waiting.
        Values are not range-checked here: the loop does it for the replies it applies."""
        out = []
        for name, channel in self.replies.items():
            h = self.hosts[name]
            while (payload := channel.try_recv()) is not None:
                if payload == self._wake_token:
                    continue
                try:
                    reply_tick, _, values = self.codec.fast(payload) or self._slow_decode(h, payload)
                    d = h.due(reply_tick)
                    if len(values) != d.n_out or not d.roles:
                        raise protocol.Rejected("count", f"{len(values)} values, expected {d.n_out}")
                except protocol.Rejected as e:
                    self.stats.reject(name, tick, e)
                    continue
                out += [Reply(role, reply_tick, values[a:b]) for role, a, b in d.outs]
        return out

    def close(self) -> None:
        """Tell the controllers the run is over (the bridge's token goes), then undeclare."""
        self._closing = True
        self.bridge_token.undeclare()
        self.info_queryable.undeclare()
        self.liveliness.undeclare()
        self.queryable.undeclare()
        for channel in self.replies.values():
            channel.undeclare()
        for history in self.history.values():
            history.close()


# --- injected network faults -------------------------------------------------------------------


@dataclass
class Drop:
    """The next `count` commands from tick `first` on are lost."""

    first: int
    count: int = 1


@dataclass
class Corrupt:
    """The next `count` commands from tick `first` on arrive with a flipped byte in the header
    and one in the values (they cannot decode)."""

    first: int
    count: int = 1


@dataclass
class Delay:
    """Every command for ticks in [first, until) arrives `seconds` late."""

    first: int
    until: int
    seconds: float


Injection = Drop | Corrupt | Delay


class FaultyChannel:
    """A reply channel as a faulty network delivers it. Which command a fault hits is decided by
    the tick the command carries, so it does not depend on timing. `recv` (lockstep) returns None
    for a lost command and holds a delayed one back until its time has come, passing the wakes
    that come meanwhile; `try_recv` (real time) holds it back too, and the bridge does not stop
    for it."""

    def __init__(
        self,
        inner: _Channel,
        injections: list[Injection],
        stats: LinkStats,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.inner, self.injections, self.stats, self.clock = inner, injections, stats, clock
        self._held: list[tuple[float, bytes]] = []

    def _deliver(self, payload: bytes) -> tuple[bytes | None, float]:
        """(the payload as delivered or None when lost, the delay it takes)."""
        tick = protocol.tick_of(payload)
        if tick is None:  # not a command (a wake, garbage): passes as it is
            return payload, 0.0
        for inj in self.injections:
            if tick < inj.first:
                continue
            if isinstance(inj, Delay):
                if tick < inj.until:
                    self.stats.injected["delay"] += 1
                    return payload, inj.seconds
                continue
            if inj.count <= 0:
                continue
            inj.count -= 1
            if isinstance(inj, Drop):
                self.stats.injected["drop"] += 1
                return None, 0.0
            self.stats.injected["corrupt"] += 1
            corrupted = bytearray(payload)
            corrupted[len(corrupted) // 2] ^= 0xFF  # a flipped byte in the values
            corrupted[0] ^= 0xFF  # and in the header: it cannot decode
            return bytes(corrupted), 0.0
        return payload, 0.0

    def recv(self) -> bytes | None:
        """Blocking, as the channel's: the next payload due (a delayed command once its delay is
        over), None for a lost command. While a command is held, whatever else arrives passes
        (the watchdog's wake of a late reply): the delay holds the command, not the reader, so
        a delay past `faults.reply_timeout` is a deadline fault, as on a slow network."""
        while True:
            payload = self.try_recv()
            if payload is not None:
                return payload
            if self._held:  # (zenoh's channel has no receive with a timeout: a wake is seen within 1 ms)
                time.sleep(min(0.001, max(0.0, min(due for due, _ in self._held) - self.clock())))
                continue
            payload, delay = self._deliver(self.inner.recv())  # nothing held: block
            if payload is None or not delay:
                return payload
            self._held.append((self.clock() + delay, payload))

    def try_recv(self) -> bytes | None:
        now = self.clock()
        while (raw := self.inner.try_recv()) is not None:
            payload, delay = self._deliver(raw)
            if payload is not None:
                self._held.append((now + delay, payload))
        for i, (due, payload) in enumerate(self._held):
            if due <= now:
                del self._held[i]
                return payload
        return None

    def undeclare(self) -> None:
        self.inner.undeclare()


def inject_faults(link: ZenohLink, injections: dict[str, list[Injection]]) -> None:
    """Play a faulty network on the commands of each role in `injections` (on the bridge's
    receiving side: the controller computes and sends as usual). A role that shares a host
    with others: on the host's commands, which carry them all."""
    plans: dict[str, list[Injection]] = {}
    for role, plan in injections.items():
        if plan:
            plans.setdefault(link.host_of[role].name, []).extend(plan)
    for host, plan in plans.items():
        channel = link.replies[host]
        assert isinstance(channel, _Channel), "faults are played once, on the subscriber's channel"
        link.replies[host] = FaultyChannel(channel, plan, link.stats)
