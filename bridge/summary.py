"""summary.json: written marked incomplete when a run starts, completed when it ends."""

from __future__ import annotations

import resource
from typing import Any

import numpy as np

from frobot.bridge.checks import evaluate
from frobot.bridge.scenario import Scenario
from frobot.bridge.units import describe, fmu_variables
from frobot.plant.variables import by_name

_FMU_SIZES = {v.name: v.count for v in by_name().values()}


def signals(sc: Scenario) -> dict[str, dict[str, Any]]:
    """The signals of timeseries.csv (time, then the logged ones in their order): unit,
    description, source (fmu output / input, setpoint, a role's output); an array's size (its
    columns are name_0 .. name_<size-1>)."""
    out = {}
    for name in ["time", *sc.log]:
        entry: dict[str, Any] = describe(name, sc.setpoints, sc.controllers)
        if _FMU_SIZES.get(name, 1) > 1:
            entry["size"] = _FMU_SIZES[name]
        out[name] = entry
    return out


def start_summary(
    sc: Scenario, *, run_id: str, transport: str, realtime: bool, faults: list[dict[str, Any]]
) -> dict[str, Any]:
    """What is known before tick 0; `incomplete` stays true if the bridge dies before the end."""
    return {
        "scenario": sc.name,
        "file": str(sc.path),
        "run_id": run_id,
        "transport": transport,
        "realtime": realtime,
        "fmi_version": sc.fmi_version,
        "passed": False,
        "incomplete": True,
        "checks": [],
        "metrics": {},
        "timing": {},
        "faults": faults,
        "signals": signals(sc),  # what timeseries.csv's columns are, in which unit
        "fmu_variables": fmu_variables(sc.plant),  # every FMU variable; parameters at the run's values
    }


def metrics(cols: dict[str, np.ndarray], t: np.ndarray) -> dict[str, Any]:
    """Figures every run reports, whatever its checks: speed over the second half, the end
    position, the lateral error from the line."""
    m: dict[str, Any] = {}
    if not len(t):
        return m
    half = t >= t[-1] / 2
    for name in ("v", "x", "y"):
        if name in cols:
            m[f"{name}_final"] = float(cols[name][-1])
    if "v" in cols:
        m["v_mean_second_half"] = float(cols["v"][half].mean())
        m["v_std_second_half"] = float(cols["v"][half].std())
    if "track_error" in cols:  # lateral error of the front wheel from the line
        e = cols["track_error"]
        m["lateral_error_rms"] = float(np.sqrt(np.mean(e * e)))
        m["lateral_error_max"] = float(np.abs(e).max())
    return m


def status_mb(field: str, pid: int | str = "self") -> float:
    """A memory field of /proc/PID/status (VmRSS, VmHWM, ...), MB. OSError where there is no
    such process or file, KeyError if the field is not there."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024
    raise KeyError(field)


def peak_rss_mb() -> float:
    """This process's peak resident memory, MB: VmHWM, which starts anew at exec (ru_maxrss
    starts at the parent's size at fork, so a bridge started by a big process would report it)."""
    try:
        return status_mb("VmHWM")
    except (OSError, KeyError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux


def finish_summary(
    summary: dict[str, Any],
    sc: Scenario,
    data: np.ndarray,
    columns: list[str],
    *,
    steps_done: int,
    wall_time: float,
    faults: list[dict[str, Any]],
    link_stats,
    timing: dict[str, Any],
    interrupted: bool = False,
) -> dict[str, Any]:
    """The verdict: every check on the logged data, and passed only when every check passed and
    every fault was recovered. An interrupted run is complete (its rows are all there) but has
    no verdict: passed is false and `interrupted` says why, and so is each check's (its value
    is kept, and `no_verdict` says why); so is each check's whose window a fault cut short."""
    t = data[:, 0]
    cols = {name: data[:, i] for i, name in enumerate(columns)}
    checks = [evaluate(chk, t, cols[chk.signal], sc.setpoints, cols) for chk in sc.checks]
    sim_time = steps_done * sc.step
    ended_early = sim_time < sc.duration - 0.5 * sc.step  # (a fault ended it)
    for c in checks:  # measured on the part that ran, for reading; a pass of it is no pass
        if interrupted:
            c["passed"] = False
            c["no_verdict"] = f"the run was interrupted at t = {sim_time:g} s: measured on the part it ran"
        elif ended_early and c["window"][1] > sim_time + 1e-9:
            c["passed"] = False
            c["no_verdict"] = (
                f"the run ended at t = {sim_time:g} s, before the check's window did ({c['window'][1]:g} s): "
                "measured on the part it ran"
            )
    summary.update(
        {
            "incomplete": False,
            "interrupted": interrupted,
            "checks": checks,
            "passed": bool(
                not interrupted and all(c["passed"] for c in checks) and all(f["recovered"] for f in faults)
            ),
            "metrics": metrics(cols, t),
            "timing": {
                "sim_time_s": sim_time,
                "wall_time_s": wall_time,
                "real_time_factor": sim_time / wall_time if wall_time > 0 else None,
                "steps": steps_done,
                "peak_rss_mb": peak_rss_mb(),
                **{key: v for key, v in timing.items() if key != "realtime"},
            },
            "rejected": dict(link_stats.rejected),
            "injected": dict(link_stats.injected),
            "resends": link_stats.resends,
            "duplicates": link_stats.duplicates,
            "rejected_total": int(sum(link_stats.rejected.values())),
            "rejections_sample": link_stats.rejections[:20],
            "controller_rejected": link_stats.controller_rejected,  # role -> category -> count, by the controllers
            "controller_rejected_total": sum(
                n for counts in link_stats.controller_rejected.values() for n in counts.values()
            ),
        }
    )
    if "realtime" in timing:
        summary["realtime_stats"] = timing["realtime"]
    return summary
