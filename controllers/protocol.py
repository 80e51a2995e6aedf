"""The wire format and key space between the bridge and the controllers (both sides import it).

Every message is a fixed header plus float64 values in the order of the role's ports:

    magic b"FB" | version u8 | kind u8 | run id (32 bytes, UTF-8, NUL padded) | session u64 |
    tick u64 | simulated time f64 | value count u16 | count x f64       (little endian)

The session is a random 64-bit nonce that each bridge run picks (and gives each controller in
its config reply): a message of another bridge run on the same run id is told apart
(`Rejected("session")`), and a controller that sees a new one knows a new bridge took over.

`INPUTS` go from the bridge to one controller host (`frobot/<run>/in/<host>`), `COMMAND` from the
host back (`frobot/<run>/cmd/<host>`). A host is one process serving one role or several (its
name is the role's for a host of one role); its messages carry the values of every role of it
due at the tick, in the host's role order (the bridge's config reply gives the order and each
role's period, so both ends know which roles are due at a tick: no list in the message). For a
host of one role this is one role's ports, as ever. `REPLAY` (same key as INPUTS) brings a
restarted controller to the state it had: the same header with tick = number of rows, count =
values per row and time = the role's index in its host (0 for a host of one role), then the rows
(tick, time, inputs...) of every input message that role was sent; it comes in parts of at most
`MAX_MESSAGE_BYTES` (Zenoh's low-latency transport does not fragment), the first `REPLAY` (the
role resets), the others `REPLAY_MORE`. `ERROR` (same key as COMMAND) is a host's last word when
one of its controllers raised or answered with the wrong number of values, or when it cannot take
the bridge's config ("refused"): the header (count 0) and a JSON body naming the role, the fault
kind and the exception; the host then exits, and the bridge records that fault instead of a
`left` (or, before the start, says why the run did not start). Binary, not JSON: encoding is
one struct call, about 1 us, which matters at 1 kHz. A receiver checks everything and raises
`Rejected` with a category, so bad messages are counted by kind and never applied.
"""

from __future__ import annotations

import json
import math
import operator
import os
import secrets
import struct
import sys
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

import numpy as np

try:  # controllers/_codec.c, built when the package is installed where a C compiler is
    from frobot.controllers import _codec as _c_codec
except ImportError:  # (a big-endian machine, no compiler): the struct code below, the same bytes
    _c_codec = None  # type: ignore[assignment]
C_FUNCTIONS = ("fast", "fast_finite", "encode", "encode_from", "scatter", "apply")
if _c_codec is not None and not all(hasattr(_c_codec, f) for f in C_FUNCTIONS):
    _c_codec = None  # type: ignore[assignment]  # built from an older _codec.c (pip install -e . again)
# FROBOT_PURE_PYTHON=1: the struct code even where the C codec is built (to compare the two)
C_CODEC = _c_codec is not None and os.environ.get("FROBOT_PURE_PYTHON") != "1"
# bus[indices] = values in C (bus: a writable buffer of doubles, indices: int64 bytes): the
# bridge puts a reply's values into its bus with it where C_CODEC
scatter: Callable[[Any, bytes, Sequence[float]], None] | None = _c_codec.scatter if C_CODEC else None

MAGIC = b"FB"
VERSION = 2
INPUTS, COMMAND, REPLAY, REPLAY_MORE, ERROR = 1, 2, 3, 4, 5
ERROR_KINDS = ("crashed", "rejected", "refused")  # what an ERROR may report (refused: at its start)
ERROR_DETAIL_CHARS = 2000
MAX_MESSAGE_BYTES = 30000  # every message stays below this (see frobot.controllers.net: no fragmentation)
HEADER = struct.Struct("<2sBB32sQQdH")
RUN_ID_BYTES = 32


class Rejected(ValueError):
    """A message that must not be applied. `category` is one of: malformed, version, kind,
    run_id, session, tick, count, non_finite, range (and, in a controller, empty, oversize,
    replay)."""

    def __init__(self, category: str, detail: str):
        super().__init__(f"{category}: {detail}")
        self.category = category


def run_id_field(run_id: str) -> bytes:
    raw = run_id.encode()
    if len(raw) > RUN_ID_BYTES:
        raise ValueError(f"run id {run_id!r} is longer than {RUN_ID_BYTES} bytes")
    return raw.ljust(RUN_ID_BYTES, b"\0")


