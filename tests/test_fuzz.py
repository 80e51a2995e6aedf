"""Property-based tests (hypothesis): the message decoder and the scenario loader take anything
and either accept it or reject it with a clear error, never crash."""

from __future__ import annotations

import copy
import math
import struct
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from frobot.bridge.scenario import ScenarioError, load, parse
from frobot.controllers import protocol as p
from frobot.controllers.roles import MOTOR

RUN = p.run_id_field("fuzz-run")
SESSION = 0x1234_5678_9ABC_DEF0
TRIED = {"messages": 0, "scenarios": 0, "files": 0}
N_MESSAGES, N_SCENARIOS, N_FILES = 3000, 1500, 1000

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=N_MESSAGES // 3, deadline=None)
@given(st.binary(max_size=400))
def test_random_bytes_are_rejected(data):
    TRIED["messages"] += 1
    with pytest.raises(p.Rejected):
        p.decode(data, kind=p.COMMAND, run_id=RUN, session=SESSION, count=2)


@settings(max_examples=N_MESSAGES // 3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    version=st.integers(0, 255),
    kind=st.integers(0, 255),
    run=st.sampled_from([b"fuzz-run", b"other", b""]),
    session=st.sampled_from([SESSION, SESSION + 1, 0]),
    tick=st.integers(0, 2**64 - 1),
    time=floats,
    values=st.lists(floats, max_size=300),
    truncate=st.integers(0, 16),
)
def test_structured_messages_accepted_only_when_valid(version, kind, run, session, tick, time, values, truncate):
    """Wrong version, kind, run id, huge arrays, NaN and inf, truncation: each gets its category;
    what passes the decoder then passes the range check only if every value is in range."""
    TRIED["messages"] += 1
    data = struct.pack(
        f"<2sBB32sQQdH{len(values)}d",
        p.MAGIC,
        version,
        kind,
        run.ljust(32, b"\0"),
        session,
        tick,
        time,
        len(values),
        *values,
    )
    if truncate:
        data = data[:-truncate]
    try:
        got_tick, got_time, got = p.decode(data, kind=p.COMMAND, run_id=RUN, session=SESSION, count=2)
    except p.Rejected as e:
        expected = {"malformed", "version", "kind", "run_id", "session", "count", "non_finite"}
        assert e.category in expected
        return
    assert version == p.VERSION and kind == p.COMMAND and run == b"fuzz-run" and session == SESSION
    assert len(values) == 2
    assert not truncate and math.isfinite(time) and got_tick == tick
    try:
        p.check_values(got, MOTOR.output_names, MOTOR.output_min, MOTOR.output_max)
    except p.Rejected as e:
        assert e.category in ("non_finite", "range")
        assert not all(-30 <= v <= 30 for v in values)
        return
    assert all(-30.0 <= v <= 30.0 for v in values)


