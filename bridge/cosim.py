"""The co-simulation master: one tick function, two pacings.

Per tick k (time t = k * step):
  1. fire the events due at k (injected faults), wait for the tick's turn (real time only);
  2. read the plant's outputs at t into the bus, apply the setpoints due at t;
  3. exchange with the controllers due at k (the pacing: lockstep waits for every reply,
     real time takes what has arrived), watching for controllers that leave or are late;
  4. log the row (plant outputs at t, commands applied from t);
  5. set the FMU inputs and doStep to t + step.
A controller's output is on the bus from the tick after it was computed, so signals between
controllers (speed -> motor) pass with a one-tick delay. A fault puts the safe state on the bus
(motors 0 V, brake on, fins and rudder neutral) for the next step; the policy says what follows.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from frobot.bridge import mcap_log
from frobot.bridge.links import ControllerFault, Link, _check_reply
from frobot.bridge.mcap_process import WriterError, abandon_writer, spawn_writer
from frobot.bridge.plant import Plant, PlantError
from frobot.bridge.plots import plot
from frobot.bridge.results import TimeseriesWriter, write_json
from frobot.bridge.scenario import Scenario
from frobot.bridge.step_watch import before_exit
from frobot.bridge.summary import finish_summary, start_summary
from frobot.controllers import scheduling
from frobot.controllers.net import host_name
from frobot.controllers.roles import FMU_INPUTS, ROLES, SAFE_STATE
from frobot.plant.variables import by_name

PLANT_VARS = by_name()
# faults not waited out under policy wait: asking again, or a restarted process, gives the same
ENDS_THE_RUN = ("rejected", "integrity", "crashed", "refused")


def ends_the_run(kind: str, ends: bool = False) -> bool:
    """Whether a fault of `kind` ends the run whatever the policy: its kind is one of
    ENDS_THE_RUN, or `ends` (ControllerFault.ends_run: a step cut short, say)."""
    return ends or kind in ENDS_THE_RUN


class RunPhase:
    """Where the run of this process is, for bridge/run.py's SIGTERM handler: `ticking` while the
    ticks go, `finishing` from their end until the summary is written (a signal then must not cut
    it short: docker compose sends SIGTERM to the plant as soon as a controller exits, which is
    how a killed controller's run ends)."""

    ticking = False
    finishing = False
    holding = False  # in a block that a stop must not cut (see held)
    held_stop = False  # a stop came meanwhile

    @staticmethod
    def held() -> _Held:
        """A block a stop (SIGTERM, SIGHUP, Ctrl-C under bridge/run.py's stop_on_sigterm) must not
        cut: one that comes in it waits for its end, then raises KeyboardInterrupt. (A signal
        mask would not do: another thread of the process may take the signal and the handler
        still runs here.) Nestable."""
        return _Held()


class _Held:
    """RunPhase.held's block: a class, not a generator's context manager, since a logged row
    enters one (half the cost)."""

    __slots__ = ("outer",)

    def __enter__(self) -> None:
        self.outer = RunPhase.holding
        RunPhase.holding = True

    def __exit__(self, kind: type[BaseException] | None, *exc: object) -> None:
        RunPhase.holding = self.outer
        if kind is None and RunPhase.held_stop and not self.outer:  # (an error in the block goes on as it is)
            RunPhase.held_stop = False
            raise KeyboardInterrupt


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
        return (
            np.concatenate([np.arange(self.slices[n].start, self.slices[n].stop) for n in names])
            if names
            else np.zeros(0, dtype=int)
        )


class Rows:
    """The logged rows on their way to timeseries.csv and run.mcap. A row is taken at its tick
    (its time and a copy of the bus: the next step changes it) and written later, while the next
    exchange waits for the controllers' replies: over Zenoh the bridge is idle then, and a row of
    run.mcap costs 60-90 us (eleven messages; in lockstep written in batches, McapLog). The loop
    writes whatever is left after each exchange and at the end, so the files get the same rows in
    the same order, and a crash keeps every row taken."""

    def __init__(
        self, bus: np.ndarray, i_log: np.ndarray, writer: TimeseriesWriter, mcap_for: Callable[[np.ndarray], Any]
    ):
        """mcap_for(copy): the run.mcap log, reading `copy` (the bus as it was at the row)."""
        self.bus, self.i_log, self.writer = bus, i_log, writer
        self.copy = bus.copy()
        self.row = np.empty(1 + len(i_log))
        self.mcap = mcap_for(self.copy)
        self.pending = False

    def take(self, t: float) -> None:
        if self.pending:
            self.write()
        self.copy[:] = self.bus
        self.row[0] = t
        self.row[1:] = self.copy[self.i_log]
        self.pending = True

    def write(self) -> None:
        if self.pending:
            # both files or neither: a Ctrl-C between them would leave the row in one only
            with RunPhase.held():
                self.pending = False
                self.writer.add(self.row)
                self.mcap.add(self.row)


def _mcap_failure(e: Exception) -> str:
    """What to say of run.mcap not finished: a WriterError says it in full, anything else from
    McapLog (a disk error, say) with its type."""
    return str(e) if isinstance(e, WriterError) else f"run.mcap not finished: {type(e).__name__}: {e}"


def _sleep_until(target: float) -> None:
    """Sleep most of the way, then spin the last 0.3 ms: time.sleep alone overshoots."""
    while True:
        remaining = target - time.perf_counter()
        if remaining <= 0:
            return
        if remaining > 0.0006:
            time.sleep(remaining - 0.0003)


class Bridge:
    def __init__(
        self,
        scenario: Scenario,
        fmu: Path,
        link: Link,
        out_dir: Path,
        *,
        run_id: str,
        realtime: bool = False,
        quiet: bool = False,
        events: Sequence[tuple[int, Any]] = (),
        mcap: bool = True,
        view: str | None = None,
        mcap_process: bool = True,
    ):
        """events: (tick, function) pairs called at the start of that tick (injected faults);
        mcap: write run.mcap (`--no-mcap`: false); view: "HOST:PORT" to serve the run live as a
        Foxglove WebSocket (`--view`; port 0: any free one), None: no live view; mcap_process:
        run.mcap by a process of its own where mcap_log.in_process_of_its_own says (a run over a
        network, in real time, or long; bridge/mcap_process.py; false: always in this thread)."""
        self.sc, self.fmu, self.link, self.out = scenario, Path(fmu), link, Path(out_dir)
        self.events = sorted(events, key=lambda e: e[0])
        self.run_id, self.realtime, self.quiet, self.mcap, self.view = run_id, realtime, quiet, mcap, view
        self.mcap_process = mcap_process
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
        defaults = {
            p.name: p.default
            for r in roles.values()
            for p in r.inputs
            if p.default is not None and p.name not in {n for n, _ in signals}
        }
        self.bus = Bus(signals + [(n, 1) for n in defaults])
        for n, value in defaults.items():  # an input nothing writes holds its default
            self.bus.values[self.bus.slices[n]] = value
        self.i_plant = self.bus.index(self.plant_outputs)
        self.i_fmu_in = self.bus.index(list(FMU_INPUTS))
        self.i_log = self.bus.index(scenario.log)
        self.i_in = {n: self.bus.index(list(r.input_names)) for n, r in roles.items()}
        self.i_out = {n: self.bus.index(list(r.output_names)) for n, r in roles.items()}
        self.i_safe = [(self.bus.slices[n], v) for n, v in SAFE_STATE.items()]
        self.ticks = {n: s.period_ticks for n, s in scenario.controllers.items()}
        self.tick = 0  # the tick the loop is at (a stop or a crash before the first: 0)
        # setpoint changes as (tick, bus index, value), in time order
        changes = []
        for name, schedule in scenario.setpoints.items():
            i = self.bus.slices[name].start
            changes += [(int(round(t / scenario.step)), i, v) for t, v in schedule]
        self.changes = sorted(changes, key=lambda c: c[0])  # (stable: a signal's changes stay in time order)

    # --- faults ----------------------------------------------------------------------------
    def safe_state(self) -> None:
        values = self.bus.values
        for where, value in self.i_safe:
            values[where] = value

    def record_fault(
        self, role: str, kind: str, detail: str, k: int, detected_after_s: float, *, ends: bool = False
    ) -> dict[str, Any]:
        """ends: the run ends whatever the policy (as for the kinds in ENDS_THE_RUN)."""
        ends = ends_the_run(kind, ends)
        entry = {
            "time": k * self.sc.step,
            "tick": k,
            "role": role,
            "kind": kind,
            "detail": detail,
            "detected_after_s": round(detected_after_s, 4),
            "action": (
                f"safe state; the run ends (a {kind} fault is not waited out)"
                if kind in ENDS_THE_RUN
                else "safe state; the run ends (this fault is not waited out, whatever the policy)"
                if ends
                else f"safe state, policy {self.sc.faults.policy}"
            ),
            "recovered": False,
        }
        self.faults.append(entry)
        if not self.quiet:
            counted = role in ("plant", "bridge") or kind == "deadline_misses"  # no policy acts on these
            policy = "" if counted else "; the run ends" if ends else f"; policy {self.sc.faults.policy}"
            print(
                f"  fault: {role} {kind} at t = {k * self.sc.step:.3f} s ({detail}){policy}",
                file=sys.stderr,
                flush=True,
            )
        return entry

    # --- the run ---------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        sc = self.sc
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "plots").mkdir(exist_ok=True)
        # an earlier run's results in this folder go first: none of them may pass for this run's
        # (a run that does not start, one without run.mcap, other plots)
        for old in [self.out / "timeseries.csv", self.out / "run.mcap", *(self.out / "plots").glob("*.png")]:
            old.unlink(missing_ok=True)
        summary = start_summary(
            sc, run_id=self.run_id, transport=self.link.transport, realtime=self.realtime, faults=self.faults
        )
        write_json(self.out / "summary.json", summary)  # replaced at the end; stays marked incomplete on a crash
        # run.mcap's writer process, if it has one, starts while the controllers do
        mcap_writer = spawn_writer() if mcap_log.in_process_of_its_own(self) else None
        try:
            hosts = self.link.start(sc.faults.start_timeout)
        except Exception as e:  # the summary says why there are no results, as the console does
            write_json(self.out / "summary.json", {**summary, "error": f"did not start: {e}"})
            if mcap_writer is not None:
                abandon_writer(mcap_writer)
            raise
        except KeyboardInterrupt:  # SIGTERM or Ctrl-C while it waited for its controllers
            why = "did not start: stopped by a signal while it waited for its controllers"
            write_json(self.out / "summary.json", {**summary, "interrupted": True, "error": why})
            if mcap_writer is not None:
                abandon_writer(mcap_writer)
            raise
        hosts["plant"] = {
            "host": host_name(),
            "pid": os.getpid(),
            "transport": self.link.transport,
        }
        summary["hosts"] = hosts

        try:
            csv, rows, plant, pacing = self._set_up(hosts, mcap_writer)
        except KeyboardInterrupt:  # a stop between the controllers' start and the first tick: none ran
            why = "did not start: stopped by a signal before its first tick"
            write_json(self.out / "summary.json", {**summary, "interrupted": True, "error": why})
            for made in (self.out / "timeseries.csv", self.out / "run.mcap"):
                made.unlink(missing_ok=True)
            raise
        mcap = rows.mcap
        columns = csv.columns
        wall0 = time.perf_counter()
        interrupted = False
        RunPhase.ticking, RunPhase.finishing = True, False
        forget = before_exit(csv.flush)  # (an in-process controller no exception can stop: step_watch.py)
        try:
            mcap.wait_ready()  # (its writer process's start, if it has one, is not the loop's time; a stop may come)
            wall0 = time.perf_counter()
            if self.realtime:  # the tick loop ahead of the machine's other work, where allowed
                self._raise_priority(hosts)
                wall0 = time.perf_counter()
            k = self._loop(plant, rows, pacing, wall0)
            pacing.finish(k)
        except KeyboardInterrupt:  # SIGINT, or SIGTERM turned into it by the command
            k, interrupted = self.tick, True
            self.record_fault("bridge", "interrupted", "stopped by a signal before the end", k, 0.0)
        except Exception as e:  # a bug: the rows so far are kept (below), the summary says where it broke
            error = f"crashed at t = {self.tick * sc.step:.6g} s: {type(e).__name__}: {e}"
            write_json(self.out / "summary.json", {**summary, "faults": self.faults, "error": error})
            try:  # run.mcap finished now with the rows so far, a batch's too (else at the exit)
                mcap.close()
            except Exception as again:
                print(f"frobot: {_mcap_failure(again)}", file=sys.stderr)
            raise
        finally:
            forget()
            RunPhase.ticking, RunPhase.finishing = False, True
            wall = time.perf_counter() - wall0
            pacing.loop_ended()  # (an interrupted loop too)
            try:  # run.mcap's rows kept in a batch: written first, whatever fails after
                mcap.flush()
            except Exception as e:
                print(f"frobot: run.mcap's last rows not written: {type(e).__name__}: {e}", file=sys.stderr)
            scheduling.restore()  # what the threads had before (nothing when not raised)
            csv.close()
            plant.close()
        self.link.collect_controller_rejections()
        data = csv.data()
        summary = finish_summary(
            summary,
            sc,
            data,
            columns,
            steps_done=k,
            wall_time=wall,
            faults=self.faults,
            link_stats=self.link.stats,
            timing=pacing.report(wall),
            interrupted=interrupted,
        )
        summary["timing"]["exchanges"] = pacing.exchanges
        cols = {name: data[:, i] for i, name in enumerate(columns)}
        write_json(self.out / "summary.json", summary)  # the verdict first: a plot that fails loses nothing
        plot_errors = []
        for p in sc.plots:
            try:
                plot(
                    self.out / "plots" / p.file_name,
                    p,
                    cols["time"],
                    cols,
                    scenario=sc.name,
                    plant=sc.plant,
                    checks=sc.checks,
                    results=summary["checks"],
                    setpoints=sc.setpoints,
                )
            except Exception as e:  # a picture is not the result: say so, keep going
                plot_errors.append(f"{p.title}: {type(e).__name__}: {e}")
                print(f"frobot: plot {p.title!r} not drawn: {type(e).__name__}: {e}", file=sys.stderr)
        if plot_errors:
            summary["plot_errors"] = plot_errors
            write_json(self.out / "summary.json", summary)
        try:
            mcap.close(summary)
        except Exception as e:  # a viewer's file, as a picture: said, and the verdict stands
            summary["mcap_error"] = _mcap_failure(e)
            write_json(self.out / "summary.json", summary)
            print(f"frobot: {summary['mcap_error']}", file=sys.stderr, flush=True)
        return summary  # RunPhase.finishing stays set: the clean-up after is the run's too

    def _set_up(
        self, hosts: dict[str, dict[str, Any]], mcap_writer: subprocess.Popen | None
    ) -> tuple[TimeseriesWriter, Rows, Plant, Lockstep | RealTime]:
        """The run's result files, its FMU and its pacing, once its controllers are there. On any
        failure or stop on the way, what was made is closed: run.mcap's writer process
        (`mcap_writer`, if one was spawned) does not wait on for the bridge's exit."""
        sc, bus = self.sc, self.bus
        columns = ["time"] + [
            c
            for n in sc.log
            for c in (
                [f"{n}_{i}" for i in range(bus.slices[n].stop - bus.slices[n].start)]
                if bus.slices[n].stop - bus.slices[n].start > 1
                else [n]
            )
        ]
        flush_rows = max(1, int(round(1.0 / sc.log_interval)))
        try:
            csv = TimeseriesWriter(self.out / "timeseries.csv", columns, flush_rows)
            # run.mcap (and the live view): the same rows, from the copy of the bus taken with each
            rows = Rows(bus.values, self.i_log, csv, lambda copy: mcap_log.for_bridge(self, copy, mcap_writer))
        except BaseException:
            if mcap_writer is not None:
                abandon_writer(mcap_writer)
            raise
        # the FMU reads and writes the bus itself: plant outputs and FMU inputs are contiguous in it
        n_out = len(self.i_plant)
        assert np.array_equal(self.i_plant, np.arange(n_out)) and np.array_equal(
            self.i_fmu_in, np.arange(n_out, n_out + len(FMU_INPUTS))
        )
        plant: Plant | None = None
        try:
            plant = Plant(
                self.fmu,
                inputs=list(FMU_INPUTS),
                outputs=self.plant_outputs,
                parameters=sc.plant,
                step_size=sc.step,
                output_buffer=bus.values[:n_out],
                input_buffer=bus.values[n_out : n_out + len(FMU_INPUTS)],
            )
            hosts["plant"]["plant_calls"] = "C" if plant.calls is not None else "Python"  # bridge/plant_tick.c or not
            self.link.wire(bus.values, self.i_in, self.i_out)
            return csv, rows, plant, RealTime(self) if self.realtime else Lockstep(self)
        except BaseException:  # (run.mcap finished now, with no rows: its writer process does not wait on)
            if plant is not None:
                plant.close()
            csv.close()
            try:
                rows.mcap.close()
            except Exception as again:
                print(f"frobot: {_mcap_failure(again)}", file=sys.stderr)
            raise

    def _raise_priority(self, hosts: dict[str, dict[str, Any]]) -> None:
        """SCHED_FIFO for this process's threads (the in-process controllers' too), reported in
        `hosts`; restored in run()'s finally."""
        said = hosts["plant"]["scheduling"] = scheduling.raise_priority(self.sc.realtime_priority)
        for h in hosts.values():
            if h.get("transport") == "inproc":  # in this process: its threads
                h["scheduling"] = said
        if "(" in said and not self.quiet:  # refused: the reason in brackets
            print(f"frobot: real time at {said}", file=sys.stderr, flush=True)

    # --- the tick -----------------------------------------------------------------------------
    def _due_lists(self) -> list[list[str]]:
        """Which controllers are due at tick k: entry k % len, over one hyperperiod."""
        cycle = math.lcm(*self.ticks.values()) if self.ticks else 1
        return [[n for n, m in self.ticks.items() if k % m == 0] for k in range(cycle)]

    def _loop(self, plant: Plant, rows: Rows, pacing: Lockstep | RealTime, wall0: float) -> int:
        """Ticks 0 .. steps; returns the last tick whose row was logged. A fault that ends the
        run lets the safe state go in for one step, then logs that step's row and stops."""
        sc, values = self.sc, self.bus.values
        steps, step, log_every = sc.steps, sc.step, sc.log_every
        due_at = self._due_lists()
        cycle = len(due_at)
        read, set_inputs, do_step = plant.read, plant.set_inputs, plant.step  # step() reads the outputs
        begin_tick, exchange = pacing.begin_tick, pacing.exchange
        take, write = rows.take, rows.write
        events, ev = self.events, 0
        next_event = events[0][0] if events else steps + 1
        changes, c = self.changes, 0
        next_change = changes[0][0] if changes else steps + 1
        last_progress = wall0
        k = 0
        try:
            read()  # the outputs at t = 0 into the bus; every step reads those at its end
            for k in range(steps + 1):
                self.tick = k
                t = k * step
                while k >= next_event:
                    events[ev][1]()
                    ev += 1
                    next_event = events[ev][0] if ev < len(events) else steps + 1
                begin_tick(k)
                while k >= next_change:
                    values[changes[c][1]] = changes[c][2]
                    c += 1
                    next_change = changes[c][0] if c < len(changes) else steps + 1
                stop = exchange(due_at[k % cycle] if k < steps else (), k, t, write)  # the last row written meanwhile
                write()
                if k % log_every == 0 or k == steps or stop:
                    take(t)
                if k == steps:
                    break
                set_inputs()  # from the bus
                do_step()
                if stop:  # the safe state went in for one step; log where it led, then end
                    k += 1
                    self.tick = k
                    take(k * step)
                    break
                if k % 1000 == 0 and not self.quiet:
                    now = time.perf_counter()
                    if now - last_progress >= 2.0:
                        last_progress = now
                        print(
                            f"  t = {t:7.2f} / {sc.duration:g} s   {t / max(now - wall0, 1e-9):6.1f}x real time",
                            file=sys.stderr,
                            flush=True,
                        )
        except PlantError as e:  # the FMU refused a step or its state is no longer finite
            self.record_fault("plant", "plant", str(e), k, 0.0)["action"] = (
                "the run ends: a fault of the plant, not of a controller"
            )
        finally:
            write()  # the row taken last: a crash keeps it too
        return k


