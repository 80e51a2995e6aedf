"""The peers, side by side in one run (`frobot bench`): what a user could pick instead of us, on
the same work. The work is constant_swing: FroBot.fmu (FMI 3) stepped at 1 ms, the motor PID
(frobot.controllers.motor.PidMotor, called through its dict API as a user's wrapper would) on
the hall angles, omega_in = 1.17 and omega_out = 0.975 rad/s. Every closed loop below computes
the same commands tick for tick as `frobot run` does (checked: the commands at every logged tick
and the final x, bit for bit, against our own run's timeseries).

- `mosaik_inproc`, `mosaik_procs`: mosaik 3 with the FMU as one simulator (fmpy) and the
  controller as another, in the world's process or as a separate process (`cmd`, mosaik's
  socket protocol); the command goes back to the FMU over a time-shifted connection, which
  gives exactly our order (the plant's outputs at t, the command from t, then the step).
- `fmpy_zmq`: the loop a user writes by hand, fmpy's getFloat64 / setFloat64 / doStep with the
  controller in another process behind a pyzmq REQ / REP pair over loopback TCP.
- `fmpy_zenoh`: the same loop over raw zenoh-python with our transport settings
  (controllers/net.py's low-latency config, express publishers, FIFO channels as in
  bridge/links.py): the transport's floor, the figure our own exchange is measured against.
- `libcosim`: OSP libcosim stepping FroBot-fmi2.fmu open loop (it has no Python controller),
  against our Plant stepping the same FMU open loop.

`python -m frobot.bench.peers zmq|zenoh ENDPOINT` and `mosaik HOST:PORT` are the controller
processes.
"""

from __future__ import annotations

import os
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import Any

import numpy as np

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "land" / "constant_swing.yaml"
STEP = 1e-3  # s
OMEGA_IN, OMEGA_OUT, PAUSE = 1.17, 0.975, -1.0  # constant_swing's setpoints; no pause command
INPUTS = struct.Struct("<qd5d")  # tick, t, hall_l, hall_r, omega_in, omega_out, pause
COMMAND = struct.Struct("<q2d")  # tick, u_motor_l, u_motor_r
QUIT = -1


def _motor():
    from frobot.controllers.motor import PidMotor

    c = PidMotor(STEP)
    c.reset()
    return c


def _motor_inputs(hall_l: float, hall_r: float) -> dict[str, float]:
    return {"hall_l": hall_l, "hall_r": hall_r, "omega_in": OMEGA_IN, "omega_out": OMEGA_OUT, "pause": PAUSE}


