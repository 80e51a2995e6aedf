"""The wire format: round trip, and every way a message is rejected (unit tests, no network)."""

from __future__ import annotations

import json
import math
import struct

import numpy as np
import pytest

from frobot.controllers import protocol as p

RUN = p.run_id_field("run-1")
SESSION = 0xDEAD_BEEF_0123_4567


def test_round_trip_is_exact():
    values = np.array([0.1, -2.5e-300, 1e308, math.pi, 0.0])
    data = p.encode(p.COMMAND, RUN, SESSION, 12345, 12.345, values)
    tick, t, got = p.decode(data, kind=p.COMMAND, run_id=RUN, session=SESSION, count=5)
    assert tick == 12345 and t == 12.345 and np.array_equal(got, values)
    assert p.session_of(data) == SESSION and p.kind_of(data) == p.COMMAND


def test_an_array_encodes_as_its_values_do():
    codec = p.Codec(p.INPUTS, p.COMMAND, RUN, SESSION)
    values = np.array([0.1, -2.5e-300, 1e308, math.pi, -0.0] * 30)
    assert codec.encode_array(7, 0.007, values) == codec.encode(7, 0.007, values.tolist())
    assert codec.encode_array(7, 0.007, values[:0]) == codec.encode(7, 0.007, [])


def test_values_from_byte_runs_encode_as_the_gathered_array_does():
    """Codec.encode_runs (a host's many inputs, as byte ranges of the bus) gives the bytes of
    encode_array of the same values gathered by numpy, for runs in and out of order."""
    bus = np.random.default_rng(7).normal(size=200)
    bus[5] = -0.0
    codec = p.Codec(p.INPUTS, p.COMMAND, p.run_id_field("r"), 99)
    for idx in ([1, 2, 9, 10, 11], list(range(40, 170)) + [3, 4, 0], [7], [150, 149, 148]):
        runs: list[slice] = []
        for i in idx:
            if runs and runs[-1].stop == 8 * i:
                runs[-1] = slice(runs[-1].start, 8 * i + 8)
            else:
                runs.append(slice(8 * i, 8 * i + 8))
        got = codec.encode_runs(12, 0.012, len(idx), memoryview(bus).cast("B"), runs)
        assert got == codec.encode_array(12, 0.012, bus[idx]) == codec.encode(12, 0.012, bus[idx].tolist())


@pytest.mark.parametrize(
    "mutate,category",
    [
        (lambda d: d[:10], "malformed"),
        (lambda d: b"XX" + d[2:], "malformed"),
        (lambda d: d[:2] + bytes([9]) + d[3:], "version"),
        (lambda d: d[:2] + bytes([1]) + d[3:], "version"),  # the previous schema, without a session
        (lambda d: d[:3] + bytes([p.INPUTS]) + d[4:], "kind"),
        (lambda d: d[:4] + p.run_id_field("other-run") + d[36:], "run_id"),
        (lambda d: d[:36] + struct.pack("<Q", SESSION ^ 1) + d[44:], "session"),
        (lambda d: d + b"\0" * 8, "count"),
        (lambda d: d[:-8], "count"),
    ],
)
def test_bad_headers_are_rejected_by_category(mutate, category):
    data = p.encode(p.COMMAND, RUN, SESSION, 1, 0.001, [1.0, 2.0])
    p.decode(data, kind=p.COMMAND, run_id=RUN, session=SESSION, count=2)  # the unmutated one passes
    with pytest.raises(p.Rejected) as e:
        p.decode(mutate(data), kind=p.COMMAND, run_id=RUN, session=SESSION, count=2)
    assert e.value.category == category


def test_non_finite_time_is_rejected():
    data = p.HEADER.pack(p.MAGIC, p.VERSION, p.COMMAND, RUN, SESSION, 1, float("nan"), 0)
    with pytest.raises(p.Rejected, match="non_finite"):
        p.decode(data, kind=p.COMMAND, run_id=RUN, session=SESSION, count=0)


