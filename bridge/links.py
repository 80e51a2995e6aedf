"""How the bridge reaches its controllers: in the same process, or over Zenoh.

Both give the same numbers bit for bit: values cross as float64 either way, and the controllers
run the same code on the same inputs.
"""
from __future__ import annotations

import json
import os
import socket
import threading
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np
import zenoh

from frobot.controllers import protocol
from frobot.controllers.protocol import keys
from frobot.bridge.scenario import ControllerSpec
from frobot.controllers.roles import ROLES
from frobot.controllers.sdk import implementation


class ControllerFault(RuntimeError):
    """A controller left or missed its deadline."""

    def __init__(self, role: str, kind: str, detail: str, detected_after_s: float):
        super().__init__(f"{role}: {kind}: {detail}")
        self.role, self.kind, self.detail, self.detected_after_s = role, kind, detail, detected_after_s
        self.partial: dict[str, np.ndarray] = {}  # valid replies of this tick gathered before the fault


class StartError(RuntimeError):
    pass


@dataclass
class Reply:
    role: str
    tick: int
    values: list[float] | tuple[float, ...]


class InprocLink:
    """Controllers as objects in the bridge's process: no network, for tests and sweeps."""

    transport = "inproc"

    def __init__(self, controllers: dict[str, ControllerSpec]):
        self.controllers = {}
        for name, spec in controllers.items():
            cls = implementation(name, spec.impl)
            self.controllers[name] = cls(spec.period, **spec.params)
        self.replies: dict[str, Reply] = {}
        self.rejected: Counter[str] = Counter()
        self.rejections: list[dict[str, Any]] = []

    def start(self, timeout: float) -> dict[str, dict[str, Any]]:
        for c in self.controllers.values():
            c.reset()
        host = socket.gethostname()
        return {name: {"host": host, "impl": c.name, "transport": "inproc"} for name, c in self.controllers.items()}

    def _step(self, role: str, tick: int, t: float, values: np.ndarray) -> list[float]:
        """One controller step on its inputs; its outputs checked as a remote reply would be."""
        r = ROLES[role]
        out = r.pack_outputs(self.controllers[role].step(t, r.unpack_inputs(values.tolist())))
        self._check(role, tick, out)
        return out

    def send(self, role: str, tick: int, t: float, values: np.ndarray) -> None:
        self.replies[role] = Reply(role, tick, self._step(role, tick, t, values))

    def wire(self, bus: np.ndarray, i_in: dict[str, np.ndarray], i_out: dict[str, np.ndarray]) -> None:
        """Where each role's ports are on the bus (indices from the bridge), for `exchange`: scalar
        inputs by index, array inputs as slices, read and written through a memoryview, whose
        items are Python floats (numpy's item access costs twice as much)."""
        self._bus, self._view = bus, memoryview(bus)
        self._wiring = {}
        for role, controller in self.controllers.items():
            r = ROLES[role]
            scalars, arrays, k = [], [], 0
            for port in r.inputs:
                idx = [int(i) for i in i_in[role][k:k + port.size]]
                k += port.size
                if port.size == 1:
                    scalars.append((port.name, idx[0]))
                elif idx == list(range(idx[0], idx[0] + port.size)):
                    arrays.append((port.name, slice(idx[0], idx[0] + port.size)))
                else:
                    arrays.append((port.name, np.array(idx)))
            self._wiring[role] = (controller.step, scalars, arrays, r.pack_outputs,
                                  tuple(zip(r.output_min, r.output_max)), [int(i) for i in i_out[role]])

    def exchange(self, due: list[str], tick: int, t: float) -> None:
        """The lockstep exchange of one tick in one go (the hot path of sweeps): each due
        controller steps on its inputs read straight from the bus, and its outputs, checked as
        a remote reply would be, go straight back into it."""
        bus, view = self._bus, self._view
        for role in due:
            step, scalars, arrays, pack, bounds, outputs = self._wiring[role]
            inputs = {name: view[i] for name, i in scalars}
            for name, where in arrays:
                inputs[name] = bus[where].copy()  # the controller may keep it; the bus changes
            values = pack(step(t, inputs))
            for v, (lo, hi) in zip(values, bounds):
                if not lo <= v <= hi:
                    self._check(role, tick, values)
            for i, v in zip(outputs, values):
                view[i] = v

    def _check(self, role: str, tick: int, values: list[float]) -> None:
        r = ROLES[role]
        try:
            protocol.check_values(values, r.output_names, r.output_min, r.output_max)
        except protocol.Rejected as e:
            self.rejected[e.category] += 1
            self.rejections.append({"role": role, "tick": tick, "reason": str(e)})
            raise ControllerFault(role, "rejected", str(e), 0.0) from None

    def poll(self, tick: int = 0) -> list[Reply]:
        out = list(self.replies.values())
        self.replies.clear()
        return out

    def close(self) -> None:
        pass


