"""Run controller implementations in one process (a controller host), talking to the bridge over Zenoh.

    frobot controller motor --impl pid --run-id R --connect tcp/127.0.0.1:7447
    frobot controller motor,speed,steering --impl pid,fuzzy_pid,ccd_pd --run-id R --connect ...

The process asks the bridge for each role's configuration (period, parameters, the bridge run's
session nonce, and which host serves the role: the scenario's `controllers.<role>.host`; a
process whose roles are not one host there is refused), declares a liveliness token per role,
then answers each input message (the inputs of its roles due at a tick, one after the other)
with one command for the same tick (their outputs). One Zenoh session, one message each way a
tick, whatever the number of roles. The run is over when the bridge's liveliness token
(`frobot/<run>/bridge`) disappears: the process exits 0, or with `--stay` waits for a new bridge.

It checks what it receives as strictly as the bridge does (docs/cosim.md): a message that is
empty, oversized, malformed, of another run or an older session, with a non-finite value, or
for a tick that is not the next one (lockstep) is rejected, counted by category and never
stepped on; the counts are in its `info/<role>` reply (`rejected`), which the bridge can put in
the run's summary. Nothing it receives ends it; its own controllers can: one that raises, or
whose `step_vector` gives the wrong number of values, is reported to the bridge (an ERROR
message: the bridge records a `crashed` or `rejected` fault rather than `left`), and the process
prints the traceback and exits 1. A config it cannot take (another grouping, parameters refused,
a reset that raises) is reported the same way ("refused": the bridge stops waiting for it).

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
import numbers
import os
import socket
import struct
import sys
import time
import traceback
from collections import Counter
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import zenoh

from frobot.controllers import protocol, scheduling
from frobot.controllers.net import asker, host_name, json_replies, open_session, process_text, token_held, wait_matched
from frobot.controllers.protocol import Rejected, keys
from frobot.controllers.roles import ROLES
from frobot.controllers.roles import role as get_role
from frobot.controllers.sdk import BadOutputs, Controller, described, has_step_vector, implementation

SESSION_CHECK_EVERY = 0.5  # s between two config fetches for an unknown session
FIFO = 64  # the input subscriber's queue (see bridge/links.py: a big one costs CPU per message)


def _valid_config(cfg: Any) -> bool:
    """A config reply with what a controller needs, of the right types (a bad one is left out)."""

    def positive(v: Any) -> bool:
        try:
            return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0
        except OverflowError:  # an int too big for a float (JSON has no bound)
            return False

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
    # who asks (the bridge says so when a second process asks for a served role, not when the
    # one serving it checks for a new bridge run)
    key = f"{keys(run_id)['config']}/{role}?{asker(host_name(), os.getpid())}"
    deadline = time.monotonic() + timeout
    while True:
        found = [c for c in json_replies(session, key, min(1.0, max(0.05, timeout))) if _valid_config(c)]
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
            # a second at a time: a bridge that will never have this role is refused meanwhile
            for c in fetch_configs(session, run_id, role, min(1.0, max(0.0, deadline - time.monotonic())))
            if c["session"] != not_session
        ]
        if fresh:
            free = [c for c in fresh if not _served_by_another(c)]
            if free:
                return free[0]
            raise RoleServed(_served_text(fresh[0], run_id, role), fresh[0]["session"])
        if not_session is None:  # (a --stay host waits on for a later run that has its role)
            _refuse_a_bridge_without(session, run_id, role)
        if time.monotonic() >= deadline:
            raise TimeoutError(
                f"no bridge answered {keys(run_id)['config']}/{role} within {timeout:g} s "
                f"(is `frobot bridge` or `frobot run` running with run id {run_id!r}, and reachable? In secured "
                f"mode: is this process's certificate one of a {role} controller? The router's access control "
                "drops a query of another role's key without a word)"
            )
        time.sleep(0.1)


def _served_by_another(cfg: dict[str, Any]) -> bool:
    """The bridge marks a role's config `served_by` while another process holds the role: a
    second one would hide the first one's going (bridge/links.py: ZenohLink._served_by)."""
    who = cfg.get("served_by")
    if not isinstance(who, dict):
        return False
    me = (host_name(), os.getpid())
    return (who.get("host"), who.get("pid")) != me  # (a --stay host asking again is the one serving)