def test_replay_carries_the_session():
    rows = np.arange(12.0).reshape(2, 6)
    (part,) = p.encode_replay(RUN, SESSION, rows)
    assert np.array_equal(p.decode_replay(part, run_id=RUN, session=SESSION, width=6), rows)
    with pytest.raises(p.Rejected) as e:
        p.decode_replay(part, run_id=RUN, session=SESSION + 1, width=6)
    assert e.value.category == "session"


def test_sessions_are_random_and_never_zero():
    sessions = {p.new_session() for _ in range(1000)}
    assert len(sessions) == 1000 and 0 not in sessions and max(sessions) < 2**64


def test_values_checked_for_finite_and_range_naming_the_port():
    names, lo, hi = ["u_motor_l", "u_motor_r"], np.array([-30.0, -30.0]), np.array([30.0, 30.0])
    p.check_values(np.array([1.0, -30.0]), names, lo, hi)
    with pytest.raises(p.Rejected, match="non_finite: u_motor_r is not finite"):
        p.check_values(np.array([1.0, np.inf]), names, lo, hi)
    with pytest.raises(p.Rejected, match=r"range: u_motor_l = 31 outside \[-30, 30\]"):
        p.check_values(np.array([31.0, 0.0]), names, lo, hi)


@pytest.mark.parametrize("n", [1, 2, 3, 10, 32, 33])
def test_the_range_test_agrees_with_the_port_by_port_check_for_every_count(n):
    """range_test writes the comparisons out for up to 32 values: each form against check_values, with
    each value in turn below, above, at a bound, NaN and infinite (a positive control: in range)."""
    lo, hi = [-1.0 - i for i in range(n)], [1.0 + i for i in range(n)]
    names = [f"y{i}" for i in range(n)]
    in_range = p.range_test(lo, hi)
    assert in_range([0.0] * n)
    for i in range(n):
        for bad in (lo[i] - 1e-9, hi[i] + 1e-9, math.nan, math.inf, -math.inf, lo[i], hi[i]):
            values = [0.0] * n
            values[i] = bad
            try:
                p.check_values(values, names, lo, hi)
                expected = True
            except p.Rejected:
                expected = False
            assert in_range(values) is expected, (i, bad)


def test_run_id_too_long_is_refused():
    with pytest.raises(ValueError, match="longer than 32 bytes"):
        p.run_id_field("x" * 33)


def test_header_layout_is_stable():
    assert p.HEADER.size == struct.calcsize("<2sBB32sQQdH") == 62
    assert p.VERSION == 2
    assert p.keys("r")["bridge"] == "frobot/r/bridge"


def test_an_error_report_round_trips_and_a_bad_one_is_rejected_by_category():
    """A host's ERROR: role, kind and detail back as sent (the detail cut to 2000 characters);
    one of another session or run, of a kind that is not a fault a host reports, or whose body
    is not the JSON object is rejected, as any message."""
    data = p.encode_error(RUN, SESSION, 300, 0.3, "motor", "crashed", "RuntimeError: " + "x" * 5000)
    tick, report = p.decode_error(data, run_id=RUN, session=SESSION)
    assert tick == 300 and report["role"] == "motor" and report["kind"] == "crashed"
    assert report["detail"].startswith("RuntimeError: x") and len(report["detail"]) == p.ERROR_DETAIL_CHARS
    assert p.kind_of(data) == p.ERROR and len(data) < p.MAX_MESSAGE_BYTES
    with pytest.raises(p.Rejected) as e:
        p.decode_error(data, run_id=RUN, session=SESSION + 1)
    assert e.value.category == "session"
    with pytest.raises(p.Rejected) as e:
        p.decode_error(data, run_id=p.run_id_field("run-2"), session=SESSION)
    assert e.value.category == "run_id"
    header = data[: p.HEADER.size]
    for body in (b"", b"not json", b"[1, 2]", b'{"role": "motor", "kind": "left", "detail": "x"}', b'{"role": 1}'):
        with pytest.raises(p.Rejected) as e:
            p.decode_error(header + body, run_id=RUN, session=SESSION)
        assert e.value.category == "malformed", body
    with pytest.raises(p.Rejected):  # a command is not an error report
        p.decode_error(p.encode(p.COMMAND, RUN, SESSION, 1, 0.001, [1.0, 2.0]), run_id=RUN, session=SESSION)


