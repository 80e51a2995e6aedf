"""Zenoh sessions: short, explicit configuration. Nothing listens unless asked (a process that
only connects has no listener at all), scouting is off (no multicast, no gossip: a process
talks to the endpoints it was given and to nothing it heard of), endpoints given."""

from __future__ import annotations

import json
import os
import queue
import re
import socket
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import zenoh

from frobot.controllers.protocol import json_of


class ConfigError(ValueError):
    pass


# Zenoh's low-latency transport does not fragment: a message bigger than a link's batch closes
# the link (measured: 50 kB forwarded by the bridge to a controller's link, DELETE then PUT of its
# liveliness token, i.e. a `left` fault). With a 32 kB batch on every link, a sender must fragment
# anything bigger, and a reassembled message over 31 kB is dropped where it arrives, so nothing
# forwarded is bigger than the next link's batch. Ours stay under protocol.MAX_MESSAGE_BYTES (30 kB).
BATCH_BYTES = 32768
RX_MAX_MESSAGE_BYTES = 31744


def config(
    *,
    mode: str | None = None,
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    config_file: str | Path | None = None,
    low_latency: bool = False,
    connect_timeout: float = 60.0,
) -> zenoh.Config:
    """A Zenoh configuration. listen: the endpoints to listen on (e.g. tcp/127.0.0.1:7447); none
    means no listener (Zenoh's own default would be every interface on a random port). mode:
    by default a *client* when it only connects (it reaches the rest through what it connects
    to, and nothing can connect to it), else a peer. A client keeps trying to connect for
    `connect_timeout` s (every 0.1 to 1 s), then opening the session fails.
    config_file: a standard Zenoh JSON5 file, taken as the base and as it is (its endpoints,
    scouting and transport settings are its own); listen/connect endpoints are added to it.

    low_latency: Zenoh's low-latency transport (QoS priorities off, which it needs); `frobot run`
    uses it for its loopback network. Measured on our 2-core machine: the round trip 150 -> 133
    us and a lockstep exchange 241 -> 199 us, with a fifth less CPU per message. It does not
    fragment: see BATCH_BYTES. Off by default: peers that started before the router they
    connect to were seen never to connect with it. A process configured otherwise still
    connects, over the normal transport."""
    if config_file:
        try:
            conf = zenoh.Config.from_file(str(config_file))
        except Exception as e:  # zenoh raises its own error type with the parser's message
            raise ConfigError(f"{config_file}: not a valid Zenoh configuration ({e})") from None
    else:
        conf = zenoh.Config()
        mode = mode or ("client" if connect and not listen else "peer")
        conf.insert_json5("mode", json.dumps(mode))
        if mode == "client":
            conf.insert_json5("connect/timeout_ms", str(int(connect_timeout * 1000)))
            conf.insert_json5("connect/exit_on_failure", "true")
            conf.insert_json5(
                "connect/retry", '{"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2}'
            )
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("scouting/gossip/enabled", "false")
        conf.insert_json5("transport/link/rx/max_message_size", str(RX_MAX_MESSAGE_BYTES))
        # Shared memory off (Zenoh's default is on). With it, a put, query or reply over 3 kB
        # between two processes of one machine goes through a shared-memory chunk, and such a
        # chunk can be lost without a word: measured with zenoh 1.10.2, after one 50 kB put from
        # a client to our bridge nothing more that client put arrived (8 of 24 runs; CI lost two
        # rounds of hostile inputs so). Zenoh's issue 2628: a chunk whose reader stalls 100 ms is
        # dropped, and a query in one hangs. Our replay parts are over 3 kB (up to 30).
        conf.insert_json5("transport/shared_memory/enabled", "false")
    if low_latency:
        conf.insert_json5("transport/unicast/lowlatency", "true")
        conf.insert_json5("transport/unicast/qos/enabled", "false")
        conf.insert_json5("transport/link/tx/batch_size", str(BATCH_BYTES))
        conf.insert_json5("transport/link/rx/max_message_size", str(RX_MAX_MESSAGE_BYTES))
    try:
        if listen or not config_file:
            conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
        if connect:
            conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    except Exception as e:
        raise ConfigError(f"bad endpoint in {list(listen) + list(connect)}: {e}") from None
    return conf


def open_session(conf: zenoh.Config) -> zenoh.Session:
    """zenoh.open, with a plain error when no endpoint can be reached (a client that cannot
    connect, a TLS handshake refused)."""
    try:
        return zenoh.open(conf)
    except Exception as e:  # zenoh raises its own ZError with the orchestrator's message
        hint = ""
        if any(str(x).startswith("tls/") for x in config_endpoints(conf, "connect")):  # (a refused handshake: no more)
            hint = (
                "; over TLS a certificate the other side refuses ends so too: one expired or not yet valid, or "
                "signed by another CA than the router's (openssl x509 -in CERT -noout -dates -issuer)"
            )
        raise ConnectionError(f"cannot open a Zenoh session: {_reason(e)}{hint}") from None


