"""A hostile Zenoh client for the tests: it publishes malformed commands to
frobot/<run>/cmd/<role>, one of each kind, and prints how many it sent as JSON.

It first reads the run's session nonce off the role's inputs, as anyone who can subscribe to
them can (plain TCP: anyone on the network), so that its stale and future ticks are rejected for
their tick and not merely for a wrong session. Where it may not subscribe (secured mode, another
role's certificate), it gives up after 5 s and uses session 0; so too waiting for the bridge's
command subscriber to be known before it publishes."""

from __future__ import annotations

import json
import sys
import time

import zenoh

from frobot.controllers import protocol as p
from frobot.controllers.net import config, wait_matched

endpoint, run_id, role, repeat = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
config_file = sys.argv[5] if len(sys.argv) > 5 else None  # a Zenoh JSON5 file (TLS), else plain
run = p.run_id_field(run_id)
with zenoh.open(config(connect=[] if config_file else [endpoint], config_file=config_file)) as s:
    session = 0
    inputs = s.declare_subscriber(f"frobot/{run_id}/in/{role}", zenoh.handlers.FifoChannel(16))
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and not session:
        sample = inputs.try_recv()
        if sample is None:
            time.sleep(0.01)
        else:
            session = p.session_of(sample.payload.to_bytes()) or 0
    inputs.undeclare()
    good = p.encode(p.COMMAND, run, session, 10**9, 0.0, [1.0, 1.0])
    kinds = {
        "malformed": [b"\x00\x01garbage", b"FB", b""],
        "version": [good[:2] + bytes([7]) + good[3:]],
        "run_id": [p.encode(p.COMMAND, p.run_id_field("someone-else"), session, 5, 0.005, [1.0, 1.0])],
        "count": [p.encode(p.COMMAND, run, session, 5, 0.005, [1.0, 1.0, 1.0])],
        "non_finite": [p.encode(p.COMMAND, run, session, 10**9, 0.0, [float("nan"), 1.0])],
        "range": [p.encode(p.COMMAND, run, session, 10**9, 0.0, [1e6, 1.0])],
        "tick": [p.encode(p.COMMAND, run, session, 0, 0.0, [1.0, 1.0]), good],  # replayed and future ticks
    }
    pub = s.declare_publisher(f"frobot/{run_id}/cmd/{role}")
    wait_matched(pub, 5.0)  # else the puts are dropped here; where it may not publish, it gives up after 5 s
    sent = {k: 0 for k in kinds}
    for _ in range(repeat):
        for kind, messages in kinds.items():
            for m in messages:
                pub.put(m)
                sent[kind] += 1
        time.sleep(0.01)
    time.sleep(0.2)
print(json.dumps(sent))
