"""Benchmarks that print figures measured side by side in one run (`frobot bench`)."""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from frobot.bench.memory import bridge_memory, print_memory
from frobot.bench.peers import part0_pairs, print_part0, print_peers, rtfs, run_peers
from frobot.bench.realtime_land import print_realtime_land, realtime_land

INPUTS = ["u_motor_l", "u_motor_r", "rudder", "brake"]
OUTPUTS = ["hall_l", "hall_r", "encoder_v", "gyro_z", "x", "y", "psi", "v", "phi_l", "phi_r"]


def _per_step_us(fn, steps: int, repeats: int = 5) -> float:
    """Best of `repeats` of the mean cost of fn() over `steps` calls, microseconds."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(steps)
        best = min(best, (time.perf_counter() - t0) / steps)
    return best * 1e6


def plant_step_costs(fmu: str | Path, steps: int = 20000) -> dict[str, float]:
    """Cost of one 1 ms step of the FMU through fmpy, microseconds:
    - `bare_do_step_us`: fmpy's doStep alone
    - `fmpy_get_set_step_us`: fmpy's setFloat64 + doStep + getFloat64 (arrays built per call)
    - `plant_step_us`: our Plant (prebuilt arrays): set_inputs + step + read, CCD included
    - `plant_step_no_ccd_us`: the same without reading the 128 CCD pixels
    """
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    from frobot.bridge.plant import Plant

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(str(fmu))
    slave = FMU3Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="FroBot", instanceName="bench")
    slave.instantiate()
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    in_vr = [vr[n] for n in INPUTS]
    out_vr = [vr[n] for n in OUTPUTS] + [vr["ccd"]]
    clock = {"t": 0.0}

    def bare(n):
        t = clock["t"]
        for _ in range(n):
            slave.doStep(t, 1e-3)
            t += 1e-3
        clock["t"] = t

    def fmpy_get_set(n):
        t = clock["t"]
        u = [1.0, 1.0, 0.0, 0.0]
        for _ in range(n):
            slave.setFloat64(in_vr, u)
            slave.doStep(t, 1e-3)
            slave.getFloat64(out_vr, len(OUTPUTS) + 128)
            t += 1e-3
        clock["t"] = t

    results = {"bare_do_step_us": _per_step_us(bare, steps), "fmpy_get_set_step_us": _per_step_us(fmpy_get_set, steps)}
    slave.terminate()
    slave.freeInstance()

    u = np.array([1.0, 1.0, 0.0, 0.0])
    for key, outs in (("plant_step_us", OUTPUTS + ["ccd"]), ("plant_step_no_ccd_us", OUTPUTS)):
        with Plant(fmu, inputs=INPUTS, outputs=outs) as plant:

            def ours(n):
                for _ in range(n):
                    plant.set_inputs(u)
                    plant.step()
                    plant.read()

            results[key] = _per_step_us(ours, steps)
    return results


def print_plant_costs(r: dict[str, float]) -> None:
    print("Plant: one 1 ms communication step of FroBot.fmu through fmpy (best of 5)")
    print(f"  fmpy doStep alone                          {r['bare_do_step_us']:8.2f} us")
    print(
        f"  fmpy setFloat64 + doStep + getFloat64      {r['fmpy_get_set_step_us']:8.2f} us"
        f"  ({r['fmpy_get_set_step_us'] / r['bare_do_step_us']:.1f}x bare)"
    )
    print(
        f"  bridge Plant set + step + read (with CCD)  {r['plant_step_us']:8.2f} us"
        f"  ({r['plant_step_us'] / r['bare_do_step_us']:.1f}x bare)"
    )
    print(
        f"  bridge Plant set + step + read (no CCD)    {r['plant_step_no_ccd_us']:8.2f} us"
        f"  ({r['plant_step_no_ccd_us'] / r['bare_do_step_us']:.1f}x bare)"
    )


# --- Zenoh floor: raw ping-pong between two processes -------------------------------------------


def _echo(endpoint: str) -> None:
    """Echo process: every payload on bench/ping comes back on bench/pong."""
    import zenoh

    from frobot.controllers.net import config

    with zenoh.open(config(connect=[endpoint], low_latency=True)) as s:
        pub = s.declare_publisher("bench/pong", express=True)
        sub = s.declare_subscriber("bench/ping", zenoh.handlers.FifoChannel(64))
        token = s.liveliness().declare_token("bench/echo")
        while True:
            payload = sub.recv().payload.to_bytes()
            if payload == b"quit":
                break
            pub.put(payload)
        token.undeclare()


def zenoh_round_trip(n: int = 5000, payload_bytes: int = 86) -> dict[str, Any]:
    """Round trip of one small message (86 bytes: the motor role's input message, header and 4
    values) to another process and back, microseconds: median and p99 after a warm-up, and the
    CPU each process spends per round trip (zenoh-python's threads included)."""
    import subprocess
    import sys

    import zenoh

    from frobot.controllers.net import config, free_tcp_port

    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    with zenoh.open(config(listen=[endpoint], low_latency=True)) as s:
        alive = s.liveliness().declare_subscriber("bench/echo", zenoh.handlers.FifoChannel(4), history=True)
        proc = subprocess.Popen([sys.executable, "-m", "frobot.bench", "echo", endpoint])
        try:
            alive.recv()
            pub = s.declare_publisher("bench/ping", express=True)
            sub = s.declare_subscriber("bench/pong", zenoh.handlers.FifoChannel(64))
            payload = bytes(payload_bytes)
            rtts = np.empty(n)
            for i in range(n + 500):
                if i == 500:
                    cpu0 = process_cpu_s(os.getpid()), process_cpu_s(proc.pid)
                t0 = time.perf_counter()
                pub.put(payload)
                sub.recv()
                if i >= 500:
                    rtts[i - 500] = time.perf_counter() - t0
            cpu = process_cpu_s(os.getpid()) - cpu0[0], process_cpu_s(proc.pid) - cpu0[1]
            pub.put(b"quit")
            proc.wait(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
    return {
        "median_us": float(np.median(rtts) * 1e6),
        "p99_us": float(np.percentile(rtts, 99) * 1e6),
        "cpu_us": {"pinger": cpu[0] / n * 1e6, "echo": cpu[1] / n * 1e6},
    }


# --- the closed loop ---------------------------------------------------------------------------

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "land" / "constant_swing.yaml"
FIGURE8 = SCENARIO.parent / "figure8.yaml"
FAULTS = SCENARIO.parents[1] / "faults"


def _exchange_scenario(n_controllers: int, duration: float):
    """constant_swing with 1, 2 or 4 controller processes, all due every 1 ms tick: the motor
    PID and `constant` stand-ins for the other roles (their step costs next to nothing)."""
    from frobot.bridge.scenario import parse

    controllers: dict[str, Any] = {"motor": {"impl": "pid"}}
    setpoints: dict[str, Any] = {"omega_in": 1.17, "omega_out": 0.975}
    extra = [("speed", {"omega_in": 1.17, "omega_out": 0.975, "brake": 0.0}), ("steering", {}), ("fins", {})]
    for role, params in extra[: n_controllers - 1]:
        controllers[role] = {"impl": "constant", "period": 0.001, "params": params}
    if n_controllers >= 2:  # the constant speed stand-in writes the swing rates: one writer per signal
        setpoints = {"v_target": 0.5}
    if n_controllers >= 4:
        setpoints.update(depth_target=0.0, roll_target=0.0, pitch_target=0.0)
    return parse(
        {
            "name": f"exchange_{n_controllers}",
            "duration": duration,
            "controllers": controllers,
            "setpoints": setpoints,
            "log": ["v"],
        },
        f"<bench: {n_controllers} controllers>",
    )


def exchanges(duration: float = 3.0) -> dict[str, float]:
    """The bridge's wall time per lockstep exchange with 1, 2 and 4 controller processes, us."""
    import tempfile

    from frobot.bridge.run import run_local

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in (1, 2, 4):
            s = run_local(_exchange_scenario(n, duration), Path(tmp) / str(n), quiet=True)
            out[str(n)] = s["timing"]["exchange_us_mean"]
    return out


def process_cpu_s(pid: int) -> float:
    """CPU time (user + system, all threads) a process has used so far, s (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def exchange_cpu(n_controllers: int, count: int = 3000) -> dict[str, Any]:
    """Where the time of a lockstep exchange goes: `count` exchanges of the bridge's link (send +
    gather) with the same controller processes as `exchanges`, and the CPU each process spends
    per exchange (its Zenoh threads included), us. More CPU than cores x wall time cannot be:
    on 2 cores the processes then wait for each other."""
    import zenoh

    from frobot.bridge.links import ZenohLink
    from frobot.bridge.run import spawn_controller, stop_processes
    from frobot.controllers import net
    from frobot.controllers.roles import ROLES

    sc = _exchange_scenario(n_controllers, 1.0)
    roles = list(sc.controllers)
    inputs = [np.full(ROLES[r].input_size, 0.5) for r in roles]
    endpoint = f"tcp/127.0.0.1:{net.free_tcp_port()}"
    with zenoh.open(net.config(listen=[endpoint], low_latency=True)) as session:
        link = ZenohLink(session, "bench-cpu", sc.controllers, 1e-3)
        procs = [spawn_controller(sc, r, "bench-cpu", endpoint, True) for r in roles]
        try:
            link.start(30.0)

            def exchange(k: int) -> None:
                for role, values in zip(roles, inputs):
                    link.send(role, k, k * 1e-3, values)
                link.gather(roles, k, 5.0)

            for k in range(300):  # warm up
                exchange(k)
            c0, b0, w0 = [process_cpu_s(p.pid) for p in procs], process_cpu_s(os.getpid()), time.perf_counter()
            for k in range(300, 300 + count):
                exchange(k)
            wall = time.perf_counter() - w0
            bridge = process_cpu_s(os.getpid()) - b0
            ctrl = [process_cpu_s(p.pid) - c for p, c in zip(procs, c0)]
        finally:
            link.close()
            stop_processes(procs)
    per = 1e6 / count
    return {
        "wall_us": wall * per,
        "bridge_cpu_us": bridge * per,
        "controller_cpu_us": {r: c * per for r, c in zip(roles, ctrl)},
        "total_cpu_us": (bridge + sum(ctrl)) * per,
    }


def closed_loop(duration: float = 10.0, scenario: Path = SCENARIO, repeats: int = 3) -> dict[str, dict]:
    """A scenario over Zenoh (one process per controller) and in-process: RTF and exchange cost.
    In-process, the best of `repeats` runs (a run is a fraction of a second: the machine's
    hiccups show otherwise)."""
    import tempfile

    from frobot.bridge.run import run_inproc, run_local
    from frobot.bridge.scenario import load

    sc = load(scenario, [f"duration={duration}", "checks=[]", "plots=[]"])
    out: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, runner, n in (("zenoh", run_local, 1), ("inproc", run_inproc, repeats)):
            for i in range(n):
                t = runner(sc, Path(tmp) / f"{name}{i}", quiet=True)["timing"]
                if name not in out or t["real_time_factor"] > out[name]["rtf"]:
                    out[name] = {
                        "rtf": t["real_time_factor"],
                        "exchange_us": t["exchange_us_mean"],
                        "wall_s": t["wall_time_s"],
                    }
    return out


def inproc_paths(
    fmu: str | Path, duration: float = 10.0, scenario: Path = FIGURE8, repeats: int = 3
) -> dict[str, float]:
    """A scenario in-process three ways and its ceiling, the best of `repeats` each, interleaved
    (a loaded machine changes within seconds): real-time factors of `frobot run --transport
    inproc` (the controllers' fast path `step_vector`, run.mcap written), the same with every
    controller through its dict `step` (as before the fast path), with the fast path and
    `--no-mcap`, and the bare loop (`bare`, as `bare_loop`). Also checks that the paths gave
    the same timeseries, bit for bit (`identical`)."""
    import tempfile

    from frobot.bridge.cosim import Bridge
    from frobot.bridge.links import InprocLink
    from frobot.bridge.run import _fmu_for
    from frobot.bridge.scenario import load

    sc = load(scenario, [f"duration={duration}", "checks=[]", "plots=[]"])
    ways = {"vectors": (True, True), "dicts": (False, True), "vectors_no_mcap": (True, False)}
    best = dict.fromkeys(ways, 0.0)
    series: dict[str, bytes] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            for name, (vectors, mcap) in ways.items():
                out = Path(tmp) / f"{name}{i}"
                link = InprocLink(sc.controllers, vectors=vectors)
                try:
                    s = Bridge(sc, _fmu_for(sc), link, out, run_id=f"bench-{name}", quiet=True, mcap=mcap).run()
                finally:
                    link.close()
                best[name] = max(best[name], s["timing"]["real_time_factor"])
                series[name] = (out / "timeseries.csv").read_bytes()
            best["bare"] = max(best.get("bare", 0.0), _bare_loop_once(fmu, duration, scenario))
    return {
        **best,
        "repeats": repeats,
        "duration_s": duration,
        "identical": series["vectors"] == series["dicts"] == series["vectors_no_mcap"],
    }


def bare_loop(fmu: str | Path, duration: float = 10.0, scenario: Path | None = None, repeats: int = 3) -> float:
    """Real-time factor of the ceiling: the same FMU (with the scenario's plant parameters: its
    track, so the CCD renders it) stepped with held inputs, no controllers, through fmpy with
    prebuilt value-reference arrays (our Plant), reading the CCD too. Best of `repeats`."""
    return max(_bare_loop_once(fmu, duration, scenario) for _ in range(repeats))


def _bare_loop_once(fmu: str | Path, duration: float, scenario: Path | None) -> float:
    from frobot.bridge.plant import Plant
    from frobot.bridge.scenario import load

    parameters = load(scenario).plant if scenario else {}
    with Plant(fmu, inputs=INPUTS, outputs=OUTPUTS + ["ccd"], parameters=parameters) as plant:
        u = np.array([5.0, 5.0, 0.0, 0.0])
        n = int(round(duration / 1e-3))
        t0 = time.perf_counter()
        for _ in range(n):
            plant.read()
            plant.set_inputs(u)
            plant.step()
        return duration / (time.perf_counter() - t0)


def fmpy_api_loop(fmu: str | Path, duration: float = 5.0, repeats: int = 3) -> float:
    """Real-time factor of the loop most users write: fmpy's getFloat64 / setFloat64 / doStep.
    Best of `repeats`."""
    return max(_fmpy_api_loop_once(fmu, duration) for _ in range(repeats))


def _fmpy_api_loop_once(fmu: str | Path, duration: float) -> float:
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier="FroBot", instanceName="api")
    slave.instantiate()
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    ins, outs = [vr[n] for n in INPUTS], [vr[n] for n in OUTPUTS]
    n = int(round(duration / 1e-3))
    t0 = time.perf_counter()
    for k in range(n):
        slave.getFloat64(outs)
        slave.setFloat64(ins, [5.0, 5.0, 0.0, 0.0])
        slave.doStep(k * 1e-3, 1e-3)
    rtf = duration / (time.perf_counter() - t0)
    slave.terminate()
    slave.freeInstance()
    return rtf


def libcosim_step(fmu2: str | Path, steps: int = 20000) -> float:
    """OSP libcosim (libcosimpy) stepping FroBot-fmi2.fmu open loop: microseconds per 1 ms step."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_step_size(step_size=int(1e6))  # 1 ms in ns
    index = execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path=str(fmu2), instance_name="frobot"))
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    execution.real_initial_value(index, refs["u_motor_l"], 5.0)
    execution.step(step_count=100)
    t0 = time.perf_counter()
    execution.step(step_count=steps)
    return (time.perf_counter() - t0) / steps * 1e6


