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
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

SYSCTLS = ("/proc/sys/net/ipv4/ip_forward", "/proc/sys/net/ipv6/conf/all/forwarding")
PACKAGES = {"dockerd": "docker.io", "containerd": "containerd", "docker": "docker.io",
            "docker-compose": "docker-compose", "nft": "nftables", "mmdebstrap": "mmdebstrap"}


class StartError(RuntimeError):
    pass


def unavailable() -> str | None:
    """None when an engine can be started here (and a base image made), else why not."""
    if os.geteuid() != 0:
        return "starting dockerd needs root"
    missing = sorted({pkg for tool, pkg in PACKAGES.items() if shutil.which(tool) is None})
    if missing:
        return f"not installed: apt-get install {' '.join(missing)}"
    return None


def _links() -> set[str]:
    return set(os.listdir("/sys/class/net"))


def network_state() -> dict:
    """What dockerd changes: the nftables ruleset (iptables' rules here live in nftables), the
    forwarding sysctls and the network interfaces."""
    return {"ruleset": subprocess.run(["nft", "list", "ruleset"], check=True, capture_output=True, text=True).stdout,
            "sysctls": {p: Path(p).read_text() for p in SYSCTLS if Path(p).exists()},
            "links": _links()}


def restore_network(saved: dict) -> None:
    """Put back what network_state() saved: the ruleset whole, the sysctls, and remove the bridges
    dockerd made (docker0, and br-* of compose networks a failed run left)."""
    ruleset = Path(f"/tmp/frobot-nft-{os.getpid()}.rules")
    ruleset.write_text("flush ruleset\n" + saved["ruleset"])
    try:
        subprocess.run(["nft", "-f", str(ruleset)], check=True, capture_output=True, text=True)
    finally:
        ruleset.unlink()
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


@contextmanager
def engine(root: Path) -> Iterator[dict[str, str]]:
    """Start containerd and dockerd with everything under root; yield an environment whose
    DOCKER_HOST is this engine's socket. Afterwards: containers removed, both daemons stopped by
    their pids, the machine's network as it was, root's mounts gone."""
    root.mkdir(parents=True, exist_ok=True)
    saved = network_state()
    procs: list[subprocess.Popen] = []
    address, socket = root / "containerd.sock", root / "docker.sock"
    env = {**os.environ, "DOCKER_HOST": f"unix://{socket}"}
    try:
        log = root / "containerd.log"
        procs.append(subprocess.Popen(
            ["containerd", "--address", str(address), "--root", str(root / "containerd"),
             "--state", str(root / "containerd-state")],
            stdout=log.open("w"), stderr=subprocess.STDOUT, start_new_session=True))
        _wait("containerd", address.exists, procs[-1], log, 30)
        log = root / "dockerd.log"
        procs.append(subprocess.Popen(
            ["dockerd", "--host", f"unix://{socket}", "--containerd", str(address),
             "--data-root", str(root / "docker"), "--exec-root", str(root / "exec"),
             "--pidfile", str(root / "dockerd.pid")],
            stdout=log.open("w"), stderr=subprocess.STDOUT, start_new_session=True))
        _wait("dockerd", lambda: subprocess.run(["docker", "version"], env=env, capture_output=True).returncode == 0,
              procs[-1], log, 60)
        yield env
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
        _unmount_under(root)