class _Fmu:
    """FroBot.fmu through fmpy's own API (what a user writes): getFloat64, setFloat64, doStep."""

    def __init__(self, fmu: str | Path):
        from fmpy import extract, read_model_description
        from fmpy.fmi3 import FMU3Slave

        md = read_model_description(str(fmu))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        self.slave = FMU3Slave(
            guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier="FroBot", instanceName="peer"
        )
        self.slave.instantiate()
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        self.halls, self.motors, self.x = [vr["hall_l"], vr["hall_r"]], [vr["u_motor_l"], vr["u_motor_r"]], [vr["x"]]

    def close(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


def _finish(fmu: _Fmu, commands: np.ndarray, wall: float, steps: int, exchange_s: float = 0.0) -> dict[str, Any]:
    (x,) = fmu.slave.getFloat64(fmu.x)
    fmu.close()
    out: dict[str, Any] = {"rtf": steps * STEP / wall, "commands": commands, "x_end": x}
    if exchange_s:
        out["exchange_us"] = exchange_s / steps * 1e6
    return out


# --- a hand-written fmpy loop, the controller in another process -----------------------------


def _serve_zmq(endpoint: str) -> None:
    import zmq

    ctx = zmq.Context()
    sock = ctx.socket(zmq.REP)
    sock.connect(endpoint)
    ctrl = _motor()
    while True:
        tick, t, hl, hr, *_ = INPUTS.unpack(sock.recv())
        if tick == QUIT:
            sock.send(COMMAND.pack(QUIT, 0.0, 0.0))
            break
        u = ctrl.step(t, _motor_inputs(hl, hr))
        sock.send(COMMAND.pack(tick, u["u_motor_l"], u["u_motor_r"]))
    sock.close()
    ctx.term()


def fmpy_zmq(fmu: str | Path, duration: float) -> dict[str, Any]:
    """The fmpy loop with the motor PID behind pyzmq REQ / REP (loopback TCP)."""
    import zmq

    from frobot.controllers.net import free_tcp_port

    endpoint = f"tcp://127.0.0.1:{free_tcp_port()}"
    ctx = zmq.Context()
    sock = ctx.socket(zmq.REQ)
    sock.bind(endpoint)
    proc = subprocess.Popen([sys.executable, "-m", "frobot.bench.peers", "zmq", endpoint])
    plant = _Fmu(fmu)
    steps = int(round(duration / STEP))
    commands = np.empty((steps, 2))
    try:
        get, put, do_step = plant.slave.getFloat64, plant.slave.setFloat64, plant.slave.doStep
        halls, motors = plant.halls, plant.motors
        pack, unpack, send, recv = INPUTS.pack, COMMAND.unpack, sock.send, sock.recv
        exchange = 0.0
        wall0 = time.perf_counter()
        for k in range(steps):
            t = k * STEP
            hl, hr = get(halls)
            t0 = time.perf_counter()
            send(pack(k, t, hl, hr, OMEGA_IN, OMEGA_OUT, PAUSE))
            tick, ul, ur = unpack(recv())
            exchange += time.perf_counter() - t0
            assert tick == k
            commands[k] = ul, ur
            put(motors, [ul, ur])
            do_step(t, STEP)
        wall = time.perf_counter() - wall0
        send(pack(QUIT, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        recv()
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
        sock.close(linger=0)
        ctx.term()
    return _finish(plant, commands, wall, steps, exchange)


# --- the same loop over raw zenoh-python with our transport settings ---------------------------


def _serve_zenoh(endpoint: str) -> None:
    import zenoh

    from frobot.controllers.net import config

    with zenoh.open(config(connect=[endpoint], low_latency=True)) as s:
        pub = s.declare_publisher("peers/cmd", express=True)
        sub = s.declare_subscriber("peers/in", zenoh.handlers.FifoChannel(4096))
        token = s.liveliness().declare_token("peers/motor")
        ctrl = _motor()
        while True:
            tick, t, hl, hr, *_ = INPUTS.unpack(sub.recv().payload.to_bytes())
            if tick == QUIT:
                break
            u = ctrl.step(t, _motor_inputs(hl, hr))
            pub.put(COMMAND.pack(tick, u["u_motor_l"], u["u_motor_r"]))
        token.undeclare()


def fmpy_zenoh(fmu: str | Path, duration: float, controller_cpus: set[int] | None = None) -> dict[str, Any]:
    """The fmpy loop with the motor PID in another process over raw zenoh-python: one put of
    the inputs, one reply, per tick (as the bridge's exchange with one controller).
    controller_cpus: where that process may run (None: where this one may)."""
    import zenoh

    from frobot.bridge.run import child
    from frobot.controllers.net import config, free_tcp_port

    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    steps = int(round(duration / STEP))
    commands = np.empty((steps, 2))
    with zenoh.open(config(listen=[endpoint], low_latency=True)) as s:
        alive = s.liveliness().declare_subscriber("peers/motor", zenoh.handlers.FifoChannel(4), history=True)
        pub = s.declare_publisher("peers/in", express=True)
        sub = s.declare_subscriber("peers/cmd", zenoh.handlers.FifoChannel(4096))
        proc = child([sys.executable, "-m", "frobot.bench.peers", "zenoh", endpoint], cpus=controller_cpus)
        try:
            plant = _Fmu(fmu)
            alive.recv()
            deadline = time.monotonic() + 10.0
            while not pub.matching_status.matching:  # a put before its subscriber is known is lost
                if time.monotonic() > deadline:
                    raise RuntimeError("the zenoh controller's subscriber never matched")
                time.sleep(0.001)
            get, put, do_step = plant.slave.getFloat64, plant.slave.setFloat64, plant.slave.doStep
            halls, motors = plant.halls, plant.motors
            pack, unpack, send, recv = INPUTS.pack, COMMAND.unpack, pub.put, sub.recv
            exchange = 0.0
            wall0 = time.perf_counter()
            for k in range(steps):
                t = k * STEP
                hl, hr = get(halls)
                t0 = time.perf_counter()
                send(pack(k, t, hl, hr, OMEGA_IN, OMEGA_OUT, PAUSE))
                tick, ul, ur = unpack(recv().payload.to_bytes())
                exchange += time.perf_counter() - t0
                assert tick == k
                commands[k] = ul, ur
                put(motors, [ul, ur])
                do_step(t, STEP)
            wall = time.perf_counter() - wall0
            pub.put(INPUTS.pack(QUIT, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
            proc.wait(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
    return _finish(plant, commands, wall, steps, exchange)


# --- mosaik 3 ----------------------------------------------------------------------------------

try:
    import mosaik_api_v3

    _Simulator: Any = mosaik_api_v3.Simulator
except ImportError:  # the `bench` extra is not installed: mosaik's rows say so
    mosaik_api_v3 = None  # type: ignore[assignment]
    _Simulator = object


class MosaikFmu(_Simulator):
    """FroBot.fmu as a mosaik simulator (fmpy inside). At time k it applies the command computed
    at k - 1 (a time-shifted connection) and steps from t_(k-1) to t_k, then offers the hall
    angles at t_k: the controller at k sees them, as in our lockstep."""

    last: MosaikFmu | None = None  # the world's instance, for its recorded commands
    META = {
        "api_version": "3.0",
        "type": "time-based",
        "models": {"FMU": {"public": True, "params": [], "attrs": ["hall_l", "hall_r", "u_motor_l", "u_motor_r"]}},
    }

    def __init__(self):
        super().__init__(self.META)

    def init(self, sid, time_resolution=1.0, fmu="", steps=0):
        self.fmu, self.commands, self.y = _Fmu(fmu), np.empty((steps, 2)), (0.0, 0.0)
        MosaikFmu.last = self
        return self.meta

    def create(self, num, model):
        return [{"eid": "frobot", "type": model}]

    def step(self, time, inputs, max_advance):
        if time > 0:
            u = inputs["frobot"]
            ul, ur = next(iter(u["u_motor_l"].values())), next(iter(u["u_motor_r"].values()))
            self.commands[time - 1] = ul, ur
            self.fmu.slave.setFloat64(self.fmu.motors, [ul, ur])
            self.fmu.slave.doStep((time - 1) * STEP, STEP)
        self.y = self.fmu.slave.getFloat64(self.fmu.halls)
        return time + 1

    def get_data(self, outputs):
        return {"frobot": {"hall_l": self.y[0], "hall_r": self.y[1]}}


class MosaikMotor(_Simulator):
    """The motor PID as a mosaik simulator."""

    META = {
        "api_version": "3.0",
        "type": "time-based",
        "models": {"Motor": {"public": True, "params": [], "attrs": ["hall_l", "hall_r", "u_motor_l", "u_motor_r"]}},
    }

    def __init__(self):
        super().__init__(self.META)

    def init(self, sid, time_resolution=1.0):
        self.ctrl, self.u = _motor(), {"u_motor_l": 0.0, "u_motor_r": 0.0}
        return self.meta

    def create(self, num, model):
        return [{"eid": "motor", "type": model}]

    def step(self, time, inputs, max_advance):
        y = inputs["motor"]
        hl, hr = next(iter(y["hall_l"].values())), next(iter(y["hall_r"].values()))
        self.u = self.ctrl.step(time * STEP, _motor_inputs(hl, hr))
        return time + 1

    def get_data(self, outputs):
        return {"motor": dict(self.u)}


def _serve_mosaik(addr: str) -> None:
    import asyncio

    host, port = addr.rsplit(":", 1)
    asyncio.run(mosaik_api_v3.run_as_client(MosaikMotor(), host, int(port)))


def mosaik_loop(fmu: str | Path, duration: float, *, processes: bool) -> dict[str, Any]:
    """mosaik 3: the FMU simulator in the world's process, the motor PID in it too or in a
    process of its own (mosaik's `cmd` start and socket protocol)."""
    import mosaik

    me = "frobot.bench.peers"
    ctrl: Any = {"cmd": f"{sys.executable} -m {me} mosaik %(addr)s"} if processes else {"python": f"{me}:MosaikMotor"}
    steps = int(round(duration / STEP))
    world = mosaik.World(
        {"FMU": {"python": f"{me}:MosaikFmu"}, "Motor": ctrl},
        time_resolution=STEP,
        skip_greetings=True,
        configure_logging=False,
    )
    plant = world.start("FMU", fmu=str(fmu), steps=steps).FMU()
    motor = world.start("Motor").Motor()
    world.connect(plant, motor, "hall_l", "hall_r")
    world.connect(
        motor,
        plant,
        "u_motor_l",
        "u_motor_r",
        time_shifted=True,
        initial_data={"u_motor_l": 0.0, "u_motor_r": 0.0},
    )
    from frobot.bench import peers  # as mosaik imported it (this module may run as __main__)

    sim = peers.MosaikFmu.last
    assert sim is not None
    wall0 = time.perf_counter()
    world.run(until=steps + 1, print_progress=False)  # the FMU's steps 1..steps apply commands 0..steps-1
    wall = time.perf_counter() - wall0
    world.shutdown()
    return _finish(sim.fmu, sim.commands, wall, steps)


# --- libcosim, open loop -----------------------------------------------------------------------


def open_loop(fmu2: str | Path, steps: int) -> dict[str, float]:
    """FroBot-fmi2.fmu stepped open loop (u_motor_l = 5 V held, nothing read) by OSP libcosim
    and by our Plant: real-time factors. The best of 3 each."""
    from frobot.bench.figures import libcosim_step
    from frobot.bridge.plant import Plant

    def ours() -> float:
        with Plant(fmu2, inputs=["u_motor_l"], outputs=[]) as plant:
            plant.set_inputs(np.array([5.0]))
            for _ in range(100):
                plant.step()
            t0 = time.perf_counter()
            for _ in range(steps):
                plant.step()
            return steps * STEP / (time.perf_counter() - t0)

    return {
        "libcosim": max(1e-3 / (libcosim_step(fmu2, steps) * 1e-6) for _ in range(3)),
        "ours": max(ours() for _ in range(3)),
    }


# --- ours, and the comparison --------------------------------------------------------------------


def ours(duration: float, transport: str, repeats: int = 1, controller_cpus: set[int] | None = None) -> dict[str, Any]:
    """constant_swing with `frobot run` over Zenoh (one controller process, on controller_cpus
    when given) or in-process (the best of `repeats`): real-time factor, the mean exchange, and
    the logged commands and x."""
    from frobot.bridge.run import run_inproc, run_local
    from frobot.bridge.scenario import load

    sc = load(SCENARIO, [f"duration={duration}", "checks=[]", "plots=[]"])
    best: dict[str, Any] = {"rtf": 0.0}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            folder = Path(tmp) / str(i)
            if transport == "zenoh":
                timing = run_local(sc, folder, quiet=True, controller_cpus=controller_cpus)["timing"]
            else:
                timing = run_inproc(sc, folder, quiet=True)["timing"]
            if timing["real_time_factor"] <= best["rtf"]:
                continue
            with open(folder / "timeseries.csv") as f:
                columns = f.readline().strip().split(",")
            data = np.loadtxt(folder / "timeseries.csv", delimiter=",", skiprows=1)
            best = {
                "rtf": timing["real_time_factor"],
                "exchange_us": timing["exchange_us_mean"],
                "every": int(round(sc.log_interval / sc.step)),
                "commands": data[:, [columns.index("u_motor_l"), columns.index("u_motor_r")]],
                "x_end": float(data[-1, columns.index("x")]),
            }
    return best


def identical(peer: dict[str, Any], ref: dict[str, Any]) -> bool:
    """The peer computed our commands bit for bit at every tick we logged, and its FMU ended at
    our x. Our rows are ticks 0, every, ..., steps; the last holds the command of the tick before."""
    every, ours_u = ref["every"], ref["commands"][:-1]
    theirs = peer["commands"][::every]
    return theirs.shape == ours_u.shape and np.array_equal(theirs, ours_u) and peer["x_end"] == ref["x_end"]


def two_cpus() -> tuple[int, int] | None:
    """The first two CPUs this process may run on; None when it has one."""
    cpus = sorted(os.sched_getaffinity(0))
    return (cpus[0], cpus[1]) if len(cpus) >= 2 else None


@contextmanager
def on_cpu(cpu: int) -> Iterator[None]:
    """Every thread of this process (Zenoh's too) on `cpu` meanwhile; afterwards each on the
    CPUs it had, and a thread started meanwhile on those this one had."""
    from frobot.controllers.scheduling import threads

    mine = os.sched_getaffinity(0)
    before: dict[int, set[int]] = {}
    for tid in threads():
        try:
            before[tid] = os.sched_getaffinity(tid)
            os.sched_setaffinity(tid, {cpu})
        except ProcessLookupError:  # (a thread that ended meanwhile)
            pass
    try:
        yield
    finally:
        for tid in threads():
            try:
                os.sched_setaffinity(tid, before.get(tid, mine))
            except ProcessLookupError:
                pass


def exchange_pairs(fmu: str | Path, duration: float, pairs: int, cpus: tuple[int, int] | None = None) -> dict[str, Any]:
    """Issue 19 part 0's figure: the raw zenoh loop and ours over Zenoh (constant_swing,
    `duration` s each) in turn, `pairs` times, every other pair with ours first so that a drift
    of the machine's speed favours neither; the mean exchange of each, us, their ratios (ours
    over raw) and the median ratio. cpus: (the bridge's, the controller's) for both loops, each
    process on its own CPU (None: where the scheduler puts them). "median_pair": the pair of the
    median ratio, (raw, ours), their whole results; "identical": every pair computed the same
    commands bit for bit."""
    runs = []
    with on_cpu(cpus[0]) if cpus else nullcontext():
        controller = {cpus[1]} if cpus else None
        for i in range(pairs):
            if i % 2:
                mine = ours(duration, "zenoh", controller_cpus=controller)
                raw = fmpy_zenoh(fmu, duration, controller)
            else:
                raw = fmpy_zenoh(fmu, duration, controller)
                mine = ours(duration, "zenoh", controller_cpus=controller)
            runs.append((raw, mine))
    ratios = [o["exchange_us"] / r["exchange_us"] for r, o in runs]
    median = sorted(range(pairs), key=ratios.__getitem__)[pairs // 2]
    return {
        "cpus": list(cpus) if cpus else None,
        "duration_s": duration,
        "raw_us": [r["exchange_us"] for r, _ in runs],
        "ours_us": [o["exchange_us"] for _, o in runs],
        "pair_ratios": ratios,
        "ratio": statistics.median(ratios),
        "identical": all(identical(r, o) for r, o in runs),
        "median_pair": runs[median],
    }


def run_peers(
    fmu3: str | Path,
    fmu2: str | Path,
    duration: float = 10.0,
    slow_duration: float = 3.0,
    pairs: int = 5,
    pinned_pairs: int = 9,
) -> dict[str, Any]:
    """Every peer and ours on constant_swing, side by side; mosaik over processes (about 1x real
    time) and ours over Zenoh for the slow ones run `slow_duration` s, the rest `duration` s.
    `pairs`: runs of the raw zenoh loop, each beside one of ours, for its row. "part0": issue 19
    part 0's figure (exchange_pairs), "unpinned" those pairs, "pinned" `pinned_pairs` more with
    the bridge's side and the controller each on a CPU of its own (where there are two): on our
    2-core VM the unpinned pairs of one run spread from 0.72x to 1.59x (of another, 0.83x to
    1.91x), the pinned ones within 1.02-1.10x but for one in nine or so (docs/performance.md,
    session 24)."""
    load_before = os.getloadavg()
    inproc, zenoh = ours(duration, "inproc", repeats=3), ours(slow_duration, "zenoh")
    rows: dict[str, dict[str, Any]] = {}

    def add(name: str, label: str, result: dict[str, Any] | None, ref: dict[str, Any], against: str, error=""):
        row: dict[str, Any] = {"label": label, "against": against, "ours_rtf": ref["rtf"]}
        if result is None:
            row.update(rtf=None, error=error)
        else:
            row.update(rtf=result["rtf"], ratio=ref["rtf"] / result["rtf"], identical=identical(result, ref))
            if "exchange_us" in result:
                row["exchange_us"] = result["exchange_us"]
                row["ours_exchange_us"] = ref["exchange_us"]
        rows[name] = row

    try:
        import mosaik  # noqa: F401

        add(
            "mosaik_inproc",
            "mosaik 3, controller in-process",
            mosaik_loop(fmu3, duration, processes=False),
            inproc,
            "frobot run --transport inproc",
        )
        add(
            "mosaik_procs",
            "mosaik 3, controller as a process",
            mosaik_loop(fmu3, slow_duration, processes=True),
            zenoh,
            "frobot run (Zenoh)",
        )
    except ImportError as e:
        for name in ("mosaik_inproc", "mosaik_procs"):
            add(name, f"mosaik 3 ({name})", None, inproc, "", f"not installed ({e}): pip install frobot[bench]")
    try:
        add(
            "fmpy_zmq",
            "fmpy loop, pyzmq REQ/REP to a process",
            fmpy_zmq(fmu3, slow_duration),
            zenoh,
            "frobot run (Zenoh)",
        )
    except ImportError as e:
        add("fmpy_zmq", "fmpy loop, pyzmq", None, inproc, "", f"not installed ({e}): pip install frobot[bench]")
    # the raw loop's row as the others: not pinned, the pair of the median ratio of `pairs`
    unpinned = exchange_pairs(fmu3, slow_duration, pairs)
    raw, mine = unpinned.pop("median_pair")
    add("fmpy_zenoh", "fmpy loop, raw zenoh-python to a process", raw, mine, "frobot run (Zenoh)")
    rows["fmpy_zenoh"]["pair_ratios"] = unpinned["pair_ratios"]
    cpus = two_cpus()
    part0 = {"unpinned": unpinned}
    if cpus is not None:
        part0["pinned"] = exchange_pairs(fmu3, slow_duration, pinned_pairs, cpus)
        del part0["pinned"]["median_pair"]
    ol = open_loop(fmu2, int(round(duration / STEP)))
    rows["libcosim"] = {
        "label": "OSP libcosim, FMI 2 FMU open loop",
        "against": "our Plant, the same FMU open loop",
        "rtf": ol["libcosim"],
        "ours_rtf": ol["ours"],
        "ratio": ol["ours"] / ol["libcosim"],
        "identical": None,
    }
    return {
        "duration_s": duration,
        "slow_duration_s": slow_duration,
        "rows": rows,
        "ours": {"inproc_rtf": inproc["rtf"], "zenoh_rtf": zenoh["rtf"]},
        "part0": part0,
        "load_before": load_before,
        "load_after": os.getloadavg(),
    }


def print_peers(r: dict[str, Any]) -> None:
    print(
        f"\nPeers on the same work: constant_swing, FroBot.fmu at 1 ms, the motor PID "
        f"({r['duration_s']:g} s simulated; {r['slow_duration_s']:g} s for the ones near real time)"
    )
    print(f"  {'peer':42s} {'real time':>10s}   {'ours':>8s}   {'ours / it':>9s}   same bits   ours measured as")
    for row in r["rows"].values():
        if row["rtf"] is None:
            print(f"  {row['label']:42s} {'-':>10s}   {row['error']}")
            continue
        same = {True: "yes", False: "NO", None: "-"}[row["identical"]]
        print(
            f"  {row['label']:42s} {row['rtf']:9.1f}x   {row['ours_rtf']:7.1f}x   {row['ratio']:8.2f}x   "
            f"{same:9s}   {row['against']}"
        )
    raw = {name: row for name, row in r["rows"].items() if "exchange_us" in row}
    if raw:
        ours_us = next(iter(raw.values()))["ours_exchange_us"]
        print(
            f"  exchange a tick: ours (frobot run, 1 controller, Zenoh) {ours_us:.1f} us; "
            + "; ".join(
                f"{name} {row['exchange_us']:.1f} us (ours {ours_us / row['exchange_us']:.2f}x)"
                for name, row in raw.items()
            )
        )
    print(f"  load average (1, 5, 15 min) before {_la(r['load_before'])}, after {_la(r['load_after'])}")


def print_part0(part0: dict[str, Any]) -> None:
    """Issue 19 part 0's figure: each set of pairs, its medians and every pair's ratio."""
    print("  ours over the raw zenoh-python loop (issue 19 part 0): constant_swing, fmpy + the motor PID in")
    print("  one controller process, our transport settings; the mean exchange of each run, in pairs of runs")
    judged = part0_pairs(part0)
    for name in ("pinned", "unpinned"):
        if name not in part0:
            continue
        p = part0[name]
        where = (
            f"the bridge's side on CPU {p['cpus'][0]}, the controller on CPU {p['cpus'][1]}"
            if p["cpus"]
            else "where the scheduler puts them"
        )
        print(
            f"      {name:8s} ({where}), {len(p['pair_ratios'])} pairs of {p['duration_s']:g} s: raw "
            f"{statistics.median(p['raw_us']):.1f} us, ours {statistics.median(p['ours_us']):.1f} us (medians); "
            f"ours {p['ratio']:.2f}x the raw loop{'   (target 1.1x)' if p is judged else ''}"
        )
        print(
            f"          the pairs: {', '.join(f'{v:.2f}' for v in p['pair_ratios'])}x; the same commands bit for bit: "
            f"{'yes' if p['identical'] else 'NO'}"
        )


def part0_pairs(part0: dict[str, Any]) -> dict[str, Any]:
    """The pairs that give part 0's figure: the pinned ones, the unpinned ones on one CPU."""
    return part0["pinned" if "pinned" in part0 else "unpinned"]


def _la(v) -> str:
    return " ".join(f"{x:.2f}" for x in v)


def rtfs(r: dict[str, Any]) -> dict[str, float | None]:
    """The JSON's `peers`: each peer's real-time factor."""
    return {name: row["rtf"] for name, row in r["rows"].items()}


def main(argv: list[str]) -> None:
    """`python -m frobot.bench.peers [DURATION [SLOW_DURATION [PINNED_PAIRS]]] [--json FILE]`:
    the peers alone."""
    import json

    from frobot.plant.build import ensure_fmus

    out = None
    if "--json" in argv:
        i = argv.index("--json")
        out, argv = argv[i + 1], argv[:i] + argv[i + 2 :]
    try:
        duration = float(argv[0]) if argv else 10.0
        slow = float(argv[1]) if len(argv) > 1 else min(duration, 3.0)
        pinned = int(argv[2]) if len(argv) > 2 else 9
        if not (0 < duration <= 3600 and 0 < slow <= 3600 and pinned >= 1) or len(argv) > 3:
            raise ValueError(f"{' '.join(argv)}")
    except ValueError as e:
        expected = "expected DURATION and SLOW_DURATION in (0, 3600] s, PINNED_PAIRS >= 1"
        print(f"frobot.bench.peers: {e}: {expected}", file=sys.stderr)
        sys.exit(2)
    r = run_peers(*ensure_fmus(), duration=duration, slow_duration=slow, pinned_pairs=pinned)
    print_peers(r)
    print_part0(r["part0"])
    if out:
        Path(out).write_text(json.dumps({"peers": rtfs(r), "peers_detail": r}, indent=2) + "\n")


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] in ("zmq", "zenoh", "mosaik"):
        {"zmq": _serve_zmq, "zenoh": _serve_zenoh, "mosaik": _serve_mosaik}[sys.argv[1]](sys.argv[2])
    else:
        main(sys.argv[1:])