def _served_text(cfg: dict[str, Any], run_id: str, role: str) -> str:
    who = cfg["served_by"]
    return (
        f"{role} on run {run_id!r} is served already, by {process_text(who)}: this process would be a second "
        f"{role}; stop that one first (a restarted controller is taken once the bridge has seen the one before "
        "go: at once for one that exited or was killed, after Zenoh's lease, about 10 s, for one that hung or "
        "lost its network)"
    )


def _refuse_a_bridge_without(session: zenoh.Session, run_id: str, role: str) -> None:
    """HostMismatch when the bridge of `run_id` is there and serves other roles, not `role`: it
    will never have a config for it (the scenario has no such controller), so waiting is no use."""
    others = [r for r in ROLES if r != role and fetch_configs(session, run_id, r, 0.0)]
    if others:
        raise HostMismatch(
            f"the bridge of run {run_id!r} has no {role} controller: its scenario has {', '.join(others)} "
            f"(start one of those, or the bridge of a scenario with {role})"
        )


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


class HostMismatch(ValueError):
    """The scenario groups this process's roles otherwise (bad input: exit 2)."""


class RoleServed(HostMismatch):
    """Another process serves this role in the bridge's run of `session` (exit 2; a --stay host
    waits for the next run)."""

    def __init__(self, text: str, session: int | None = None):
        super().__init__(text)
        self.session = session


class ControllerFailed(Exception):
    """A role's controller raised ("crashed") or gave outputs that are not its ports' ("rejected"):
    the host tells the bridge (an ERROR message) and exits 1. Asking again would give the same."""

    def __init__(self, role: str, kind: str, detail: str):
        super().__init__(f"{role}: {kind}: {detail}")
        self.role, self.kind, self.detail = role, kind, detail
        self.tick, self.time = 0, 0.0  # where, set by the host


class RoleState:
    """One role of a host: its controller and where it is in the session."""

    def __init__(self, name: str, impl: str, params: dict[str, Any]):
        self.name, self.impl, self.params = name, impl, params
        self.role, self.cls = get_role(name), implementation(name, impl)
        self.width = 2 + self.role.input_size  # a replay row: tick, time, inputs
        self.last_tick: int | None = None  # the last tick answered (or replayed) in this session
        self.replaying = False  # between a REPLAY and the first inputs after it
        self.params_used: dict[str, Any] = {}  # what it runs with, once configured (the bridge's summary)

    def configured(self, cfg: dict[str, Any], step: float, say: Callable[..., None]) -> RoleState:
        """This role for the bridge run of `cfg`, as a new object (this one is left as it was:
        the implementation may refuse the parameters, TypeError or ValueError)."""
        new = RoleState(self.name, self.impl, self.params)  # (not copy.copy: its dict is slower to read)
        new._configure(cfg, step, say)
        return new

    def _configure(self, cfg: dict[str, Any], step: float, say: Callable[..., None]) -> None:
        own = dict(self.params)
        if cfg.get("impl") == self.impl:
            theirs = cfg.get("params", {})
            merged = {**theirs, **own}
            for name, value in own.items():  # the run is not the scenario's there: said, and in the info
                if name not in theirs:
                    say(f"{self.name}: --param {name}={value!r} in place of its default (the scenario sets none)")
                elif theirs[name] != value:
                    say(f"{self.name}: --param {name}={value!r} in place of the scenario's {theirs[name]!r}")
        else:  # a swapped-in implementation keeps its own defaults
            say(f"scenario names {self.name} impl {cfg.get('impl')!r}, running {self.impl!r} with its own parameters")
            merged = own
        self.controller: Controller = self.cls(cfg["period"], **merged)
        self.params_used = merged
        self.controller.reset()
        self.period_ticks = max(1, int(round(cfg["period"] / step)))
        self.last_tick, self.replaying = None, False
        self.unpack = _unpacker(self.role)
        self.outputs = self._stepper()

    def _stepper(self) -> Callable[[float, Sequence[float]], Sequence[float]]:
        """(t, the role's input values) -> its output values: through the SDK's fast path
        `step_vector` where the controller has one (as the bridge's in-process link: no dicts;
        3.6 -> 2.9 us a step for the motor PID), else `step` through the role's ports."""
        controller, name, n = self.controller, self.name, len(self.role.outputs)
        if has_step_vector(controller):
            step_vector = controller.step_vector

            def by_vector(t: float, x: Sequence[float]) -> Sequence[float]:
                try:
                    y = step_vector(t, x)
                except BadOutputs as e:  # (a step_vector that packs a dict itself)
                    raise ControllerFailed(name, "rejected", str(e)) from e
                except (Exception, SystemExit) as e:  # (a sys.exit in a controller is a crash too)
                    raise ControllerFailed(name, "crashed", described(e)) from e
                try:
                    count = len(y)
                except TypeError:
                    raise ControllerFailed(name, "rejected", f"step_vector returned a {type(y).__name__}") from None
                if count != n:
                    raise ControllerFailed(name, "rejected", f"step_vector returned {count} values, expected {n}")
                return y

            return by_vector
        step, unpack, pack = controller.step, self.unpack, self.role.pack_outputs

        def by_dict(t: float, x: Sequence[float]) -> Sequence[float]:
            try:
                return pack(step(t, unpack(x)))
            except BadOutputs as e:
                raise ControllerFailed(name, "rejected", str(e)) from e
            except (Exception, SystemExit) as e:  # (a missing output too: pack says which)
                raise ControllerFailed(name, "crashed", described(e)) from e

        return by_dict


