"""The wire format between the bridge and the controllers.

Every message is a fixed header plus float64 values:

    magic b"FB" | version u8 | kind u8 | roles u8 | run id (32 bytes, UTF-8, NUL padded) |
    tick u64 | simulated time f64 | value count u16 | count x f64       (little endian)

`roles` is a bit set of roles (bit i: the i-th role of `controllers.roles.ROLES`). `INPUTS` go
from the bridge to the roles due at a tick in one message, on `frobot/<run>/in/<role>/<role>...`
(the due roles in bit order), with the inputs of each role in the set one after the other in
bit order; every controller subscribes to `frobot/<run>/in/**/<its role>/**` and reads its own
part, so a tick costs one put however many controllers are due. `COMMAND` goes from one role
back (`frobot/<run>/cmd/<role>`, `roles` its own bit). `REPLAY` (on `in/<role>`) brings a
restarted controller to the state it had: the same header with tick = number of rows and count =
values per row, then the rows (tick, time, inputs...) of every input message it was sent.
Binary, not JSON: encoding is one struct call, about 1 us, which matters at 1 kHz. A receiver
checks everything and raises `Rejected` with a category, so bad messages are counted by kind and
never applied.
"""
from __future__ import annotations

import math
import struct
from typing import Sequence

import numpy as np

MAGIC = b"FB"
VERSION = 2
INPUTS, COMMAND, REPLAY = 1, 2, 3
HEADER = struct.Struct("<2sBBB32sQdH")
RUN_ID_BYTES = 32


class Rejected(ValueError):
    """A message that must not be applied. `category` is one of: malformed, version, kind,
    roles, run_id, tick, count, non_finite, range."""

    def __init__(self, category: str, detail: str):
        super().__init__(f"{category}: {detail}")
        self.category = category


def run_id_field(run_id: str) -> bytes:
    raw = run_id.encode()
    if len(raw) > RUN_ID_BYTES:
        raise ValueError(f"run id {run_id!r} is longer than {RUN_ID_BYTES} bytes")
    return raw.ljust(RUN_ID_BYTES, b"\0")


_BODIES: dict[int, struct.Struct] = {}
_VALUES: dict[int, struct.Struct] = {}


def _body(count: int) -> struct.Struct:
    """Header and `count` values in one precompiled struct: one pack or unpack per message."""
    st = _BODIES.get(count)
    if st is None:
        st = _BODIES[count] = struct.Struct(HEADER.format + f"{count}d")
    return st


def _values(count: int) -> struct.Struct:
    st = _VALUES.get(count)
    if st is None:
        st = _VALUES[count] = struct.Struct(f"<{count}d")
    return st


def encode(kind: int, run_id: bytes, tick: int, time: float, values: Sequence[float], roles: int = 0) -> bytes:
    """run_id: the padded field from `run_id_field` (computed once per run); roles: the bit set."""
    if isinstance(values, np.ndarray):
        values = values.tolist()
    return _body(len(values)).pack(MAGIC, VERSION, kind, roles, run_id, tick, time, len(values), *values)


def _check_header(data: bytes, kind: int, run_id: bytes) -> tuple[int, int, float, int]:
    """(roles, tick, time, count) of a header that is this run's and of this kind."""
    if len(data) < HEADER.size:
        raise Rejected("malformed", f"{len(data)} bytes, shorter than the {HEADER.size}-byte header")
    magic, version, got_kind, roles, got_run, tick, time, n = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise Rejected("malformed", "not a FroBot message (bad magic)")
    if version != VERSION:
        raise Rejected("version", f"schema version {version}, expected {VERSION}")
    if got_kind != kind:
        raise Rejected("kind", f"message kind {got_kind}, expected {kind}")
    if got_run != run_id:
        raise Rejected("run_id", f"run id {got_run.rstrip(bytes(1))!r} is not this run")
    if len(data) != HEADER.size + 8 * n:
        raise Rejected("count", f"{n} values in {len(data)} bytes")
    if not math.isfinite(time):
        raise Rejected("non_finite", "simulated time is not finite")
    return roles, tick, time, n


