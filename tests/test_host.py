"""The controller host's checks on what it receives (unit tests of controllers/host.py: a real
controller implementation, no network; the same checks over Zenoh are in tests/test_security.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from frobot.controllers import protocol as p
from frobot.controllers.host import Host

RUN, SESSION = "unit", 0x1111_2222_3333_4444
FIELD = p.run_id_field(RUN)
CFG = {"run_id": RUN, "role": "motor", "impl": "pid", "period": 0.001, "params": {}, "step": 0.001, "session": SESSION}


def host(**cfg) -> Host:
    h = Host(None, "motor", "pid", RUN, params={}, say=lambda *a: None, connect=[])
    h.configure({**CFG, **cfg})
    return h


def inputs(tick: int, values=(0.7, 0.7, 1.17, 0.975, -1.0), session: int = SESSION, t: float | None = None) -> bytes:
    return p.encode(p.INPUTS, FIELD, session, tick, tick * 0.001 if t is None else t, list(values))


def rejected(h: Host, payload: bytes) -> str:
    with pytest.raises(p.Rejected) as e:
        h.handle(payload)
    return e.value.category


def test_ticks_in_order_are_answered_and_a_repeat_from_the_cache():
    h = host()
    first = h.handle(inputs(0))
    assert p.decode(first, kind=p.COMMAND, run_id=FIELD, session=SESSION, count=2)[0] == 0
    assert h.handle(inputs(1)) != first
    again = h.handle(inputs(1))  # a resend: the same bytes, the controller not stepped twice
    assert again == h.last_reply and h.last_tick == 1


def test_stale_future_and_mistimed_ticks_are_rejected_and_change_nothing():
    h, clean = host(), host()
    for k in range(3):
        h.handle(inputs(k)), clean.handle(inputs(k))
    assert rejected(h, inputs(0)) == "tick"  # stale
    assert rejected(h, inputs(10**6)) == "tick"  # future
    assert rejected(h, inputs(3, t=1.0)) == "tick"  # tick 3 with another time
    assert h.handle(inputs(3)) == clean.handle(inputs(3))  # the next one still answered, the same


def test_real_time_takes_a_later_tick_on_the_period_but_not_an_earlier_one():
    h = host(realtime=True, period=0.02)
    h.handle(inputs(0))
    assert h.handle(inputs(60)) is not None  # two periods lost on the way
    assert rejected(h, inputs(40)) == "tick"
    assert rejected(h, inputs(61)) == "tick"  # not on the 20-tick period


def test_empty_oversize_non_finite_and_foreign_messages_are_rejected():
    h = host()
    h.handle(inputs(0))
    assert rejected(h, b"") == "empty"  # it used to end the controller
    assert rejected(h, b"FB" + bytes(p.MAX_MESSAGE_BYTES)) == "oversize"
    assert rejected(h, inputs(1, values=(math.nan, 0.7, 1.17, 0.975, -1.0))) == "non_finite"
    assert rejected(h, inputs(1)[:-8]) == "count"
    assert rejected(h, p.encode(p.COMMAND, FIELD, SESSION, 1, 0.001, [0.0, 0.0])) == "kind"
    assert rejected(h, p.encode(p.INPUTS, p.run_id_field("other"), SESSION, 1, 0.001, [0.0] * 5)) == "run_id"
    h.old_sessions.add(7)
    assert rejected(h, inputs(1, session=7)) == "session"  # an older bridge run's: no config fetched
    assert h.handle(inputs(1)) is not None


def test_rejections_are_counted_by_category_in_the_info_reply():
    import json

    h = host()
    for payload in (b"", b"", inputs(5)):
        try:
            h.handle(payload)
        except p.Rejected as e:
            h.reject(e)
    info = json.loads(h.info())
    assert info["rejected"] == {"empty": 2, "tick": 1} and info["rejected_total"] == 3
    assert info["session"] == SESSION and info["impl"] == "pid"


def test_a_replay_resets_only_a_controller_that_has_not_stepped():
    rows = np.array([[k, k * 0.001, 0.7, 0.7, 1.17, 0.975, -1.0] for k in range(5)])
    fresh, reference = host(), host()
    for part in p.encode_replay(FIELD, SESSION, rows):
        assert fresh.handle(part) is None
    for k in range(5):
        reference.handle(inputs(k))
    assert fresh.handle(inputs(5)) == reference.handle(inputs(5))  # where the predecessor was
    # after stepping, a replay (even of 0 rows) is refused: it used to reset the controller silently
    assert rejected(fresh, p.encode_replay(FIELD, SESSION, np.zeros((0, 7)))[0]) == "replay"
    more = p.encode_replay(FIELD, SESSION, rows)[0]
    more = more[:3] + bytes([p.REPLAY_MORE]) + more[4:]
    assert rejected(host(), more) == "replay"  # more of a replay that did not begin
    shuffled = rows[[0, 2, 1, 3, 4]]
    assert rejected(host(), p.encode_replay(FIELD, SESSION, shuffled)[0]) == "replay"
    assert fresh.handle(inputs(6)) == reference.handle(inputs(6))
