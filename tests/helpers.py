"""Helpers shared by the tests."""

from __future__ import annotations

import math

import numpy as np
from pytest import approx

from frobot.bench.peers import two_cpus
from frobot.bridge.plant import Plant

PHI_MIN, PHI_MAX = 3 * math.pi / 20, 11 * math.pi / 40  # the paper's swing range
K_E, GEAR = 0.0388, 150.0
U_MAX = 30.0  # V, the motor inputs' range


def drive_gait(
    fmu,
    *,
    w_in=1.17,
    w_out=0.975,
    pause=0.15,
    duration=10.0,
    step=1e-3,
    parameters=None,
    outputs=("v", "x", "phi_l", "beta_l", "beta_r"),
    brake=0.0,
):
    """Open-loop test driver: legs follow the paper's gait by a PD law with back-EMF
    feed-forward. Returns (time, outputs array). Not the controllers' code on purpose."""
    outs = ["phi_l", "omega_l", "phi_r", "omega_r"] + [o for o in outputs]
    rows = []
    with Plant(
        fmu, inputs=["u_motor_l", "u_motor_r", "brake"], outputs=outs, parameters=parameters or {}, step_size=step
    ) as p:
        ref, phase, t_pause = PHI_MAX, "in", 0.0
        n = int(round(duration / step))
        for k in range(n):
            t = k * step
            y = p.read()
            if phase == "in":
                ref -= w_in * step
                w_ref = -w_in
                if ref <= PHI_MIN:
                    ref, phase = PHI_MIN, "out"
            elif phase == "out":
                ref += w_out * step
                w_ref = w_out
                if ref >= PHI_MAX:
                    ref, phase, t_pause = PHI_MAX, "pause", t
            else:
                w_ref = 0.0
                if t - t_pause >= pause:
                    phase = "in"
            ff = K_E * GEAR * w_ref
            u_l = ff + 400 * (ref - y[0]) + 20 * (w_ref - y[1])
            u_r = ff + 400 * (ref - y[2]) + 20 * (w_ref - y[3])
            p.set_inputs(
                np.clip([u_l, u_r, brake], [-U_MAX, -U_MAX, 0.0], [U_MAX, U_MAX, 1.0])
            )  # the FMU's input range
            p.step()
            rows.append(p.read()[4:].copy())
    return np.arange(1, n + 1) * step, np.array(rows)


def check_bench_figures(b: dict, stdout: str) -> None:
    """What `frobot bench --quick` must write (the figures themselves are read by people, not
    asserted; see docs/performance.md): every key, a console that is a table (no Python
    reprs), and the profile behind the exchange figures with every process measured."""
    for key in (
        "zenoh_rtt_us",
        "exchange_us",
        "rtf_zenoh",
        "rtf_inproc",
        "bare_fmpy_rtf",
        "libcosim_us_per_step",
        "realtime",
        "machine",
    ):
        assert key in b, key
    assert set(b["exchange_us"]) == {"1", "2", "4"} and all(v > 0 for v in b["exchange_us"].values())
    assert set(b["realtime"]) >= {"jitter_p50_ms", "jitter_p99_ms", "drift_ms", "misses_over_5ms"}
    land = b["realtime_land"]  # figure8 in real time, one process per role and one host of three
    for layout in ("per_role", "one_host"):
        assert set(land[layout]["deadline_misses"]) == {"motor", "speed", "steering"}
        assert land[layout]["requests"]["motor"] == 5000 and land[layout]["jitter_p99_ms"] >= 0
        assert land[layout]["cpu_steal_ms"] >= 0 and land[layout]["tick_wait_ms"] >= 0  # (Linux: /proc)
    assert b["machine"]["cores"] >= 1 and b["rtf_inproc"] > 0 and b["zenoh_rtt_us"] > 0
    assert "lockstep exchange, 4 controller" in stdout
    assert "{" not in stdout and "None" not in stdout, "a Python repr in the console"
    assert set(b["peers"]) == {"mosaik_inproc", "mosaik_procs", "fmpy_zmq", "fmpy_zenoh", "libcosim"}
    assert all(v > 0 for v in b["peers"].values())
    assert b["exchange_raw_zenoh_us"] > 0 and b["exchange_1_over_raw"] > 0 and b["exchange_1_over_raw_unpinned"] > 0
    part0 = b["peers_detail"]["part0"]  # part 0's figure: the pinned pairs, on one CPU the unpinned
    # (two_cpus: what the bench pins by; not part0_pairs, the choice this checks)
    judged = part0["pinned"] if two_cpus() is not None else part0["unpinned"]
    assert b["exchange_1_over_raw"] == judged["ratio"] and judged["identical"] is True
    assert "ours over the raw zenoh-python loop (issue 19 part 0)" in stdout
    assert b["inproc_paths"]["identical"] is True and b["inproc_paths"]["vectors"] > 0
    cpu = b["exchange_cpu"]["4"]
    assert set(cpu["controller_cpu_us"]) == {"motor", "speed", "steering", "fins"}
    assert abs(cpu["total_cpu_us"] - sum(cpu["controller_cpu_us"].values()) - cpu["bridge_cpu_us"]) < 1e-6 * max(
        1.0, cpu["total_cpu_us"]
    )
    assert cpu["total_cpu_us"] > 0
    for transport, m in b["memory"].items():  # bench/memory.py sampled the bridge as the run went
        assert m["logged_kb_per_s"] == approx(11 * 8 / 0.01 / 1024, abs=0.01), transport  # 11 columns, 10 ms
        assert len(m["samples"]) >= 3 and 30 < m["peak_mb"] < 1000
        assert m["growth_kb_per_s"] is None or math.isfinite(m["growth_kb_per_s"])  # None: too short to say
    assert set(b["memory"]) == {"zenoh", "inproc"} and "kB per simulated second" in stdout
    for key in ("exchange_split", "exchange_split_1x4", "exchange_split_2x2"):  # each side ours or raw
        split = b[key]
        assert all(split[f"{name}_us"] > 0 for name in ("raw_rtt", "raw_raw", "ours_raw", "raw_ours", "ours_ours"))
        assert split["bridge_us"] == split["ours_raw_us"] - split["raw_raw_us"] and "ours on both sides" in stdout
    assert "one host of four roles (1x4), each side ours or raw" in stdout
    assert "two hosts of two roles (2x2), each side ours or raw" in stdout


def late_roles(summary: dict) -> list[str]:
    """The roles of a real-time run that answered late more often than faults.miss_limit (its
    default, 10 % of their requests) allows: those a `deadline_misses` fault may name; and
    "bridge" when that share of its ticks started over 5 ms late (an `overrun`). A loaded
    machine may make them; the real-time tests allow those faults for these roles only."""
    rt = summary.get("realtime_stats") or {}
    late = [role for role, n in rt.get("deadline_misses", {}).items() if n > 0.1 * rt["requests"][role]]
    return late + (["bridge"] if rt and rt["misses_over_5ms"] > 0.1 * rt["ticks"] else [])
