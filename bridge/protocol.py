"""The wire format between the bridge and the controllers.

Every message is a fixed header plus float64 values in the order of the role's ports:

    magic b"FB" | version u8 | kind u8 | run id (32 bytes, UTF-8, NUL padded) | tick u64 |
    simulated time f64 | value count u16 | count x f64       (little endian)

`INPUTS` go from the bridge to one role (`frobot/<run>/in/<role>`), `COMMAND` from the role back
(`frobot/<run>/cmd/<role>`). Binary, not JSON: encoding is one struct call, about 1 us, which
matters at 1 kHz. A receiver checks everything and raises `Rejected` with a category, so bad
messages are counted by kind and never applied.
"""
from __future__ import annotations

import math
import struct
from typing import Sequence

import numpy as np

MAGIC = b"FB"
VERSION = 1
INPUTS, COMMAND = 1, 2
HEADER = struct.Struct("<2sBB32sQdH")
RUN_ID_BYTES = 32


class Rejected(ValueError):
    """A message that must not be applied. `category` is one of: malformed, version, kind,
    run_id, tick, count, non_finite, range."""

    def __init__(self, category: str, detail: str):
        super().__init__(f"{category}: {detail}")
        self.category = category


def run_id_field(run_id: str) -> bytes:
    raw = run_id.encode()
    if len(raw) > RUN_ID_BYTES:
        raise ValueError(f"run id {run_id!r} is longer than {RUN_ID_BYTES} bytes")
    return raw.ljust(RUN_ID_BYTES, b"\0")


def encode(kind: int, run_id: bytes, tick: int, time: float, values: Sequence[float] | np.ndarray) -> bytes:
    """run_id: the padded field from `run_id_field` (computed once per run)."""
    arr = np.asarray(values, dtype="<f8")
    return HEADER.pack(MAGIC, VERSION, kind, run_id, tick, time, arr.size) + arr.tobytes()


def decode(data: bytes, *, kind: int, run_id: bytes, count: int) -> tuple[int, float, np.ndarray]:
    """Check the header against what the receiver expects; returns (tick, time, values)."""
    if len(data) < HEADER.size:
        raise Rejected("malformed", f"{len(data)} bytes, shorter than the {HEADER.size}-byte header")
    magic, version, got_kind, got_run, tick, time, n = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise Rejected("malformed", "not a FroBot message (bad magic)")
    if version != VERSION:
        raise Rejected("version", f"schema version {version}, expected {VERSION}")
    if got_kind != kind:
        raise Rejected("kind", f"message kind {got_kind}, expected {kind}")
    if got_run != run_id:
        raise Rejected("run_id", f"run id {got_run.rstrip(bytes(1))!r} is not this run")
    if n != count or len(data) != HEADER.size + 8 * n:
        raise Rejected("count", f"{n} values in {len(data)} bytes, expected {count} values")
    if not math.isfinite(time):
        raise Rejected("non_finite", "simulated time is not finite")
    values = np.frombuffer(data, dtype="<f8", count=n, offset=HEADER.size)
    return tick, time, values


def check_values(values: np.ndarray, names: Sequence[str], lo: np.ndarray, hi: np.ndarray) -> None:
    """Every value finite and within [lo, hi] of its port, else Rejected naming the port."""
    if not np.all(np.isfinite(values)):
        bad = names[int(np.flatnonzero(~np.isfinite(values))[0])]
        raise Rejected("non_finite", f"{bad} is not finite")
    out = (values < lo) | (values > hi)
    if out.any():
        i = int(np.flatnonzero(out)[0])
        raise Rejected("range", f"{names[i]} = {values[i]:g} outside [{lo[i]:g}, {hi[i]:g}]")
