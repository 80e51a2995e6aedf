"""The controller host's checks on what it receives (unit tests of controllers/host.py: a real
controller implementation, no network; the same checks over Zenoh are in tests/test_security.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from frobot.controllers import protocol as p
from frobot.controllers.host import ControllerFailed, Host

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
    assert rejected(h, inputs(1, values=(math.inf, 0.7, -math.inf, 0.975, -1.0))) == "non_finite"  # (sum NaN)
    big = host()  # finite values whose sum overflows (the quick check's inf): taken
    assert big.handle(inputs(0, values=(1e308, 1e308, 1.17, 0.975, -1.0))) is not None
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


# --- a host of several roles (one process, one message a tick for the roles due) ---------------------

PAIR_CFG = {
    "motor": {**CFG, "host": "pair", "host_roles": ["motor", "speed"]},
    "speed": {**CFG, "role": "speed", "impl": "pid", "period": 0.003, "host": "pair", "host_roles": ["motor", "speed"]},
}
MOTOR_IN, SPEED_IN = (0.7, 0.7, 1.17, 0.975, -1.0), (0.3, 0.5, 0.7, 0.7)


def pair() -> Host:
    h = Host(None, ["speed", "motor"], ["pid", "pid"], RUN, params={}, say=lambda *a: None, connect=[])
    h.configure(PAIR_CFG)
    return h


def pair_inputs(tick: int, speed_too: bool | None = None, t: float | None = None) -> bytes:
    due = tick % 3 == 0 if speed_too is None else speed_too
    values = list(MOTOR_IN) + (list(SPEED_IN) if due else [])
    return p.encode(p.INPUTS, FIELD, SESSION, tick, tick * 0.001 if t is None else t, values)


def test_a_host_of_two_roles_answers_the_roles_due_in_the_bridges_order():
    """motor every tick, speed every 3rd: the reply carries motor's 2 outputs, plus speed's 4
    when it is due, in the bridge's order (not the command line's), each as its own controller
    would answer alone."""
    h = pair()
    assert [r.name for r in h.order] == ["motor", "speed"] and h.name == "pair"
    alone = {"motor": host(), "speed": Host(None, "speed", "pid", RUN, params={}, say=lambda *a: None, connect=[])}
    alone["speed"].configure({k: v for k, v in PAIR_CFG["speed"].items() if not k.startswith("host")})
    for k in range(7):
        reply = p.decode(h.handle(pair_inputs(k)), kind=p.COMMAND, run_id=FIELD, session=SESSION, count=None)
        motor = p.decode(alone["motor"].handle(inputs(k)), kind=p.COMMAND, run_id=FIELD, session=SESSION, count=2)
        expected = list(motor[2])
        if k % 3 == 0:
            speed_msg = p.encode(p.INPUTS, FIELD, SESSION, k, k * 0.001, list(SPEED_IN))
            speed = p.decode(alone["speed"].handle(speed_msg), kind=p.COMMAND, run_id=FIELD, session=SESSION, count=4)
            expected += list(speed[2])
        assert reply[0] == k and list(reply[2]) == expected


def test_a_host_rejects_a_message_whose_values_are_not_its_due_roles():
    h = pair()
    h.handle(pair_inputs(0))
    assert rejected(h, pair_inputs(1, speed_too=True)) == "count"  # speed is not due at 1
    assert rejected(h, pair_inputs(2, speed_too=False)) == "tick"  # motor's next tick is 1
    assert h.handle(pair_inputs(1)) is not None  # positive control
    assert rejected(h, pair_inputs(3, speed_too=False)) == "count"  # speed is due at 3
    assert h.handle(pair_inputs(2)) is not None


def test_a_host_replay_goes_to_the_role_its_index_names():
    """A restarted host is replayed each role's inputs (the role's index in the host in the
    replay's time field) and answers as the host that was never killed."""
    motor_rows = np.array([[k, k * 0.001, *MOTOR_IN] for k in range(6)])
    speed_rows = np.array([[k, k * 0.001, *SPEED_IN] for k in (0, 3)])
    fresh, reference = pair(), pair()
    assert fresh.handle(p.encode_replay(FIELD, SESSION, motor_rows, 0)[0]) is None
    assert fresh.handle(p.encode_replay(FIELD, SESSION, speed_rows, 1)[0]) is None
    for k in range(6):
        reference.handle(pair_inputs(k))
    assert fresh.handle(pair_inputs(6)) == reference.handle(pair_inputs(6))
    assert rejected(pair(), p.encode_replay(FIELD, SESSION, speed_rows, 2)[0]) == "replay"  # no third role
    assert rejected(pair(), p.encode_replay(FIELD, SESSION, speed_rows, 0)[0]) == "count"  # motor's width is 7


