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

`exchange_split()` takes the motor's exchange apart: each side ours or a raw stand-in with none
of our checks, over one ZenohLink's session and keys, so what our bridge and our host each add
to the transport is measured, not inferred.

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


def host_exchange(groups: list[list[str]], count: int = 3000, warmup: int = 300) -> dict[str, Any]:
    """Mean and median wall us of `count` lockstep exchanges with the roles of `groups`, each
    group one host process."""
    import zenoh

    from frobot.bench.figures import _exchange_scenario, process_cpu_s
    from frobot.bridge.cosim import Bridge
    from frobot.bridge.links import ZenohLink
    from frobot.bridge.run import spawn_controller, stop_processes
    from frobot.controllers import net

    roles = [r for g in groups for r in g]
    sc = _exchange_scenario(len(roles), 1.0)
    for g in groups:
        for r in g:
            sc.controllers[r].host = f"h{groups.index(g)}" if len(g) > 1 else None
    endpoint = f"tcp/127.0.0.1:{net.free_tcp_port()}"
    run_id = f"bench-host-{os.getpid()}"
    with zenoh.open(net.config(listen=[endpoint], low_latency=True)) as session:
        link = ZenohLink(session, run_id, sc.controllers, 1e-3)
        procs = [spawn_controller(sc, g, run_id, endpoint, True) for g in groups]
        try:
            link.start(60.0)
            b = Bridge(sc, Path("unused.fmu"), link, Path("unused"), run_id=run_id)
            b.bus.values[:] = 0.5
            link.wire(b.bus.values, b.i_in, b.i_out)
            exchange = link.exchange
            for k in range(warmup):
                exchange(roles, k, k * 1e-3, 5.0)
            times = np.empty(count)
            clock = time.perf_counter
            cpu0 = [process_cpu_s(os.getpid())] + [process_cpu_s(p.pid) for p in procs]
            for i in range(count):
                k = warmup + i
                t0 = clock()
                exchange(roles, k, k * 1e-3, 5.0)
                times[i] = clock() - t0
            cpu = [process_cpu_s(os.getpid()) - cpu0[0]] + [process_cpu_s(p.pid) - c for p, c in zip(procs, cpu0[1:])]
        finally:
            link.close()
            stop_processes(procs)
    return {
        "mean_us": float(times.mean() * 1e6),
        "median_us": float(np.median(times) * 1e6),
        "cpu_us": {"bridge": cpu[0] / count * 1e6, "hosts": [c / count * 1e6 for c in cpu[1:]]},
    }