def test_json_from_the_network_nested_too_deeply_is_a_value_error_and_text_is_made_printable():
    """json.loads raises RecursionError for '[' x 5000, which the receivers' `except ValueError`
    did not catch (a forged config reply ended the controller); json_of raises ValueError. A
    lone surrogate (not writable as UTF-8) and control characters (an ANSI escape) come out
    printable; plain text is kept as it is (the control)."""
    with pytest.raises(ValueError, match="nested too deeply"):
        p.json_of("[" * 5000)
    assert p.json_of('{"a": [1, 2]}') == {"a": [1, 2]}
    assert p.printable("RuntimeError: a bug at t = 0.3 s") == "RuntimeError: a bug at t = 0.3 s"
    odd = p.printable("\udcff\x1b[31m\nnext\x00")
    assert odd == "?\\x1b[31m\\nnext\\x00" and odd.encode("utf-8") and odd.isprintable()


def test_a_reply_a_remote_process_sent_is_kept_printable_and_shallow():
    """What the bridge keeps of a host's info reply (summary.json `hosts`): every string, keys
    too, made printable (a lone surrogate could not be written as UTF-8), nesting past four
    levels cut; numbers and plain text as they were (the control)."""
    from frobot.bridge.links import _printable_json

    got = _printable_json({"host": "\udcff\x1b[31m", "pid": 7, "roles": {"motor": "pid"}, "deep": [[[[[1]]]]]})
    assert got == {"host": "?\\x1b[31m", "pid": 7, "roles": {"motor": "pid"}, "deep": [[["..."]]]}
    assert json.dumps(got, ensure_ascii=False).encode("utf-8")


# --- the C codec (controllers/_codec.c) against the struct code it stands in for ----------------


class _Emptying:
    """A number whose float() empties the list it is in: a value that changes what is being read."""

    def __init__(self, values: list, value: float):
        self.values, self.value = values, value

    def __float__(self) -> float:
        self.values.clear()
        return self.value


needs_c = pytest.mark.skipif(p._c_codec is None, reason="the C codec is not built here (no compiler at the install)")


def _c_and_struct() -> tuple[p.Codec, p.Codec]:
    """A codec on the C functions and one on the struct code (the methods), same run and session."""
    assert p._c_codec is not None
    c = p.Codec(p.INPUTS, p.INPUTS, RUN, SESSION)
    c.fast = lambda data: p._c_codec.fast(c.receive_prefix, data)  # type: ignore[method-assign]
    c.encode = lambda tick, t, values: p._c_codec.encode(c.send_prefix, tick, t, values)  # type: ignore[method-assign]
    c.encode_from = lambda tick, t, bus, at: p._c_codec.encode_from(c.send_prefix, tick, t, bus, at)  # type: ignore[method-assign]
    c.fast_finite = lambda data: p._c_codec.fast_finite(c.receive_prefix, data)  # type: ignore[method-assign]
    c.apply = lambda data, tick, bounds, bus, at: p._c_codec.apply(c.receive_prefix, data, tick, bounds, bus, at)  # type: ignore[method-assign]
    py = p.Codec(p.INPUTS, p.INPUTS, RUN, SESSION)
    for name in ("fast", "encode", "encode_from", "fast_finite", "apply"):
        setattr(py, name, getattr(p.Codec, name).__get__(py))
    return c, py


def test_the_c_codec_is_built_where_it_can_be():
    """Where the install had a C compiler and Python's headers (as CI's), the C codec is there,
    and used unless FROBOT_PURE_PYTHON=1: otherwise the figures of docs/performance.md are not
    what runs. The skips above apply only where it cannot be built."""
    import os
    import shutil
    import sysconfig
    from pathlib import Path

    if shutil.which("cc") and (Path(sysconfig.get_paths()["include"]) / "Python.h").exists():
        assert p._c_codec is not None, "controllers/_codec.c was not built: pip install -e . again"
        assert p.C_CODEC == (os.environ.get("FROBOT_PURE_PYTHON") != "1")