_BODIES: dict[int, struct.Struct] = {}


def _body(count: int) -> struct.Struct:
    """Header and `count` values in one precompiled struct: one pack or unpack per message."""
    st = _BODIES.get(count)
    if st is None:
        st = _BODIES[count] = struct.Struct(HEADER.format + f"{count}d")
    return st


def new_session() -> int:
    """A bridge run's session nonce: random, never 0 (0 is no session)."""
    return secrets.randbits(64) or 1


def encode(
    kind: int, run_id: bytes, session: int, tick: int, time: float, values: Sequence[float] | np.ndarray
) -> bytes:
    """run_id: the padded field from `run_id_field` (computed once per run); session: the
    bridge run's nonce."""
    if isinstance(values, np.ndarray):
        values = values.tolist()
    return _body(len(values)).pack(MAGIC, VERSION, kind, run_id, session, tick, time, len(values), *values)


def _header(data: bytes) -> tuple:
    if len(data) < HEADER.size:
        raise Rejected("malformed", f"{len(data)} bytes, shorter than the {HEADER.size}-byte header")
    return HEADER.unpack_from(data)


def decode(
    data: bytes, *, kind: int, run_id: bytes, session: int, count: int | None
) -> tuple[int, float, tuple[float, ...]]:
    """Check the header against what the receiver expects; returns (tick, time, values).
    count None: any count the length agrees with (a host's message, whose count depends on the
    tick: the receiver checks it against the roles due then)."""
    magic, version, got_kind, got_run, got_session, tick, time, n = _header(data)
    if magic != MAGIC:
        raise Rejected("malformed", "not a FroBot message (bad magic)")
    if version != VERSION:
        raise Rejected("version", f"schema version {version}, expected {VERSION}")
    if got_kind != kind:
        raise Rejected("kind", f"message kind {got_kind}, expected {kind}")
    if got_run != run_id:
        raise Rejected("run_id", f"run id {got_run.rstrip(bytes(1))!r} is not this run")
    if got_session != session:
        raise Rejected("session", f"session {got_session:#x}, this run's is {session:#x}")
    if (count is not None and n != count) or len(data) != HEADER.size + 8 * n:
        raise Rejected("count", f"{n} values in {len(data)} bytes, expected {count} values")
    if not math.isfinite(time):
        raise Rejected("non_finite", "simulated time is not finite")
    return tick, time, _body(n).unpack(data)[8:]


def json_of(data: bytes | str) -> Any:
    """A JSON value received from the network: ValueError for anything that is not one, a
    nesting too deep for the parser included (json raises RecursionError for that)."""
    try:
        return json.loads(data)
    except RecursionError:
        raise ValueError("JSON nested too deeply") from None


def printable(text: str) -> str:
    """`text` from the network made safe to print and to write as UTF-8: a lone surrogate
    becomes '?', a control character (an ANSI escape, a newline, a NUL) its escape."""
    text = text.encode("utf-8", "replace").decode("utf-8")
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


def encode_error(run_id: bytes, session: int, tick: int, time: float, role: str, kind: str, detail: str) -> bytes:
    """A host's report that `role`'s controller failed at `tick`: kind "crashed" (it raised),
    "rejected" (its outputs were not its ports') or "refused" (the host could not take the
    bridge's config); detail cut to ERROR_DETAIL_CHARS."""
    assert kind in ERROR_KINDS, kind
    body = json.dumps({"role": role, "kind": kind, "detail": detail[:ERROR_DETAIL_CHARS]}).encode()
    return HEADER.pack(MAGIC, VERSION, ERROR, run_id, session, tick, time, 0) + body


def _checked_header(data: bytes, kinds: tuple[int, ...], run_id: bytes, session: int, what: str) -> tuple:
    """(tick, time, count) of a message of one of `kinds`, this run and session; Rejected
    otherwise, `what` (e.g. "a replay") naming it."""
    magic, version, kind, got_run, got_session, tick, time, n = _header(data)
    if magic != MAGIC or kind not in kinds:
        raise Rejected("malformed", f"not {what}")
    if version != VERSION:
        raise Rejected("version", f"schema version {version}, expected {VERSION}")
    if got_run != run_id:
        raise Rejected("run_id", f"{what} of another run")
    if got_session != session:
        raise Rejected("session", f"{what} of session {got_session:#x}, this run's is {session:#x}")
    return tick, time, n


