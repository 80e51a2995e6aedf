"""Run one controller implementation as its own process, talking to the bridge over Zenoh.

    frobot controller motor --impl pid --run-id R --connect tcp/127.0.0.1:7447

The process asks the bridge for its role's configuration (period, parameters and the bridge
run's session nonce), declares its liveliness token, then answers each input message with a
command for the same tick. The run is over when the bridge's liveliness token
(`frobot/<run>/bridge`) disappears: the process exits 0, or with `--stay` waits for a new bridge.

It checks what it receives as strictly as the bridge does (docs/cosim.md): a message that is
empty, oversized, malformed, of another run or an older session, with a non-finite value, or
for a tick that is not the next one (lockstep) is rejected, counted by category and never
stepped on; the counts are in its `info/<role>` reply (`rejected`), which the bridge can put in
the run's summary. Nothing it receives ends it.

Recovery (docs/faults.md): inputs for the tick it last answered get the same reply again without
stepping (a lost reply is asked for again, and the controller's state does not move twice); a
REPLAY message, sent to a controller that has not stepped yet in this session, resets it and
steps it through every input the bridge had sent its predecessor, so a restarted controller
continues exactly where the killed one was. This rests on the SDK's contract: a controller's
outputs depend only on its parameters and its inputs so far.

A message of a session other than the configured one means a new bridge run (a restarted
bridge on the same run id), or a stale or foreign sender: the process asks for the config again
and, if the bridge now serving it has that session, resets and reconfigures; otherwise it
rejects the message (at most one such check every 0.5 s, so a flood of made-up sessions costs
little).
"""

from __future__ import annotations

import json
import math
import os
import socket
import sys
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np
import zenoh

from frobot.controllers import protocol
from frobot.controllers.net import open_session
from frobot.controllers.protocol import Rejected, keys
from frobot.controllers.roles import role as get_role
from frobot.controllers.sdk import Controller, implementation

SESSION_CHECK_EVERY = 0.5  # s between two config fetches for an unknown session


def _valid_config(cfg: Any) -> bool:
    """A config reply with what a controller needs, of the right types (a bad one is left out)."""

    def positive(v: Any) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0

    return (
        isinstance(cfg, dict)
        and isinstance(cfg.get("session"), int)
        and not isinstance(cfg["session"], bool)
        and positive(cfg.get("period"))
        and positive(cfg.get("step"))
        and isinstance(cfg.get("impl"), str)
        and isinstance(cfg.get("params", {}), dict)
    )


def fetch_configs(session: zenoh.Session, run_id: str, role: str, timeout: float) -> list[dict[str, Any]]:
    """Every config reply for `role` (one per bridge answering), waiting up to `timeout` s for
    the first; [] when none. A reply that is not a valid config (see _valid_config) is left out."""
    key = f"{keys(run_id)['config']}/{role}"
    deadline = time.monotonic() + timeout
    while True:
        found = []
        for reply in session.get(key, timeout=min(1.0, max(0.05, timeout))):
            if reply.ok is None:
                continue
            try:
                cfg = json.loads(reply.ok.payload.to_string())
                if _valid_config(cfg):
                    found.append(cfg)
            except ValueError:
                continue
        if found or time.monotonic() >= deadline:
            return found
        time.sleep(0.1)


def fetch_config(
    session: zenoh.Session, run_id: str, role: str, timeout: float, not_session: int | None = None
) -> dict[str, Any]:
    """The config of the bridge serving `role` (not of session `not_session`: the one that ended)."""
    deadline = time.monotonic() + timeout
    while True:
        fresh = [
            c
            for c in fetch_configs(session, run_id, role, max(0.0, deadline - time.monotonic()))
            if c["session"] != not_session
        ]
        if fresh:
            return fresh[0]
        if time.monotonic() >= deadline:
            raise TimeoutError(
                f"no bridge answered {keys(run_id)['config']}/{role} within {timeout:g} s "
                f"(is `frobot bridge` or `frobot run` running with run id {run_id!r}, and reachable?)"
            )
        time.sleep(0.1)


def local_address(endpoints: list[str]) -> str | None:
    """This host's address toward the first tcp/udp endpoint it connects to (no packet is sent)."""
    for ep in endpoints or []:
        proto, _, rest = ep.partition("/")
        host, _, port = rest.rpartition(":")
        if proto in ("tcp", "udp", "tls", "quic") and host and port.isdigit():
            host = host.strip("[]")
            family = socket.AF_INET6 if ":" in host else socket.AF_INET
            try:
                with socket.socket(family, socket.SOCK_DGRAM) as s:
                    s.connect((host, int(port)))
                    return s.getsockname()[0]
            except OSError:
                return None
    return None


