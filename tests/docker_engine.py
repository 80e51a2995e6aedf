"""A private Docker engine for the compose test: containerd and dockerd started by hand as root
(no systemd), their data, state and sockets all in one folder of our own, so no system daemon is
used or touched. dockerd changes the machine's network and leaves the changes behind when it
stops (its iptables chains and FORWARD policy DROP, ip_forward on, the docker0 bridge): they are
saved before it starts and put back after it stops."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

TMPFS_SIZE = "12g"  # the engine's data: the images and build stages take about 4 GB
SYSCTLS = ("/proc/sys/net/ipv4/ip_forward", "/proc/sys/net/ipv6/conf/all/forwarding")
ENGINE = {"dockerd": "docker.io", "containerd": "containerd", "docker": "docker.io"}
TOOLS = {"docker-compose": "docker-compose", "nft": "nftables", "mmdebstrap": "mmdebstrap"}


class StartError(RuntimeError):
    pass


def _missing(tools: dict[str, str]) -> str | None:
    packages = sorted({pkg for tool, pkg in tools.items() if shutil.which(tool) is None})
    return f"apt-get install {' '.join(packages)}" if packages else None


def unavailable() -> str | None:
    """None when an engine can be started here, else why not."""
    if os.geteuid() != 0:
        return "starting dockerd needs root"
    missing = _missing(ENGINE)
    return f"no Docker engine installed: {missing}" if missing else None


def tools_missing() -> str | None:
    """What else the compose test needs (the engine can start without them)."""
    return _missing(TOOLS)


def _links() -> set[str]:
    return set(os.listdir("/sys/class/net"))


def network_state() -> dict:
    """What dockerd changes: the nftables ruleset (iptables' rules here live in nftables), the
    forwarding sysctls and the network interfaces."""
    return {
        "ruleset": subprocess.run(["nft", "list", "ruleset"], check=True, capture_output=True, text=True).stdout,
        "sysctls": {p: Path(p).read_text() for p in SYSCTLS if Path(p).exists()},
        "links": _links(),
    }


def restore_network(saved: dict) -> None:
    """Put back what network_state() saved: the ruleset whole, the sysctls, and remove the bridges
    dockerd made (docker0, and br-* of compose networks a failed run left)."""
    subprocess.run(
        ["nft", "-f", "/dev/stdin"],
        input="flush ruleset\n" + saved["ruleset"],
        check=True,
        capture_output=True,
        text=True,
    )
    for path, value in saved["sysctls"].items():
        Path(path).write_text(value)
    for link in _links() - saved["links"]:
        if link == "docker0" or link.startswith(("br-", "veth")):
            subprocess.run(["ip", "link", "delete", link], capture_output=True)


def _wait(what: str, ready, proc: subprocess.Popen, log: Path, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not ready():
        if proc.poll() is not None or time.monotonic() > deadline:
            raise StartError(f"{what} did not start (exit {proc.poll()}):\n{log.read_text()[-3000:]}")
        time.sleep(0.1)


def _stop(proc: subprocess.Popen, grace: float = 30.0) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _shims(address: Path) -> list[int]:
    """Pids of the containerd shims our containerd started (they outlive it)."""
    pids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                cmdline = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if cmdline[0].endswith(b"containerd-shim-runc-v2") and str(address).encode() in cmdline:
                pids.append(int(entry))
    return pids


def _unmount_under(root: Path) -> None:
    mounts = [line.split()[1] for line in Path("/proc/mounts").read_text().splitlines()]
    for m in sorted((m for m in mounts if m.startswith(str(root) + "/")), key=len, reverse=True):
        subprocess.run(["umount", "-l", m], capture_output=True)


@dataclass
class Engine:
    env: dict[str, str]  # the environment with DOCKER_HOST set to this engine's socket
    pids: list[int]  # containerd's and dockerd's


@contextmanager
def engine(root: Path) -> Iterator[Engine]:
    """Start containerd and dockerd with everything under root, a tmpfs (StartError if they do
    not come up). Afterwards, also after an exception: containers removed, both daemons stopped
    by their pids, the machine's network as it was, root unmounted (and so empty)."""
    root.mkdir(parents=True, exist_ok=True)
    # in memory: gigabytes of image layers are written fast and gone at umount (deleting them
    # file by file from this disk took a minute)
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={TMPFS_SIZE},mode=0700", "frobot-docker", str(root)],
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        raise StartError(f"cannot mount a tmpfs on {root}: {r.stderr.strip()}")
    procs: list[subprocess.Popen] = []
    logs = []
    address, socket = root / "containerd.sock", root / "docker.sock"
    env = {**os.environ, "DOCKER_HOST": f"unix://{socket}"}
    try:
        saved = network_state()
        try:
            log = root / "containerd.log"
            logs.append(log.open("w"))
            procs.append(
                subprocess.Popen(
                    [
                        "containerd",
                        "--address",
                        str(address),
                        "--root",
                        str(root / "containerd"),
                        "--state",
                        str(root / "containerd-state"),
                    ],
                    stdout=logs[-1],
                    stderr=subprocess.STDOUT,
                    start_new_session=True,
                )
            )
            _wait("containerd", address.exists, procs[-1], log, 30)
            log = root / "dockerd.log"
            logs.append(log.open("w"))
            procs.append(
                subprocess.Popen(
                    [
                        "dockerd",
                        "--host",
                        f"unix://{socket}",
                        "--containerd",
                        str(address),
                        "--data-root",
                        str(root / "docker"),
                        "--exec-root",
                        str(root / "exec"),
                        "--pidfile",
                        str(root / "dockerd.pid"),
                    ],
                    stdout=logs[-1],
                    stderr=subprocess.STDOUT,
                    start_new_session=True,
                )
            )
            _wait(
                "dockerd",
                lambda: subprocess.run(["docker", "version"], env=env, capture_output=True).returncode == 0,
                procs[-1],
                log,
                60,
            )
            yield Engine(env, [p.pid for p in procs])
        finally:
            if procs and procs[-1].args[0] == "dockerd" and procs[-1].poll() is None:
                ids = subprocess.run(["docker", "ps", "-aq"], env=env, capture_output=True, text=True).stdout.split()
                if ids:
                    subprocess.run(["docker", "rm", "-f", *ids], env=env, capture_output=True)
            for proc in reversed(procs):
                _stop(proc)
            for pid in _shims(address):
                os.kill(pid, signal.SIGKILL)
            restore_network(saved)
    finally:
        for f in logs:
            f.close()
        _unmount_under(root)
        subprocess.run(["umount", str(root)], check=True, capture_output=True)
