"""Hosts on one machine: Linux network namespaces joined by veth pairs to a bridge in a switch
namespace of their own, addresses of our own choosing (10.77.0.0/24). Made and removed by
`frobot run --netns` and the tests; nothing touches the machine's own network."""

from __future__ import annotations

import os
import shutil
import subprocess
from contextlib import contextmanager


def available() -> str | None:
    """None when namespaces can be made here, else why not."""
    if os.geteuid() != 0:
        return "needs root (ip netns)"
    if shutil.which("ip") is None:
        return "needs iproute2 (ip)"
    return None


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


@contextmanager
def hosts(names: list[str], prefix: str = "fb"):
    """{name: address} of namespaces `<prefix>-<name>` on one switched 10.77.0.0/24 network."""
    sw = f"{prefix}-sw"
    made = []
    try:
        _ip("netns", "add", sw)
        made.append(sw)
        _ip("-n", sw, "link", "add", "br0", "type", "bridge")
        _ip("-n", sw, "link", "set", "br0", "up")
        addresses = {}
        for i, name in enumerate(names, start=1):
            ns = f"{prefix}-{name}"
            _ip("netns", "add", ns)
            made.append(ns)
            _ip("-n", ns, "link", "add", "eth0", "type", "veth", "peer", "name", f"p{i}", "netns", sw)
            _ip("-n", sw, "link", "set", f"p{i}", "master", "br0")
            _ip("-n", sw, "link", "set", f"p{i}", "up")
            addresses[name] = f"10.77.0.{i}"
            _ip("-n", ns, "addr", "add", f"10.77.0.{i}/24", "dev", "eth0")
            _ip("-n", ns, "link", "set", "eth0", "up")
            _ip("-n", ns, "link", "set", "lo", "up")
        yield addresses
    finally:
        for ns in reversed(made):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def cmd(host: str, argv: list[str], prefix: str = "fb") -> list[str]:
    return ["ip", "netns", "exec", f"{prefix}-{host}", *argv]


def set_link(namespace: str, up: bool) -> None:
    """Cut (or restore) a host's only link."""
    _ip("-n", namespace, "link", "set", "eth0", "up" if up else "down")