def decode_error(data: bytes, *, run_id: bytes, session: int) -> tuple[int, dict[str, str]]:
    """(tick, {"role", "kind", "detail"}) of an ERROR message of this run and session; Rejected
    otherwise."""
    tick, _, n = _checked_header(data, (ERROR,), run_id, session, "an error report")
    if n != 0:
        raise Rejected("malformed", f"an error report with {n} values")
    try:
        report = json_of(data[HEADER.size :])
    except ValueError:
        report = None
    if (
        not isinstance(report, dict)
        or report.get("kind") not in ERROR_KINDS
        or not all(isinstance(report.get(k), str) for k in ("role", "detail"))
    ):
        raise Rejected("malformed", "an error report without a role, a fault kind and a detail")
    return tick, {k: printable(report[k])[:ERROR_DETAIL_CHARS] for k in ("role", "kind", "detail")}


PREFIX = struct.Struct("<2sBB32sQ")  # what is the same in every message of one kind, run and session
TAIL = struct.Struct("<QdH")  # tick, time, count
_VALUES: dict[int, struct.Struct] = {}
_COUNT = struct.Struct("<QdH")  # tick, time, count: what comes before a message's values


class Codec:
    """The hot path of one end of a run: encode what it sends (`send_kind`) and check what it
    receives (`receive_kind`) for one run id and session. A received message's fixed part
    (magic, version, kind, run id, session: 44 bytes) is checked with one bytes comparison; one
    that differs goes through `decode`, which says what is wrong (Rejected). Same checks as
    `decode` with count None, about a third of its cost. Where the C codec is built (C_CODEC),
    `fast`, `fast_finite`, `encode`, `encode_from` and `apply` are its functions (0.1 us against
    0.5 us warm, and fewer cache misses just after a message wakes the process); the methods
    below are the reference, the same bytes and values (tests/test_protocol.py)."""

    def __init__(self, send_kind: int, receive_kind: int, run_id: bytes, session: int):
        self.send_kind, self.receive_kind, self.run_id, self.session = send_kind, receive_kind, run_id, session
        self.send_prefix = PREFIX.pack(MAGIC, VERSION, send_kind, run_id, session)
        self.receive_prefix = PREFIX.pack(MAGIC, VERSION, receive_kind, run_id, session)
        if C_CODEC:
            assert _c_codec is not None
            self.fast = partial(_c_codec.fast, self.receive_prefix)  # type: ignore[method-assign]
            self.encode = partial(_c_codec.encode, self.send_prefix)  # type: ignore[method-assign]
            self.encode_from = partial(_c_codec.encode_from, self.send_prefix)  # type: ignore[method-assign]
            self.fast_finite = partial(_c_codec.fast_finite, self.receive_prefix)  # type: ignore[method-assign]
            self.apply = partial(_c_codec.apply, self.receive_prefix)  # type: ignore[method-assign]

    def encode(self, tick: int, time: float, values: Sequence[float]) -> bytes:
        n = len(values)
        st = _VALUES.get(n)
        if st is None:
            st = _VALUES[n] = struct.Struct(f"<QdH{n}d")
        return self.send_prefix + st.pack(tick, time, n, *values)

    def encode_from(self, tick: int, time: float, bus: Any, indices: bytes) -> bytes:
        """`encode` of the values of `bus` (a buffer of float64: the bridge's bus, or its bytes)
        at `indices` (int64 bytes): a host's inputs, taken from the bus in one call. IndexError
        for an index outside it."""
        at = np.frombuffer(indices, dtype=np.int64)
        values = np.frombuffer(bus, dtype=np.float64)
        if len(at) and (at.min() < 0 or at.max() >= len(values)):
            raise IndexError("an index beyond the bus")
        return Codec.encode(self, tick, time, values[at].tolist())

    def encode_array(self, tick: int, time: float, values: np.ndarray) -> bytes:
        """`encode` of a float64 array: its bytes as they are, no Python float made (the
        steering role's 128 CCD pixels gathered from the bus: 2.8 us against 7.2 us by a list)."""
        return self.send_prefix + _COUNT.pack(tick, time, len(values)) + values.astype("<f8", copy=False).tobytes()

    def encode_runs(self, tick: int, time: float, count: int, memory: memoryview, runs: Sequence[slice]) -> bytes:
        """`encode` of `count` float64 values lying in `memory` (bytes of little-endian doubles)
        at the byte ranges `runs`, in order: their bytes joined, no array made (a host of four
        roles, 144 values in 8 runs on the bus: 1.6 us against 3.1 us gathered by numpy)."""
        return b"".join([self.send_prefix, _COUNT.pack(tick, time, count), *[memory[r] for r in runs]])

    def decode(self, data: bytes) -> tuple[int, float, tuple[float, ...]]:
        """(tick, time, values); Rejected as `decode` says."""
        got = self.fast(data)
        if got is None:
            return decode(data, kind=self.receive_kind, run_id=self.run_id, session=self.session, count=None)
        return got

    def fast(self, data: bytes) -> tuple[int, float, tuple[float, ...]] | None:
        """(tick, time, values) of a message whose fixed part and length are right and whose
        time is finite; None for any other (`decode` says what is wrong with it)."""
        if data[:44] != self.receive_prefix:
            return None
        n = len(data)
        st = _BY_LENGTH.get(n)
        if st is None:
            if n < HEADER.size or (n - HEADER.size) % 8 or n > MAX_MESSAGE_BYTES:
                return None
            st = _BY_LENGTH[n] = struct.Struct(f"<44xQdH{(n - HEADER.size) // 8}d")
        got = st.unpack(data)
        if got[2] != (n - HEADER.size) >> 3 or not math.isfinite(got[1]):
            return None
        return got[0], got[1], got[3:]

    def fast_finite(self, data: bytes) -> tuple[int, float, tuple[float, ...]] | None:
        """`fast`, and None too when a value is not finite (a host's inputs: the check is then done)."""
        got = Codec.fast(self, data)
        if got is None or (total := sum(got[2])) - total != 0.0 and not all(map(math.isfinite, got[2])):
            return None
        return got

    def apply(self, data: bytes, tick: int, bounds: bytes, bus: Any, indices: bytes) -> bool:
        """The bridge's lockstep reply in one call: True when `data` is a reply `fast` takes,
        for `tick`, with one value per index of `indices` (int64 bytes), each within its [lo, hi]
        (`bounds`: float64 bytes, lo and hi per value; a NaN is in no range): its values are then
        written to bus[indices] (bus: a writable buffer of float64). False, nothing written, for
        any other message (the caller's checks say what is wrong with it). TypeError unless data,
        bounds and indices are bytes and tick an integer (numpy's too)."""
        if not (isinstance(data, bytes) and isinstance(bounds, bytes) and isinstance(indices, bytes)):
            raise TypeError("apply(data: bytes, tick: int, bounds: bytes, bus, indices: bytes)")
        at = np.frombuffer(indices, dtype=np.int64)
        lo_hi = np.frombuffer(bounds, dtype="<f8")
        if len(lo_hi) != 2 * len(at):
            raise ValueError("indices of int64 and bounds of two float64 per index")
        tick = operator.index(tick)
        got = Codec.fast(self, data)
        if got is None or got[0] != tick or len(got[2]) != len(at):
            return False
        if not all(a <= v <= b for v, a, b in zip(got[2], lo_hi[0::2].tolist(), lo_hi[1::2].tolist())):
            return False
        values = np.frombuffer(bus, dtype=np.float64)
        if not values.flags.writeable:
            raise BufferError("a bus it may not write")
        if len(at) and (at.min() < 0 or at.max() >= len(values)):
            raise IndexError("an index beyond the bus (of float64)")
        values[at] = got[2]
        return True