@needs_c
def test_c_encode_gives_the_struct_codes_bytes_and_its_errors():
    c, py = _c_and_struct()
    rng = np.random.default_rng(3)
    specials = [0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324, -1.7976931348623157e308, 1e-310]
    numbers = [1, True, np.float64(2.5), np.int64(3)]  # what struct's "d" takes besides floats
    cases = [[], [1.0], specials, rng.normal(size=144).tolist(), np.arange(5.0), numbers]
    bits = struct.unpack("<d", struct.pack("<Q", 0x7FF4_0000_0000_0001))[0]  # a NaN with a payload: kept
    cases.append([bits])
    for values in cases:
        for tick, t in ((0, 0.0), (2**64 - 1, -0.0), (np.int64(12), 12e-3), (7, math.nan), (3, 1)):
            assert c.encode(tick, t, values) == py.encode(tick, t, values), (tick, t, values)
    for bad in (
        (-1, 0.0, [1.0]),  # a tick below 0
        (2**64, 0.0, [1.0]),  # above u64
        (1.5, 0.0, [1.0]),  # not an integer
        (1, "x", [1.0]),  # a time that is not a number
        (1, 0.0, [1.0, "2"]),  # a value that is not a number
        (1, 0.0, [None]),
        (1, 0.0, [10**400]),  # an int too big for a double
        (1, 0.0, [0.0] * 65536),  # more values than the count field holds
    ):
        with pytest.raises(struct.error):
            py.encode(*bad)
        with pytest.raises(struct.error):
            c.encode(*bad)
    for not_a_sequence in (5.0, (v for v in [1.0, 2.0])):  # no len(): TypeError, both ways
        with pytest.raises(TypeError):
            py.encode(1, 0.0, not_a_sequence)
        with pytest.raises(TypeError):
            c.encode(1, 0.0, not_a_sequence)

    # a value whose __float__ empties the list being encoded: the values as they were when the
    # call began, both ways (the C code once read the list while it changed, and crashed)
    for encode in (py.encode, c.encode):
        values: list = [3.0, 4.0]
        values.insert(0, _Emptying(values, 2.0))
        assert encode(1, 0.0, values) == p.Codec.encode(py, 1, 0.0, [2.0, 3.0, 4.0])


@needs_c
def test_c_encode_from_takes_the_bus_values_at_the_indices():
    c, py = _c_and_struct()
    bus = np.random.default_rng(5).normal(size=300)
    bus[[4, 17]] = -0.0, math.nan
    for at in ([], [4], [17, 4, 0, 299], list(range(140, 290)), [3, 3, 3]):
        idx = np.asarray(at, dtype=np.int64).tobytes()
        want = p.Codec.encode(py, 9, 0.009, bus[at].tolist())
        assert c.encode_from(9, 0.009, memoryview(bus).cast("B"), idx) == want
        assert py.encode_from(9, 0.009, memoryview(bus).cast("B"), idx) == want
        assert c.encode_from(9, 0.009, bus, idx) == want  # the array itself: its buffer
    for at in ([300], [-1], [0, 10**6]):
        idx = np.asarray(at, dtype=np.int64).tobytes()
        with pytest.raises(IndexError):
            c.encode_from(1, 0.0, bus, idx)
        with pytest.raises(IndexError):
            py.encode_from(1, 0.0, bus, idx)
    whole = np.asarray([1], dtype=np.int64).tobytes()
    for bus_bytes, idx in ((bus.tobytes()[:-1], whole), (bus.tobytes(), whole + b"\0")):  # not whole 8-byte items
        with pytest.raises(ValueError):
            c.encode_from(1, 0.0, bus_bytes, idx)
        with pytest.raises(ValueError):
            py.encode_from(1, 0.0, bus_bytes, idx)
    moved = bytearray(np.asarray([4], dtype=np.int64).tobytes())

    class Tick:  # a tick whose __index__ moves the index past the bus: the index as it was
        def __index__(self) -> int:
            moved[:] = np.asarray([10**6], dtype=np.int64).tobytes()
            return 9

    assert p._c_codec.encode_from(c.send_prefix, Tick(), 0.009, bus, moved) == p.Codec.encode(  # type: ignore[union-attr]
        py, 9, 0.009, [bus[4]]
    )
    unaligned = memoryview(b"\0" + np.asarray([4, 17], dtype=np.int64).tobytes())[1:]  # (read by memcpy)
    assert c.encode_from(9, 0.009, bus, unaligned) == p.Codec.encode(py, 9, 0.009, bus[[4, 17]].tolist())