class ZenohLink:
    """Controllers in other processes (or hosts), reached through a Zenoh session.

    Per due controller one put of its inputs; each role's replies arrive on a FIFO subscriber of
    its own, on the exact key (a wildcard subscription costs zenoh-python some 10-20 us a
    message). A liveliness subscriber and a watchdog thread wake the waiting bridge (a sample
    local to this session, on the key of the role it waits for, carrying a random token) when a
    controller leaves or is late, so it never blocks forever.
    """

    transport = "zenoh"

    def __init__(self, session: zenoh.Session, run_id: str, controllers: dict[str, ControllerSpec],
                 scenario_step: float):
        self.session, self.run_id, self.specs = session, run_id, controllers
        self.k = keys(run_id)
        self.run_field = protocol.run_id_field(run_id)
        self.rejected: Counter[str] = Counter()
        self.rejections: list[dict[str, Any]] = []
        self.alive: set[str] = set()
        self.left: dict[str, float] = {}  # role -> wall time it left
        self._lock = threading.Lock()
        self.waiting_since: float | None = None
        self.timeout = 5.0
        self._closing = False
        # every input row each controller answered, for a restarted one to replay
        self.history: dict[str, list[tuple]] = {r: [] for r in controllers}
        self._sent: dict[str, tuple] = {}
        self._sent_at: dict[str, float] = {}
        self._answered: dict[str, int] = {}
        self.resends = 0
        self.duplicates = 0
        # injected faults on the commands: role -> list of [action, first tick, remaining, delay]
        self.injections: dict[str, list[list]] = {r: [] for r in controllers}
        self.injected: Counter[str] = Counter()
        self._held: list[tuple[float, str, bytes]] = []  # delayed replies (real time)

        self.publishers = {r: session.declare_publisher(f"{self.k['in']}/{r}", express=True) for r in controllers}
        self.replies = {r: session.declare_subscriber(f"{self.k['cmd']}/{r}", zenoh.handlers.FifoChannel(4096))
                        for r in controllers}
        self._wakers = {r: session.declare_publisher(f"{self.k['cmd']}/{r}",
                                                     allowed_destination=zenoh.Locality.SESSION_LOCAL)
                        for r in controllers}
        self._waiting_for: str | None = None  # the role whose reply channel gather blocks on
        self._wake_token = os.urandom(16)  # a wake's payload: no remote sender can pass for one
        self._config = {r: json.dumps({"run_id": run_id, "role": r, "impl": s.impl, "period": s.period,
                                       "params": s.params, "step": scenario_step})
                        for r, s in controllers.items()}
        self.queryable = session.declare_queryable(f"{self.k['config']}/*", self._answer_config)
        self.liveliness = session.liveliness().declare_subscriber(f"{self.k['alive']}/*", self._on_liveliness,
                                                                  history=True)
        self._watchdog = threading.Thread(target=self._watch, name="frobot-watchdog", daemon=True)
        self._watchdog.start()

    # --- callbacks (zenoh threads: never block) ----------------------------------------------
    def _answer_config(self, query: zenoh.Query) -> None:
        role = str(query.key_expr).rsplit("/", 1)[-1]
        if role in self._config:
            query.reply(query.key_expr, self._config[role])

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        role = str(sample.key_expr).rsplit("/", 1)[-1]
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self.alive.add(role)
                self.left.pop(role, None)
            else:
                self.alive.discard(role)
                self.left[role] = time.monotonic()
        self._wake()

    def _wake(self) -> None:
        role = self._waiting_for
        if role is not None and not self._closing:
            self._wakers[role].put(self._wake_token)

    RESEND_AFTER = 0.1  # s without a reply before the inputs of the tick are sent again

    def _watch(self) -> None:
        while not self._closing:
            time.sleep(0.02)
            since = self.waiting_since
            if since is not None and time.monotonic() - since > self.RESEND_AFTER:
                self._wake()

    # --- start ----------------------------------------------------------------------------
    def start(self, timeout: float) -> dict[str, dict[str, Any]]:
        """Wait until every controller of the scenario is alive; returns where each runs."""
        deadline = time.monotonic() + timeout
        while True:
            with self._lock:
                missing = sorted(set(self.specs) - self.alive)
            if not missing:
                break
            if time.monotonic() > deadline:
                raise StartError(
                    f"timed out after {timeout:g} s waiting for controller(s) {', '.join(missing)} "
                    f"on run {self.run_id!r} (start them with: "
                    + "; ".join(f"frobot controller {m} --impl {self.specs[m].impl} --run-id {self.run_id} "
                                "--connect <bridge endpoint>" for m in missing) + ")")
            time.sleep(0.01)
        info = {}
        for role in self.specs:
            info[role] = {"host": "?", "impl": "?", "transport": "zenoh"}
            for reply in self.session.get(f"{self.k['info']}/{role}", timeout=2.0):
                if reply.ok is not None:
                    info[role] = {**json.loads(reply.ok.payload.to_string()), "transport": "zenoh"}
        # drop anything that arrived before the start (stale or foreign messages)
        for channel in self.replies.values():
            while channel.try_recv() is not None:
                pass
        return info

    # --- the exchange ----------------------------------------------------------------------
    def send(self, role: str, tick: int, t: float, values: np.ndarray) -> None:
        values = values.tolist()
        self._sent[role] = (tick, t, *values)
        self._sent_at[role] = time.monotonic()
        self.publishers[role].put(protocol.encode(protocol.INPUTS, self.run_field, tick, t, values))

    def replay(self, role: str) -> int:
        """Send a restarted controller every input its predecessor answered; returns how many."""
        rows = np.array(self.history[role], dtype=float).reshape(len(self.history[role]), -1) \
            if self.history[role] else np.zeros((0, 2 + ROLES[role].input_size))
        for part in protocol.encode_replay(self.run_field, rows):  # blocking, not dropped when queues fill
            self.session.put(f"{self.k['in']}/{role}", part, congestion_control=zenoh.CongestionControl.BLOCK)
        return len(rows)

    def inject(self, role: str, action: str, tick: int, count: int = 1, delay: float = 0.0,
               until_tick: int = 0) -> None:
        """From `tick` on, drop or corrupt the next `count` commands of `role`, or delay each by
        `delay` s until `until_tick`: the bridge's receiving side plays the faulty network."""
        self.injections[role].append([action, tick, count if action != "delay" else until_tick, delay])

    def _injected(self, role: str, tick: int, payload: bytes) -> bytes | None:
        """The command as the faulty network delivers it (None: lost)."""
        for inj in self.injections[role]:
            action, first, remaining, delay = inj
            if tick < first:
                continue
            if action == "delay":
                if tick < remaining:
                    time.sleep(delay)
                    self.injected["delay"] += 1
                continue
            if remaining <= 0:
                continue
            inj[2] -= 1
            self.injected[action] += 1
            if action == "drop":
                return None
            corrupted = bytearray(payload)
            corrupted[len(corrupted) // 2] ^= 0xFF  # a flipped byte in the values
            corrupted[0] ^= 0xFF                    # and in the header: it cannot decode
            return bytes(corrupted)
        return payload

    def _reject(self, role: str, tick: int, error: protocol.Rejected) -> None:
        self.rejected[error.category] += 1
        if len(self.rejections) < 1000:
            self.rejections.append({"role": role, "tick": tick, "reason": str(error)})

    def _check_lost(self, pending: set[str], started: float) -> None:
        with self._lock:
            lost = [(r, self.left[r]) for r in sorted(pending) if r in self.left]
        if lost:
            role, when = lost[0]
            raise ControllerFault(role, "left", "liveliness token dropped", max(0.0, time.monotonic() - started))
        if time.monotonic() - started > self.timeout:
            role = sorted(pending)[0]
            raise ControllerFault(role, "deadline", f"no valid reply within {self.timeout:g} s", self.timeout)

    def _decode(self, role: str, payload: bytes) -> tuple[int, tuple[float, ...]]:
        r = ROLES[role]
        tick, _, values = protocol.decode(payload, kind=protocol.COMMAND, run_id=self.run_field,
                                          count=len(r.outputs))
        protocol.check_values(values, r.output_names, r.output_min, r.output_max)
        return tick, values

    def _resend(self, pending: set[str], tick: int) -> None:
        """Ask again for the tick: a message lost on a reconnecting link costs 0.1 s, not a fault.
        Controllers answer a repeated tick from their cache, so nothing is computed twice."""
        now = time.monotonic()
        for role in pending:
            sent = self._sent.get(role)
            if sent is not None and sent[0] == tick and now - self._sent_at.get(role, now) >= self.RESEND_AFTER:
                self.publishers[role].put(protocol.encode(protocol.INPUTS, self.run_field, tick, sent[1], sent[2:]))
                self._sent_at[role] = now
                self.resends += 1

    def gather(self, roles: list[str], tick: int, timeout: float) -> dict[str, tuple[float, ...]]:
        """Block until every role in `roles` has replied validly for `tick`, reading each role's
        channel in turn (all are needed, so the order does not matter). The echo of a resend for
        a tick already answered is a duplicate (counted apart); any other reply for another tick
        is rejected (a stale, replayed or foreign one)."""
        self.timeout = timeout
        pending = set(roles)
        got: dict[str, tuple[float, ...]] = {}
        started = time.monotonic()
        self.waiting_since = started
        try:
            for role in roles:
                channel, injections = self.replies[role], self.injections[role]
                self._waiting_for = role
                while role in pending:
                    if self.left:
                        self._check_lost(pending, started)
                    payload = channel.recv().payload.to_bytes()
                    if payload == self._wake_token:  # a controller left, or the reply is late
                        self._check_lost(pending, started)
                        self._resend(pending, tick)
                        continue
                    if injections:
                        payload = self._injected(role, tick, payload)
                        if payload is None:
                            continue
                    try:
                        reply_tick, values = self._decode(role, payload)
                    except protocol.Rejected as e:
                        self._reject(role, tick, e)
                        continue
                    if reply_tick == tick:
                        got[role] = values
                        pending.discard(role)
                        self.history[role].append(self._sent[role])
                        self._answered[role] = tick
                    elif reply_tick == self._answered.get(role):
                        self.duplicates += 1
                    else:
                        self._reject(role, tick, protocol.Rejected(
                            "tick", f"reply for tick {reply_tick}, expected tick {tick}"))
        except ControllerFault as fault:
            fault.partial = got
            raise
        finally:
            self.waiting_since = None
            self._waiting_for = None
        return got

    def wait_alive(self, role: str, timeout: float) -> bool:
        """Block until `role` has a liveliness token again (a restarted controller)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                back = role in self.alive
            # and its subscriber known here: a put before that would be dropped
            if back and self.publishers[role].matching_status:
                return True
            time.sleep(0.001)
        return False

    def poll(self, tick: int = 0) -> list[Reply]:
        """Real time: every valid reply that has arrived, without waiting. An injected delay
        holds a reply back until its time has come (the bridge does not stop for it)."""
        now = time.monotonic()
        arrived = []
        for role, channel in self.replies.items():
            while (sample := channel.try_recv()) is not None:
                payload = sample.payload.to_bytes()
                if payload == self._wake_token:
                    continue
                delay = self._delay(role, tick)
                if delay:
                    self._held.append((now + delay, role, payload))
                    continue
                payload = self._injected(role, tick, payload)
                if payload is not None:
                    arrived.append((role, payload))
        if self._held:
            due = [h for h in self._held if h[0] <= now]
            self._held = [h for h in self._held if h[0] > now]
            arrived = [(role, payload) for _, role, payload in due] + arrived
        out = []
        for role, payload in arrived:
            try:
                out.append(Reply(role, *self._decode(role, payload)))
            except protocol.Rejected as e:
                self._reject(role, -1, e)
        return out

    def _delay(self, role: str, tick: int) -> float:
        for action, first, until, delay in self.injections[role]:
            if action == "delay" and first <= tick < until:
                self.injected["delay"] += 1
                return delay
        return 0.0

    def close(self) -> None:
        """Tell the controllers the run is over (an empty input message), then undeclare."""
        self._closing = True
        for pub in self.publishers.values():
            pub.put(b"")
        self.liveliness.undeclare()
        self.queryable.undeclare()
        for channel in self.replies.values():
            channel.undeclare()