class Lockstep:
    """Wait for every due controller's reply before stepping: results are a function of the
    scenario alone. Policy `wait` holds simulated time while a controller is away: the safe state
    is noted but no step is taken, and the bus is restored afterwards, so waiting changes nothing
    but the wall time. It waits at most `faults.max_wait` wall seconds per fault."""

    def __init__(self, bridge: Bridge):
        self.b, self.link, self.sc = bridge, bridge.link, bridge.sc
        self.exchanges, self.exchange_time = 0, 0.0
        self.timeout = self.sc.faults.reply_timeout

    def begin_tick(self, k: int) -> None:
        pass

    def finish(self, k: int) -> None:
        pass  # every reply was waited for

    def loop_ended(self) -> None:
        pass

    def exchange(self, due, k: int, t: float, meanwhile: Callable[[], None] | None = None) -> bool:
        """True when a fault ends the run. meanwhile(): done while the replies are awaited."""
        if not due:
            return False
        t0 = time.perf_counter()
        stop = False
        try:
            self.link.exchange(due, k, t, self.timeout, meanwhile)
        except ControllerFault as fault:
            stop = not self._recover(fault, due, k, t)
        self.exchange_time += time.perf_counter() - t0
        self.exchanges += 1
        return stop

    def _recover(self, fault: ControllerFault, due, k: int, t: float) -> bool:
        """After a fault in tick k: True when every due controller has answered in the end (the
        replies are then on the bus), False when the run ends (the safe state is on the bus).
        A controller that left is waited for (a restarted one), replayed every input its
        predecessor answered, then sent tick k; one that was late, or whose reply was lost, is
        asked again for tick k (it answers a repeated tick from its cache)."""
        b, link, faults = self.b, self.link, self.sc.faults
        bus = b.bus.values
        got = dict(fault.partial)
        waited_since = time.monotonic()
        entry: dict[str, Any] = {}
        chain: list[dict[str, Any]] = []  # this tick's faults, one after another: recovered together or not
        while True:
            snapshot = bus.copy()
            b.safe_state()
            if entry.get("role") == fault.role and entry.get("kind") == fault.kind:
                entry["retries"] = entry.get("retries", 0) + 1  # the same fault again while waiting it out
            else:
                entry = b.record_fault(
                    fault.role, fault.kind, fault.detail, k, fault.detected_after_s, ends=fault.ends_run
                )
                chain.append(entry)
            if faults.policy != "wait" or ends_the_run(fault.kind, fault.ends_run):
                return False
            left = max(0.0, faults.max_wait - (time.monotonic() - waited_since))
            pending = [n for n in due if n not in got]
            if fault.kind == "left":
                back0 = time.monotonic()
                if not link.wait_alive(fault.role, left):  # (its whole host: the roles of its process)
                    entry["action"] += f"; not back within max_wait {faults.max_wait:g} s, the run ends"
                    return False
                entry["back_after_s"] = round(time.monotonic() - back0, 3)
                if not _same_controller(link, fault.role, entry):
                    return False
                peers = link.peers(fault.role)
                replayed = {n: link.replay(n) for n in peers}  # a restarted host lost every role's state
                entry["replayed_ticks"] = replayed[fault.role]
                bus[:] = snapshot  # the inputs of tick k, as sent before the fault
                link.send([n for n in pending if n in peers], k, t)
            else:
                if left <= 0:
                    entry["action"] += f"; no reply within max_wait {faults.max_wait:g} s, the run ends"
                    return False
                bus[:] = snapshot
                link.send(pending, k, t)
            try:
                got.update(link.gather(pending, k, min(self.timeout, max(left, 0.001))))
            except ControllerFault as again:
                got.update(again.partial)
                fault = again
                continue
            for e in chain:
                e["recovered"] = True
            for n, v in got.items():
                bus[b.i_out[n]] = v
            return True

    def report(self, wall: float) -> dict[str, Any]:
        return {"exchange_us_mean": 1e6 * self.exchange_time / self.exchanges if self.exchanges else None}