_BY_LENGTH: dict[int, struct.Struct] = {}


def check_values(values: Sequence[float], names: Sequence[str], lo: Sequence[float], hi: Sequence[float]) -> None:
    """Every value finite and within [lo, hi] of its port, else Rejected naming the port.
    (A NaN fails every comparison, so `lo <= v <= hi` is False for it too.)"""
    for v, name, a, b in zip(values, names, lo, hi):
        if not a <= v <= b:
            try:
                shown = f"{float(v):g}"  # (a Fraction has no :g)
                finite = math.isfinite(v)
            except OverflowError:  # an int past a float's range: out of range too
                shown, finite = f"an integer of {int(v).bit_length()} bits", True
            if not finite:
                raise Rejected("non_finite", f"{name} is not finite")
            raise Rejected("range", f"{name} = {shown} outside [{_bound(a)}, {_bound(b)}]")


def _bound(x: float) -> str:
    """A port's bound as it says it: ±inf where unbounded (Role's ±float max)."""
    return f"{x:g}" if abs(x) < sys.float_info.max else ("inf" if x > 0 else "-inf")


def range_test(lo: Sequence[float], hi: Sequence[float]) -> Callable[[Sequence[float]], bool]:
    """A test that each of len(lo) values is within [lo, hi] of its port (a NaN is not), for a
    sequence the caller knows has that many. Up to 32 values, the comparisons are written out
    (as dataclasses writes its methods: source text, the bounds passed as names, not as text):
    0.2 us against 0.5 us by two C loops of map for a motor's two, 0.44 against 0.86 us for a
    host's ten; more values, those two loops."""
    lo, hi = tuple(lo), tuple(hi)
    if len(lo) > 32:
        return lambda v: all(map(operator.le, lo, v)) and all(map(operator.le, v, hi))
    bounds = {f"lo{i}": float(a) for i, a in enumerate(lo)} | {f"hi{i}": float(b) for i, b in enumerate(hi)}
    test = " and ".join(f"lo{i} <= v[{i}] <= hi{i}" for i in range(len(lo))) or "True"
    return eval(f"lambda v: {test}", bounds)  # (our own text: names and indices only)