def test_a_host_refuses_a_grouping_the_bridge_does_not_have():
    from frobot.controllers.host import HostMismatch

    h = Host(None, ["motor"], ["pid"], RUN, params={}, say=lambda *a: None, connect=[])
    with pytest.raises(HostMismatch, match="puts motor on host 'pair' \\(motor, speed\\)"):
        h.configure({"motor": PAIR_CFG["motor"]})
    h.configure({"motor": CFG})  # positive control: alone, as the bridge says


def test_the_replay_history_reads_back_every_roles_rows_as_sent():
    """InputHistory.rows reads a host's messages in bulk (numpy); the oracle decodes them one by
    one with struct, as the messages were made: the same rows, bit for bit, for every role of a
    host whose roles are due at different ticks (1, 20 and 10 ms)."""
    import struct

    import numpy as np

    from frobot.bridge.links import InputHistory, _Host
    from frobot.controllers import protocol
    from frobot.controllers.roles import ROLES

    h = _Host("land", ["motor", "speed", "steering"], [1, 20, 10])
    idx, a = {}, 0
    for r in h.roles:
        idx[r] = np.arange(a, a + ROLES[r].input_size)
        a += ROLES[r].input_size
    h.wire(idx, {r: np.arange(len(ROLES[r].outputs)) for r in h.roles})
    codec = protocol.Codec(protocol.INPUTS, protocol.COMMAND, protocol.run_id_field("x"), 1)
    history, sent = InputHistory(), {r: [] for r in h.roles}
    history.BUFFER_BYTES = 3000  # written to its file in several parts (the offsets of each part)
    rng = np.random.default_rng(7)
    for k in range(3 + 2 * h.cycle):
        due = h.due(k)
        values = rng.standard_normal(len(due.i_in)).tolist()
        history.append(codec.encode(k, k * 1e-3, values))
        history.spare()  # as the link does while it waits for the next reply
        for r, lo, hi in due.ins:
            sent[r].append([k, k * 1e-3, *values[lo:hi]])
    assert len(history) == 3 + 2 * h.cycle and 0 < history._written < len(history)  # some still buffered
    for r in h.roles:
        rows = history.rows(h.due, r, h.cycle)
        assert rows.shape == (len(sent[r]), 2 + ROLES[r].input_size)
        assert np.array_equal(rows, np.array(sent[r])), r
        assert np.array_equal(history.rows(h.due, r), rows)  # without the cycle: every tick its own key
    # the oracle's own positive control: a message decoded by hand is the first motor row
    history._flush()
    history._file.seek(0)
    data = history._file.read()
    tick, t, n = protocol.TAIL.unpack_from(data, protocol.PREFIX.size)
    first = struct.unpack_from(f"<{ROLES['motor'].input_size}d", data, protocol.HEADER.size)
    assert [tick, t, *first] == sent["motor"][0]
    history.close()


def test_the_host_steps_through_step_vector_with_the_dict_steps_numbers():
    """A controller with the SDK's fast path is stepped through `step_vector` by the host too
    (here its dict `step` would fail), giving the bytes the dict path gives (motor.pid through
    either, on the same inputs); one returning the wrong number of values stops the host with
    an error naming the role and both counts (ControllerFailed, `rejected`: the host tells the
    bridge so and exits), as a dict step that leaves an output out does (`crashed`: a KeyError)."""
    from frobot.controllers.motor import PidMotor
    from frobot.controllers.sdk import register

    @register("motor", "_vector_only")
    class VectorOnly(PidMotor):
        params = {**PidMotor.params, "short": False}

        def step(self, t, inputs):
            raise AssertionError("the dict step was called")

        def step_vector(self, t, x):
            u = super().step_vector(t, x)
            return u[:1] if self.p["short"] else u

    def make(impl, **params):
        h = Host(None, "motor", impl, RUN, params=params, say=lambda *a: None, connect=[])
        h.configure({**CFG, "impl": impl})
        return h

    fast, by_dict = make("_vector_only"), make("pid")
    by_dict.order[0].outputs = lambda t, x, r=by_dict.order[0]: r.role.pack_outputs(r.controller.step(t, r.unpack(x)))
    rng = np.random.default_rng(3)
    for k in range(200):
        values = (*rng.uniform(0.2, 1.4, 2), 1.17, 0.975, -1.0)
        assert fast.handle(inputs(k, values)) == by_dict.handle(inputs(k, values)), k
    short = make("_vector_only", short=True)
    with pytest.raises(ControllerFailed, match="motor: rejected: step_vector returned 1 values, expected 2") as e:
        short.handle(inputs(0))
    assert (e.value.role, e.value.kind, e.value.tick) == ("motor", "rejected", 0)
    tick, report = p.decode_error(short.error_report(e.value), run_id=FIELD, session=SESSION)
    assert (tick, report["kind"], report["role"]) == (0, "rejected", "motor")