def late_ticks_text(rt: dict[str, Any]) -> str:
    """What realtime_stats say of the ticks over 5 ms late, in words: how many of them came of a
    stall that began while the tick thread slept in time (it was not run when its time came: the
    machine, or the hypervisor, had the CPU), the rest of one that began in a tick's own work;
    and, over the whole loop, the hypervisor's steal and the tick thread's wait for a CPU, where
    the system says them. Totals over the loop only hint at a cause: they cannot say when."""
    late, woken = rt["misses_over_5ms"], rt["misses_woken_late"]
    said = f"of the {late} ticks over 5 ms late, {woken} came of a stall that began while the tick slept in time"
    over = []
    if rt.get("cpu_steal_ms") is not None:
        over.append(f"the hypervisor took {rt['cpu_steal_ms']:.0f} ms of the machine's CPU time (steal)")
    if rt.get("tick_wait_ms") is not None:
        over.append(f"the tick thread waited {rt['tick_wait_ms']:.1f} ms for a CPU here")
    return said + ("; over the loop " + " and ".join(over) if over else "")


def lateness(ms: float, digits: int = 3) -> str:
    """A percentile of RealTime's lateness histogram, whose last bin holds everything from 100 ms on."""
    return ">= 100 ms" if ms >= 100.0 - 1e-6 else f"{ms:.{digits}f} ms"