def encode_replay(run_id: bytes, session: int, rows: np.ndarray, index: int = 0) -> list[bytes]:
    """rows: (n, 2 + inputs) float64, each (tick, time, inputs...), of the role at `index` in its
    host. Returns the messages: a REPLAY, then as many REPLAY_MORE as it takes to keep each
    under MAX_MESSAGE_BYTES."""
    rows = np.ascontiguousarray(rows, dtype="<f8")
    per_part = max(1, (MAX_MESSAGE_BYTES - HEADER.size) // (8 * max(1, rows.shape[1])))
    parts = [rows[i : i + per_part] for i in range(0, len(rows), per_part)] or [rows]
    return [
        HEADER.pack(
            MAGIC, VERSION, REPLAY if i == 0 else REPLAY_MORE, run_id, session, len(part), float(index), rows.shape[1]
        )
        + part.tobytes()
        for i, part in enumerate(parts)
    ]


def decode_replay(data: bytes, *, run_id: bytes, session: int, width: int) -> np.ndarray:
    """The rows of a REPLAY or REPLAY_MORE message (tick field = number of rows, count = width)."""
    rows, _, cols = _checked_header(data, (REPLAY, REPLAY_MORE), run_id, session, "a replay")
    if cols != width or len(data) != HEADER.size + 8 * rows * cols:
        raise Rejected("count", f"replay of {rows} x {cols} values in {len(data)} bytes, expected width {width}")
    return np.frombuffer(data, dtype="<f8", offset=HEADER.size).reshape(rows, cols)


def replay_index(data: bytes) -> float | None:
    """The role's index in its host a replay message is for (its time field; None when short)."""
    return HEADER.unpack_from(data)[6] if len(data) >= HEADER.size else None


def kind_of(data: bytes) -> int | None:
    """The message kind, without checking anything else (None when too short)."""
    return data[3] if len(data) >= HEADER.size else None


def session_of(data: bytes) -> int | None:
    """The session field of a message (None when shorter than the header): what a controller
    looks at, after `decode` said `Rejected("session")`, to tell a new bridge run from an old one."""
    return HEADER.unpack_from(data)[4] if len(data) >= HEADER.size else None


def tick_of(data: bytes) -> int | None:
    """The tick a message carries, without checking anything else (None when not one of ours)."""
    if len(data) < HEADER.size or data[:2] != MAGIC:
        return None
    return HEADER.unpack_from(data)[5]


def keys(run_id: str) -> dict[str, str]:
    """The key space of one run: everything lives under frobot/<run-id>/."""
    base = f"frobot/{run_id}"
    return {
        "base": base,
        "in": f"{base}/in",
        "cmd": f"{base}/cmd",
        "alive": f"{base}/alive",
        "config": f"{base}/config",
        "info": f"{base}/info",
        "bridge": f"{base}/bridge",
    }
