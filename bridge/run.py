"""`frobot run` and `frobot bridge`: start a run, locally or joining a Zenoh network."""

from __future__ import annotations

import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NoReturn

import zenoh

from frobot.bridge import netns
from frobot.bridge.cli import PARENT_ENV
from frobot.bridge.cosim import Bridge, RunPhase
from frobot.bridge.links import Corrupt, Delay, Drop, Injection, InprocLink, StartError, ZenohLink, inject_faults
from frobot.bridge.scenario import Scenario, ScenarioError
from frobot.controllers import net
from frobot.plant.build import ensure_fmus


def new_run_id(scenario: Scenario) -> str:
    return f"{scenario.name[:20]}-{secrets.token_hex(4)}"


def _fmu_for(scenario: Scenario) -> Path:
    fmu3, fmu2 = ensure_fmus()
    return fmu3 if scenario.fmi_version == 3 else fmu2


def check_inproc(scenario: Scenario) -> None:
    """ScenarioError when the scenario cannot run in this process (its injected faults)."""
    if scenario.faults.inject:
        raise ScenarioError(
            scenario.path,
            "faults.inject",
            "the zenoh transport: faults are injected into controller processes and their messages",
        )


def run_inproc(
    scenario: Scenario,
    out: Path,
    *,
    realtime: bool = False,
    quiet: bool = False,
    run_id: str | None = None,
    mcap: bool = True,
    view: str | None = None,
) -> dict[str, Any]:
    """The whole run in this process: controllers as objects, no network. mcap: write run.mcap;
    view: "HOST:PORT" of a live Foxglove WebSocket view (None: none)."""
    check_inproc(scenario)
    run_id = run_id or new_run_id(scenario)
    link = InprocLink(scenario.controllers, quiet=quiet, faults=scenario.faults)
    real_exit, run_thread = os._exit, threading.get_ident()

    def controller_exit(status: int) -> NoReturn:
        """A controller's os._exit in this process: its crash (as sys.exit is), not the run's
        end with that exit status (0: a shell saw a pass, with no verdict written)."""
        if threading.get_ident() != run_thread:
            real_exit(status)  # (another thread's: the step watch's own, say)
        raise SystemExit(f"os._exit({status}) in the bridge's process")

    os._exit = controller_exit
    try:
        return Bridge(
            scenario, _fmu_for(scenario), link, out, run_id=run_id, realtime=realtime, quiet=quiet, mcap=mcap, view=view
        ).run()
    finally:
        os._exit = real_exit
        link.close()


def child(cmd: list[str], env: dict[str, str] | None = None, cpus: set[int] | None = None) -> subprocess.Popen:
    """A process of this run: no standard input, gone when this process goes, and in a session
    of its own, so that a signal to this process's group (`timeout`, a supervisor) reaches the
    bridge alone, which ends the run as interrupted and then stops its controllers. cpus: the
    CPUs it may run on (None: this process's)."""
    proc = subprocess.Popen(
        cmd, stdin=subprocess.DEVNULL, env={**(env or os.environ), PARENT_ENV: str(os.getpid())}, start_new_session=True
    )
    if cpus is not None:  # (at once: the interpreter starting has one thread, the later ones inherit it)
        os.sched_setaffinity(proc.pid, cpus)  # (a child exited already is not reaped yet: this holds)
    return proc


def spawn_controller(
    scenario: Scenario, role: str | list[str], run_id: str, endpoint: str, quiet: bool, cpus: set[int] | None = None
) -> subprocess.Popen:
    """One controller host in its own process, for one role or several (a fresh interpreter:
    zenoh sessions do not survive fork), on the low-latency transport like run_local's own
    session; on `cpus` (None: this process's)."""
    roles = [role] if isinstance(role, str) else role
    cmd = [
        sys.executable,
        "-m",
        "frobot.bridge.cli",
        "controller",
        ",".join(roles),
        "--impl",
        ",".join(scenario.controllers[r].impl for r in roles),
        "--run-id",
        run_id,
        "--connect",
        endpoint,
        "--low-latency",
        "--max-priority",  # this run's own controllers: the scenario's priority is theirs too
        str(scenario.realtime_priority),
    ]
    if quiet:
        cmd.append("--quiet")
    return child(cmd, cpus=cpus)