def realtime_run(duration: float = 30.0) -> dict[str, Any]:
    """constant_swing in real time at 1 kHz over Zenoh: jitter, deadline misses, drift. Run by
    `frobot run` in a process of its own (the bench's leftover threads would take the GIL)."""
    import json
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "frobot.bridge.cli", "run", str(SCENARIO), "--realtime", "--quiet", "--out", tmp]
        cmd += ["--set", f"duration={duration}", "--set", "checks=[]", "--set", "plots=[]"]
        subprocess.run(cmd, capture_output=True, check=False, timeout=duration + 120)
        return json.loads((Path(tmp) / "summary.json").read_text())["realtime_stats"]


def realtime_fault_detection(repeats: int = 3) -> dict[str, Any]:
    """scenarios/faults/kill_stop.yaml in real time: the motor controller SIGKILLed at 2.0 s; how
    long (ms, simulated = wall) until the bridge has the fault and the safe state is on."""
    import json
    import subprocess
    import sys
    import tempfile

    late = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            out = Path(tmp) / str(i)
            # (its verdict line, FAIL for the fault the scenario makes, is not the bench's: kept back)
            cmd = [sys.executable, "-m", "frobot.bridge.cli", "run", str(FAULTS / "kill_stop.yaml"), "--realtime"]
            done = subprocess.run([*cmd, "--quiet", "--out", str(out)], capture_output=True, text=True)
            if not (out / "summary.json").exists():
                raise RuntimeError(f"kill_stop wrote no summary (exit {done.returncode}):\n{done.stderr}")
            faults = json.loads((out / "summary.json").read_text())["faults"]
            left = next(f for f in faults if f["kind"] == "left")  # (deadline_misses may follow, over the run)
            late.append((left["time"] - 2.0) * 1e3)
    return {"kill_detected_ms": late, "max_ms": max(late)}