def _a_float(v: Any) -> bool:
    """A value the codec takes: a real number a float holds (not 10**400)."""
    if not isinstance(v, numbers.Real):
        return False
    try:
        float(v)
    except OverflowError:
        return False
    return True


def _unpacker(role) -> Callable[[Sequence[float]], dict[str, Any]]:
    """role.unpack_inputs for this role, made once: a dict of its scalars by zip (their values
    come from struct as Python floats), its array ports as numpy copies."""
    names = tuple(p.name for p in role.inputs)
    if all(p.size == 1 for p in role.inputs):
        return lambda values: dict(zip(names, values))
    return role.unpack_inputs


def _host_of(cfg: dict[str, Any], role: str) -> tuple[str, list[str]]:
    """(host name, its roles in order) from a config reply; a bridge that says nothing: the role alone."""
    name, roles = cfg.get("host", role), cfg.get("host_roles", [role])
    if not isinstance(name, str) or not isinstance(roles, list) or not all(isinstance(r, str) for r in roles):
        return role, [role]
    return name, roles


class Host:
    """One controller process's side of a run: the roles it serves (one or several, one Zenoh
    session), the state of the session it serves, and the checks every message goes through
    before a controller sees it."""

    def __init__(
        self,
        session: zenoh.Session,
        roles: str | list[str],
        impls: str | list[str],
        run_id: str,
        *,
        params: dict[str, Any],
        say: Callable[..., None],
        connect: list[str],
        max_priority: int = 10,
    ):
        """roles, impls: one each, or lists of the same length; params: the one role's, or
        {role: its params} for several; max_priority: the highest SCHED_FIFO priority a
        bridge's real-time run may give this process (0: never real-time)."""
        roles = [roles] if isinstance(roles, str) else list(roles)
        impls = [impls] if isinstance(impls, str) else list(impls)
        if len(roles) == 1 and roles[0] not in params:
            params = {roles[0]: params}
        self.session, self.run_id, self.max_priority = session, run_id, max_priority
        self.roles = {r: RoleState(r, i, dict(params.get(r, {}))) for r, i in zip(roles, impls)}
        self.say = say
        self.k = keys(run_id)
        self.run_field = protocol.run_id_field(run_id)
        self.rejected: Counter[str] = Counter()  # in this bridge run (info replies)
        self.rejected_earlier: Counter[str] = Counter()  # in the runs before (--stay)
        self.old_sessions: set[int] = set()
        self.bridge_session: int | None = None
        self.name = roles[0] if len(roles) == 1 else "+".join(roles)
        self._checked_at = -math.inf
        self._identity = {
            "host": host_name(),
            "address": local_address(connect),
            "pid": os.getpid(),
        }
        self.scheduling = scheduling.current()

    # --- configuration (one per bridge run) --------------------------------------------------
    def check_grouping(self, cfgs: dict[str, dict[str, Any]]) -> tuple[str, list[str]]:
        """The host name and role order the bridge gives; HostMismatch when its grouping of
        these roles is not this process's (each role's config says which host serves it)."""
        mine = set(self.roles)
        for role, cfg in cfgs.items():
            name, group = _host_of(cfg, role)
            if set(group) != mine:
                there = f"host {name!r} ({', '.join(group)})" if len(group) > 1 else "a process of its own"
                raise HostMismatch(
                    f"the scenario puts {role} on {there}; this process serves {', '.join(self.roles)}: "
                    f"start `frobot controller {','.join(group)} --impl ...` (controllers.<role>.host "
                    "in the scenario says which roles share a process)"
                )
            sessions = {c["session"] for c in cfgs.values()}
            if len(sessions) != 1:
                raise HostMismatch(f"the roles' configs come from {len(sessions)} bridge runs")
        first = next(iter(cfgs))
        return _host_of(cfgs[first], first)

    def configure(self, cfgs: dict[str, dict[str, Any]]) -> None:
        """Reset for the bridge run whose configs (one per role; one config for a host of one
        role) these are."""
        if "session" in cfgs and len(self.roles) == 1:
            cfgs = {next(iter(self.roles)): cfgs}
        name, order = self.check_grouping(cfgs)
        cfg = cfgs[order[0]]
        step = float(cfg["step"])
        # every role's new state first: a config refused here leaves the host serving as it was
        roles = {r: self.roles[r].configured(cfgs[r], step, self.say) for r in self.roles}
        if self.bridge_session is not None:
            self.old_sessions.add(self.bridge_session)
        if cfg["session"] != self.bridge_session:  # a new bridge run: its own counts
            self.rejected_earlier = self.rejected_earlier + self.rejected
            self.rejected = Counter()
        self.roles, self.name, self.step = roles, name, step
        self.realtime = bool(cfg.get("realtime", False))
        self.order = [self.roles[r] for r in order]  # the bridge's order: the values' order in a message
        self.bridge_session = cfg["session"]
        self.codec = protocol.Codec(protocol.COMMAND, protocol.INPUTS, self.run_field, self.bridge_session)
        self.last_tick: int | None = None  # the last tick answered in this session
        self.last_reply = b""
        self._due: dict[int, tuple[list[tuple[RoleState, int, int]], int]] = {}
        self.cycle = math.lcm(*(r.period_ticks for r in self.order))
        self.period_ticks = min(r.period_ticks for r in self.order)
        self._schedule(cfg.get("priority", 0) if self.realtime else 0)  # last: a config refused above changes nothing

    def _schedule(self, priority: Any) -> None:
        """The bridge's real-time priority for this process's threads, at most --max-priority (0:
        the threads as they were, also after a real-time run when --stay serves a lockstep one)."""
        if isinstance(priority, bool) or not isinstance(priority, int) or not 0 <= priority <= 99:
            self.say(f"the bridge asks for priority {priority!r:.40}, not a whole number in [0, 99]: none")
            priority = 0
        if priority > self.max_priority:
            cut = f"taking {self.max_priority}" if self.max_priority else "none"
            self.say(f"the bridge asks for priority {priority}, above --max-priority {self.max_priority}: {cut}")
            priority = self.max_priority
        if priority:
            self.scheduling = scheduling.raise_priority(priority)
            if "(" in self.scheduling:  # refused: the reason in brackets
                self.say(f"real time at {self.scheduling}")
        elif scheduling.raised():
            scheduling.restore()
            self.scheduling = scheduling.current()

    def due(self, tick: int) -> tuple[list[tuple[RoleState, int, int]], int]:
        """The roles due at `tick`, in order, each with where its inputs are in the message, and
        their number of input values (cached over the hyperperiod of the roles' periods when it
        is short)."""
        cycle = self.cycle
        key = tick % cycle if cycle <= 100_000 else tick
        got = self._due.get(key)
        if got is None:
            roles, a = [], 0
            for r in self.order:
                if tick % r.period_ticks == 0:
                    roles.append((r, a, a + r.role.input_size))
                    a += r.role.input_size
            got = (roles, a)
            if cycle <= 100_000:
                self._due[key] = got
        return got

    def info(self, role: str | None = None) -> str:
        r = self.roles[role if role in self.roles else next(iter(self.roles))]
        return json.dumps(
            {
                **self._identity,
                "impl": r.impl,
                # the parameters it was given, those its own --param set (over the scenario's),
                # and every one it runs with, defaults included (what a restart must match)
                "params": r.params_used,
                "params_from_host": r.params,
                "params_in_effect": getattr(getattr(r, "controller", None), "p", None),
                "host_name": self.name,
                "roles": {r: s.impl for r, s in self.roles.items()},
                "session": self.bridge_session,
                "scheduling": self.scheduling,
                "rejected": dict(self.rejected),
                "rejected_total": sum(self.rejected.values()),
            },
            default=str,  # (a --param in YAML may be a date, say)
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
        config has it, else False (the message is rejected). A config this host cannot take is
        refused to that bridge (an ERROR), and the host serves on as it was."""
        now = time.monotonic()
        if session in self.old_sessions or now - self._checked_at < SESSION_CHECK_EVERY:
            return False
        self._checked_at = now
        cfgs = {}
        for role in self.roles:
            found = [c for c in fetch_configs(self.session, self.run_id, role, 1.0) if c["session"] == session]
            if not found:
                return False
            cfgs[role] = found[0]
        old = self.bridge_session
        try:
            self.configure(cfgs)
        except (Exception, SystemExit) as e:  # parameters it does not take, another grouping, a reset that raises
            why = described(e)
            self.say(f"the config of session {session:#x} is not usable: {why}")
            self.old_sessions.add(session)  # its next messages: rejected at once, not configured again
            role = next(iter(cfgs))
            try:  # that bridge ends its run with the reason, not a deadline
                _say_refused(self, cfgs[role], role, why)
            except Exception as failed:
                self.say(f"could not tell the bridge of session {session:#x}: {described(failed)}")
            return False
        self.say(f"a new bridge run on {self.run_id!r} (session {session:#x}, was {old:#x}): reset and reconfigured")
        return True

    def _expect(self, r: RoleState, tick: int) -> None:
        """The tick must be the role's next one due (lockstep), or later (real time)."""
        expected = 0 if r.last_tick is None else r.last_tick + r.period_ticks
        if tick == expected:
            return
        if self.realtime:
            if tick < expected or tick % r.period_ticks:
                raise Rejected("tick", f"tick {tick}: stale or not on {r.name}'s period ({r.period_ticks} ticks)")
        else:
            raise Rejected("tick", f"tick {tick}, expected tick {expected} for {r.name}")

    def _replay(self, payload: bytes, kind: int) -> None:
        index = protocol.replay_index(payload)
        if index is None or index not in range(len(self.order)) or index != int(index):
            raise Rejected("replay", f"a replay for role index {index!r}: this host has {len(self.order)} roles")
        width = self.order[int(index)].width
        rows = self._checked(
            lambda: protocol.decode_replay(payload, run_id=self.run_field, session=self.bridge_session, width=width),
            payload,
        )
        r = self.order[int(index)]  # (after: a replay of a new bridge run reconfigures, with new role states)
        if kind == protocol.REPLAY:
            if r.last_tick is not None and not r.replaying:
                raise Rejected(
                    "replay",
                    f"a replay after tick {r.last_tick} was answered by {r.name}: only a controller "
                    "that has not stepped yet is replayed",
                )
        elif not r.replaying:
            raise Rejected("replay", "more of a replay that did not begin")
        start = 0 if kind == protocol.REPLAY else r.last_tick + r.period_ticks  # type: ignore[operator]
        ticks = start + r.period_ticks * np.arange(len(rows))
        if len(rows) and (
            not np.array_equal(rows[:, 0], ticks)
            or not np.allclose(rows[:, 1], ticks * self.step, rtol=1e-9, atol=1e-12)
        ):
            raise Rejected("replay", f"replay rows are not ticks {start}, {start + r.period_ticks}, ... in order")
        if not np.isfinite(rows).all():
            raise Rejected("non_finite", "a replayed input is not finite")
        if kind == protocol.REPLAY:
            r.controller.reset()
            r.last_tick, r.replaying = None, True
            self.last_tick, self.last_reply = None, b""  # the cache was of the predecessor's state
        outputs = r.outputs  # as live messages are stepped (the replies are not sent)
        for row in rows.tolist():
            try:
                outputs(row[1], row[2:])
            except ControllerFailed as e:
                e.tick, e.time = int(row[0]), row[1]
                raise
        if len(rows):
            r.last_tick = int(rows[-1, 0])

    def _decode(self, payload: bytes) -> tuple[int, float, tuple[float, ...]] | None:
        """What `handle` checks before the ticks, for a message the codec's fast path did not
        take: (tick, time, values) of inputs, None for a replay (taken); Rejected otherwise."""
        if not payload:
            raise Rejected("empty", "an empty message (the run ends when the bridge's liveliness token goes)")
        if len(payload) > protocol.MAX_MESSAGE_BYTES:
            raise Rejected("oversize", f"{len(payload)} bytes, over {protocol.MAX_MESSAGE_BYTES}")
        kind = protocol.kind_of(payload)
        if kind in (protocol.REPLAY, protocol.REPLAY_MORE):
            self._replay(payload, kind)
            return None
        try:
            return self.codec.decode(payload)
        except Rejected as e:  # of another session: a new bridge run (reconfigured: then again), or not
            if e.category != "session" or not self._new_bridge(protocol.session_of(payload)):
                raise
        return self.codec.decode(payload)

    def handle(self, payload: bytes) -> bytes | None:
        """One input message: the command to publish (None: nothing to answer). Raises Rejected
        (the message is not applied), or ControllerFailed (a controller raised or gave outputs
        that are not its ports': the host is done)."""
        got = self.codec.fast_finite(payload)  # (the fast path: this session's inputs, every value finite)
        finite = got is not None
        if got is None and (got := self._decode(payload)) is None:
            return None
        tick, t, values = got
        if tick == self.last_tick and self.last_reply:  # asked again: the reply was lost, do not step twice
            return self.last_reply
        cycle = self.cycle
        due, count = self._due.get(tick % cycle if cycle <= 100_000 else tick) or self.due(tick)
        if len(values) != count or not due:
            if not due:
                raise Rejected("tick", f"tick {tick}: no role of this host is due")
            raise Rejected("count", f"{len(values)} values, expected {count} (the inputs of the roles due at {tick})")
        for r, _, _ in due:
            if tick != (0 if r.last_tick is None else r.last_tick + r.period_ticks):
                self._expect(r, tick)
        # (the bridge's time is tick x step exactly: the tolerance is worked out only when not)
        if t != tick * self.step and abs(t - tick * self.step) > 1e-9 * max(1.0, abs(t)):
            raise Rejected("tick", f"time {t!r} s is not tick {tick} x step {self.step:g} s")
        # a finite sum has no inf or NaN in it (they stay in a sum): the exact check only when not
        if not finite and (total := sum(values)) - total != 0.0 and not all(map(math.isfinite, values)):
            raise Rejected("non_finite", "an input value is not finite")
        out: list[float] = []
        try:
            for r, a, b in due:
                if r.replaying:
                    self.say(f"{r.name} replayed up to tick {r.last_tick}")
                    r.replaying = False
                y = r.outputs(t, values[a:b])
                try:
                    out.extend(y)  # (not +=: a numpy array on the right would be added to the list)
                except TypeError as e:
                    detail = f"outputs that are not a sequence: {described(e)}"
                    raise ControllerFailed(r.name, "rejected", detail) from e
                r.last_tick = tick
            try:
                self.last_reply = self.codec.encode(tick, t, out)
            except (struct.error, TypeError) as e:  # a value that is not a number: whose?
                at = 0
                for r, _, _ in due:
                    n = len(r.role.outputs)
                    if not all(map(_a_float, out[at : at + n])):
                        break
                    at += n
                raise ControllerFailed(r.name, "rejected", f"outputs that are not numbers: {e}") from e
        except ControllerFailed as e:
            e.tick, e.time = tick, t
            raise
        self.last_tick = tick
        return self.last_reply

    def error_report(self, failed: ControllerFailed) -> bytes:
        """The ERROR message that tells the bridge why this host stops answering."""
        return protocol.encode_error(
            self.run_field, self.bridge_session or 0, failed.tick, failed.time, failed.role, failed.kind, failed.detail
        )

    def reject(self, error: Rejected) -> None:
        self.rejected[error.category] += 1
        n = sum(self.rejected.values())
        if n <= 10 or n % 1000 == 0:  # say the first few, then now and then: a flood must not flood the log
            self.say(f"rejected input message ({n} so far): {error}")


def fetch_host_configs(
    session: zenoh.Session, run_id: str, roles: list[str], timeout: float, not_session: int | None = None
) -> dict[str, dict[str, Any]]:
    """Every role's config from the bridge serving them (one session for all)."""
    deadline = time.monotonic() + timeout
    first = fetch_config(session, run_id, roles[0], timeout, not_session)
    out = {roles[0]: first}
    if set(_host_of(first, roles[0])[1]) != set(roles):
        return out  # the bridge groups these roles otherwise: configure says so now, not after `timeout`
    for role in roles[1:]:
        while True:
            found = [
                c
                for c in fetch_configs(session, run_id, role, max(0.0, deadline - time.monotonic()))
                if c["session"] == first["session"]
            ]
            if found and all(map(_served_by_another, found)):
                raise RoleServed(_served_text(found[0], run_id, role), found[0]["session"])
            if found:
                out[role] = found[0]
                break
            if time.monotonic() >= deadline:
                raise TimeoutError(f"the bridge of session {first['session']:#x} gave no config for {role}")
    return out


def _configure_or_say_why(host: Host, cfgs: dict[str, dict[str, Any]]) -> None:
    """host.configure(cfgs); when the host cannot take them (parameters its implementation
    refuses, another grouping, a controller whose reset raises), it tells the bridge first (an
    ERROR of kind "refused"), so the bridge does not wait out its start timeout for it."""
    try:
        host.configure(cfgs)
    except (Exception, SystemExit) as e:
        role = next(iter(cfgs))
        _say_refused(host, cfgs[role], role, described(e))
        raise


def _say_refused(host: Host, cfg: dict[str, Any], role: str, detail: str) -> None:
    """Tell the bridge of `cfg` that this process cannot serve its run (an ERROR "refused" on
    the key of the host it names), so that it stops waiting and says why."""
    name, _ = _host_of(cfg, role)
    report = protocol.encode_error(host.run_field, cfg["session"], 0, 0.0, role, "refused", detail)
    _last_word(host.session, f"{host.k['cmd']}/{name}", report)


def _last_word(session: zenoh.Session, key: str, report: bytes) -> None:
    """Put an ERROR before the process ends: blocking (a publisher's default may drop it) and
    express (not left in a batch the session's close may not send), once the bridge's
    subscriber is known here (at most 2 s)."""
    publisher = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK, express=True)
    if wait_matched(publisher, 2.0):
        publisher.put(report)
    publisher.undeclare()