class Host:
    """One controller process's side of a run: the state of the session it serves, and the
    checks every message goes through before the controller sees it."""

    def __init__(
        self,
        session: zenoh.Session,
        role_name: str,
        impl: str,
        run_id: str,
        *,
        params: dict[str, Any],
        say: Callable[..., None],
        connect: list[str],
    ):
        self.session, self.role_name, self.impl, self.run_id = session, role_name, impl, run_id
        self.role, self.cls = get_role(role_name), implementation(role_name, impl)
        self.params, self.say = params, say
        self.k = keys(run_id)
        self.run_field = protocol.run_id_field(run_id)
        self.rejected: Counter[str] = Counter()
        self.old_sessions: set[int] = set()
        self.bridge_session: int | None = None
        self._checked_at = -math.inf
        self._identity = {
            "host": os.environ.get("FROBOT_HOST") or socket.gethostname(),
            "address": local_address(connect),
            "pid": os.getpid(),
            "impl": impl,
        }

    # --- configuration (one per bridge run) --------------------------------------------------
    def configure(self, cfg: dict[str, Any]) -> None:
        """Reset for the bridge run whose config this is."""
        if self.bridge_session is not None:
            self.old_sessions.add(self.bridge_session)
        own = dict(self.params)
        if cfg.get("impl") == self.impl:
            merged = {**cfg.get("params", {}), **own}
        else:  # a swapped-in implementation keeps its own defaults
            self.say(f"scenario names impl {cfg.get('impl')!r}, running {self.impl!r} with its own parameters")
            merged = own
        self.controller: Controller = self.cls(cfg["period"], **merged)
        self.controller.reset()
        self.bridge_session = cfg["session"]
        self.step = float(cfg["step"])
        self.period_ticks = max(1, int(round(cfg["period"] / self.step)))
        self.realtime = bool(cfg.get("realtime", False))
        self.last_tick: int | None = None  # the last tick answered (or replayed) in this session
        self.last_reply = b""
        self.replaying = False  # between a REPLAY and the first inputs after it

    def info(self) -> str:
        return json.dumps(
            {
                **self._identity,
                "session": self.bridge_session,
                "rejected": dict(self.rejected),
                "rejected_total": sum(self.rejected.values()),
            }
        )

    # --- checks ---------------------------------------------------------------------------
    def _checked(self, decode: Callable[[], Any], payload: bytes) -> Any:
        """decode(); when it rejects the session only, and a new bridge run has it, again."""
        try:
            return decode()
        except Rejected as e:
            if e.category != "session" or not self._new_bridge(protocol.session_of(payload)):
                raise
        return decode()

    def _new_bridge(self, session: int | None) -> bool:
        """A message of another session: True (reconfigured) when the bridge now serving the
        config has it, else False (the message is rejected)."""
        now = time.monotonic()
        if session in self.old_sessions or now - self._checked_at < SESSION_CHECK_EVERY:
            return False
        self._checked_at = now
        for cfg in fetch_configs(self.session, self.run_id, self.role_name, 1.0):
            if cfg["session"] == session:
                old = self.bridge_session
                try:
                    self.configure(cfg)
                except (TypeError, ValueError) as e:  # parameters this implementation does not take
                    self.say(f"the config of session {session:#x} is not usable: {e}")
                    return False
                self.say(
                    f"a new bridge run on {self.run_id!r} (session {session:#x}, was {old:#x}): reset and reconfigured"
                )
                return True
        return False

    def _expect(self, tick: int, t: float) -> None:
        """The tick must be the next one due (lockstep), or later (real time); its time tick x step."""
        expected = 0 if self.last_tick is None else self.last_tick + self.period_ticks
        if self.realtime:
            if tick < expected or tick % self.period_ticks:
                raise Rejected("tick", f"tick {tick}: stale or not on this role's period ({self.period_ticks} ticks)")
        elif tick != expected:
            raise Rejected("tick", f"tick {tick}, expected tick {expected}")
        if abs(t - tick * self.step) > 1e-9 * max(1.0, abs(t)):
            raise Rejected("tick", f"time {t!r} s is not tick {tick} x step {self.step:g} s")

    def _replay(self, payload: bytes, kind: int) -> None:
        rows = self._checked(
            lambda: protocol.decode_replay(
                payload, run_id=self.run_field, session=self.bridge_session, width=2 + self.role.input_size
            ),
            payload,
        )
        if kind == protocol.REPLAY:
            if self.last_tick is not None and not self.replaying:
                raise Rejected(
                    "replay",
                    f"a replay after tick {self.last_tick} was answered: only a controller "
                    "that has not stepped yet is replayed",
                )
        elif not self.replaying:
            raise Rejected("replay", "more of a replay that did not begin")
        start = 0 if kind == protocol.REPLAY else self.last_tick + self.period_ticks
        ticks = start + self.period_ticks * np.arange(len(rows))
        if len(rows) and (
            not np.array_equal(rows[:, 0], ticks)
            or not np.allclose(rows[:, 1], ticks * self.step, rtol=1e-9, atol=1e-12)
        ):
            raise Rejected("replay", f"replay rows are not ticks {start}, {start + self.period_ticks}, ... in order")
        if not np.isfinite(rows).all():
            raise Rejected("non_finite", "a replayed input is not finite")
        if kind == protocol.REPLAY:
            self.controller.reset()
            self.last_tick, self.last_reply, self.replaying = None, b"", True
        for row in rows:
            self.controller.step(float(row[1]), self.role.unpack_inputs(row[2:].tolist()))
        if len(rows):
            self.last_tick = int(rows[-1, 0])

    def handle(self, payload: bytes) -> bytes | None:
        """One input message: the command to publish (None: nothing to answer). Raises Rejected."""
        if not payload:
            raise Rejected("empty", "an empty message (the run ends when the bridge's liveliness token goes)")
        if len(payload) > protocol.MAX_MESSAGE_BYTES:
            raise Rejected("oversize", f"{len(payload)} bytes, over {protocol.MAX_MESSAGE_BYTES}")
        kind = protocol.kind_of(payload)
        if kind in (protocol.REPLAY, protocol.REPLAY_MORE):
            self._replay(payload, kind)
            return None
        tick, t, values = self._checked(
            lambda: protocol.decode(
                payload,
                kind=protocol.INPUTS,
                run_id=self.run_field,
                session=self.bridge_session,
                count=self.role.input_size,
            ),
            payload,
        )
        if tick == self.last_tick and self.last_reply:  # asked again: the reply was lost, do not step twice
            return self.last_reply
        self._expect(tick, t)
        if not all(map(math.isfinite, values)):
            raise Rejected("non_finite", "an input value is not finite")
        if self.replaying:
            self.say(f"replayed up to tick {self.last_tick}")
            self.replaying = False
        out = self.role.pack_outputs(self.controller.step(t, self.role.unpack_inputs(values)))
        self.last_tick = tick
        self.last_reply = protocol.encode(protocol.COMMAND, self.run_field, self.bridge_session, tick, t, out)
        return self.last_reply

    def reject(self, error: Rejected) -> None:
        self.rejected[error.category] += 1
        n = sum(self.rejected.values())
        if n <= 10 or n % 1000 == 0:  # say the first few, then now and then: a flood must not flood the log
            self.say(f"rejected input message ({n} so far): {error}")


