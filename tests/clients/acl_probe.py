"""Probe the router's access control: an *actor* session (one certificate) tries each operation
that belongs to one part of a run, an *observer* session (the certificate of the part it would
fool) looks whether it went through. Prints {operation: true if the observer saw it}.

    acl_probe.py RUN OPERATION ACTOR.json5 OBSERVER.json5

Operations (the part they belong to in brackets):
  serve_config   answer config/motor with forged parameters          [plant]    observer: motor
  serve_info     answer info/motor with a forged host                [motor]    observer: plant
  alive_token    hold alive/motor                                    [motor]    observer: plant
  bridge_token   hold the bridge's token                             [plant]    observer: motor
  serve_plant    answer info/plant                                   [plant]    observer: plant
  put_inputs     publish on in/motor                                 [plant]    observer: motor
  put_command    publish on cmd/motor                                [motor]    observer: plant
  read_inputs    subscribe to in/motor (another role's inputs)       [motor]    observer: plant (publishes)
"""

from __future__ import annotations

import json
import sys
import time

import zenoh

run, op, actor_conf, observer_conf = sys.argv[1:5]
base = f"frobot/{run}"
FORGED = json.dumps(
    {
        "run_id": run,
        "role": "motor",
        "impl": "pid",
        "period": 0.001,
        "step": 0.001,
        "params": {"kp": 0.0, "ki": 0.0, "kd": 0.0},
        "session": 1,
        "host": "forged-host",
    }
)


def replies(session: zenoh.Session, key: str) -> list[str]:
    return [r.ok.payload.to_string() for r in session.get(key, timeout=2.0) if r.ok is not None]


def received(sub) -> bool:
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        if sub.try_recv() is not None:
            return True
        time.sleep(0.02)
    return False


with zenoh.open(zenoh.Config.from_file(actor_conf)) as actor, zenoh.open(zenoh.Config.from_file(observer_conf)) as obs:
    seen = False
    if op in ("serve_config", "serve_info", "serve_plant"):
        key = {
            "serve_config": f"{base}/config/motor",
            "serve_info": f"{base}/info/motor",
            "serve_plant": f"{base}/info/plant",
        }[op]
        q = actor.declare_queryable(key, lambda query: query.reply(query.key_expr, FORGED))
        time.sleep(0.5)
        seen = FORGED in replies(obs, key)
    elif op in ("alive_token", "bridge_token"):
        key = f"{base}/alive/motor" if op == "alive_token" else f"{base}/bridge"
        token = actor.liveliness().declare_token(key)
        time.sleep(0.5)
        seen = any(r.ok is not None for r in obs.liveliness().get(key, timeout=2.0))
    elif op in ("put_inputs", "put_command"):
        key = f"{base}/in/motor" if op == "put_inputs" else f"{base}/cmd/motor"
        sub = obs.declare_subscriber(key, zenoh.handlers.FifoChannel(64))
        time.sleep(0.5)
        for _ in range(5):
            actor.put(key, b"probe")
            time.sleep(0.05)
        seen = received(sub)
    elif op == "read_inputs":
        sub = actor.declare_subscriber(f"{base}/in/motor", zenoh.handlers.FifoChannel(64))
        time.sleep(0.5)
        for _ in range(5):
            obs.put(f"{base}/in/motor", b"probe")
            time.sleep(0.05)
        seen = received(sub)
    else:
        sys.exit(f"unknown operation {op!r}")
print(json.dumps({op: seen}))