def injected_faults(
    scenario: Scenario, link: ZenohLink, procs: dict[str, subprocess.Popen], respawn
) -> list[tuple[int, Any]]:
    """The scenario's `faults.inject` as bridge events (kill, cut) and network faults on the
    link's receiving side (drop, corrupt, delay)."""
    events = []
    network: dict[str, list[Injection]] = {role: [] for role in scenario.controllers}
    hosts = os.environ.get(NETNS_ENV)  # set by `frobot run --netns` for the bridge it starts
    for inj in scenario.faults.inject:
        tick = int(round(inj.at / scenario.step))
        if inj.action == "cut":
            if not hosts:
                raise ScenarioError(scenario.path, "faults.inject", "a cut needs hosts to cut: `frobot run --netns`")

            def cut(ns=f"{hosts}-{inj.role}", seconds=inj.duration):
                netns.set_link(ns, False)
                threading.Timer(seconds, netns.set_link, (ns, True)).start()

            events.append((tick, cut))
            continue
        if inj.action == "kill":

            def kill(role=inj.role, after=inj.restart_after):
                procs[role].kill()
                procs[role].wait()  # gone before the bridge sends it this tick
                if after is not None:
                    threading.Timer(after, lambda: procs.__setitem__(role, respawn(role))).start()

            events.append((tick, kill))
        elif inj.action == "delay":
            network[inj.role].append(Delay(tick, tick + int(round(inj.duration / scenario.step)), inj.delay))
        elif inj.action == "drop":
            network[inj.role].append(Drop(tick, inj.count))
        else:
            network[inj.role].append(Corrupt(tick, inj.count))
    inject_faults(link, network)
    return events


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


STOP_GRACE = 0.5  # s the ticks go on after SIGTERM, for a fault already on its way to be seen


def _interrupt(signum, frame):
    """SIGTERM, SIGHUP: before the ticks, stop at once; while they go, let them go on STOP_GRACE s, so
    that what caused the signal (compose stops every container when a controller exits) is the
    run's verdict if the bridge sees it meanwhile, then interrupt them (as Ctrl-C); once they
    are over, nothing: the summary is being written."""
    if not _stop_is_due():
        return
    if not RunPhase.ticking:
        raise KeyboardInterrupt

    def interrupt() -> None:
        if RunPhase.ticking:
            os.kill(os.getpid(), signal.SIGINT)

    threading.Timer(STOP_GRACE, interrupt).start()


def _ctrl_c(signum, frame):
    """SIGINT: Ctrl-C at once (KeyboardInterrupt), but nothing once the ticks are over: the
    verdict is written, and the plots and run.mcap's end must not be cut short by it."""
    if _stop_is_due():
        raise KeyboardInterrupt


def _stop_is_due() -> bool:
    """False when a stop is moot (the ticks are over) or must wait (RunPhase.held: noted)."""
    if RunPhase.finishing:
        return False
    if RunPhase.holding:
        RunPhase.held_stop = True
        return False
    return True


@contextmanager
def stop_on_sigterm():
    """SIGTERM (and SIGHUP: the terminal or ssh session closed) as Ctrl-C while the run goes
    (see _interrupt): the bridge ends it where it is and writes its summary, marked interrupted,
    and the controllers are stopped. From the end of the ticks to the end of this block (the
    summary, the plots, the clean-up) these signals are ignored: a signal then (docker compose
    stops every container when one exits) must not turn the run's verdict into another exit
    code. The handlers before are restored at the end."""
    signals = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)
    previous = {s: signal.getsignal(s) for s in signals}
    RunPhase.finishing = False  # (an in-process run or sweep before, in this process, left it set)
    signal.signal(signal.SIGTERM, _interrupt)
    if previous[signal.SIGHUP] is not signal.SIG_IGN:  # under nohup: asked to outlive the terminal
        signal.signal(signal.SIGHUP, _interrupt)
    # Ctrl-C too, and the SIGINT _interrupt sends itself: a process started in the background by
    # a script inherits SIGINT ignored
    signal.signal(signal.SIGINT, _ctrl_c)
    try:
        yield
    finally:
        for s in signals:
            signal.signal(s, previous[s])
        RunPhase.finishing = False


