"""The co-simulation master loop.

Per tick k (time t = k * step):
  1. read the plant's outputs at t into the bus, apply the setpoints due at t;
  2. send each controller due at k its inputs (one put each, no extra round trip);
  3. lockstep: wait for every due controller's command for tick k; real time: take whatever
     has arrived (latest wins, zero-order hold);
  4. log the row (plant outputs at t, commands applied from t);
  5. set the FMU inputs and doStep to t + step.
A controller's output is on the bus from the tick after it was computed, so signals between
controllers (speed -> motor) pass with a one-tick delay.
"""
from __future__ import annotations

import math
import os
import socket
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from frobot.bridge.links import ControllerFault
from frobot.bridge.plant import Plant
from frobot.bridge.results import TimeseriesWriter, evaluate, plot, write_json
from frobot.bridge.scenario import Scenario
from frobot.controllers.roles import FMU_INPUTS, ROLES, SAFE_STATE
from frobot.plant.variables import by_name

PLANT_VARS = by_name()


class Bus:
    """Every signal of the run in one float64 vector; names map to slices."""

    def __init__(self, signals: list[tuple[str, int]]):
        self.slices: dict[str, slice] = {}
        k = 0
        for name, size in signals:
            if name not in self.slices:
                self.slices[name] = slice(k, k + size)
                k += size
        self.values = np.zeros(k)

    def index(self, names: list[str]) -> np.ndarray:
        return np.concatenate([np.arange(self.slices[n].start, self.slices[n].stop) for n in names]) \
            if names else np.zeros(0, dtype=int)


def _sleep_until(target: float) -> None:
    """Sleep most of the way, then spin the last 0.3 ms: time.sleep alone overshoots."""
    while True:
        remaining = target - time.perf_counter()
        if remaining <= 0:
            return
        if remaining > 0.0006:
            time.sleep(remaining - 0.0003)


