"""The wire format: round trip, and every way a message is rejected (unit tests, no network)."""
from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from bridge import protocol as p

RUN = p.run_id_field("run-1")


def test_round_trip_is_exact():
    values = np.array([0.1, -2.5e-300, 1e308, math.pi, 0.0])
    data = p.encode(p.COMMAND, RUN, 12345, 12.345, values)
    tick, t, got = p.decode(data, kind=p.COMMAND, run_id=RUN, count=5)
    assert tick == 12345 and t == 12.345 and np.array_equal(got, values)


@pytest.mark.parametrize("mutate,category", [
    (lambda d: d[:10], "malformed"),
    (lambda d: b"XX" + d[2:], "malformed"),
    (lambda d: d[:2] + bytes([9]) + d[3:], "version"),
    (lambda d: d[:3] + bytes([p.INPUTS]) + d[4:], "kind"),
    (lambda d: d[:4] + bytes([4]) + d[5:], "roles"),
    (lambda d: d[:5] + p.run_id_field("other-run") + d[37:], "run_id"),
    (lambda d: d + b"\0" * 8, "count"),
    (lambda d: d[:-8], "count"),
])
def test_bad_headers_are_rejected_by_category(mutate, category):
    data = p.encode(p.COMMAND, RUN, 1, 0.001, [1.0, 2.0], roles=1)
    with pytest.raises(p.Rejected) as e:
        p.decode(mutate(data), kind=p.COMMAND, run_id=RUN, count=2, roles=1)
    assert e.value.category == category


def test_non_finite_time_is_rejected():
    data = p.HEADER.pack(p.MAGIC, p.VERSION, p.COMMAND, 1, RUN, 1, float("nan"), 0)
    with pytest.raises(p.Rejected, match="non_finite"):
        p.decode(data, kind=p.COMMAND, run_id=RUN, count=0)


def test_values_checked_for_finite_and_range_naming_the_port():
    names, lo, hi = ["u_motor_l", "u_motor_r"], np.array([-30.0, -30.0]), np.array([30.0, 30.0])
    p.check_values(np.array([1.0, -30.0]), names, lo, hi)
    with pytest.raises(p.Rejected, match="non_finite: u_motor_r is not finite"):
        p.check_values(np.array([1.0, np.inf]), names, lo, hi)
    with pytest.raises(p.Rejected, match=r"range: u_motor_l = 31 outside \[-30, 30\]"):
        p.check_values(np.array([31.0, 0.0]), names, lo, hi)


def test_run_id_too_long_is_refused():
    with pytest.raises(ValueError, match="longer than 32 bytes"):
        p.run_id_field("x" * 33)


def test_header_layout_is_stable():
    assert p.HEADER.size == struct.calcsize("<2sBBB32sQdH") == 55


def test_fanout_message_gives_each_role_its_own_part():
    """Roles 0, 2 and 3 due together (sizes 4, 2, 129, 6): one message, three readers."""
    sizes = [4, 2, 129, 6]
    parts = {0: [1.0, 2.0, 3.0, 4.0], 2: [float(v) for v in range(129)], 3: [-1.0] * 6}
    data = p.encode(p.INPUTS, RUN, 7, 0.007, parts[0] + parts[2] + parts[3], roles=0b1101)
    for index, want in parts.items():
        tick, t, got = p.decode_inputs(data, run_id=RUN, layout=p.fanout_layout(sizes, index), count=sizes[index])
        assert (tick, t, list(got)) == (7, 0.007, want)
    with pytest.raises(p.Rejected, match="roles"):  # role 1 is not in the set
        p.decode_inputs(data, run_id=RUN, layout=p.fanout_layout(sizes, 1), count=2)
    short = p.encode(p.INPUTS, RUN, 7, 0.007, parts[0] + parts[2], roles=0b1101)
    with pytest.raises(p.Rejected, match="count"):  # the set says three parts, two are there
        p.decode_inputs(short, run_id=RUN, layout=p.fanout_layout(sizes, 0), count=4)