def scenario_link(session: zenoh.Session, scenario: Scenario, run_id: str, realtime: bool, **kw: Any) -> ZenohLink:
    """The bridge's link to the scenario's controllers (its roles, base step and real-time
    priority); kw: ZenohLink's endpoints and announce."""
    return ZenohLink(
        session,
        run_id,
        scenario.controllers,
        scenario.step,
        realtime=realtime,
        priority=scenario.realtime_priority,
        **kw,
    )


def run_local(
    scenario: Scenario,
    out: Path,
    *,
    realtime: bool = False,
    quiet: bool = False,
    run_id: str | None = None,
    mcap: bool = True,
    view: str | None = None,
    controller_cpus: set[int] | None = None,
) -> dict[str, Any]:
    """`frobot run`: an embedded Zenoh network on loopback, one process per controller. mcap
    and view as for run_inproc. controller_cpus: the CPUs the controller processes may run on
    (None: this process's; the bench pins them apart from the bridge)."""
    run_id = run_id or new_run_id(scenario)
    fmu = _fmu_for(scenario)
    endpoint = f"tcp/127.0.0.1:{net.free_tcp_port()}"
    procs: dict[str, subprocess.Popen] = {}
    try:
        with stop_on_sigterm(), net.session(net.config(listen=[endpoint], low_latency=True)) as session:
            link = scenario_link(session, scenario, run_id, realtime)
            try:

                def spawn(role: str) -> subprocess.Popen:  # the role's host: one process for its roles
                    proc = spawn_controller(scenario, link.peers(role), run_id, endpoint, quiet, controller_cpus)
                    procs.update(dict.fromkeys(link.peers(role), proc))
                    return proc

                for role in scenario.controllers:
                    if role not in procs:
                        spawn(role)
                link.check_start = lambda missing: _not_gone(procs, missing)
                events = injected_faults(scenario, link, procs, spawn)
                return Bridge(
                    scenario,
                    fmu,
                    link,
                    out,
                    run_id=run_id,
                    realtime=realtime,
                    quiet=quiet,
                    events=events,
                    mcap=mcap,
                    view=view,
                ).run()
            finally:
                link.close()
                stop_processes(list({id(p): p for p in procs.values()}.values()))
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()


def _not_gone(procs: dict[str, subprocess.Popen], missing: list[str]) -> None:
    """StartError when the process of a role not yet there has exited: it will not come (its
    error is on stderr above), so the run need not wait out its start timeout."""
    for role in missing:
        code = procs[role].poll() if role in procs else None
        if code is not None:
            why = (
                " (its output's reader went away: a pipe such as `| head` that closed)"
                if code in (-signal.SIGPIPE, 128 + signal.SIGPIPE)
                else ""
            )
            raise StartError(f"controller {role}'s process exited with code {code} before it started{why}")


def reachable_endpoints(conf: zenoh.Config) -> list[str]:
    """Where a controller on another host reaches this bridge: the router it connects to, else
    its own listeners, with a wildcard address named by this host's name."""
    connect = net.config_endpoints(conf, "connect")
    if connect:
        return connect
    out = []
    for ep in net.config_endpoints(conf, "listen"):
        if ep.endswith(":0"):  # a random port: nothing a user can type
            continue
        for wildcard in ("0.0.0.0", "[::]"):
            ep = ep.replace(f"/{wildcard}:", f"/{socket.gethostname()}:")
        out.append(ep)
    return out