class Bridge:
    def __init__(self, scenario: Scenario, fmu: Path, link, out_dir: Path, *, run_id: str,
                 realtime: bool = False, quiet: bool = False, events: list[tuple[int, Any]] = ()):
        """events: (tick, function) pairs called at the start of that tick (injected faults)."""
        self.sc, self.fmu, self.link, self.out = scenario, Path(fmu), link, Path(out_dir)
        self.events = sorted(events, key=lambda e: e[0])
        self.run_id, self.realtime, self.quiet = run_id, realtime, quiet
        self.faults: list[dict[str, Any]] = []

        roles = {name: ROLES[name] for name in scenario.controllers}
        plant_out = [v for v in PLANT_VARS.values() if v.causality == "output"]
        needed = set(scenario.log) | {p.name for r in roles.values() for p in r.inputs}
        self.plant_outputs = [v.name for v in plant_out if v.name in needed]
        signals = [(n, PLANT_VARS[n].count) for n in self.plant_outputs]
        signals += [(n, 1) for n in FMU_INPUTS]
        signals += [(n, 1) for n in scenario.setpoints]
        for r in roles.values():
            signals += [(p.name, p.size) for p in r.outputs]
        defaults = {p.name: p.default for r in roles.values() for p in r.inputs
                    if p.default is not None and p.name not in {n for n, _ in signals}}
        self.bus = Bus(signals + [(n, 1) for n in defaults])
        for n, value in defaults.items():  # an input nothing writes holds its default
            self.bus.values[self.bus.slices[n]] = value
        self.i_plant = self.bus.index(self.plant_outputs)
        self.i_fmu_in = self.bus.index(list(FMU_INPUTS))
        self.i_log = self.bus.index(scenario.log)
        self.i_in = {n: self.bus.index(list(r.input_names)) for n, r in roles.items()}
        self.i_out = {n: self.bus.index(list(r.output_names)) for n, r in roles.items()}
        self.ticks = {n: s.period_ticks for n, s in scenario.controllers.items()}
        # setpoint changes as (tick, bus index, value), in time order
        changes = []
        for name, schedule in scenario.setpoints.items():
            i = self.bus.slices[name].start
            changes += [(int(round(t / scenario.step)), i, v) for t, v in schedule]
        self.changes = sorted(changes)

    # --- helpers ---------------------------------------------------------------------------
    def _progress(self, k: int, wall0: float, last: list[float]) -> None:
        now = time.perf_counter()
        if self.quiet or now - last[0] < 2.0:
            return
        last[0] = now
        t = k * self.sc.step
        print(f"  t = {t:7.2f} / {self.sc.duration:g} s   {t / max(now - wall0, 1e-9):6.1f}x real time",
              file=sys.stderr, flush=True)

    def _fault(self, fault: ControllerFault, k: int) -> None:
        self.faults.append({"time": k * self.sc.step, "tick": k, "role": fault.role, "kind": fault.kind,
                            "detail": fault.detail, "detected_after_s": round(fault.detected_after_s, 4),
                            "action": f"safe state, policy {self.sc.faults.policy}", "recovered": False})
        for name, value in SAFE_STATE.items():
            self.bus.values[self.bus.slices[name]] = value

    def _gather(self, due: list[str], k: int, t: float) -> dict[str, list[float]] | None:
        """The due controllers' commands for tick k; None when a fault ends the run.

        Policy `wait` in lockstep holds simulated time: the safe state is noted but no step is
        taken while waiting, and the bus is restored afterwards, so waiting changes nothing but
        the wall time. A controller that left is waited for (a restarted one), replayed every
        input its predecessor answered, then sent tick k; one that was late, or whose reply was
        lost, is asked again for tick k (it answers a repeated tick from its cache)."""
        got: dict[str, list[float]] = {}
        pending = list(due)
        while True:
            try:
                got.update(self.link.gather(pending, k, self.sc.faults.reply_timeout))
                return got
            except ControllerFault as fault:
                got.update(fault.partial)
                snapshot = self.bus.values.copy()
                self._fault(fault, k)
                if self.sc.faults.policy != "wait":
                    return None
                entry = self.faults[-1]
                pending = [n for n in due if n not in got]
                if fault.kind == "left":
                    wall0 = time.monotonic()
                    if not self.link.wait_alive(fault.role, self.sc.faults.start_timeout):
                        entry["action"] += f"; not back within {self.sc.faults.start_timeout:g} s"
                        return None
                    entry["back_after_s"] = round(time.monotonic() - wall0, 3)
                    entry["replayed_ticks"] = self.link.replay(fault.role)
                    self.link.send(fault.role, k, t, snapshot[self.i_in[fault.role]])
                else:
                    for n in pending:
                        self.link.send(n, k, t, snapshot[self.i_in[n]])
                entry["recovered"] = True
                self.bus.values[:] = snapshot

    # --- the run ---------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        sc, bus = self.sc, self.bus
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "plots").mkdir(exist_ok=True)
        summary: dict[str, Any] = {"scenario": sc.name, "file": str(sc.path), "run_id": self.run_id,
                                   "transport": self.link.transport, "realtime": self.realtime,
                                   "fmi_version": sc.fmi_version, "passed": False, "incomplete": True,
                                   "checks": [], "metrics": {}, "timing": {}, "faults": self.faults}
        write_json(self.out / "summary.json", summary)  # replaced at the end; stays marked incomplete on a crash
        hosts = self.link.start(sc.faults.start_timeout)
        hosts["plant"] = {"host": os.environ.get("FROBOT_HOST") or socket.gethostname(), "pid": os.getpid(),
                          "transport": self.link.transport}
        summary["hosts"] = hosts

        columns = ["time"] + [c for n in sc.log for c in
                              ([f"{n}_{i}" for i in range(bus.slices[n].stop - bus.slices[n].start)]
                               if bus.slices[n].stop - bus.slices[n].start > 1 else [n])]
        flush_rows = max(1, int(round(1.0 / sc.log_interval)))
        writer = TimeseriesWriter(self.out / "timeseries.csv", columns, flush_rows)
        # the FMU reads and writes the bus itself: plant outputs and FMU inputs are contiguous in it
        n_out = len(self.i_plant)
        assert np.array_equal(self.i_plant, np.arange(n_out)) and np.array_equal(
            self.i_fmu_in, np.arange(n_out, n_out + len(FMU_INPUTS)))
        plant = Plant(self.fmu, inputs=list(FMU_INPUTS), outputs=self.plant_outputs, parameters=sc.plant,
                      step_size=sc.step, output_buffer=bus.values[:n_out],
                      input_buffer=bus.values[n_out:n_out + len(FMU_INPUTS)])
        wall0 = time.perf_counter()
        try:
            loop = self._loop_realtime if self.realtime else self._loop_lockstep
            k, timing = loop(plant, writer, wall0)
        finally:
            wall = time.perf_counter() - wall0
            writer.close()
            plant.close()
        steps_done = k
        data = writer.data()
        t_col = data[:, 0]
        cols = {name: data[:, i] for i, name in enumerate(columns)}
        checks = [evaluate(chk, t_col, cols[chk.signal], sc.setpoints, cols) for chk in sc.checks]
        sim_time = steps_done * sc.step
        summary.update({
            "incomplete": False,
            "checks": checks,
            "passed": bool(all(c["passed"] for c in checks) and all(f["recovered"] for f in self.faults)),
            "metrics": self._metrics(cols, t_col),
            "timing": {"sim_time_s": sim_time, "wall_time_s": wall,
                       "real_time_factor": sim_time / wall if wall > 0 else None, "steps": steps_done,
                       **{key: v for key, v in timing.items() if key != "realtime"}},
            "rejected": dict(self.link.rejected),
            "injected": dict(getattr(self.link, "injected", {})),
            "resends": getattr(self.link, "resends", 0),
            "duplicates": getattr(self.link, "duplicates", 0),
            "rejected_total": int(sum(self.link.rejected.values())),
            "rejections_sample": self.link.rejections[:20],
        })
        if self.realtime:
            summary["realtime_stats"] = timing["realtime"]
        for p in sc.plots:
            safe = "".join(ch if ch.isalnum() else "_" for ch in p.title)
            plot(self.out / "plots" / f"{safe}.png", p, t_col, cols, sc.name, sc.plant)
        write_json(self.out / "summary.json", summary)
        return summary

    # --- the loops ------------------------------------------------------------------------------
    def _due_lists(self) -> list[list[str]]:
        """Which controllers are due at tick k: entry k % len, over one hyperperiod."""
        cycle = math.lcm(*self.ticks.values()) if self.ticks else 1
        return [[n for n, m in self.ticks.items() if k % m == 0] for k in range(cycle)]

    def _setpoints_until(self, k: int, c: int) -> int:
        changes, values = self.changes, self.bus.values
        while c < len(changes) and changes[c][0] <= k:
            values[changes[c][1]] = changes[c][2]
            c += 1
        return c

    def _log(self, writer: TimeseriesWriter, row: np.ndarray, t: float) -> None:
        row[0] = t
        row[1:] = self.bus.values[self.i_log]
        writer.add(row)

    def _loop_lockstep(self, plant: Plant, writer: TimeseriesWriter, wall0: float) -> tuple[int, dict]:
        sc, link, values = self.sc, self.link, self.bus.values
        steps, step, log_every = sc.steps, sc.step, sc.log_every
        i_in, i_out = self.i_in, self.i_out
        direct = hasattr(link, "exchange")  # in-process controllers: one call per tick
        if direct:
            link.wire(values, i_in, i_out)
        due_at = self._due_lists()
        cycle = len(due_at)
        row = np.empty(1 + len(self.i_log))
        exchange_time, exchanges = 0.0, 0
        read, set_inputs, do_step, clock = plant.read, plant.set_inputs, plant.step, time.perf_counter
        last_progress = [wall0]
        events, ev = self.events, 0
        next_event = events[0][0] if events else steps + 1
        changes, c = self.changes, 0
        next_change = changes[0][0] if changes else steps + 1
        k = 0
        for k in range(steps + 1):
            t = k * step
            while k >= next_event:
                events[ev][1]()
                ev += 1
                next_event = events[ev][0] if ev < len(events) else steps + 1
            read()  # into the bus
            if k >= next_change:
                c = self._setpoints_until(k, c)
                next_change = changes[c][0] if c < len(changes) else steps + 1
            stopped = False
            due = due_at[k % cycle] if k < steps else ()
            if due:
                t_ex = clock()
                if direct:
                    try:
                        link.exchange(due, k, t)
                    except ControllerFault as fault:
                        self._fault(fault, k)
                        stopped = True
                else:
                    for n in due:
                        link.send(n, k, t, values[i_in[n]])
                    replies = self._gather(due, k, t)
                    if replies is None:
                        stopped = True
                    else:
                        for n, v in replies.items():
                            values[i_out[n]] = v
                exchange_time += clock() - t_ex
                exchanges += 1
            if k % log_every == 0 or k == steps or stopped:
                self._log(writer, row, t)
            if k == steps:
                break
            set_inputs()  # from the bus
            do_step()
            if stopped:  # the safe state goes in for one step, then the run ends
                k += 1
                read()
                self._log(writer, row, k * step)
                break
            if k % 1000 == 0 and not self.quiet:
                self._progress(k, wall0, last_progress)
        return k, {"exchanges": exchanges,
                   "exchange_us_mean": 1e6 * exchange_time / exchanges if exchanges else None}

    def _loop_realtime(self, plant: Plant, writer: TimeseriesWriter, wall0: float) -> tuple[int, dict]:
        """Ticks paced to the wall clock from the start (never sleep-per-step), latest command held."""
        sc, link, values = self.sc, self.link, self.bus.values
        steps, step, log_every = sc.steps, sc.step, sc.log_every
        due_at = self._due_lists()
        cycle = len(due_at)
        row = np.empty(1 + len(self.i_log))
        lateness = np.zeros(steps + 1)
        misses = {n: 0 for n in self.ticks}
        outstanding: dict[str, int | None] = {n: None for n in self.ticks}
        applied = {n: -1 for n in self.ticks}
        last_progress = [wall0]
        events, ev = self.events, 0
        c = 0
        for k in range(steps + 1):
            while ev < len(events) and events[ev][0] <= k:
                events[ev][1]()
                ev += 1
            target = wall0 + k * step
            _sleep_until(target)
            lateness[k] = time.perf_counter() - target
            t = k * step
            plant.read()
            c = self._setpoints_until(k, c)
            for rep in link.poll(k):
                if applied[rep.role] < rep.tick <= k:
                    values[self.i_out[rep.role]] = rep.values
                    applied[rep.role] = rep.tick
                    if outstanding[rep.role] == rep.tick:
                        outstanding[rep.role] = None
            if k < steps:
                for n in due_at[k % cycle]:
                    if outstanding[n] is not None:
                        misses[n] += 1
                    link.send(n, k, t, values[self.i_in[n]])
                    outstanding[n] = k
            if k % log_every == 0 or k == steps:
                self._log(writer, row, t)
            if k == steps:
                break
            plant.set_inputs()
            plant.step()
            if not self.quiet and k % 1000 == 0:
                self._progress(k, wall0, last_progress)
        wall = time.perf_counter() - wall0
        late = lateness * 1e3
        stats = {"jitter_p50_ms": float(np.percentile(late, 50)), "jitter_p99_ms": float(np.percentile(late, 99)),
                 "jitter_max_ms": float(late.max()), "misses_over_5ms": int((late > 5.0).sum()),
                 "deadline_misses": misses, "drift_ms": (wall - steps * step) * 1e3}
        return k, {"realtime": stats}

    def _metrics(self, cols: dict[str, np.ndarray], t: np.ndarray) -> dict[str, Any]:
        m: dict[str, Any] = {}
        half = t >= t[-1] / 2 if len(t) else t
        for name in ("v", "x", "y"):
            if name in cols and len(t):
                m[f"{name}_final"] = float(cols[name][-1])
        if "v" in cols and len(t):
            m["v_mean_second_half"] = float(cols["v"][half].mean())
            m["v_std_second_half"] = float(cols["v"][half].std())
        if "track_error" in cols and len(t):  # lateral error of the front wheel from the line
            e = cols["track_error"]
            m["lateral_error_rms"] = float(np.sqrt(np.mean(e * e)))
            m["lateral_error_max"] = float(np.abs(e).max())
        return m