@needs_c
def test_c_fast_decodes_what_the_struct_code_decodes_and_refuses_the_rest():
    """Every message the struct code takes, the C code takes with the same tick, time and value
    bits; every one it refuses (None), the C code refuses: good ones, each byte of the header
    flipped, every length around the header, counts that disagree, times not finite, values
    that are (passed: the receiver checks them), and the size limit."""
    c, py = _c_and_struct()
    rng = np.random.default_rng(11)
    good = [
        p.Codec.encode(py, tick, t, values)
        for tick, t, values in (
            (0, 0.0, []),
            (1, 1e-3, [0.5, -0.5]),
            (2**64 - 1, -0.0, [math.nan, math.inf, -math.inf, -0.0, 5e-324]),
            (77, 77e-3, rng.normal(size=144).tolist()),
        )
    ]
    messages = list(good)
    for m in good[:2]:
        for i in range(len(m)):
            flipped = bytearray(m)
            flipped[i] ^= 0x01
            messages.append(bytes(flipped))
        messages += [m[:n] for n in range(len(m))] + [m + bytes(k) for k in (1, 7, 8, 9, 16)]
    base = p.Codec.encode(py, 5, 5e-3, [1.0, 2.0])
    for count in (0, 1, 3, 65535):  # a count field that disagrees with the length
        messages.append(base[:60] + struct.pack("<H", count) + base[62:])
    for t in (math.nan, math.inf, -math.inf):
        messages.append(p.Codec.encode(py, 5, t, [1.0]))
    limit = (p.MAX_MESSAGE_BYTES - p.HEADER.size) // 8
    messages += [p.Codec.encode(py, 1, 0.0, [0.0] * n) for n in (limit, limit + 1)]
    messages += [b"", b"FB", bytes(62), bytes(70)]
    for bad in (math.nan, math.inf, -math.inf):  # a value not finite: fast takes it, fast_finite does not
        messages += [p.Codec.encode(py, 5, 5e-3, [1.0, bad]), p.Codec.encode(py, 5, 5e-3, [bad] + [0.0] * 127)]
    messages.append(p.Codec.encode(py, 5, 5e-3, [1e308, 1e308]))  # finite values whose sum is not
    taken = {"fast": 0, "fast_finite": 0}
    for m in messages:
        for way in taken:
            want, got = getattr(py, way)(m), getattr(c, way)(m)
            if want is None:
                assert got is None, (way, m[:70])
                continue
            taken[way] += 1
            assert got is not None and got[0] == want[0] and len(got[2]) == len(want[2])
            assert struct.pack("<d", got[1]) == struct.pack("<d", want[1])
            assert struct.pack(f"<{len(want[2])}d", *got[2]) == struct.pack(f"<{len(want[2])}d", *want[2])
    # (the positive controls: the good ones and the largest message taken; fast_finite refuses the
    # good one with values that are not finite and the 6 made so, and takes 1e308 and 1e308)
    assert taken["fast"] >= len(good) + 1 + 7 and taken["fast_finite"] == taken["fast"] - 7