def _same_controller(link: Link, role: str, entry: dict[str, Any]) -> bool:
    """Whether the process back in `role`'s place (after a `left` fault) runs what the one that
    left ran; if not, the fault is not recovered and `entry` says why: the replay would drive the
    rest of the run with another controller's commands, credited to the first one."""
    why, info = link.changed(role)
    if "pid" in info:
        entry["restarted"] = {k: info[k] for k in ("host", "pid") if k in info}
    if why is None:
        return True
    entry["action"] += f"; the controller back in its place is not the one that left ({why}), the run ends"
    return False


class RealTime:
    """Ticks paced to the wall clock from the start (never sleep-per-step, which drifts); each
    controller's latest valid command is held (zero-order hold). Faults as in lockstep, detected
    while the clock runs on: a controller whose liveliness token goes (`left`), or that owes a
    reply for longer than `faults.reply_timeout` s or for `faults.late_limit` of its periods in
    a row (`deadline`), or whose values are out of range (`rejected`). The safe state goes on the
    bus at once; `stop` ends the run after that step; `wait` holds the safe state while the clock
    runs on and the other controllers go on, until the controller is back (a restarted one is
    replayed its predecessor's inputs first), at most `faults.max_wait` wall seconds."""

    LATENESS_BIN_S = 1e-6  # jitter histogram: 1 us bins up to 100 ms, so memory stays flat
    LATENESS_BINS = 100_000

    def __init__(self, bridge: Bridge):
        self.b, self.link, self.sc = bridge, bridge.link, bridge.sc
        roles = list(bridge.ticks)
        self.newest: dict[str, int | None] = {n: None for n in roles}  # the newest tick sent, until answered
        self.owed_since: dict[str, float | None] = {n: None for n in roles}  # a reply owed, none come since
        self.applied = {n: -1 for n in roles}
        self.late_run = {n: 0 for n in roles}  # due again with the last request unanswered, in a row
        self.misses = {n: 0 for n in roles}
        self.requests = {n: 0 for n in roles}
        self.away: dict[str, tuple[dict[str, Any], float, int]] = {}  # role -> (fault entry, since wall, since tick)
        self.replayed: dict[str, dict[str, Any]] = {}  # role back and replayed -> its `left` entry, until it answers
        self.safe_ticks = 0
        self.exchanges = 0
        self.hist = np.zeros(self.LATENESS_BINS + 1, dtype=np.int64)
        self.late_max = 0.0
        self.wall0: float | None = None
        # of the ticks over 5 ms late, those of a stall that began while the tick thread slept in
        # time (it was not run when its time came); the rest, of one that began in a tick's work
        self.misses_woken_late = 0
        self.stall_in_sleep = self.last_tick_late = False
        # the machine's steal and the tick thread's wait for a CPU at the start (scheduling.py)
        self.steal0: float | None = None
        self.wait0: float | None = None
        self.steal_and_wait: dict[str, float | None] | None = None  # their growth over the loop, at its end

    def begin_tick(self, k: int) -> None:
        if self.wall0 is None:
            self.steal0, self.wait0 = scheduling.cpu_steal_s(), scheduling.run_delay_s()
            self.wall0 = time.perf_counter()
        target = self.wall0 + k * self.sc.step
        behind = time.perf_counter() - target  # > 0: the work since the last tick ran past this one's start
        _sleep_until(target)
        late = time.perf_counter() - target
        b = min(int(late / self.LATENESS_BIN_S), self.LATENESS_BINS)
        self.hist[b] += 1
        if late > self.late_max:
            self.late_max = late
        if b > self.LATE_BIN:  # over 5 ms late (as _late_ticks counts): whose stall? ticks catching up count with it
            if behind <= 0.0 or not self.last_tick_late:
                self.stall_in_sleep = behind <= 0.0
            self.misses_woken_late += self.stall_in_sleep
            self.last_tick_late = True
        else:
            self.last_tick_late = False

    def _fault(self, role: str, kind: str, detail: str, k: int, after: float, *, ends: bool = False) -> bool:
        """Record it; True when the run ends. ends: whatever the policy."""
        ends = ends_the_run(kind, ends)
        entry = self.b.record_fault(role, kind, detail, k, after, ends=ends)
        if ends:  # (a restarted host that fails in its replay: its `left` was not got past)
            for peer in self.link.peers(role):
                if peer in self.replayed:
                    self.replayed.pop(peer)["recovered"] = False
        if self.sc.faults.policy != "wait" or ends:
            return True
        self.away[role] = (entry, time.monotonic(), k)
        self.newest[role] = self.owed_since[role] = None
        return False

    def exchange(self, due, k: int, t: float, meanwhile: Callable[[], None] | None = None) -> bool:
        """Apply what has arrived, look for faults, send to the due controllers; True when a
        fault ends the run. (Nothing is awaited here: `meanwhile` is left to the loop.)"""
        b, link, faults = self.b, self.link, self.sc.faults
        values = b.bus.values
        now = time.monotonic()
        stop = False
        lost = link.lost()  # before the replies: a host that said why it stops said it before its token went
        ended: set[str] = set()  # the roles of a host whose fault ends the run: not `left` as well
        try:
            for rep in link.poll(k):
                role = rep.role
                if role not in self.applied or not self.applied[role] < rep.tick <= k:
                    continue  # stale, or not for us
                _check_reply(link.stats, role, rep.tick, rep.values)
                values[b.i_out[role]] = rep.values
                self.applied[role] = rep.tick
                self.replayed.pop(role, None)
                if self.newest[role] == rep.tick:
                    self.newest[role] = self.owed_since[role] = None
                    self.late_run[role] = 0
                elif self.owed_since[role] is not None:
                    self.owed_since[role] = now  # it answers, behind
                if role in self.away and self.away[role][0]["kind"] == "deadline":
                    self._back(role, k)
        except ControllerFault as fault:
            stop = self._fault(fault.role, fault.kind, fault.detail, k, 0.0) or stop
            ended.update(link.peers(fault.role))
        for role, when in lost.items():
            if role in self.applied and role not in self.away and role not in ended:
                stop = self._fault(role, "left", "liveliness token dropped", k, now - when) or stop
        for role, since in self.owed_since.items():
            if since is not None and role not in self.away and now - since > faults.reply_timeout:
                stop = (
                    self._fault(role, "deadline", f"no reply within {faults.reply_timeout:g} s", k, now - since) or stop
                )
        for role, (entry, since, _) in list(self.away.items()):
            if role not in self.away:
                continue  # back with a peer of its host, just now
            if entry["kind"] == "left" and link.is_back(role):  # (its whole host)
                if not _same_controller(link, role, entry):
                    stop = True
                    continue
                for peer in link.peers(role):  # the roles of one process come back together
                    away = self.away.get(peer)
                    if away is not None and away[0]["kind"] == "left":
                        away[0]["back_after_s"] = round(time.monotonic() - away[1], 3)
                        away[0]["replayed_ticks"] = link.replay(peer)
                        self.replayed[peer] = away[0]
                        self._back(peer, k)
            elif time.monotonic() - since > faults.max_wait:
                entry["action"] += f"; not back within max_wait {faults.max_wait:g} s, the run ends"
                stop = True
        sending = []
        try:
            for role in due:
                away = self.away.get(role)
                if away is not None and away[0]["kind"] == "left":
                    continue  # nobody there to send to
                if self.newest[role] is not None:
                    self.misses[role] += 1
                    self.late_run[role] += 1
                    if faults.late_limit and self.late_run[role] >= faults.late_limit and away is None:
                        stop = (
                            self._fault(
                                role,
                                "deadline",
                                f"{self.late_run[role]} replies late in a row",
                                k,
                                now - (self.owed_since[role] or now),
                            )
                            or stop
                        )
                sending.append(role)
                self.requests[role] += 1
                self.newest[role] = k
                if self.owed_since[role] is None:
                    self.owed_since[role] = now
            link.send(sending, k, t, record=True)  # one message per host
        except ControllerFault as fault:  # an in-process controller's: values out of range, a step cut short
            stop = (
                self._fault(fault.role, fault.kind, fault.detail, k, fault.detected_after_s, ends=fault.ends_run)
                or stop
            )
        if due:
            self.exchanges += 1
        if self.away or stop:
            b.safe_state()
            self.safe_ticks += 1
        return stop

    def _back(self, role: str, k: int) -> None:
        entry, _, since_tick = self.away.pop(role)
        entry["recovered"] = True
        entry["safe_state_s"] = round((k - since_tick) * self.sc.step, 6)
        self.late_run[role] = 0
        if not self.b.quiet:
            print(
                f"  {role} back at t = {k * self.sc.step:.3f} s after {entry['safe_state_s']:g} s in the safe state",
                file=sys.stderr,
                flush=True,
            )

    LATE_TICK_S = 0.005  # a tick started later than this counts against the run (misses_over_5ms)
    LATE_BIN = int(LATE_TICK_S / LATENESS_BIN_S)  # the histogram's bins above this one

    def finish(self, k: int) -> None:
        """A controller that answered late too often kept real time in name only: the plant ran on
        stale commands, so the run has no verdict on them (a fault, not recovered). The same for
        the plant's own ticks: when more than `faults.miss_limit` of them started over 5 ms late
        (a step this machine cannot keep, or a machine too busy), the controllers were not tested
        in real time (`overrun`, role bridge)."""
        limit = self.sc.faults.miss_limit
        ticks, late = int(self.hist.sum()), self._late_ticks()
        steal_and_wait = self.loop_ended()
        if ticks and late > limit * ticks:
            counts = {"misses_over_5ms": late, "misses_woken_late": self.misses_woken_late}
            why = late_ticks_text({**counts, **steal_and_wait})
            entry = self.b.record_fault(
                "bridge",
                "overrun",
                f"{late} of {ticks} ticks started more than {self.LATE_TICK_S * 1e3:g} ms late "
                f"({100 * late / ticks:.1f} %, faults.miss_limit {100 * limit:g} %; p99 "
                f"{lateness(self._percentile(99), 1)}): the plant's loop did not keep real time at step "
                f"{self.sc.step:g} s on this machine (a longer step, a quieter machine, or lockstep); " + why,
                k,
                0.0,
            )
            entry["action"] = "none (counted over the run): no real-time verdict when the plant's own ticks ran late"
        for role, n in self.requests.items():
            if n and self.misses[role] > limit * n:
                entry = self.b.record_fault(
                    role,
                    "deadline_misses",
                    f"{self.misses[role]} of {n} requests answered late ({100 * self.misses[role] / n:.1f} %, "
                    f"faults.miss_limit {100 * limit:g} %): real time was not kept",
                    k,
                    0.0,
                )
                entry["action"] = "none (counted over the run): no verdict on commands that came late"

    def _late_ticks(self) -> int:
        return int(self.hist[self.LATE_BIN + 1 :].sum())

    def loop_ended(self) -> dict[str, float | None]:
        """The machine's steal and the tick thread's wait over the loop, read once on the tick's
        thread as the loop ends (before its priority goes back), then the same each call:
        `cpu_steal_ms`, the CPU time the hypervisor took from this VM, all its CPUs together;
        `tick_wait_ms`, how long the tick thread waited runnable for a CPU here. None where the
        system does not say (or the loop never began)."""
        if self.steal_and_wait is not None:
            return self.steal_and_wait
        steal, wait = scheduling.cpu_steal_s(), scheduling.run_delay_s()

        def grown_ms(now: float | None, then: float | None, digits: int) -> float | None:
            # (a counter that went back, as some hypervisors' steal has: 0)
            return None if now is None or then is None else max(0.0, round((now - then) * 1e3, digits))

        # (steal comes in clock ticks of 10 ms on most systems: whole ms)
        self.steal_and_wait = {
            "cpu_steal_ms": grown_ms(steal, self.steal0, 0),
            "tick_wait_ms": grown_ms(wait, self.wait0, 3),
        }
        return self.steal_and_wait

    def _percentile(self, q: float) -> float:
        counts = np.cumsum(self.hist)
        i = int(np.searchsorted(counts, q / 100 * counts[-1]))
        return i * self.LATENESS_BIN_S * 1e3

    def report(self, wall: float) -> dict[str, Any]:
        steps = self.b.tick
        return {
            "realtime": {
                "jitter_p50_ms": self._percentile(50),
                "jitter_p99_ms": self._percentile(99),
                "jitter_max_ms": self.late_max * 1e3,
                "misses_over_5ms": self._late_ticks(),
                "ticks": int(self.hist.sum()),
                "deadline_misses": dict(self.misses),
                "requests": dict(self.requests),
                "drift_ms": (wall - steps * self.sc.step) * 1e3,
                "safe_state_s": self.safe_ticks * self.sc.step,
                "misses_woken_late": self.misses_woken_late,
                **self.loop_ended(),  # (as read when the loop ended)
            }
        }