def exchange_host(count: int = 3000, repeats: int = 3) -> dict[str, Any]:
    """{"1x4": us, "2x2": us} (mean wall us per exchange), with `4x1`, `1x1`, the raw round trip
    (`raw_rtt_us`, median, and its `raw_rtt_mean_us`), each layout's median, the ratios to the
    raw round trip and the load average, all from this one run. The layouts and the raw round
    trip are measured in turn `repeats` times (a 2-core machine's figures move by a third from
    one run to the next); each figure is that of its median run (the upper middle one of an
    even count), a layout's CPU that of the same run."""
    from frobot.bench.figures import zenoh_round_trip

    load = os.getloadavg()
    raws: list[dict[str, Any]] = []
    runs: dict[str, list[dict[str, Any]]] = {name: [] for name in LAYOUTS}
    for _ in range(repeats):
        raws.append(zenoh_round_trip(n=count))
        for name, groups in LAYOUTS.items():
            runs[name].append(host_exchange(groups, count))
    raws.append(zenoh_round_trip(n=count))
    out: dict[str, Any] = {}
    for name, rs in runs.items():
        mid = sorted(rs, key=lambda r: r["mean_us"])[len(rs) // 2]
        out[name], out[f"{name}_median_us"], out[f"{name}_cpu_us"] = mid["mean_us"], mid["median_us"], mid["cpu_us"]
        out[f"{name}_runs_us"] = [r["mean_us"] for r in rs]
    mid_raw = sorted(raws, key=lambda r: r["median_us"])[len(raws) // 2]
    out["raw_rtt_us"] = mid_raw["median_us"]
    out["raw_rtt_runs_us"] = [r["median_us"] for r in raws]
    out["raw_rtt_cpu_us"] = mid_raw["cpu_us"]
    out["over_raw"] = {name: out[name] / out["raw_rtt_us"] for name in LAYOUTS}
    out["repeats"] = repeats
    out["load_average"] = [load, os.getloadavg()]
    return out


# --- where our exchange's time goes: each side ours or raw, on one link ------------------------

MOTOR_INPUTS = [0.5, 0.5, 1.17, 0.975, -1.0]  # hall_l, hall_r, omega_in, omega_out, pause


def _raw_host(endpoint: str, run_id: str) -> None:
    """The controller side with none of our host's checks: the motor's config fetched, then each
    input message through the codec's fast path to the PidMotor's step_vector, its reply encoded
    and put (no tick, time or finiteness checks, no repeat cache, no bridge watch). Ends on a
    message the fast path does not take."""
    import json

    import zenoh

    from frobot.controllers import net, protocol
    from frobot.controllers.host import fetch_config
    from frobot.controllers.motor import PidMotor

    k = protocol.keys(run_id)
    with zenoh.open(net.config(connect=[endpoint], low_latency=True)) as s:
        cfg = fetch_config(s, run_id, "motor", 30.0)
        codec = protocol.Codec(protocol.COMMAND, protocol.INPUTS, protocol.run_id_field(run_id), cfg["session"])
        ctrl = PidMotor(cfg["period"])
        ctrl.reset()
        sub = s.declare_subscriber(f"{k['in']}/motor", zenoh.handlers.FifoChannel(64))
        pub = s.declare_publisher(f"{k['cmd']}/motor", express=True)
        info = json.dumps({"session": cfg["session"], "impl": "pid", "params_in_effect": {}})
        queryable = s.declare_queryable(f"{k['info']}/motor", lambda q: q.reply(q.key_expr, info))
        token = s.liveliness().declare_token(f"{k['alive']}/motor")
        recv, fast, step, encode, put = sub.recv, codec.fast, ctrl.step_vector, codec.encode, pub.put
        while (got := fast(recv().payload.to_bytes())) is not None:
            tick, t, values = got
            put(encode(tick, t, step(t, values)))
        token.undeclare()
        queryable.undeclare()


def split_exchange(bridge: str, host: str, count: int = 3000, warmup: int = 300) -> dict[str, Any]:
    """Mean and median wall us of `count` exchanges with the motor alone, over one ZenohLink's
    session, keys and channels: `bridge` "ours" is ZenohLink.exchange (every check, the replay
    history), "raw" the same message put on the link's publisher and its reply taken from the
    link's channel, no more; `host` "ours" is `frobot controller motor`, "raw" _raw_host."""
    import zenoh

    from frobot.bench.figures import _exchange_scenario
    from frobot.bridge.cosim import Bridge
    from frobot.bridge.links import ZenohLink
    from frobot.bridge.run import spawn_controller, stop_processes
    from frobot.controllers import net

    sc = _exchange_scenario(1, 1.0)
    endpoint = f"tcp/127.0.0.1:{net.free_tcp_port()}"
    run_id = f"bench-split-{os.getpid()}"
    with zenoh.open(net.config(listen=[endpoint], low_latency=True)) as session:
        link = ZenohLink(session, run_id, sc.controllers, 1e-3)
        if host == "ours":
            proc = spawn_controller(sc, ["motor"], run_id, endpoint, True)
        else:
            proc = subprocess.Popen([sys.executable, "-m", "frobot.bench.exchange_host", "raw-host", endpoint, run_id])
        try:
            link.start(60.0)
            b = Bridge(sc, Path("unused.fmu"), link, Path("unused"), run_id=run_id)
            b.bus.values[:] = 0.5
            b.bus.values[b.i_in["motor"]] = MOTOR_INPUTS
            link.wire(b.bus.values, b.i_in, b.i_out)
            exchange, put, recv = link.exchange, link.publishers["motor"].put, link.replies["motor"].recv
            encode, clock = link.codec.encode, time.perf_counter
            times = np.empty(count)
            reply: bytes | None = b""
            for i in range(warmup + count):
                t0 = clock()
                if bridge == "ours":
                    exchange(["motor"], i, i * 1e-3, 5.0)
                else:
                    put(encode(i, i * 1e-3, MOTOR_INPUTS))
                    reply = recv()
                if i >= warmup:
                    times[i - warmup] = clock() - t0
            got = link.codec.fast((reply if bridge == "raw" else link.hosts["motor"].answered[1]) or b"")
        finally:
            link.close()
            stop_processes([proc])
    return {
        "mean_us": float(times.mean() * 1e6),
        "median_us": float(np.median(times) * 1e6),
        "last_command": list(got[2]) if got else None,  # the same whichever side is ours
    }


SPLITS = {f"{b}_{h}": (b, h) for b, h in (("raw", "raw"), ("ours", "raw"), ("raw", "ours"), ("ours", "ours"))}


def exchange_split(count: int = 3000, rounds: int = 3) -> dict[str, Any]:
    """The motor's exchange four ways (SPLITS: bridge side, host side), alternated `rounds` times,
    each the median of its rounds' means, us; and what each side of ours adds to raw on both
    (`bridge_us`, `host_us`), with the raw zenoh round trip of the same rounds (`raw_rtt_us`)."""
    from frobot.bench.figures import zenoh_round_trip

    runs: dict[str, list[float]] = {name: [] for name in ["raw_rtt", *SPLITS]}
    for _ in range(rounds):
        runs["raw_rtt"].append(zenoh_round_trip(n=count)["median_us"])
        for name, (bridge, host) in SPLITS.items():
            runs[name].append(split_exchange(bridge, host, count)["mean_us"])
    out: dict[str, Any] = {name + "_us": float(np.median(v)) for name, v in runs.items()}
    out["runs_us"] = runs
    out["bridge_us"] = out["ours_raw_us"] - out["raw_raw_us"]
    out["host_us"] = out["raw_ours_us"] - out["raw_raw_us"]
    return out


def print_exchange_split(r: dict[str, Any]) -> None:
    print("\nThe motor's exchange, each side ours or raw on one link (medians of the rounds' means)")
    rows = [
        ("raw zenoh round trip (bench/ping, bench/pong)", r["raw_rtt_us"], ""),
        ("raw on both sides, through our link's session and keys", r["raw_raw_us"], ""),
        ("our bridge (ZenohLink.exchange), the raw host", r["ours_raw_us"], f"(+{r['bridge_us']:.1f})"),
        ("the raw bridge, our host (frobot controller)", r["raw_ours_us"], f"(+{r['host_us']:.1f})"),
        ("ours on both sides", r["ours_ours_us"], f"({r['ours_ours_us'] / r['raw_raw_us']:.2f}x raw on both)"),
    ]
    for label, us, note in rows:
        print(f"  {label:58s}{us:7.1f} us   {note}")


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
    print(f"  raw zenoh round trip (the median run of {len(r['raw_rtt_runs_us'])}: "
          f"{', '.join(f'{v:.0f}' for v in r['raw_rtt_runs_us'])} us)"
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
    "2x2": us}) and `exchange_host` (every figure of `exchange_host`)."""
    r = exchange_host(1000 if quick else 3000, 1 if quick else 3)
    print_exchange_host(r)
    results["exchange_host_us"] = {"1x4": r["1x4"], "2x2": r["2x2"]}
    results["exchange_host"] = r
    split = exchange_split(1000 if quick else 3000, 1 if quick else 3)
    print_exchange_split(split)
    results["exchange_split"] = split
    return results


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "raw-motor":
        _raw_motor(sys.argv[2])
    elif len(sys.argv) == 4 and sys.argv[1] == "raw-host":
        _raw_host(sys.argv[2], sys.argv[3])
    elif len(sys.argv) >= 2 and sys.argv[1] == "split":
        print_exchange_split(exchange_split(int(sys.argv[2]) if len(sys.argv) > 2 else 3000))
    elif len(sys.argv) >= 2 and sys.argv[1] == "swing":
        r = swing_ticks(float(sys.argv[2]) if len(sys.argv) > 2 else 5.0)
        for k, v in r.items():
            print(f"  {k:24s} {v:10.1f}" if isinstance(v, float) else f"  {k:24s} {v}")
    else:
        print_exchange_host(exchange_host(int(sys.argv[1]) if len(sys.argv) > 1 else 3000))