def controller_costs(n: int = 5000) -> dict[str, float]:
    """Cost of one call of each built-in controller's step, microseconds."""
    from frobot.controllers.motor import PidMotor
    from frobot.controllers.speed import FuzzyPidSpeed, PidSpeed, fuzzy_gains

    cases = {
        "motor_pid_us": (
            PidMotor(0.001),
            {"hall_l": 0.7, "hall_r": 0.7, "omega_in": 1.17, "omega_out": 0.975, "pause": -1.0},
        ),
        # the speed loops infer once a stroke (the fuzzy gains): most calls cost the brake alone
        "speed_pid_us": (PidSpeed(0.02), {"encoder_v": 0.45, "v_target": 0.5, "hall_l": 0.7, "hall_r": 0.7}),
        "speed_fuzzy_pid_us": (FuzzyPidSpeed(0.02), {"encoder_v": 0.45, "v_target": 0.5, "hall_l": 0.7, "hall_r": 0.7}),
    }
    out = {}
    for key, (ctrl, inputs) in cases.items():
        t0 = time.perf_counter()
        for k in range(n):
            ctrl.step(k * ctrl.period, inputs)
        out[key] = (time.perf_counter() - t0) / n * 1e6
        # the SDK's fast path on the same inputs (a fresh controller: the same sequence of states)
        fresh, x = type(ctrl)(ctrl.period), tuple(inputs.values())
        t0 = time.perf_counter()
        for k in range(n):
            fresh.step_vector(k * fresh.period, x)
        out[key.replace("_us", "_vector_us")] = (time.perf_counter() - t0) / n * 1e6
    # the CCD line follower on a dark line moving across its 128 pixels (its step_vector; its
    # dict step takes the pixels as an array)
    from frobot.controllers.steering import CcdPd

    j = np.arange(128)
    frames = [(*(0.9 - 0.7 * np.exp(-(((j - 64 - 40 * np.sin(k * 0.01)) / 3.0) ** 2))).tolist(), 0.4) for k in range(n)]
    steering = CcdPd(0.01)
    t0 = time.perf_counter()
    for k, x in enumerate(frames):
        steering.step_vector(k * 0.01, x)
    out["steering_ccd_pd_vector_us"] = (time.perf_counter() - t0) / n * 1e6
    t0 = time.perf_counter()
    for _ in range(n):
        fuzzy_gains(1.3, -0.7)
    out["fuzzy_inference_us"] = (time.perf_counter() - t0) / n * 1e6
    return out