def _bridge_alive(session: zenoh.Session, key: str) -> bool:
    return any(r.ok is not None for r in session.liveliness().get(key, timeout=1.0))


def serve(
    role_name: str,
    impl: str,
    *,
    run_id: str,
    zenoh_config: zenoh.Config,
    params: dict[str, Any] | None = None,
    wait: float = 60.0,
    quiet: bool = False,
    connect: list[str] | None = None,
    stay: bool = False,
) -> int:
    """Serve bridge runs on `run_id` until the bridge's liveliness token goes (then exit 0), or
    with `stay` serve the next bridge run too. TimeoutError when no bridge answers within `wait` s."""
    say = (lambda *a: None) if quiet else (lambda *a: print(f"[{role_name}]", *a, file=sys.stderr, flush=True))
    with open_session(zenoh_config) as session:
        host = Host(session, role_name, impl, run_id, params=dict(params or {}), say=say, connect=connect or [])
        k = host.k
        host.configure(fetch_config(session, run_id, role_name, wait))
        inputs = session.declare_subscriber(f"{k['in']}/{role_name}", zenoh.handlers.FifoChannel(4096))
        # the bridge's token going wakes the loop: a put local to this session, carrying a random
        # token no remote sender can know
        wake_token = os.urandom(16)
        waker = session.declare_publisher(f"{k['in']}/{role_name}", allowed_destination=zenoh.Locality.SESSION_LOCAL)
        watch = session.liveliness().declare_subscriber(
            k["bridge"], lambda s: s.kind == zenoh.SampleKind.DELETE and waker.put(wake_token), history=True
        )
        info_q = session.declare_queryable(f"{k['info']}/{role_name}", lambda q: q.reply(q.key_expr, host.info()))
        publisher = session.declare_publisher(f"{k['cmd']}/{role_name}", express=True)
        # a put before the bridge's subscriber is known here is dropped: be sure it is, then say so
        deadline = time.monotonic() + wait
        while not publisher.matching_status and time.monotonic() < deadline:
            time.sleep(0.001)
        token = session.liveliness().declare_token(f"{k['alive']}/{role_name}")
        say(f"{impl} ready on run {run_id!r}, period {host.period_ticks * host.step:g} s")
        try:
            while True:
                payload = inputs.recv().payload.to_bytes()
                if payload == wake_token:
                    if _bridge_alive(session, k["bridge"]):
                        continue  # another bridge holds the run: its first message reconfigures us
                    say(f"the bridge of run {run_id!r} is gone (session {host.bridge_session:#x})")
                    if not stay:
                        break
                    say("waiting for a new bridge (--stay)")
                    host.configure(fetch_config(session, run_id, role_name, wait, not_session=host.bridge_session))
                    say(f"serving the new bridge run (session {host.bridge_session:#x})")
                    continue
                try:
                    reply = host.handle(payload)
                except Rejected as e:
                    host.reject(e)
                    continue
                if reply is not None:
                    publisher.put(reply)
        finally:
            token.undeclare()
            watch.undeclare()
            info_q.undeclare()
        total = sum(host.rejected.values())
        say(f"done ({total} input messages rejected{': ' + json.dumps(dict(host.rejected)) if total else ''})")
    return 0
