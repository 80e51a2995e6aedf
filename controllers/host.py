"""Run one controller implementation as its own process, talking to the bridge over Zenoh.

    frobot controller motor --impl pid --run-id R --connect tcp/127.0.0.1:7447

The process asks the bridge for its role's configuration (period and parameters from the
scenario), declares its liveliness token, then answers each input message with a command for
the same tick. An empty input message ends it.

Recovery (docs/faults.md): inputs for the tick it last answered get the same reply again without
stepping (a lost reply is asked for again, and the controller's state does not move twice); a
REPLAY message resets the controller and steps it through every input the bridge had sent its
predecessor, so a restarted controller continues exactly where the killed one was. This rests on
the SDK's contract: a controller's outputs depend only on its parameters and its inputs so far.
"""
from __future__ import annotations

import json
import os
import socket
import sys
import time
from typing import Any

import zenoh

from frobot.controllers import protocol
from frobot.controllers.net import open_session
from frobot.controllers.protocol import keys
from frobot.controllers.roles import role as get_role
from frobot.controllers.sdk import implementation


def fetch_config(session: zenoh.Session, run_id: str, role: str, timeout: float) -> dict[str, Any]:
    key = f"{keys(run_id)['config']}/{role}"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for reply in session.get(key, timeout=1.0):
            if reply.ok is not None:
                return json.loads(reply.ok.payload.to_string())
        time.sleep(0.1)
    raise TimeoutError(f"no bridge answered {key} within {timeout:g} s (is `frobot bridge` or "
                       f"`frobot run` running with run id {run_id!r}, and reachable?)")


def local_address(endpoints: list[str]) -> str | None:
    """This host's address toward the first tcp/udp endpoint it connects to (no packet is sent)."""
    for ep in endpoints or []:
        proto, _, rest = ep.partition("/")
        host, _, port = rest.rpartition(":")
        if proto in ("tcp", "udp", "tls", "quic") and host and port.isdigit():
            try:
                with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                    s.connect((host.strip("[]"), int(port)))
                    return s.getsockname()[0]
            except OSError:
                return None
    return None


def serve(role_name: str, impl: str, *, run_id: str, zenoh_config: zenoh.Config,
          params: dict[str, Any] | None = None, wait: float = 60.0, quiet: bool = False,
          connect: list[str] | None = None) -> int:
    role = get_role(role_name)
    cls = implementation(role_name, impl)
    k = keys(run_id)
    run_field = protocol.run_id_field(run_id)
    say = (lambda *a: None) if quiet else (lambda *a: print(f"[{role_name}]", *a, file=sys.stderr, flush=True))
    with open_session(zenoh_config) as session:
        cfg = fetch_config(session, run_id, role_name, wait)
        own = dict(params or {})
        if cfg["impl"] == impl:
            merged = {**cfg["params"], **own}
        else:  # a swapped-in implementation keeps its own defaults
            say(f"scenario names impl {cfg['impl']!r}, running {impl!r} with its own parameters")
            merged = own
        controller = cls(cfg["period"], **merged)
        controller.reset()
        n_in = role.input_size
        info = json.dumps({"host": os.environ.get("FROBOT_HOST") or socket.gethostname(),
                           "address": local_address(connect or []), "pid": os.getpid(), "impl": impl})
        info_q = session.declare_queryable(f"{k['info']}/{role_name}",
                                           lambda q: q.reply(q.key_expr, info))
        inputs = session.declare_subscriber(f"{k['in']}/{role_name}", zenoh.handlers.FifoChannel(4096))
        publisher = session.declare_publisher(f"{k['cmd']}/{role_name}", express=True)
        # a put before the bridge's subscriber is known here is dropped: be sure it is, then say so
        deadline = time.monotonic() + wait
        while not publisher.matching_status and time.monotonic() < deadline:
            time.sleep(0.001)
        token = session.liveliness().declare_token(f"{k['alive']}/{role_name}")
        say(f"{impl} ready on run {run_id!r}, period {cfg['period']} s")
        rejected = 0
        replayed: int | None = None  # ticks replayed so far, while a replay is coming in
        last_tick, last_reply = None, b""
        while True:
            payload = inputs.recv().payload.to_bytes()
            if not payload:
                break  # the bridge ended the run
            try:
                kind = protocol.kind_of(payload)
                if kind in (protocol.REPLAY, protocol.REPLAY_MORE):  # the first part resets, the rest go on
                    rows = protocol.decode_replay(payload, run_id=run_field, width=2 + n_in)
                    if kind == protocol.REPLAY:
                        controller.reset()
                        replayed, last_tick = 0, None
                    for row in rows:
                        controller.step(float(row[1]), role.unpack_inputs(row[2:].tolist()))
                    if len(rows):
                        last_tick = int(rows[-1, 0])
                    replayed = (replayed or 0) + len(rows)
                    continue
                tick, t, values = protocol.decode(payload, kind=protocol.INPUTS, run_id=run_field, count=n_in)
            except protocol.Rejected as e:
                rejected += 1
                say(f"rejected input message: {e}")
                continue
            if replayed is not None:
                say(f"replayed {replayed} ticks")
                replayed = None
            if tick == last_tick and last_reply:  # asked again: the reply was lost, do not step twice
                publisher.put(last_reply)
                continue
            out = role.pack_outputs(controller.step(t, role.unpack_inputs(values)))
            last_tick, last_reply = tick, protocol.encode(protocol.COMMAND, run_field, tick, t, out)
            publisher.put(last_reply)
        token.undeclare()
        info_q.undeclare()
        say(f"done ({rejected} input messages rejected)")
    return 0
