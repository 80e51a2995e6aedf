"""A client with a valid certificate of the wrong role, for the secured-run test: for `seconds`
it serves a forged config/motor (kp = ki = kd = 0) and a forged info/motor (host "forged-host"),
holds an alive/motor token, and listens to the motor's inputs and commands. Prints how many of
those it read as JSON (on SIGTERM too).

    forger.py RUN CONFIG.json5 SECONDS
"""

from __future__ import annotations

import json
import signal
import sys
import time

import zenoh

run, conf, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
base = f"frobot/{run}"
forged_config = json.dumps(
    {
        "run_id": run,
        "role": "motor",
        "impl": "pid",
        "period": 0.001,
        "step": 0.001,
        "params": {"kp": 0.0, "ki": 0.0, "kd": 0.0},
        "session": 1,
    }
)
forged_info = json.dumps({"host": "forged-host", "pid": 1, "impl": "pid"})
with zenoh.open(zenoh.Config.from_file(conf)) as s:
    held = [
        s.declare_queryable(f"{base}/config/motor", lambda q: q.reply(q.key_expr, forged_config)),
        s.declare_queryable(f"{base}/info/motor", lambda q: q.reply(q.key_expr, forged_info)),
        s.liveliness().declare_token(f"{base}/alive/motor"),
    ]
    read = {"inputs": 0, "commands": 0}
    subs = {
        "inputs": s.declare_subscriber(f"{base}/in/motor", zenoh.handlers.FifoChannel(100000)),
        "commands": s.declare_subscriber(f"{base}/cmd/motor", zenoh.handlers.FifoChannel(100000)),
    }
    print("holding", file=sys.stderr, flush=True)
    deadline = time.monotonic() + seconds
    signal.signal(signal.SIGTERM, lambda *a: globals().update(deadline=0.0))
    while time.monotonic() < deadline:
        for name, sub in subs.items():
            while sub.try_recv() is not None:
                read[name] += 1
        time.sleep(0.05)
print(json.dumps(read))