@settings(max_examples=N_MESSAGES // 3, deadline=None)
@given(rows=st.integers(0, 2000), cols=st.integers(0, 10), junk=st.binary(max_size=64))
def test_replay_messages_checked(rows, cols, junk):
    """Split into parts under MAX_MESSAGE_BYTES, the first a REPLAY, that give back every row."""
    TRIED["messages"] += 1
    table = np.arange(rows * cols, dtype=float).reshape(rows, cols)
    parts = p.encode_replay(RUN, SESSION, table)
    assert all(len(m) <= p.MAX_MESSAGE_BYTES for m in parts)
    assert [p.kind_of(m) for m in parts] == [p.REPLAY] + [p.REPLAY_MORE] * (len(parts) - 1)
    if cols == 6:
        back = np.concatenate([p.decode_replay(m, run_id=RUN, session=SESSION, width=6) for m in parts])
        assert np.array_equal(back, table)
    else:
        with pytest.raises(p.Rejected):
            p.decode_replay(parts[0], run_id=RUN, session=SESSION, width=6)
    with pytest.raises(p.Rejected):
        p.decode_replay(parts[-1] + junk + b"x", run_id=RUN, session=SESSION, width=cols)


BASE = {
    "name": "fuzz",
    "duration": 2.0,
    "step": 0.001,
    "fmi_version": 3,
    "plant": {"slope": 0.01, "track": 1},
    "controllers": {
        "motor": {"impl": "pid", "period": 0.001, "params": {"kp": 400}},
        "speed": {"impl": "fuzzy_pid", "period": 0.02},
    },
    "setpoints": {"v_target": [[0, 0.3], [1, 0.5]]},
    "log": ["v", "x"],
    "log_interval": 0.01,
    "checks": [{"name": "c", "kind": "mean", "signal": "v", "window": [0, 2], "min": 0, "max": 1}],
    "faults": {
        "policy": "stop",
        "reply_timeout": 1.0,
        "inject": [{"action": "drop", "role": "motor", "at": 1.0, "count": 2}],
    },
    "plots": [{"title": "v", "signals": ["v"]}],
    "sweep": {"plant.slope": [0.0, 0.01]},
}


def _paths(node, prefix=()):
    """Every field of the base scenario, as a key path."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield prefix + (k,)
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield prefix + (i,)
            yield from _paths(v, prefix + (i,))


PATHS = list(_paths(BASE))
anything = st.recursive(
    st.none() | st.booleans() | st.integers() | floats | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3),
    max_leaves=6,
)


def test_base_scenario_is_valid():
    assert parse(copy.deepcopy(BASE), "fuzz.yaml").duration == 2.0


@settings(max_examples=N_SCENARIOS, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(path=st.sampled_from(PATHS), value=anything, delete=st.booleans())
def test_every_field_wrong_in_turn_gives_a_clear_error(path, value, delete):
    TRIED["scenarios"] += 1
    data = copy.deepcopy(BASE)
    node = data
    for key in path[:-1]:
        node = node[key]
    if delete and isinstance(node, dict):
        del node[path[-1]]
    else:
        node[path[-1]] = value
    try:
        parse(data, "fuzz.yaml")
    except ScenarioError as e:
        assert str(e).startswith("fuzz.yaml: ") and e.field and e.expected


SHIPPED = sorted((Path(__file__).resolve().parents[1] / "scenarios").rglob("*.yaml"))
TMP = Path(tempfile.mkdtemp(prefix="frobot-fuzz-"))
YAML_BITS = [
    "*a",
    "&a ",
    "[",
    "]",
    "{",
    "}",
    ":",
    "- ",
    "'",
    '"',
    "!!python/object:os.system ",
    "\t",
    "\x00",
    "\u00e9",
    "1e400",
    ".nan",
    "<<: *a",
    "? ",
    "%YAML 1.1\n",
    "---\n",
    "\n  ",
    "#",
]


def _load_bytes(data: bytes) -> None:
    TRIED["files"] += 1
    path = TMP / "fuzz.yaml"
    path.write_bytes(data)
    try:
        load(path)
    except ScenarioError as e:
        assert str(e).startswith(f"{path}: ") and e.field and e.expected
        assert len(str(e)) < 2000


@settings(max_examples=N_FILES // 2, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.binary(max_size=300) | st.text(max_size=300).map(str.encode))
def test_any_file_gives_a_scenario_or_a_clear_error(data):
    _load_bytes(data)


@settings(max_examples=N_FILES // 2, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    path=st.sampled_from(SHIPPED),
    edits=st.lists(st.tuples(st.floats(0, 1), st.sampled_from(YAML_BITS), st.integers(0, 3)), min_size=1, max_size=4),
)
def test_shipped_files_edited_at_random_give_a_clear_error(path, edits):
    """A real scenario with YAML syntax put in, or characters cut out, at random places."""
    text = path.read_text()
    for where, bit, cut in edits:
        i = int(where * len(text))
        text = text[:i] + bit + text[i + cut :]
    _load_bytes(text.encode("utf-8", "surrogatepass"))


def test_counts():
    """How much was tried (docs/faults.md reports these numbers)."""
    assert TRIED["messages"] >= N_MESSAGES - 3 and TRIED["scenarios"] >= N_SCENARIOS
    assert TRIED["files"] >= N_FILES
    print(
        f"\nfuzzed {TRIED['messages']} messages, {TRIED['scenarios']} scenario variants and "
        f"{TRIED['files']} scenario files"
    )