def decode(data: bytes, *, kind: int, run_id: bytes, count: int,
           roles: int | None = None) -> tuple[int, float, tuple[float, ...]]:
    """Check the header against what the receiver expects (roles: the bit set, if given);
    returns (tick, time, values)."""
    got_roles, tick, time, n = _check_header(data, kind, run_id)
    if n != count:
        raise Rejected("count", f"{n} values, expected {count}")
    if roles is not None and got_roles != roles:
        raise Rejected("roles", f"roles {got_roles:#x}, expected {roles:#x}")
    return tick, time, _values(n).unpack_from(data, HEADER.size)


def fanout_layout(sizes: Sequence[int], index: int) -> dict[int, tuple[int, int]]:
    """Where role `index`'s inputs are in an INPUTS message for each bit set that holds it:
    {roles: (offset, total values)}. sizes: every role's input count, in bit order."""
    layout = {}
    for roles in range(1, 1 << len(sizes)):
        if roles >> index & 1:
            members = [i for i in range(len(sizes)) if roles >> i & 1]
            offset = sum(sizes[i] for i in members if i < index)
            layout[roles] = (offset, sum(sizes[i] for i in members))
    return layout


def decode_inputs(data: bytes, *, run_id: bytes, layout: dict[int, tuple[int, int]],
                  count: int) -> tuple[int, float, tuple[float, ...]]:
    """One role's part of an INPUTS message (layout from `fanout_layout`): (tick, time, values)."""
    roles, tick, time, n = _check_header(data, INPUTS, run_id)
    where = layout.get(roles)
    if where is None:
        raise Rejected("roles", f"roles {roles:#x} do not include this one")
    offset, total = where
    if n != total:
        raise Rejected("count", f"{n} values for roles {roles:#x}, expected {total}")
    return tick, time, _values(count).unpack_from(data, HEADER.size + 8 * offset)


def check_values(values: Sequence[float], names: Sequence[str], lo: Sequence[float], hi: Sequence[float]) -> None:
    """Every value finite and within [lo, hi] of its port, else Rejected naming the port.
    (A NaN fails every comparison, so `lo <= v <= hi` is False for it too.)"""
    for v, name, a, b in zip(values, names, lo, hi):
        if not a <= v <= b:
            if not math.isfinite(v):
                raise Rejected("non_finite", f"{name} is not finite")
            raise Rejected("range", f"{name} = {v:g} outside [{a:g}, {b:g}]")


def encode_replay(run_id: bytes, rows: np.ndarray, roles: int = 0) -> bytes:
    """rows: (n, 2 + inputs) float64, each (tick, time, inputs...)."""
    rows = np.ascontiguousarray(rows, dtype="<f8")
    return HEADER.pack(MAGIC, VERSION, REPLAY, roles, run_id, rows.shape[0], 0.0, rows.shape[1]) + rows.tobytes()


def decode_replay(data: bytes, *, run_id: bytes, width: int) -> np.ndarray:
    if len(data) < HEADER.size:
        raise Rejected("malformed", "replay shorter than the header")
    magic, version, kind, _, got_run, rows, _, cols = HEADER.unpack_from(data)
    if magic != MAGIC or kind != REPLAY:
        raise Rejected("malformed", "not a replay message")
    if version != VERSION:
        raise Rejected("version", f"schema version {version}, expected {VERSION}")
    if got_run != run_id:
        raise Rejected("run_id", "replay for another run")
    if cols != width or len(data) != HEADER.size + 8 * rows * cols:
        raise Rejected("count", f"replay of {rows} x {cols} values in {len(data)} bytes, expected width {width}")
    return np.frombuffer(data, dtype="<f8", offset=HEADER.size).reshape(rows, cols)


def kind_of(data: bytes) -> int | None:
    """The message kind, without checking anything else (None when too short)."""
    return data[3] if len(data) >= HEADER.size else None