def figure8_bound(bare_rtf: float, costs: dict[str, float]) -> float:
    """The most figure8 in-process can reach on this machine: a tick costs at least the bare
    loop's (the FMU through fmpy, no controllers) plus its controllers' own steps, each at its
    period (motor every 1 ms tick, steering every 10, speed every 20), with nothing else."""
    per_tick_s = 1e-3 / bare_rtf + 1e-6 * (
        costs["motor_pid_vector_us"] + costs["steering_ccd_pd_vector_us"] / 10 + costs["speed_fuzzy_pid_vector_us"] / 20
    )
    return 1e-3 / per_tick_s


def sweep_engines(points: int = 8, duration: float = 10.0, tiny_points: int = 16, repeats: int = 2) -> dict[str, Any]:
    """`frobot sweep` throughput, local processes (--jobs) against a Dask LocalCluster
    (--cluster local:N), with 1 and 2 workers: simulated s per wall s of a sweep of `points`
    fuzzy PID points (robust_speed_steps, `duration` s each), and the wall time per point of
    `tiny_points` points of 0.05 s simulated (what a point costs besides its simulation). Each
    engine is started and warmed up (a point run on every worker) before it is timed; each figure
    is the best of `repeats` sweeps; the load average is read before and after (the machine may
    be shared: then the figures are low and noisy)."""
    import tempfile

    from frobot.bridge.cluster import DaskRunner
    from frobot.bridge.sweep import LocalRunner, plan, point_calls, run_sweep

    scenario = SCENARIO.parent / "robust_speed_steps.yaml"
    step_at = min(8.0, duration / 2)  # at least 3 s after the step: the step's rise is measured
    base = [
        f"duration={duration}",
        f"setpoints.v_target=[[0, 0.3], [{step_at}, 0.5]]",
        f"checks.0.window=[{step_at - 0.1}, {duration}]",
        f"checks.1.window=[{step_at - 0.1}, {duration}]",
        f"checks.2.window=[{duration * 0.7}, {duration}]",
    ]
    tiny = ["duration=0.05", "checks=[]", "sweep.metrics={}", "sweep.plot=[]"]
    out: dict[str, Any] = {
        "points": points,
        "duration_s": duration,
        "tiny_points": tiny_points,
        "repeats": repeats,
        "load_before": os.getloadavg(),
    }
    first = point_calls(plan(scenario, [*tiny, "sweep.lhs.n=1"]))[0]
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            runners = (("jobs", LocalRunner(workers)), ("cluster", DaskRunner(f"local:{workers}")))
            for engine, runner in runners:  # (their processes start on entering)
                with runner as r:
                    r.warm_up(first)  # imports, FMU, controllers' tables: on every worker, before timing

                    def best(sets: list[str], n: int) -> dict[str, Any]:
                        sweeps = (
                            run_sweep(scenario, [*sets, f"sweep.lhs.n={n}"], Path(tmp) / "s", runner=r, quiet=True)
                            for _ in range(repeats)
                        )
                        return max((s["timing"] for s in sweeps), key=lambda timing: timing["sim_s_per_wall_s"])

                    s, t = best(base, points), best(tiny, tiny_points)
                out[f"{engine}_{workers}"] = {
                    "sim_s_per_wall_s": s["sim_s_per_wall_s"],
                    "wall_s": s["wall_time_s"],
                    "tiny_point_ms": t["wall_time_s"] / tiny_points * 1e3,
                }
    out["load_after"] = os.getloadavg()
    for engine in ("jobs", "cluster"):
        out[f"{engine}_speedup"] = out[f"{engine}_2"]["sim_s_per_wall_s"] / out[f"{engine}_1"]["sim_s_per_wall_s"]
    return out


