"""A hostile plain-TCP client for the tests: it connects to a bridge, reads the run's session and
current tick off the motor's inputs (anyone who can subscribe can), then sends the motor
controller every kind of bad input message and one 50 kB message that no link may carry without
fragmenting, `repeat` rounds. After each round it asks the controller's info reply for its
rejection counts until that round is in (10 s at most), then prints
{"sent": {category: n}, "info": {...}, "rounds": [{"counted": n, "wanted": n, "after_s": s}],
"ticking_after": bool}: a round never counted says when, and whether the controller still
answered (counted None); ticking_after, whether the bridge still sent inputs after the last.

    input_injector.py ENDPOINT RUN REPEAT
"""

from __future__ import annotations

import json
import secrets
import sys
import time

import numpy as np
import zenoh

from frobot.controllers import protocol as p
from frobot.controllers.net import config, wait_matched

endpoint, run_id, repeat = sys.argv[1], sys.argv[2], int(sys.argv[3])
field = p.run_id_field(run_id)
key = f"frobot/{run_id}/in/motor"
conf = config(connect=[endpoint])
conf.insert_json5("transport/shared_memory/enabled", "true")  # Zenoh's default; ours is off, so unused
with zenoh.open(conf) as s:

    def next_input(timeout: float) -> bytes | None:
        """The motor's next input message (anyone subscribed sees it), None after `timeout` s."""
        sniff = s.declare_subscriber(key, zenoh.handlers.RingChannel(1))
        deadline = time.monotonic() + timeout
        while (sample := sniff.try_recv()) is None and time.monotonic() < deadline:
            time.sleep(0.001)
        sniff.undeclare()
        return None if sample is None else sample.payload.to_bytes()

    data = next_input(60.0)
    if data is None:
        sys.exit(f"no input message on {key} within 60 s: is the run going?")
    session, tick = p.session_of(data), p.HEADER.unpack_from(data)[5]
    values = list(
        p.decode(data, kind=p.INPUTS, run_id=field, session=session, count=(len(data) - p.HEADER.size) // 8)[2]
    )  # the role's inputs, as sent
    replay = p.encode_replay(field, session, np.zeros((0, 2 + len(values))))[0]
    good = p.encode(p.INPUTS, field, session, tick, tick * 0.001, values)
    kinds = {
        "empty": b"",
        "replay": [replay, replay[:3] + bytes([p.REPLAY_MORE]) + replay[4:]],
        "tick": [
            p.encode(p.INPUTS, field, session, 0, 0.0, values),
            p.encode(p.INPUTS, field, session, tick + 10**6, (tick + 10**6) * 0.001, values),
        ],
        "session": p.encode(p.INPUTS, field, secrets.randbits(64) | 1, tick + 1, (tick + 1) * 0.001, values),
        "non_finite": p.encode(p.INPUTS, field, session, tick + 1, float("nan"), values),
        "malformed": b"\x00garbage",
        "version": good[:2] + bytes([7]) + good[3:],
        "count": p.encode(p.INPUTS, field, session, tick + 1, (tick + 1) * 0.001, values + [0.0]),
        "kind": p.encode(p.COMMAND, field, session, tick + 1, (tick + 1) * 0.001, [0.0, 0.0]),
        "run_id": p.encode(p.INPUTS, p.run_id_field("someone-else"), session, tick + 1, (tick + 1) * 0.001, values),
        "oversize": b"FB" + bytes(30500),  # over MAX_MESSAGE_BYTES, under what Zenoh delivers
    }
    sent: dict[str, int] = {}
    info: dict = {}  # the controller's last info reply
    rounds = []

    def counted() -> int | None:
        """The controller's rejections but the oversize ones (of the 50 kB messages, how many
        Zenoh delivers varies), or None when it did not answer."""
        for reply in s.get(f"frobot/{run_id}/info/motor", timeout=2.0):
            if reply.ok is not None:
                info.update(json.loads(reply.ok.payload.to_string()))
                return sum(n for k, n in info["rejected"].items() if k != "oversize")
        return None

    # Blocking, not Zenoh's default for a put (dropped when the link is congested): the test
    # counts what the controller rejected, so none may be lost on the way.
    pub = s.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
    assert wait_matched(pub, 10.0), f"no subscriber of {key} known after 10 s"  # else the puts are dropped
    for _ in range(repeat):
        started = time.monotonic()
        for kind, messages in kinds.items():
            for m in messages if isinstance(messages, list) else [messages]:
                pub.put(m)
                sent[kind] = sent.get(kind, 0) + 1
            time.sleep(0.01)
        pub.put(b"x" * 50000)  # dropped where it arrives (reassembled over 31 kB): never forwarded
        wanted = sum(n for k, n in sent.items() if k != "oversize")
        n = counted()
        while (n is None or n < wanted) and time.monotonic() - started < 10.0:
            time.sleep(0.05)
            n = counted()
        rounds.append({"counted": n, "wanted": wanted, "after_s": round(time.monotonic() - started, 3)})
        if n is None or n < wanted:
            break  # (the rounds say which and when)
    # still ticking after the last round: the attack was during the run, not after its end
    later = next_input(2.0)
    ticking_after = later is not None and p.HEADER.unpack_from(later)[5] > tick
    deadline = time.monotonic() + 2.0  # the last oversize ones, for the info printed
    while info.get("rejected_total", 0) < sum(sent.values()) and time.monotonic() < deadline:
        time.sleep(0.1)
        counted()
print(json.dumps({"sent": sent, "info": info, "rounds": rounds, "ticking_after": ticking_after}))
