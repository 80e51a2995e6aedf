"""Controller hosts against the raw Zenoh round trip, side by side in one run (issue 19).

    python -m frobot.bench.exchange_host [COUNT]
    python -m frobot.bench.exchange_host split [COUNT]

`exchange_host()` returns the bridge's wall time per lockstep exchange (ZenohLink.exchange: one
put per host with the inputs of its due roles, one reply each, every check of docs/cosim.md)
with 4 roles due every 1 ms tick: `1x4` one host process with all four, `2x2` two host
processes with two each, `4x1` one process per role, `1x1` the motor alone; and, measured in the
same run, the raw zenoh-python round trip (`raw_rtt_us`: one 86-byte put to an echo process and
back, the same low-latency transport). The roles are the motor PID and `constant` stand-ins for
speed, steering and fins (bench/figures.py's exchange scenario).

`exchange_split()` takes the motor's exchange (or another layout's) apart: each side ours
or a raw stand-in with none of our checks, over one ZenohLink's session and keys, so what our
bridge and our host each add to the transport is measured, not inferred; raw on both sides is
the floor of any host of Python controllers. Both interleave what they compare in rounds of a
fraction of a second (this machine changes speed by half within seconds).

`swing_ticks()` is the whole loop of constant_swing (the FMU, the motor PID in another process)
two ways: `frobot run` (every check) and a hand-written loop over raw zenoh-python with the same
transport settings, the same FMU through our Plant and the same PidMotor (`raw`): wall us a tick.
"""

from __future__ import annotations

import os
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

LAYOUTS = {"1x1": [["motor"]], "1x4": [["motor", "speed", "steering", "fins"]]}
LAYOUTS["2x2"] = [["motor", "speed"], ["steering", "fins"]]
LAYOUTS["4x1"] = [["motor"], ["speed"], ["steering"], ["fins"]]


def _start(link, spawns: list) -> list[subprocess.Popen]:
    """Each process of `spawns` (functions) started, then link.start(); when anything fails (or a
    Ctrl-C comes) the link is closed and the processes started so far stopped before the error
    goes on: the caller has no handle on them yet."""
    from frobot.bridge.run import stop_processes

    procs: list[subprocess.Popen] = []
    try:
        for spawn in spawns:
            procs.append(spawn())
        link.start(60.0)
    except BaseException:
        link.close()
        stop_processes(procs)
        raise
    return procs


def _served(
    session,
    endpoint: str,
    run_id: str,
    groups: list[list[str]],
    raw: bool = False,
    motor_inputs: list[float] | None = None,
) -> tuple[Any, list[subprocess.Popen], list[str], np.ndarray]:
    """A ZenohLink on the bench's session (`run_id`) wired to a bus (every input 0.5, the motor's
    `motor_inputs` where given), its host processes started, one per group (`frobot controller`,
    or with `raw` _raw_host stand-ins): (link, processes, host names, bus)."""
    from frobot.bench.figures import _exchange_scenario
    from frobot.bridge.cosim import Bridge
    from frobot.bridge.links import ZenohLink
    from frobot.bridge.run import spawn_controller

    sc = _exchange_scenario(sum(len(g) for g in groups), 1.0)
    hosts = [f"h{i}" if len(g) > 1 else g[0] for i, g in enumerate(groups)]
    for h, g in zip(hosts, groups):
        for r in g:
            sc.controllers[r].host = h if len(g) > 1 else None
    link = ZenohLink(session, run_id, sc.controllers, 1e-3)
    cmd = [sys.executable, "-m", "frobot.bench.exchange_host", "raw-host", endpoint, run_id]

    def spawn(h: str, g: list[str]) -> subprocess.Popen:
        if raw:
            return subprocess.Popen([*cmd, h, ",".join(g)])
        return spawn_controller(sc, g, run_id, endpoint, True)

    procs = _start(link, [lambda h=h, g=g: spawn(h, g) for h, g in zip(hosts, groups)])
    b = Bridge(sc, Path("unused.fmu"), link, Path("unused"), run_id=run_id)
    b.bus.values[:] = 0.5
    if motor_inputs is not None:
        b.bus.values[b.i_in["motor"]] = motor_inputs
    link.wire(b.bus.values, b.i_in, b.i_out)
    return link, procs, hosts, b.bus.values