def print_sweep_engines(r: dict[str, Any]) -> None:
    print(
        f"\nSweeps: {r['points']} points of {r['duration_s']:g} s (fuzzy PID), --jobs N against --cluster local:N, "
        f"best of {r['repeats']}"
    )
    print("                                          --jobs      --cluster   cluster / jobs")
    for w in (1, 2):
        j, c = r[f"jobs_{w}"]["sim_s_per_wall_s"], r[f"cluster_{w}"]["sim_s_per_wall_s"]
        print(f"  {w} worker{'s' if w > 1 else ' '}, simulated s per wall s   {j:8.1f}    {c:8.1f}      {c / j:6.2f}")
    print(
        f"  2 workers / 1 worker                  {r['jobs_speedup']:8.2f}x   {r['cluster_speedup']:8.2f}x"
        f"     (goal >= 1.8x)"
    )
    for w in (1, 2):
        j, c = r[f"jobs_{w}"]["tiny_point_ms"], r[f"cluster_{w}"]["tiny_point_ms"]
        print(
            f"  wall per 0.05 s point, {w} worker{'s' if w > 1 else ' '}       {j:7.0f} ms  {c:7.0f} ms"
            f"    cluster overhead {c - j:+.0f} ms per point"
        )

    def la(v: Sequence[float]) -> str:
        return " ".join(f"{x:.2f}" for x in v)

    print(
        f"  load average (1, 5, 15 min) before {la(r['load_before'])}, after {la(r['load_after'])}; "
        f"{os.cpu_count()} cores"
    )