def _alone(session: zenoh.Session, k: dict[str, str], roles: list[str], host: Host, run_id: str) -> None:
    """RoleServed when another process answers for one of `roles` too, and answered first: two
    that took the config together (the bridge refuses a second one only once the run has
    started) would hold one liveliness token between them, and the first one's going would
    never be seen. Of two that see each other the one that declared its answer later stops
    (by `declared_at`, then host and pid), so one of them serves."""
    me = (host._identity["declared_at"], str(host._identity["host"]), host._identity["pid"])

    def first(i: dict[str, Any]) -> bool:  # (one without declared_at, another program's: taken as first)
        when = i.get("declared_at")
        return not isinstance(when, (int, float)) or (when, str(i.get("host")), i.get("pid")) < me

    for r in roles:
        others = [i for i in json_replies(session, f"{k['info']}/{r}", 1.0) if (i.get("host"), i.get("pid")) != me[1:]]
        other = next((i for i in others if first(i)), None)
        if other is not None:
            raise RoleServed(
                f"{r} on run {run_id!r} is served by {process_text(other)} too, which answered first: this process "
                "stops; stop the one you did not mean"
            )


def _next_bridge(
    session: zenoh.Session, run_id: str, roles: list[str], wait: float, old: int | None, say: Callable[..., None]
) -> dict[str, dict[str, Any]]:
    """--stay: the configs of the next bridge run on `run_id`, however long it takes to come."""
    said, served = False, ""
    while True:
        try:
            return fetch_host_configs(session, run_id, roles, wait, not_session=old)
        except TimeoutError:
            if not said:
                say(f"no new bridge on run {run_id!r} for {wait:g} s; still waiting (--stay)")
                said = True
        except RoleServed as e:  # (another process took this run: the next one may be ours)
            if str(e) != served:
                say(f"{e}; waiting for the next run (--stay)")
                served = str(e)
            time.sleep(1.0)


