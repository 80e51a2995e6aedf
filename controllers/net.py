"""Zenoh sessions: short, explicit configuration (multicast scouting off, endpoints given)."""
from __future__ import annotations

import json
import socket
from pathlib import Path
from typing import Sequence

import zenoh


class ConfigError(ValueError):
    pass


def config(*, mode: str = "peer", listen: Sequence[str] = (), connect: Sequence[str] = (),
           config_file: str | Path | None = None, low_latency: bool = False) -> zenoh.Config:
    """A Zenoh configuration. config_file: a standard Zenoh JSON5 file, taken as the base (and as
    it is: its transport settings are its own); listen/connect endpoints (e.g.
    tcp/127.0.0.1:7447) are added to it.

    low_latency: Zenoh's low-latency transport (QoS priorities off, which it needs); `frobot run`
    uses it for its loopback network. Measured on our 2-core machine: the round trip 150 -> 133
    us and a lockstep exchange 241 -> 199 us, with a fifth less CPU per message. It does not
    fragment: a message over about 40 kB closes the link, so ours stay under
    frobot.controllers.protocol.MAX_MESSAGE_BYTES (replays come in parts). Off by default: peers that started
    before the router they connect to were seen never to connect with it. A peer configured
    otherwise still connects, over the normal transport."""
    if config_file:
        try:
            conf = zenoh.Config.from_file(str(config_file))
        except Exception as e:  # zenoh raises its own error type with the parser's message
            raise ConfigError(f"{config_file}: not a valid Zenoh configuration ({e})") from None
    else:
        conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps(mode))
        conf.insert_json5("scouting/multicast/enabled", "false")
    if low_latency:
        conf.insert_json5("transport/unicast/lowlatency", "true")
        conf.insert_json5("transport/unicast/qos/enabled", "false")
    try:
        if listen:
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
        raise ConnectionError(f"cannot open a Zenoh session: {str(e).splitlines()[0]}") from None


def free_tcp_port(host: str = "127.0.0.1") -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]