@needs_c
def test_c_scatter_puts_the_values_at_the_indices_or_nothing():
    assert p.scatter is not None or not p.C_CODEC
    scatter = p._c_codec.scatter  # type: ignore[union-attr]
    bus = np.arange(20.0)
    want = bus.copy()
    at, values = [3, 19, 0, 7], (-0.0, math.nan, 1e308, 2)
    want[at] = values
    scatter(memoryview(bus).cast("B"), np.asarray(at, dtype=np.int64).tobytes(), values)
    assert bus.tobytes() == want.tobytes()
    scatter(bus, b"", ())  # nothing to put
    assert bus.tobytes() == want.tobytes()
    for at, values, error in (
        ([3, 20], (1.0, 2.0), IndexError),  # beyond the bus: nothing written, the first one neither
        ([3, -1], (1.0, 2.0), IndexError),
        ([3, 4], (1.0,), ValueError),  # as many values as indices
        ([3, 4], (1.0, "x"), TypeError),
    ):
        with pytest.raises(error):
            scatter(bus, np.asarray(at, dtype=np.int64).tobytes(), values)
        assert bus.tobytes() == want.tobytes()
    with pytest.raises(BufferError):  # a bus it may not write
        scatter(memoryview(bus.tobytes()), np.asarray([1], dtype=np.int64).tobytes(), (1.0,))

    # values whose __float__ empties their list: converted from a copy, all written, no crash
    # indices a value's __float__ changes (a bytearray's): the indices as they were, nothing
    # written outside the bus (they once were read again after it ran)
    idx = bytearray(np.asarray([5, 6], dtype=np.int64).tobytes())

    class Retargeting:
        def __float__(self) -> float:
            idx[:8] = np.asarray([-1], dtype=np.int64).tobytes()
            return 7.0

    big = np.zeros(21)
    scatter(memoryview(big)[1:], idx, [5.0, Retargeting()])
    assert big[0] == 0.0 and big[6] == 5.0 and big[7] == 7.0 and np.count_nonzero(big) == 2
    values: list = [5.0]
    values.insert(0, _Emptying(values, 9.0))
    scatter(bus, np.asarray([1, 2], dtype=np.int64).tobytes(), values)
    want[[1, 2]] = 9.0, 5.0
    assert bus.tobytes() == want.tobytes()


@needs_c
def test_c_apply_writes_exactly_the_replies_the_bridges_checks_take():
    """Codec.apply (the bridge's lockstep reply: decode, the tick, the count, every value in its
    port's range, into the bus) against its reference in Python and against the checks it
    stands in for (fast, the tick, the count, range_test): for each message, both say the same,
    and the bus holds the reply's values exactly when they say True, else is untouched."""
    c, py = _c_and_struct()
    lo, hi = [-1.0, 0.0, -math.inf, 2.0], [1.0, math.inf, math.inf, 2.0]  # (a port fixed at one value too)
    bounds = np.column_stack([lo, hi]).astype("<f8").tobytes()
    at = np.asarray([7, 0, 19, 3], dtype=np.int64)
    in_range = p.range_test(lo, hi)
    good = p.Codec.encode(py, 9, 9e-3, [0.5, 1e308, -math.inf, 2.0])
    messages = [good]
    for i in range(len(good)):  # each byte flipped: the header and every value's
        flipped = bytearray(good)
        flipped[i] ^= 0x80 if i >= p.HEADER.size else 0x01
        messages.append(bytes(flipped))
    messages += [good[:n] for n in (0, 44, 61, 62, len(good) - 8, len(good) - 1)] + [good + bytes(8)]
    for values in (
        [1.0, 0.0, 0.0, 2.0],
        [-1.0, 0.0, math.inf, 2.0],
        [1.0000001, 0, 0, 2],
        [0, -1e-300, 0, 2],
        [math.nan, 0, 0, 2],
        [0, math.nan, 0, 2],
        [0, 0, math.nan, 2],
        [0, 0, 0, 2.0000000001],
        [0.0] * 3,
    ):
        messages.append(p.Codec.encode(py, 9, 9e-3, values))
    messages += [p.Codec.encode(py, 8, 8e-3, [0, 0, 0, 2]), p.Codec.encode(py, 9, math.nan, [0, 0, 0, 2])]
    taken = 0
    for m in messages:
        got = py.fast(m)
        expected = got is not None and got[0] == 9 and len(got[2]) == 4 and in_range(got[2])
        for codec in (c, py):
            bus = np.full(20, -7.0)
            assert codec.apply(m, 9, bounds, memoryview(bus).cast("B"), at.tobytes()) is expected, m[44:]
            want = np.full(20, -7.0)
            if expected:
                want[at] = got[2]  # type: ignore[index]
            assert bus.tobytes() == want.tobytes()
        taken += expected
    assert taken >= 4  # (the positive controls: the good message, two at the bounds and the inf one)
    for codec in (c, py):
        bus = np.zeros(20)
        with pytest.raises(ValueError):  # bounds for another count
            codec.apply(good, 9, bounds[:-16], bus, at.tobytes())
        with pytest.raises(IndexError):  # an index beyond the bus: nothing written
            codec.apply(good, 9, bounds, bus, np.asarray([7, 0, 20, 3], dtype=np.int64).tobytes())
        assert not bus.any()
        with pytest.raises(BufferError):  # a bus it may not write
            codec.apply(good, 9, bounds, bus.tobytes(), at.tobytes())
        # the tick: any integer (numpy's too); one no message can have is False
        assert codec.apply(good, np.int64(9), bounds, bus, at.tobytes()) is True
        assert codec.apply(good, np.uint64(9), bounds, bus, at.tobytes()) is True
        for tick in (-1, 2**64 + 9):
            assert codec.apply(good, tick, bounds, bus, at.tobytes()) is False
        with pytest.raises(TypeError):
            codec.apply(good, 9.0, bounds, bus, at.tobytes())
        with pytest.raises(ValueError):  # (the sizes are checked first)
            codec.apply(good, 9.0, bounds[:-16], bus, at.tobytes())
        for m, b, i in ((bytearray(good), bounds, at.tobytes()), (good, memoryview(bounds), at.tobytes())):
            with pytest.raises(TypeError):  # bytes only, as the bridge has them
                codec.apply(m, 9, b, bus, i)
        with pytest.raises(ValueError):  # a bus of part items, with indices and without
            codec.apply(good, 9, bounds, bytearray(8 * 20 + 1), at.tobytes())
        with pytest.raises(ValueError):
            codec.apply(p.Codec.encode(py, 9, 9e-3, []), 9, b"", bytearray(9), b"")