def run_all(quick: bool = False) -> dict:
    """Everything, side by side in one run; prints the figures and returns them."""
    import platform
    from importlib.metadata import version

    import fmpy

    from frobot.bridge.scenario import load
    from frobot.plant.build import ensure_fmus

    fmu3, fmu2 = ensure_fmus()
    from frobot.controllers import protocol

    print(f"codec: {'C (controllers/_codec.c)' if protocol.C_CODEC else 'struct (FROBOT_PURE_PYTHON=1, or not built)'}")
    dur = 3.0 if quick else 10.0
    plant = plant_step_costs(fmu3, steps=5000 if quick else 20000)
    print_plant_costs(plant)
    rtt = zenoh_round_trip(n=1000 if quick else 5000)
    ex = exchanges(duration=1.0 if quick else 3.0)
    loop = closed_loop(duration=dur, scenario=FIGURE8)
    swing = closed_loop(duration=dur, scenario=SCENARIO)
    bare = bare_loop(fmu3, duration=dur, scenario=FIGURE8)
    # the whole figure8 (85 s): long enough that run.mcap is written by its own process, as a user's run of it is
    paths = inproc_paths(
        fmu3, duration=dur if quick else load(FIGURE8).duration, scenario=FIGURE8, repeats=2 if quick else 3
    )
    peer = run_peers(
        fmu3,
        fmu2,
        duration=dur,
        slow_duration=1.0 if quick else 3.0,
        pairs=3 if quick else 5,
        pinned_pairs=3 if quick else 9,
    )
    ctrl = controller_costs(1000 if quick else 5000)
    bound = figure8_bound(paths["bare"], ctrl)
    part0 = part0_pairs(peer["part0"])  # issue 19 part 0's figure: the pinned pairs where there are 2 CPUs
    api = fmpy_api_loop(fmu3, duration=dur / 2)
    cosim_us = libcosim_step(fmu2, steps=5000 if quick else 20000)
    cores = os.cpu_count() or 1
    cpu = {n: exchange_cpu(int(n), 1000 if quick else 3000) for n in ex}
    print("\nZenoh and the lockstep exchange (every controller due every 1 ms tick)")
    print(
        f"  raw zenoh ping-pong, 2 processes, loopback    median {rtt['median_us']:7.1f} us"
        f"   p99 {rtt['p99_us']:7.1f} us"
        f"   CPU per round trip: {rtt['cpu_us']['pinger']:.0f} + {rtt['cpu_us']['echo']:.0f} us"
    )
    print_part0(peer["part0"])
    for n, us in ex.items():
        c = cpu[n]
        print(
            f"  lockstep exchange, {n} controller process(es)  mean   {us:7.1f} us   "
            f"({us / rtt['median_us']:.2f}x the round trip)"
        )
        print(
            f"      CPU per exchange: bridge {c['bridge_cpu_us']:.0f} us, controllers "
            + " + ".join(f"{v:.0f}" for v in c["controller_cpu_us"].values())
            + f" us: {c['total_cpu_us']:.0f} us of CPU, on {cores} cores no less than "
            f"{c['total_cpu_us'] / cores:.0f} us = {c['total_cpu_us'] / cores / rtt['median_us']:.2f}x the round trip"
        )
    print("\nReal-time factors (1 ms step)")
    print(f"  figure8, full land loop over Zenoh (motor, speed, steering)  {loop['zenoh']['rtf']:6.1f}x")
    print(f"  figure8, full land loop in-process                           {loop['inproc']['rtf']:6.1f}x")
    print(
        f"  constant_swing (motor only), Zenoh / in-process              {swing['zenoh']['rtf']:6.1f}x / "
        f"{swing['inproc']['rtf']:.1f}x"
    )
    print(
        f"  bare loop, prebuilt arrays, no controllers (the ceiling)     {bare:6.1f}x"
        f"   (figure8 in-process: {loop['inproc']['rtf'] / bare:.2f} of it)"
    )
    pb = paths["bare"]
    print(
        f"  figure8 ({paths['duration_s']:g} s) in-process against the bare loop, each the best of "
        f"{paths['repeats']:g}, interleaved (the same bits each way: "
        f"{'yes' if paths['identical'] else 'NO'})"
    )
    print(f"      the bare loop (the ceiling)                              {pb:6.1f}x")
    print(
        f"      controllers' fast path (step_vector), run.mcap written   {paths['vectors']:6.1f}x"
        f"   {paths['vectors'] / pb:.2f} of the ceiling   (targets: 50x, 0.5)"
    )
    print(
        f"      every controller through its dict step (before)          {paths['dicts']:6.1f}x"
        f"   {paths['dicts'] / pb:.2f} of the ceiling"
    )
    print(
        f"      fast path, --no-mcap                                     {paths['vectors_no_mcap']:6.1f}x"
        f"   {paths['vectors_no_mcap'] / pb:.2f} of the ceiling"
    )
    print(
        f"      the most it can reach here: the bare loop's tick + the controllers' own steps   {bound:6.1f}x"
        f"   (motor {ctrl['motor_pid_vector_us']:.1f} us a tick, steering {ctrl['steering_ccd_pd_vector_us']:.1f} us"
        f" every 10, speed {ctrl['speed_fuzzy_pid_vector_us']:.1f} us every 20)"
    )
    print(
        f"  bare loop through fmpy's get/set/doStep API                  {api:6.1f}x"
        f"   (figure8 in-process: {loop['inproc']['rtf'] / api:.2f} of it)"
    )
    print(
        f"  OSP libcosim stepping FroBot-fmi2.fmu open loop              {cosim_us:6.1f} us per step "
        f"({1e3 / cosim_us:.0f}x)"
    )
    print_peers(peer)
    print("\nControllers and sweeps")
    print("                                               dict step   step_vector")
    for key, name in (("motor_pid", "motor pid"), ("speed_pid", "speed pid"), ("speed_fuzzy_pid", "speed fuzzy_pid")):
        print(f"  {name:40s} {ctrl[key + '_us']:8.1f} us  {ctrl[key + '_vector_us']:8.1f} us")
    print(
        f"  fuzzy inference (once a stroke)          {ctrl['fuzzy_inference_us']:8.1f} us   (scikit-fuzzy: tens of ms)"
    )
    sweep = sweep_engines(points=4 if quick else 8, duration=6.0 if quick else 10.0, tiny_points=4 if quick else 16)
    print_sweep_engines(sweep)
    rt_s = 5.0 if quick else 30.0
    rt = realtime_run(rt_s)
    print(f"\nReal time at 1 kHz over Zenoh, {rt_s:g} s (constant_swing)")
    print(
        f"  jitter p50 {rt['jitter_p50_ms']:.3f} ms   p99 {rt['jitter_p99_ms']:.3f} ms"
        f"   max {rt['jitter_max_ms']:.3f} ms"
        f"   misses over 5 ms {rt['misses_over_5ms']}   drift {rt['drift_ms']:.3f} ms"
        "   deadline misses " + (", ".join(f"{role} {n}" for role, n in rt["deadline_misses"].items()) or "none")
    )
    if rt["misses_over_5ms"]:
        from frobot.bridge.cosim import late_ticks_text

        print(f"  {late_ticks_text(rt)}")
    land = realtime_land(5.0 if quick else 60.0)
    print_realtime_land(land)
    det = realtime_fault_detection(2 if quick else 5)
    print(
        f"  a killed controller seen in real time after {' / '.join(f'{v:.0f}' for v in det['kill_detected_ms'])} ms"
        f" (target 10 ms), the safe state on the next tick"
    )
    # in process runs 3-4 times faster: 60 s simulated for a few seconds of samples when quick
    mem_s = {"zenoh": 15.0, "inproc": 60.0} if quick else {"zenoh": 300.0, "inproc": 300.0}
    mem = {t: bridge_memory(d, transport=t) for t, d in mem_s.items()}
    print("\nMemory of the bridge (figure8; longer runs: python -m frobot.bench.memory)")
    for m in mem.values():
        print("  ", end="")
        print_memory(m)
    return {
        "memory": mem,
        "realtime_fault_detection": det,
        "zenoh_rtt_us": rtt["median_us"],
        "zenoh_rtt_p99_us": rtt["p99_us"],
        "exchange_us": ex,
        "exchange_cpu": cpu,
        "zenoh_rtt_cpu_us": rtt["cpu_us"],
        "exchange_over_rtt": {n: us / rtt["median_us"] for n, us in ex.items()},
        "rtf_zenoh": loop["zenoh"]["rtf"],
        "rtf_inproc": loop["inproc"]["rtf"],
        "bare_fmpy_rtf": bare,
        "inproc_over_bare": loop["inproc"]["rtf"] / bare,
        "fmpy_api_rtf": api,
        "inproc_over_fmpy_api": loop["inproc"]["rtf"] / api,
        "constant_swing": swing,
        "inproc_paths": paths,
        "inproc_vectors_over_bare": paths["vectors"] / paths["bare"],
        "figure8_inproc_bound_rtf": bound,
        "peers": rtfs(peer),
        "peers_detail": peer,
        "exchange_raw_zenoh_us": statistics.median(part0["raw_us"]),
        "exchange_1_over_raw": part0["ratio"],
        "exchange_1_over_raw_unpinned": peer["part0"]["unpinned"]["ratio"],
        "libcosim_us_per_step": cosim_us,
        "realtime": rt,
        "realtime_duration_s": rt_s,
        "realtime_land": land,
        "plant": plant,
        "controllers": ctrl,
        "sweep": sweep,
        "machine": {
            "cores": os.cpu_count(),
            "cpu": _cpu_model(),
            "python": platform.python_version(),
            "fmpy": fmpy.__version__,
            "zenoh": version("eclipse-zenoh"),
            "codec": "C" if protocol.C_CODEC else "struct",  # controllers/_codec.c, or FROBOT_PURE_PYTHON=1
        },
    }


def _cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    import platform

    return platform.processor() or "?"