def test_a_config_the_implementation_refuses_changes_nothing():
    """A new session's config with a parameter the motor PID does not take (ValueError) leaves
    the host serving the old session as it was: the controller's state, the session and this
    run's rejection counts (else a forged config would erase them). Positive control: the same
    config without the bad parameter takes, and starts the counts afresh."""
    h, clean = host(), host()
    for k in range(5):
        h.handle(inputs(k)), clean.handle(inputs(k))
    h.reject(p.Rejected("empty", "as the serving loop counts one"))
    with pytest.raises(ValueError, match="unknown parameter"):
        h.configure({**CFG, "session": SESSION + 1, "params": {"no_such_gain": 1.0}})
    assert h.bridge_session == SESSION and h.rejected == {"empty": 1} and not h.rejected_earlier
    assert h.handle(inputs(5)) == clean.handle(inputs(5))  # not reset: tick 5 next, the same reply
    h.configure({**CFG, "session": SESSION + 1})
    assert h.bridge_session == SESSION + 1 and h.rejected == {} and h.rejected_earlier == {"empty": 1}
    assert h.handle(p.encode(p.INPUTS, FIELD, SESSION + 1, 0, 0.0, [0.7, 0.7, 1.17, 0.975, -1.0])) is not None


def test_a_replay_of_a_new_bridge_run_goes_to_the_reconfigured_role(monkeypatch):
    """A REPLAY carrying a new session (a restarted bridge's first message to a host that
    stepped in the old one): the host fetches the new config, reconfigures (new role states)
    and replays into the role it now serves, so the next inputs of the new session are
    answered as by a host that stepped through them. The control: the same rows stepped live."""
    import frobot.controllers.host as host_module

    new = SESSION + 1
    monkeypatch.setattr(host_module, "fetch_configs", lambda *a: [{**CFG, "session": new}])
    h, reference = host(), host(session=new)
    for k in range(3):
        h.handle(inputs(k))  # the old run
    rows = np.array([[k, k * 0.001, 0.7, 0.7, 1.17, 0.975, -1.0] for k in range(5)])
    for part in p.encode_replay(FIELD, new, rows):
        assert h.handle(part) is None
    for k in range(5):
        reference.handle(inputs(k, session=new))
    assert h.bridge_session == new
    assert h.handle(inputs(5, session=new)) == reference.handle(inputs(5, session=new))


def test_a_new_bridge_runs_config_that_cannot_be_taken_is_refused_to_it(monkeypatch):
    """A message of a new session whose config the host cannot take (here its controller's reset
    raises): the message is rejected, the host serves the old session as it was, and that bridge
    is told why (an ERROR "refused"; before, the exception ended the host without a word). The
    control: the same new session with a reset that works reconfigures the host."""
    import frobot.controllers.host as host_module
    from frobot.controllers import register
    from frobot.controllers.motor import PidMotor

    @register("motor", "_reset_fails_later")
    class Flaky(PidMotor):
        fail = False

        def reset(self):
            if Flaky.fail:
                raise RuntimeError("no calibration file")
            super().reset()

    new, told = SESSION + 1, []
    monkeypatch.setattr(
        host_module, "fetch_configs", lambda *a: [{**CFG, "impl": "_reset_fails_later", "session": new}]
    )
    monkeypatch.setattr(host_module, "_say_refused", lambda h, cfg, role, why: told.append((cfg["session"], role, why)))

    def serving(fail: bool) -> Host:
        Flaky.fail = False
        h = Host(None, "motor", "_reset_fails_later", RUN, params={}, say=lambda *a: None, connect=[])
        h.configure({**CFG, "impl": "_reset_fails_later"})
        for k in range(3):
            h.handle(inputs(k))
        Flaky.fail = fail
        return h

    h = serving(fail=True)
    assert rejected(h, inputs(0, session=new)) == "session"
    assert told == [(new, "motor", "RuntimeError: no calibration file")]
    assert h.bridge_session == SESSION and h.handle(inputs(3)) is not None  # serving the old run on
    h._checked_at = -math.inf  # (past the wait between checks)
    assert rejected(h, inputs(1, session=new)) == "session" and len(told) == 1  # refused once, not again

    def cannot_tell(*a):
        raise RuntimeError("the network is gone")

    monkeypatch.setattr(host_module, "_say_refused", cannot_tell)
    h = serving(fail=True)
    assert rejected(h, inputs(0, session=new)) == "session"  # the host goes on all the same
    assert h.handle(inputs(3)) is not None
    monkeypatch.setattr(host_module, "_say_refused", lambda h, cfg, role, why: told.append((cfg["session"], role, why)))
    told.clear()
    h = serving(fail=False)  # the control
    assert h.handle(inputs(0, session=new)) is not None and h.bridge_session == new and told == []


def test_a_config_reply_with_a_number_too_big_for_a_float_is_left_out():
    """JSON has no bound on integers: a period of 10**400 made math.isfinite raise OverflowError,
    which ended the host fetching its config (a forged reply on a plain network). It is a bad
    config now, left out like any other; the bridge's own config is taken (the control)."""
    from frobot.controllers.host import _valid_config

    assert _valid_config(CFG)
    assert not _valid_config({**CFG, "period": 10**400}) and not _valid_config({**CFG, "step": 10**400})