def test_an_unbounded_output_port_takes_any_finite_value_and_no_infinity():
    """The range the bridge checks a reply against (Role.output_min, output_max) is finite where
    the port is unbounded: ±inf is a non_finite rejection, the largest finite values are taken."""
    from frobot.controllers.sdk import Port, Role

    role = Role("free", inputs=(), outputs=(Port("a", "1"), Port("b", "1", min=0.0)), period=1e-3)
    assert role.outputs[0].min == -math.inf  # (the port itself says unbounded, as `frobot list` shows)
    in_range = p.range_test(role.output_min, role.output_max)
    for values in ([1.7e308, 0.0], [-1.7e308, 1.7e308]):
        p.check_values(values, role.output_names, role.output_min, role.output_max)
        assert in_range(values)
    for values, name in (([math.inf, 0.0], "a"), ([-math.inf, 0.0], "a"), ([0.0, math.inf], "b")):
        with pytest.raises(p.Rejected) as e:
            p.check_values(values, role.output_names, role.output_min, role.output_max)
        assert str(e.value) == f"non_finite: {name} is not finite"
        assert not in_range(values)
    with pytest.raises(p.Rejected) as e:  # (the bound unbounded says so)
        p.check_values([0.0, -1.0], role.output_names, role.output_min, role.output_max)
    assert str(e.value) == "range: b = -1 outside [0, inf]"


def test_the_codec_uses_the_c_functions_where_built():
    codec = p.Codec(p.INPUTS, p.COMMAND, RUN, SESSION)
    kind = "C" if p.C_CODEC else "struct"
    assert (type(codec.fast).__name__ == "partial") == (kind == "C")
    m = codec.encode(3, 3e-3, [1.0, 2.0])
    back = p.Codec(p.COMMAND, p.INPUTS, RUN, SESSION)
    assert back.fast(m) == (3, 3e-3, (1.0, 2.0))