def run_bridge(
    scenario: Scenario,
    out: Path,
    *,
    zenoh_config: zenoh.Config,
    run_id: str,
    realtime: bool = False,
    quiet: bool = False,
    mcap: bool = True,
    view: str | None = None,
) -> dict[str, Any]:
    """`frobot bridge`: only the plant side; controllers are started elsewhere. mcap and view
    as for run_inproc."""
    fmu = _fmu_for(scenario)
    if any(inj.action == "kill" for inj in scenario.faults.inject):
        raise ScenarioError(
            scenario.path,
            "faults.inject",
            "no kill: `frobot bridge` does not own the controller processes (run it with `frobot run`)",
        )
    with stop_on_sigterm(), net.session(zenoh_config) as session:
        link = scenario_link(
            session, scenario, run_id, realtime, endpoints=reachable_endpoints(zenoh_config), announce=not quiet
        )
        events = injected_faults(scenario, link, {}, None)
        try:
            return Bridge(
                scenario,
                fmu,
                link,
                out,
                run_id=run_id,
                realtime=realtime,
                quiet=quiet,
                events=events,
                mcap=mcap,
                view=view,
            ).run()
        finally:
            link.close()


NETNS_ENV = "FROBOT_NETNS"


def run_netns(
    scenario_path: Path,
    overrides: list[str],
    scenario: Scenario,
    out: Path,
    *,
    realtime: bool = False,
    quiet: bool = False,
    run_id: str | None = None,
    mcap: bool = True,
) -> dict[str, Any]:
    """`frobot run --netns`: the bridge and every controller each on a host of its own (network
    namespaces on this machine, joined by a switch), so link faults can be injected for real.
    mcap: the bridge writes run.mcap (else it is started with --no-mcap); no live view (the
    bridge's host is not reachable from this one)."""
    why = netns.available()
    if why:
        raise StartError(f"--netns {why}")
    shared = sorted(r for r, spec in scenario.controllers.items() if spec.host)
    if shared:  # one namespace per role: a host of several roles would need one per host
        raise ScenarioError(scenario.path, f"controllers.{shared[0]}.host", "none with --netns (a host per role)")
    run_id = run_id or new_run_id(scenario)
    _fmu_for(scenario)  # build before the processes start
    prefix = f"fr{os.getpid() % 100000}"
    cli = [sys.executable, "-m", "frobot.bridge.cli"]
    env = {**os.environ, NETNS_ENV: prefix}
    with netns.hosts(["plant", *scenario.controllers], prefix=prefix) as ip:
        endpoint = f"tcp/{ip['plant']}:7447"
        sets = [a for o in overrides for a in ("--set", o)]
        bridge = [
            *cli,
            "bridge",
            str(scenario_path),
            "--run-id",
            run_id,
            "--listen",
            endpoint,
            "--out",
            str(out),
            *sets,
            *(["--realtime"] if realtime else []),
            *(["--quiet"] if quiet else []),
            *([] if mcap else ["--no-mcap"]),
        ]
        procs = [
            child(
                netns.cmd(
                    role,
                    [
                        *cli,
                        "controller",
                        role,
                        "--impl",
                        spec.impl,
                        "--run-id",
                        run_id,
                        "--connect",
                        endpoint,
                        "--max-priority",
                        str(scenario.realtime_priority),
                        "--quiet",
                    ],
                    prefix,
                ),
                env={**env, "FROBOT_HOST": f"{role}-host"},
            )
            for role, spec in scenario.controllers.items()
        ]
        plant = child(netns.cmd("plant", bridge, prefix), env={**env, "FROBOT_HOST": "plant-host"})
        try:
            with stop_on_sigterm():
                returncode = plant.wait()
        except KeyboardInterrupt:  # the bridge ends its run and writes the summary, marked interrupted
            plant.terminate()
            returncode = plant.wait(timeout=30)
        finally:
            stop_processes(procs)
    summary_path = Path(out) / "summary.json"
    if returncode == 2 or not summary_path.exists():
        raise StartError(f"the bridge on its host ended with exit code {returncode}")
    return json.loads(summary_path.read_text())


def run_router(zenoh_config: zenoh.Config, quiet: bool = False) -> int:
    """`frobot router`: a Zenoh router until Ctrl-C or SIGTERM."""
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *a: stop.update(now=True))
    with net.open_session(zenoh_config):
        if not quiet:
            print(f"frobot router running (pid {os.getpid()})", file=sys.stderr, flush=True)
        try:
            while not stop["now"]:
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass
    return 0
