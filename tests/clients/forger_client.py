"""A forger on a plain network for the tests: it follows the bridge's inputs for a role and, for
each, publishes well-formed commands for the next few ticks on that role's command key, as if it
were the controller (some arrive before the real controller's), until it sent `rounds` x 3 or the
inputs stop for 2 s. Prints what it sent as JSON."""

from __future__ import annotations

import json
import sys
import time

import zenoh

from frobot.controllers import protocol as p
from frobot.controllers.net import config, wait_matched

endpoint, run_id, role, rounds = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
run = p.run_id_field(run_id)
session = zenoh.open(config(connect=[endpoint]))
inputs = session.declare_subscriber(f"frobot/{run_id}/in/{role}", zenoh.handlers.FifoChannel(4096))
pub = session.declare_publisher(f"frobot/{run_id}/cmd/{role}")
assert wait_matched(pub, 10.0), "the bridge's command subscriber not known after 10 s"  # else puts drop
sent, first = 0, None
deadline, last = time.monotonic() + 60, None
while sent < 3 * rounds and time.monotonic() < deadline:
    sample = inputs.try_recv()
    if sample is None:
        if last is not None and time.monotonic() - last > 2.0:
            break  # no inputs for 2 s since the first: the run is over (the forgery was seen)
        time.sleep(0.0001)
        continue
    last = time.monotonic()
    payload = sample.payload.to_bytes()
    tick, session_nonce = p.tick_of(payload), p.session_of(payload)  # anyone who can subscribe reads them
    if tick is None:
        continue
    first = tick + 1 if first is None else first
    for k in (tick + 1, tick + 2, tick + 3):
        pub.put(p.encode(p.COMMAND, run, session_nonce, k, k * 1e-3, [5.0, 5.0]))
        sent += 1
print(json.dumps({"sent": sent, "from_tick": first}), flush=True)
inputs.undeclare()
try:
    session.close()
except zenoh.ZError:  # the bridge may have ended the run meanwhile
    pass