def config_endpoints(conf: zenoh.Config, which: str) -> list[str]:
    """The "connect" or "listen" endpoints of `conf` in its mode (Zenoh's defaults are per mode)."""
    mode = json.loads(conf.get_json("mode") or '"peer"')
    value = json.loads(conf.get_json(f"{which}/endpoints") or "[]")
    return value.get(mode, []) if isinstance(value, dict) else value


def host_name() -> str:
    """This host's name as the processes of a run report it: FROBOT_HOST (a container's or a
    namespace's name for itself), else the system's."""
    return os.environ.get("FROBOT_HOST") or socket.gethostname()


def asker(host: str, pid: object) -> str:
    """The parameters of a config query that name who asks, "host=lab1;pid=42" (Zenoh's have no
    escaping: a host name's ; and = are left out)."""
    return f"host={re.sub('[;=]', '', host)};pid={pid}"


def process_text(info: dict[str, Any]) -> str:
    """The process of a host's info (controllers/host.py: Host.info), "pid 123 on host 'lab1' (impl pid)"."""
    return f"pid {info.get('pid', '?')} on host {info.get('host', '?')!r} (impl {info.get('impl', '?')})"


def _reason(e: Exception) -> str:
    """A ZError's first line without the Rust source path Zenoh appends ("... at /x/y.rs:135.")."""
    return re.sub(r" at /\S+\.rs:\d+\.?$", "", (str(e).splitlines() or [type(e).__name__])[0])


@contextmanager
def session(conf: zenoh.Config) -> Iterator[zenoh.Session]:
    """open_session's session, closed at the end of the block. A close that times out (a peer
    stopped with SIGSTOP keeps its link half open) is said, not raised: the run is over, its
    results are written, and its verdict must stay its exit code."""
    s = open_session(conf)
    try:
        yield s
    finally:
        try:
            s.close()
        except zenoh.ZError as e:
            print(f"frobot: the Zenoh session did not close cleanly: {_reason(e)}", file=sys.stderr, flush=True)


def replies(get: Callable[..., Any], key: str, timeout: float, **options: Any) -> Iterator[zenoh.Reply]:
    """The replies to `get(key, ...)` (a session's get or its liveliness' get) within `timeout` s,
    by our own clock. Zenoh ends a query at its timeout, but can fail to while the session's
    receiving is blocked (a subscriber's full FifoChannel): a `--stay` controller's config query
    waited so for ever, where it could have asked again (controllers/host.py: serve)."""
    got: queue.SimpleQueue[Any] = queue.SimpleQueue()
    ended = object()
    # (called in Zenoh's thread, not in one started for the query: each reply comes before the
    # end. `indirect` is marked unstable in zenoh-python 1.10, which pyproject.toml pins)
    get(key, zenoh.handlers.Callback(got.put, lambda: got.put(ended), indirect=False), timeout=timeout, **options)
    deadline = time.monotonic() + timeout + 0.1  # (Zenoh's own end first, where it comes)
    while True:
        try:
            reply = got.get(timeout=max(0.0, deadline - time.monotonic()))
        except queue.Empty:
            return
        if reply is ended:
            return
        yield reply


def token_held(session: zenoh.Session, key: str, timeout: float = 1.0) -> bool:
    """Whether a liveliness token on `key` is held, as far as this session sees within `timeout` s."""
    return any(r.ok is not None for r in replies(session.liveliness().get, key, timeout))


def json_replies(session: zenoh.Session, key: str, timeout: float) -> Iterator[dict[str, Any]]:
    """The JSON objects answered to a query on `key` within `timeout` s (our config and info
    queries). Every reply, not Zenoh's default of one per key: another replier on the key (a
    stale process; on a plain network anyone) must not hide the real one. A reply that is not a
    JSON object is left out."""
    for reply in replies(session.get, key, timeout, consolidation=zenoh.ConsolidationMode.NONE):
        if reply.ok is None:
            continue
        try:
            value = json_of(reply.ok.payload.to_string())
        except ValueError:
            continue
        if isinstance(value, dict):
            yield value


def wait_matched(publisher: zenoh.Publisher, timeout: float) -> bool:
    """Wait until `publisher` knows of a matching subscriber (True), at most `timeout` s (False).
    A put before then is dropped in this session, unsent."""
    deadline = time.monotonic() + timeout
    while not publisher.matching_status.matching:  # type: ignore[attr-defined]  # (the stubs say bool)
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.001)
    return True


def free_tcp_port(host: str = "127.0.0.1") -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]
