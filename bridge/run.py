"""`frobot run` and `frobot bridge`: start a run, locally or joining a Zenoh network."""
from __future__ import annotations

import os
import secrets
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import zenoh

from bridge import net
from bridge.cosim import Bridge
from bridge.links import InprocLink, ZenohLink
from bridge.scenario import Scenario
from plant.build import ensure_fmus


def new_run_id(scenario: Scenario) -> str:
    return f"{scenario.name[:20]}-{secrets.token_hex(4)}"


def _fmu_for(scenario: Scenario) -> Path:
    fmu3, fmu2 = ensure_fmus()
    return fmu3 if scenario.fmi_version == 3 else fmu2


def run_inproc(scenario: Scenario, out: Path, *, realtime: bool = False, quiet: bool = False,
               run_id: str | None = None) -> dict[str, Any]:
    """The whole run in this process: controllers as objects, no network."""
    run_id = run_id or new_run_id(scenario)
    link = InprocLink(scenario.controllers)
    return Bridge(scenario, _fmu_for(scenario), link, out, run_id=run_id, realtime=realtime, quiet=quiet).run()


def spawn_controllers(scenario: Scenario, run_id: str, endpoint: str, quiet: bool) -> list[subprocess.Popen]:
    """One process per controller (a fresh interpreter: zenoh sessions do not survive fork)."""
    procs = []
    for role, spec in scenario.controllers.items():
        cmd = [sys.executable, "-m", "bridge.cli", "controller", role, "--impl", spec.impl,
               "--run-id", run_id, "--connect", endpoint]
        if quiet:
            cmd.append("--quiet")
        procs.append(subprocess.Popen(cmd, stdin=subprocess.DEVNULL))
    return procs


def stop_processes(procs: Sequence[subprocess.Popen], grace: float = 3.0) -> None:
    deadline = time.monotonic() + grace
    for p in procs:
        try:
            p.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run_local(scenario: Scenario, out: Path, *, realtime: bool = False, quiet: bool = False,
              run_id: str | None = None) -> dict[str, Any]:
    """`frobot run`: an embedded Zenoh network on loopback, one process per controller."""
    run_id = run_id or new_run_id(scenario)
    fmu = _fmu_for(scenario)
    endpoint = f"tcp/127.0.0.1:{net.free_tcp_port()}"
    procs: list[subprocess.Popen] = []
    previous = signal.getsignal(signal.SIGTERM)
    signal.signal(signal.SIGTERM, _interrupt)  # clean up the controllers on SIGTERM too
    try:
        with zenoh.open(net.config(listen=[endpoint])) as session:
            link = ZenohLink(session, run_id, scenario.controllers, scenario.step)
            try:
                procs = spawn_controllers(scenario, run_id, endpoint, quiet)
                return Bridge(scenario, fmu, link, out, run_id=run_id, realtime=realtime, quiet=quiet).run()
            finally:
                link.close()
                stop_processes(procs)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
        signal.signal(signal.SIGTERM, previous)


def run_bridge(scenario: Scenario, out: Path, *, zenoh_config: zenoh.Config, run_id: str,
               realtime: bool = False, quiet: bool = False) -> dict[str, Any]:
    """`frobot bridge`: only the plant side; controllers are started elsewhere."""
    fmu = _fmu_for(scenario)
    with zenoh.open(zenoh_config) as session:
        link = ZenohLink(session, run_id, scenario.controllers, scenario.step)
        try:
            return Bridge(scenario, fmu, link, out, run_id=run_id, realtime=realtime, quiet=quiet).run()
        finally:
            link.close()


def run_router(zenoh_config: zenoh.Config, quiet: bool = False) -> int:
    """`frobot router`: a Zenoh router until Ctrl-C or SIGTERM."""
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *a: stop.update(now=True))
    with zenoh.open(zenoh_config):
        if not quiet:
            print(f"frobot router running (pid {os.getpid()})", file=sys.stderr, flush=True)
        try:
            while not stop["now"]:
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass
    return 0