def serve(
    roles: str | list[str],
    impls: str | list[str],
    *,
    run_id: str,
    zenoh_config: zenoh.Config,
    params: dict[str, Any] | None = None,
    wait: float = 60.0,
    quiet: bool = False,
    connect: list[str] | None = None,
    stay: bool = False,
    max_priority: int = 10,
) -> int:
    """Serve bridge runs on `run_id` until the bridge's liveliness token goes (then exit 0), or
    with `stay` serve the next bridge run too. roles, impls: one, or several of the same length
    (one process, one Zenoh session, one message a tick for all of them); params: the one
    role's, or {role: params}. TimeoutError when no bridge answers within `wait` s;
    HostMismatch when the scenario groups these roles otherwise."""
    roles = [roles] if isinstance(roles, str) else list(roles)
    label = ",".join(roles)
    say = (lambda *a: None) if quiet else (lambda *a: print(f"[{label}]", *a, file=sys.stderr, flush=True))
    with open_session(zenoh_config) as session:
        host = Host(
            session,
            roles,
            impls,
            run_id,
            params=dict(params or {}),
            say=say,
            connect=connect or [],
            max_priority=max_priority,
        )
        k = host.k
        try:
            cfgs = fetch_host_configs(session, run_id, roles, wait)
        except RoleServed as e:  # (a --stay host: the run after this one may be ours)
            if not stay:
                raise
            say(f"{e}; waiting for the next run (--stay)")
            cfgs = _next_bridge(session, run_id, roles, wait, e.session, say)
        _configure_or_say_why(host, cfgs)
        name = host.name

        def listen() -> zenoh.Subscriber:
            return session.declare_subscriber(f"{k['in']}/{name}", zenoh.handlers.FifoChannel(FIFO))

        inputs = listen()
        # the bridge's token going wakes the loop: a put local to this session, carrying a random
        # token no remote sender can know
        wake_token = os.urandom(16)
        waker = session.declare_publisher(f"{k['in']}/{name}", allowed_destination=zenoh.Locality.SESSION_LOCAL)
        watch = session.liveliness().declare_subscriber(
            k["bridge"], lambda s: s.kind == zenoh.SampleKind.DELETE and waker.put(wake_token), history=True
        )
        host._identity["declared_at"] = time.time()  # (of two for one role, the later stops: _alone)
        info_qs = [
            session.declare_queryable(f"{k['info']}/{r}", lambda q, r=r: q.reply(q.key_expr, host.info(r)))
            for r in roles
        ]
        publisher = session.declare_publisher(f"{k['cmd']}/{name}", express=True)
        if not wait_matched(publisher, wait):  # a put before the bridge's subscriber is known here is dropped
            say(f"the bridge's command subscriber is not known here after {wait:g} s: its first replies may be lost")
        tokens = [session.liveliness().declare_token(f"{k['alive']}/{r}") for r in roles]
        periods = ", ".join(f"{r.name} {r.period_ticks * host.step:g} s" for r in host.order)
        recv, handle, put = inputs.recv, host.handle, publisher.put
        status = 0
        try:
            _alone(session, k, roles, host, run_id)
            say(f"{','.join(s.impl for s in host.roles.values())} ready on run {run_id!r}, period {periods}")
            while True:
                payload = recv().payload.to_bytes()
                if payload == wake_token:
                    if token_held(session, k["bridge"]):
                        continue  # another bridge holds the run: its first message reconfigures us
                    say(f"the bridge of run {run_id!r} is gone (session {host.bridge_session:#x})")
                    if not stay:
                        break
                    say("waiting for a new bridge (--stay)")
                    # unsubscribed meanwhile: a new bridge's inputs for another process serving
                    # our roles would fill the queue, and a full one blocks this session's
                    # receiving, the new bridge's config replies too (they never came)
                    inputs.undeclare()
                    cfgs = _next_bridge(session, run_id, roles, wait, host.bridge_session, say)
                    # (before our info says this run: the bridge may start at once, and its first
                    # input must find us listening)
                    inputs = listen()
                    recv = inputs.recv
                    _configure_or_say_why(host, cfgs)
                    if not token_held(session, k["bridge"]):  # (gone before we listened again)
                        waker.put(wake_token)
                    if host.name != name:  # (its keys are the old name's)
                        why = f"the new bridge run names this host {host.name!r}, not {name!r}: restart the process"
                        _say_refused(host, cfgs[roles[0]], roles[0], why)
                        say(why)
                        status = 1
                        break
                    say(f"serving the new bridge run (session {host.bridge_session:#x})")
                    continue
                try:
                    reply = handle(payload)
                except Rejected as e:
                    host.reject(e)
                    continue
                except ControllerFailed as e:
                    _last_word(session, f"{k['cmd']}/{name}", host.error_report(e))
                    if not quiet:
                        traceback.print_exception(e.__cause__ or e, file=sys.stderr)
                    say(
                        f"{e.role}'s controller ({host.roles[e.role].impl if e.role in host.roles else '?'}) "
                        f"{'raised' if e.kind == 'crashed' else 'gave wrong outputs'} at tick {e.tick} "
                        f"(t = {e.time:.4f} s): {e.detail}; the bridge was told, this process exits 1"
                    )
                    status = 1
                    break
                if reply is not None:
                    put(reply)
        finally:
            for token in tokens:
                token.undeclare()
            watch.undeclare()
            for q in info_qs:
                q.undeclare()
        every = host.rejected_earlier + host.rejected
        total = sum(every.values())
        say(f"done ({total} input messages rejected{': ' + json.dumps(dict(every)) if total else ''})")
    return status