class _Layout:
    """One layout's run: its ZenohLink on the bench's session (a run id of its own), its host
    processes, and the ticks it has exchanged."""

    def __init__(self, session, endpoint: str, name: str, groups: list[list[str]]):
        self.roles = [r for g in groups for r in g]
        self.link, self.procs, _, _ = _served(session, endpoint, f"bench-host-{name}-{os.getpid()}", groups)
        self.tick = 0

    def run(self, n: int, times: np.ndarray) -> None:
        """n exchanges, their wall times (s) into times[:n]."""
        exchange, roles, clock = self.link.exchange, self.roles, time.perf_counter
        for i in range(n):
            k = self.tick + i
            t0 = clock()
            exchange(roles, k, k * 1e-3, 5.0)
            times[i] = clock() - t0
        self.tick += n


def exchange_host(count: int = 3000, repeats: int = 3, chunk: int = 250, warmup: int = 300) -> dict[str, Any]:
    """{"1x4": us, "2x2": us} (mean wall us per exchange), with `4x1`, `1x1`, the raw round trip
    (`raw_rtt_us`, median), each layout's median, the ratios to the raw round trip, each
    process's CPU and the load average, all from this one run.

    Each layout beside the raw round trip, interleaved: with the raw echo up all along, each
    layout's host processes are started in turn (`repeats` times), and its `count` exchanges go
    in rounds of `chunk`, each after `chunk` raw round trips. This machine changes speed by
    half within seconds: a ratio (`over_raw`: the median over a layout's rounds of its mean over
    the raw median just before) compares figures taken within the same second. (All layouts up
    at once would slow every one: eight idle peers more on the session.) `<name>_runs_us`: each
    repeat's mean; `raw_rtt_runs_us`: the raw median beside each repeat of the layouts."""
    import zenoh

    from frobot.bench.figures import process_cpu_s
    from frobot.bridge.run import stop_processes
    from frobot.controllers import net

    load = os.getloadavg()
    endpoint = f"tcp/127.0.0.1:{net.free_tcp_port()}"
    per_layout = max(1, count // chunk)
    rounds = per_layout * repeats
    times = {name: np.empty((rounds, chunk)) for name in LAYOUTS}
    raw_times = {name: np.empty((rounds, chunk)) for name in LAYOUTS}  # the raw round trips before each
    cpu = {name: np.zeros(1 + len(groups)) for name, groups in LAYOUTS.items()}
    raw_cpu = np.zeros(2)
    me = os.getpid()
    with zenoh.open(net.config(listen=[endpoint], low_latency=True)) as session:
        alive = session.liveliness().declare_subscriber("bench/echo", zenoh.handlers.FifoChannel(4), history=True)
        echo = subprocess.Popen([sys.executable, "-m", "frobot.bench", "echo", endpoint])
        layout: _Layout | None = None
        try:
            alive.recv()
            ping = session.declare_publisher("bench/ping", express=True)
            pong = session.declare_subscriber("bench/pong", zenoh.handlers.FifoChannel(64))
            payload = bytes(86)  # the motor role's input message, header and values

            def raw(n: int, out: np.ndarray) -> None:
                put, recv, clock = ping.put, pong.recv, time.perf_counter
                for i in range(n):
                    t0 = clock()
                    put(payload)
                    recv()
                    out[i] = clock() - t0

            scratch = np.empty(warmup)
            raw(warmup, scratch)
            for rep in range(repeats):
                for name, groups in LAYOUTS.items():
                    layout = _Layout(session, endpoint, name, groups)
                    layout.run(warmup, scratch)
                    pids = [me, *(p.pid for p in layout.procs)]
                    for j in range(rep * per_layout, (rep + 1) * per_layout):
                        before = process_cpu_s(me), process_cpu_s(echo.pid)
                        raw(chunk, raw_times[name][j])
                        raw_cpu += [process_cpu_s(me) - before[0], process_cpu_s(echo.pid) - before[1]]
                        before_all = [process_cpu_s(pid) for pid in pids]
                        layout.run(chunk, times[name][j])
                        cpu[name] += [process_cpu_s(pid) - c for pid, c in zip(pids, before_all)]
                    layout.link.close()
                    stop_processes(layout.procs)
                    layout = None
            ping.put(b"quit")
            echo.wait(timeout=10)
        finally:
            if layout is not None:
                layout.link.close()
            stop_processes([echo, *(layout.procs if layout is not None else [])])
    n = rounds * chunk
    out: dict[str, Any] = {}
    for name in LAYOUTS:
        t = times[name]
        out[name], out[f"{name}_median_us"] = float(t.mean() * 1e6), float(np.median(t) * 1e6)
        out[f"{name}_runs_us"] = [float(t[i : i + per_layout].mean() * 1e6) for i in range(0, rounds, per_layout)]
        out[f"{name}_cpu_us"] = {"bridge": cpu[name][0] / n * 1e6, "hosts": [c / n * 1e6 for c in cpu[name][1:]]}
        out.setdefault("over_raw", {})[name] = float(np.median(t.mean(axis=1) / np.median(raw_times[name], axis=1)))
    every_raw = np.concatenate([raw_times[name] for name in LAYOUTS])
    out["raw_rtt_us"] = float(np.median(every_raw) * 1e6)
    out["raw_rtt_runs_us"] = [
        float(np.median([raw_times[name][i : i + per_layout] for name in LAYOUTS]) * 1e6)
        for i in range(0, rounds, per_layout)
    ]
    m = n * len(LAYOUTS)
    out["raw_rtt_cpu_us"] = {"pinger": raw_cpu[0] / m * 1e6, "echo": raw_cpu[1] / m * 1e6}
    out["rounds"], out["chunk"], out["repeats"] = rounds, chunk, repeats
    out["load_average"] = [load, os.getloadavg()]
    return out


# --- where our exchange's time goes: each side ours or raw, on one link ------------------------

MOTOR_INPUTS = [0.5, 0.5, 1.17, 0.975, -1.0]  # hall_l, hall_r, omega_in, omega_out, pause


def _raw_host(endpoint: str, run_id: str, host: str, roles: list[str]) -> None:
    """The controller side with none of our host's checks: the roles' configs fetched, then each
    input message through the codec's fast path, each role's step_vector on its slice of the
    values (every role is due every tick here), their outputs joined, encoded and put (no tick,
    time or finiteness checks, no repeat cache, no crash or output checks). Ends on a message the
    fast path does not take, which it sends itself when the bridge's liveliness token goes."""
    import json

    import zenoh

    from frobot.controllers import net, protocol
    from frobot.controllers.host import fetch_config
    from frobot.controllers.roles import ROLES
    from frobot.controllers.sdk import implementation

    k = protocol.keys(run_id)
    with zenoh.open(net.config(connect=[endpoint], low_latency=True)) as s:
        cfgs = {r: fetch_config(s, run_id, r, 30.0) for r in roles}
        session = cfgs[roles[0]]["session"]
        codec = protocol.Codec(protocol.COMMAND, protocol.INPUTS, protocol.run_id_field(run_id), session)
        steps, a = [], 0
        for r in roles:
            ctrl = implementation(r, cfgs[r]["impl"])(cfgs[r]["period"], **cfgs[r]["params"])
            ctrl.reset()
            steps.append((ctrl.step_vector, a, a + ROLES[r].input_size))
            a += ROLES[r].input_size
        sub = s.declare_subscriber(f"{k['in']}/{host}", zenoh.handlers.FifoChannel(64))
        pub = s.declare_publisher(f"{k['cmd']}/{host}", express=True)
        infos = {r: json.dumps({"session": session, "impl": cfgs[r]["impl"], "params_in_effect": {}}) for r in roles}
        queryables = [
            s.declare_queryable(f"{k['info']}/{r}", lambda q, r=r: q.reply(q.key_expr, infos[r])) for r in roles
        ]
        tokens = [s.liveliness().declare_token(f"{k['alive']}/{r}") for r in roles]
        waker = s.declare_publisher(f"{k['in']}/{host}", allowed_destination=zenoh.Locality.SESSION_LOCAL)
        watch = s.liveliness().declare_subscriber(
            k["bridge"], lambda sample: sample.kind == zenoh.SampleKind.DELETE and waker.put(b"gone"), history=True
        )
        recv, fast, encode, put = sub.recv, codec.fast, codec.encode, pub.put
        if len(steps) == 1:  # (one role: its outputs as they are)
            ((step, _, _),) = steps
            while (got := fast(recv().payload.to_bytes())) is not None:
                tick, t, values = got
                put(encode(tick, t, step(t, values)))
        else:
            while (got := fast(recv().payload.to_bytes())) is not None:
                tick, t, values = got
                out: list[float] = []
                for step, a, b in steps:
                    out.extend(step(t, values[a:b]))
                put(encode(tick, t, out))
        watch.undeclare()
        for token in tokens:
            token.undeclare()
        for q in queryables:
            q.undeclare()


class _SplitLink:
    """One layout (LAYOUTS: "1x1", the motor alone; "1x4", one host of four roles; "2x2", two of
    two...) on a ZenohLink of the bench's session, served by `host` ("ours": `frobot controller`
    processes; "raw": _raw_host ones), and exchanged with either way: `ours` through
    ZenohLink.exchange (every check, the replay history), `raw` as the same messages (the bus's
    values, as ours takes them) put on the link's publishers and their replies taken from the
    link's channels, no more. The ticks run on across both ways, so the hosts see one run."""

    def __init__(self, session, endpoint: str, host: str, layout: str = "1x1"):
        run_id, groups = f"bench-split-{layout}-{host}-{os.getpid()}", LAYOUTS[layout]
        self.roles = [r for g in groups for r in g]
        self.link, self.procs, self.hosts, bus = _served(
            session, endpoint, run_id, groups, raw=host == "raw", motor_inputs=MOTOR_INPUTS
        )
        dues = [self.link.hosts[h].due(0) for h in self.hosts]  # every role due at every tick
        self.inputs = [bus[d.i_in].tolist() for d in dues]
        self.indices = [d.i_in_bytes for d in dues]
        self.tick, self.last_tick = 0, {"ours": -1, "raw": -1}
        self.replies: dict[str, list[bytes | None]] = {}  # each way's last replies, by bridge ("ours", "raw")

    def run(self, bridge: str, n: int, times: np.ndarray) -> None:
        exchange, clock, k0, roles = self.link.exchange, time.perf_counter, self.tick, self.roles
        puts = [self.link.publishers[h].put for h in self.hosts]
        recvs = [self.link.replies[h].recv for h in self.hosts]
        bus, codec = self.link._c_bus, self.link.codec
        if bus is not None:  # the inputs from the bus in one C call, as ours takes them: the least a bridge does
            messages = [lambda k, at=at: codec.encode_from(k, k * 1e-3, bus, at) for at in self.indices]
        else:
            messages = [lambda k, v=v: codec.encode(k, k * 1e-3, v) for v in self.inputs]
        if bridge == "raw":  # a reply the last rounds left (the echo of a resend) is not this round's
            for h in self.hosts:
                while self.link.replies[h].try_recv() is not None:
                    pass
        if bridge == "ours":
            for i in range(n):
                k = k0 + i
                t0 = clock()
                exchange(roles, k, k * 1e-3, 5.0)
                times[i] = clock() - t0
            self.replies[bridge] = [self.link.hosts[h].answered[1] for h in self.hosts]
        elif len(self.hosts) == 1:  # (no list walked a tick: the floor of one host carries no loop of ours)
            ((put,), (recv,), (message,)) = puts, recvs, messages
            reply: bytes | None = None
            for i in range(n):
                k = k0 + i
                t0 = clock()
                put(message(k))
                reply = recv()
                times[i] = clock() - t0
            self.replies[bridge] = [reply]
        else:  # every host's message put, then every reply taken: as ours does
            pairs = list(zip(puts, messages))
            got: list[bytes | None] = [None] * len(puts)
            for i in range(n):
                k = k0 + i
                t0 = clock()
                for put, message in pairs:
                    put(message(k))
                got = [recv() for recv in recvs]
                times[i] = clock() - t0
            self.replies[bridge] = got
        self.tick += n
        self.last_tick[bridge] = self.tick - 1

    def last_command(self, bridge: str) -> list[float] | None:
        """The values of every host's last reply to the `bridge` way, in the hosts' order; None
        unless each is a reply for the last tick that way asked for (a reply taken for another
        tick, left from a round before, would time other work)."""
        values: list[float] = []
        for reply in self.replies.get(bridge, [None]):
            got = self.link.codec.fast(reply or b"")
            if got is None or got[0] != self.last_tick[bridge]:
                return None
            values.extend(got[2])
        return values


SPLITS = {f"{b}_{h}": (b, h) for b, h in (("raw", "raw"), ("ours", "raw"), ("raw", "ours"), ("ours", "ours"))}


def exchange_split(
    count: int = 3000, repeats: int = 3, chunk: int = 250, warmup: int = 300, layout: str = "1x1"
) -> dict[str, Any]:
    """The exchange of `layout` ("1x1": the motor; "1x4": one host of four roles; "2x2": two
    hosts of two) four ways (SPLITS: bridge side, host side) and the raw zenoh round trip,
    interleaved as exchange_host's layouts are (rounds of `chunk` each, `count` of each per
    repeat; the layout's host processes twice, ours and raw, each exchanged with both ways), us:
    each way's mean over all, and what each side of ours adds to raw on both (`bridge_us`,
    `host_us`); `last_command`: each way's last replies' values, in the hosts' order (the same:
    the four do the same work; None for a way whose last replies were not for its last tick,
    `last_tick`).
    Raw on both sides is what any hosts of Python controllers cost over this transport: the
    round trips, the messages' size, the controllers' steps, one decode and one encode a
    message."""
    import zenoh

    from frobot.bridge.run import stop_processes
    from frobot.controllers import net

    endpoint = f"tcp/127.0.0.1:{net.free_tcp_port()}"
    n_rounds = max(1, count // chunk) * repeats
    times = {name: np.empty((n_rounds, chunk)) for name in ["raw_rtt", *SPLITS]}
    with zenoh.open(net.config(listen=[endpoint], low_latency=True)) as session:
        alive = session.liveliness().declare_subscriber("bench/echo", zenoh.handlers.FifoChannel(4), history=True)
        echo = subprocess.Popen([sys.executable, "-m", "frobot.bench", "echo", endpoint])
        links: dict[str, _SplitLink] = {}
        try:
            alive.recv()
            ping = session.declare_publisher("bench/ping", express=True)
            pong = session.declare_subscriber("bench/pong", zenoh.handlers.FifoChannel(64))
            for host in ("raw", "ours"):
                links[host] = _SplitLink(session, endpoint, host, layout)
            scratch = np.empty(warmup)
            for bridge, host in SPLITS.values():
                links[host].run(bridge, warmup, scratch)
            for j in range(n_rounds):
                out = times["raw_rtt"][j]
                for i in range(chunk):
                    t0 = time.perf_counter()
                    ping.put(bytes(86))
                    pong.recv()
                    out[i] = time.perf_counter() - t0
                for name, (bridge, host) in SPLITS.items():
                    links[host].run(bridge, chunk, times[name][j])
            commands = {name: links[host].last_command(bridge) for name, (bridge, host) in SPLITS.items()}
            last_ticks = {name: links[host].last_tick[bridge] for name, (bridge, host) in SPLITS.items()}
            ping.put(b"quit")
            echo.wait(timeout=10)
        finally:
            for link in links.values():
                link.link.close()
            stop_processes([echo, *(p for link in links.values() for p in link.procs)])
    r: dict[str, Any] = {"raw_rtt_us": float(np.median(times["raw_rtt"]) * 1e6)}
    r |= {f"{name}_us": float(times[name].mean() * 1e6) for name in SPLITS}
    r["bridge_us"] = r["ours_raw_us"] - r["raw_raw_us"]
    r["host_us"] = r["raw_ours_us"] - r["raw_raw_us"]
    r["last_command"], r["last_tick"], r["rounds"], r["chunk"] = commands, last_ticks, n_rounds, chunk
    r["layout"] = layout
    return r


def print_exchange_split(r: dict[str, Any]) -> None:
    rounds = f"{r['rounds']} rounds of {r['chunk']}, interleaved"
    hosts = {"1x4": "one host of four roles", "2x2": "two hosts of two roles", "4x1": "four hosts of one role"}
    hosts = hosts.get(r["layout"], r["layout"])
    what = "The motor's exchange" if r["layout"] == "1x1" else f"The exchange of {hosts} ({r['layout']})"
    print(f"\n{what}, each side ours or raw on one link ({rounds})")
    rows = [
        ("raw zenoh round trip (bench/ping, bench/pong; median)", r["raw_rtt_us"], ""),
        ("raw on both sides, through our link's session and keys", r["raw_raw_us"], ""),
        ("our bridge (ZenohLink.exchange), the raw host", r["ours_raw_us"], f"({r['bridge_us']:+.1f})"),
        ("the raw bridge, our host (frobot controller)", r["raw_ours_us"], f"({r['host_us']:+.1f})"),
        ("ours on both sides", r["ours_ours_us"], f"({r['ours_ours_us'] / r['raw_raw_us']:.2f}x raw on both)"),
    ]
    for label, us, note in rows:
        print(f"  {label:58s}{us:7.1f} us   {note}")
    print(
        f"  over the raw round trip: raw on both sides {r['raw_raw_us'] / r['raw_rtt_us']:.2f}x (what any host of "
        f"Python controllers costs here), ours {r['ours_ours_us'] / r['raw_rtt_us']:.2f}x"
    )


# --- the whole constant_swing loop: ours against a hand-written raw zenoh loop -----------------


def _raw_motor(endpoint: str) -> None:
    """The controller side of the hand-written loop: the same PidMotor, fed by struct-packed
    floats on bench/raw/in, answering on bench/raw/out (no checks, no history, no watchdog)."""
    import zenoh

    from frobot.controllers.motor import PidMotor
    from frobot.controllers.net import config

    ctrl = PidMotor(0.001)
    ctrl.reset()
    ins, outs = struct.Struct("<d5d"), struct.Struct("<2d")
    with zenoh.open(config(connect=[endpoint], low_latency=True)) as s:
        pub = s.declare_publisher("bench/raw/out", express=True)
        sub = s.declare_subscriber("bench/raw/in", zenoh.handlers.FifoChannel(64))
        token = s.liveliness().declare_token("bench/raw/motor")
        while True:
            payload = sub.recv().payload.to_bytes()
            if payload == b"quit":
                break
            t, hl, hr, w_in, w_out, pause = ins.unpack(payload)
            u = ctrl.step(t, {"hall_l": hl, "hall_r": hr, "omega_in": w_in, "omega_out": w_out, "pause": pause})
            pub.put(outs.pack(u["u_motor_l"], u["u_motor_r"]))
        token.undeclare()


def raw_swing(duration: float = 5.0) -> dict[str, Any]:
    """constant_swing's loop written by hand: our Plant (prebuilt arrays), one put of the motor's
    inputs a tick to the PidMotor in another process over raw zenoh-python (low-latency
    transport, as `frobot run`), wait for its reply, step. Wall us a tick, and the trajectory's
    last x (to show it is the same run as ours)."""
    import zenoh

    from frobot.bridge.plant import Plant
    from frobot.bridge.scenario import load
    from frobot.controllers.net import config, free_tcp_port
    from frobot.plant.build import ensure_fmus

    sc = load(Path(__file__).resolve().parents[1] / "scenarios" / "land" / "constant_swing.yaml")
    w_in, w_out = sc.setpoints["omega_in"][0][1], sc.setpoints["omega_out"][0][1]
    fmu, _ = ensure_fmus()
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    ins, outs = struct.Struct("<d5d"), struct.Struct("<2d")
    n = int(round(duration / sc.step))
    with zenoh.open(config(listen=[endpoint], low_latency=True)) as s:
        alive = s.liveliness().declare_subscriber("bench/raw/motor", zenoh.handlers.FifoChannel(4), history=True)
        proc = subprocess.Popen([sys.executable, "-m", "frobot.bench.exchange_host", "raw-motor", endpoint])
        try:
            alive.recv()
            pub = s.declare_publisher("bench/raw/in", express=True)
            sub = s.declare_subscriber("bench/raw/out", zenoh.handlers.FifoChannel(64))
            while not pub.matching_status:
                time.sleep(0.001)
            with Plant(
                fmu, inputs=["u_motor_l", "u_motor_r"], outputs=["hall_l", "hall_r", "x"], parameters=sc.plant
            ) as plant:
                y = plant.read()
                u = np.zeros(2)
                t0 = time.perf_counter()
                for k in range(n):
                    pub.put(ins.pack(k * sc.step, y[0], y[1], w_in, w_out, -1.0))
                    u[:] = outs.unpack(sub.recv().payload.to_bytes())
                    plant.set_inputs(u)
                    plant.step()
                    y = plant.read()
                wall = time.perf_counter() - t0
                x = float(y[2])
            pub.put(b"quit")
            proc.wait(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
    return {"tick_us": wall / n * 1e6, "rtf": duration / wall, "x_end": x}


def ours_swing(duration: float = 5.0) -> dict[str, Any]:
    """constant_swing with `frobot run` (one motor process, every check): wall us a tick."""
    import tempfile

    from frobot.bridge.run import run_local
    from frobot.bridge.scenario import load

    sc = load(
        Path(__file__).resolve().parents[1] / "scenarios" / "land" / "constant_swing.yaml",
        [f"duration={duration}", "checks=[]", "plots=[]", "log=[x]"],
    )
    with tempfile.TemporaryDirectory() as tmp:
        s = run_local(sc, Path(tmp), quiet=True)
        rows = (Path(tmp) / "timeseries.csv").read_text().splitlines()
    t = s["timing"]
    return {
        "tick_us": t["wall_time_s"] / t["steps"] * 1e6,
        "rtf": t["real_time_factor"],
        "exchange_us": t["exchange_us_mean"],
        "x_end": float(rows[-1].split(",")[1]),
    }


def swing_ticks(duration: float = 5.0, repeats: int = 2) -> dict[str, Any]:
    """Ours and the raw loop, alternated `repeats` times; the best of each (the machine is shared)."""
    runs: dict[str, list[dict[str, Any]]] = {"ours": [], "raw": []}
    for _ in range(repeats):
        runs["raw"].append(raw_swing(duration))
        runs["ours"].append(ours_swing(duration))
    best = {k: min(v, key=lambda r: r["tick_us"]) for k, v in runs.items()}
    return {**best, "ours_over_raw": best["ours"]["tick_us"] / best["raw"]["tick_us"], "load": os.getloadavg()}


def print_exchange_host(r: dict[str, Any]) -> None:
    print("\nController hosts: 4 roles due every 1 ms tick, the bridge's wall time per exchange")
    print(
        f"  (each layout in {r['rounds']} rounds of {r['chunk']} exchanges, each after {r['chunk']} raw round trips; "
        "a ratio: the median over its rounds of its mean over the raw median just before)"
    )
    print(f"  raw zenoh round trip (the repeats: {', '.join(f'{v:.0f}' for v in r['raw_rtt_runs_us'])} us)"
          f"  {r['raw_rtt_us']:7.1f} us; CPU per round trip {r['raw_rtt_cpu_us']['pinger']:.0f} + "
          f"{r['raw_rtt_cpu_us']['echo']:.0f} us")  # fmt: skip
    for name, target in (("1x1", None), ("1x4", 1.3), ("2x2", 2.0), ("4x1", None)):
        aim = f"   (target <= {target}x)" if target else ""
        print(
            f"  {name}: mean {r[name]:7.1f} us (runs {', '.join(f'{v:.0f}' for v in r[name + '_runs_us'])}), "
            f"median {r[name + '_median_us']:7.1f} us, {r['over_raw'][name]:.2f}x the raw round trip{aim}"
        )
        c = r[f"{name}_cpu_us"]
        hosts = " + ".join(f"{v:.0f}" for v in c["hosts"])
        print(f"       CPU per exchange: bridge {c['bridge']:.0f} us, hosts {hosts} us")
    print(f"  load average before / after: {r['load_average'][0][0]:.1f} / {r['load_average'][1][0]:.1f}")


def add_exchange_host(results: dict[str, Any], quick: bool = False) -> dict[str, Any]:
    """`frobot bench`'s figures with these added (printed too): `exchange_host_us` ({"1x4": us,
    "2x2": us}), `exchange_host` (every figure of `exchange_host`) and `exchange_split`,
    `exchange_split_1x4`, `exchange_split_2x2` (each `exchange_split`'s figures)."""
    r = exchange_host(1000 if quick else 3000, 1 if quick else 3)
    print_exchange_host(r)
    results["exchange_host_us"] = {"1x4": r["1x4"], "2x2": r["2x2"]}
    results["exchange_host"] = r
    split = exchange_split(1000 if quick else 3000, 1 if quick else 3)
    print_exchange_split(split)
    results["exchange_split"] = split
    for layout in ("1x4", "2x2"):
        split = exchange_split(1000 if quick else 3000, 1 if quick else 3, layout=layout)
        print_exchange_split(split)
        results[f"exchange_split_{layout}"] = split
    return results


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "raw-motor":
        _raw_motor(sys.argv[2])
    elif len(sys.argv) == 6 and sys.argv[1] == "raw-host":
        _raw_host(sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5].split(","))
    elif len(sys.argv) >= 2 and sys.argv[1] == "split":  # split [COUNT [LAYOUT]]
        count, layout = int(sys.argv[2]) if len(sys.argv) > 2 else 3000, sys.argv[3] if len(sys.argv) > 3 else "1x1"
        print_exchange_split(exchange_split(count, layout=layout))
    elif len(sys.argv) >= 2 and sys.argv[1] == "swing":
        r = swing_ticks(float(sys.argv[2]) if len(sys.argv) > 2 else 5.0)
        for k, v in r.items():
            print(f"  {k:24s} {v:10.1f}" if isinstance(v, float) else f"  {k:24s} {v}")
    else:
        print_exchange_host(exchange_host(int(sys.argv[1]) if len(sys.argv) > 1 else 3000))
