"""The `frobot` command. Exit codes: 0 every check passed; 1 a check failed or a fault ended the
run; 2 bad input (scenario, configuration, arguments), with the file, field and expectation."""

from __future__ import annotations

import argparse
import faulthandler
import json
import os
import select
import signal
import sys
import threading
import time
from collections.abc import Sequence
from contextlib import nullcontext
from pathlib import Path
from typing import Any

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
EXIT_SIGPIPE = 128 + 13  # as a process ended by SIGPIPE: its reader stopped early
DEFAULT_LISTEN = "tcp/127.0.0.1:7447"  # loopback only: beyond it with --listen


PARENT_ENV = "FROBOT_PARENT_PID"


def exit_with_parent() -> None:
    """In a process `frobot run` started: exit when that parent is gone, even by SIGKILL, so no
    controller outlives its run. (Not prctl's PDEATHSIG: it follows the thread that forked, and
    a restarted controller is started from a timer thread.)"""
    parent = os.environ.get(PARENT_ENV)
    if not parent:
        return

    def watch() -> None:
        while os.getppid() == int(parent):
            time.sleep(0.2)
        os._exit(1)

    threading.Thread(target=watch, name="frobot-parent-watch", daemon=True).start()


def _err(msg: str) -> None:
    print(f"frobot: {msg}", file=sys.stderr, flush=True)


def _zenoh_config(
    args: argparse.Namespace,
    *,
    mode: str | None = None,
    default_listen: Sequence[str] = (),
    connect_timeout: float = 60.0,
):
    """Nothing listens beyond loopback unless asked: without --listen a process that connects
    has no listener, one that does not connect listens on `default_listen` (loopback)."""
    from frobot.controllers.net import config

    # a configuration file keeps its own endpoints unless --listen / --connect add to them
    listen = args.listen or ([] if args.zenoh_config or args.connect else list(default_listen))
    return config(
        mode=mode,
        listen=listen,
        connect=args.connect or [],
        config_file=args.zenoh_config,
        low_latency=args.low_latency,
        connect_timeout=connect_timeout,
    )


NAME_WIDTH = 50  # characters of a check's name on one line of the table; longer names wrap


def number_text(x: float, limits: Sequence[float | None] = ()) -> str:
    """A measured value at 4 significant digits, more when 4 would put it on the other side of
    (or onto) one of its limits than it is: 0.52004 against a max of 0.52 shows as 0.52004."""
    for digits in range(4, 17):
        text = f"{x:.{digits}g}"
        shown = float(text)
        if all((shown < b) == (x < b) and (shown > b) == (x > b) for b in limits if b is not None):
            return text
    return repr(x)


def _unit_text(unit: str) -> str:
    return f" {unit}" if unit and unit != "1" else ""


def check_row(c: dict[str, Any]) -> tuple[str, str, str, str]:
    """One check of summary.json as (verdict, name, measured, limits) for the console: values at
    sensible precision with their unit; a relative deviation (paper_fit, a swing rate against its
    setpoint) in %; no value: the note says why."""
    from frobot.bridge.plots import limits_text

    lo, hi = c["limit"]
    unit = c.get("unit", "")
    value = c["value"]
    if c.get("kind") == "paper_fit" or (c.get("kind") == "swing" and c.get("unit") == "1"):  # relative: in %
        scale, unit = 100.0, "%"
        lo, hi = (None if b is None else b * scale for b in (lo, hi))
        value = None if value is None else value * scale
    if value is None:
        measured = "no value"
    elif isinstance(value, list):  # a band: [min, max] of the signal
        measured = f"[{number_text(value[0], [lo])}, {number_text(value[1], [hi])}]{_unit_text(unit)}"
    else:
        measured = f"{number_text(value, [lo, hi])}{_unit_text(unit)}"
    return ("PASS" if c["passed"] else "FAIL", c["name"], measured, limits_text(lo, hi, unit))


def check_table(checks: Sequence[dict[str, Any]], *, stopped_at: float | None = None) -> list[str]:
    """The checks as table lines: verdict, name, measured value, limits; a note below its row.
    stopped_at: the run was interrupted there (s): each check is shown as measured on the part
    that ran, marked `--`, not PASS or FAIL (none of them is a verdict)."""
    import textwrap

    rows = [check_row(c) for c in checks]
    if not rows:
        return ["  (the scenario has no checks)"]
    width = min(NAME_WIDTH, max(len(r[1]) for r in rows))
    measured_w = max(len("measured"), *(len(r[2]) for r in rows))
    lines = [f"  {'':4}  {'check':<{width}}  {'measured':<{measured_w}}  limits"]
    if stopped_at is not None:
        lines.insert(0, f"  stopped at t = {stopped_at:g} s: the checks on the part that ran, none of them a verdict")
        rows = [("  --", *r[1:]) for r in rows]
    for c, (mark, name, measured, limits) in zip(checks, rows):
        parts = textwrap.wrap(name, width) or [""]
        if c.get("no_verdict") and stopped_at is None:  # (its window ran past a fault's end of the run)
            mark = "  --"
        lines.append(f"  {mark}  {parts[0]:<{width}}  {measured:<{measured_w}}  {limits}")
        lines += [f"        {p}" for p in parts[1:]]
        if c.get("no_verdict") and stopped_at is None:
            lines += [f"        no verdict: {n}" for n in textwrap.wrap(c["no_verdict"], 100)]
        if c.get("note"):
            lines += [f"        note: {n}" for n in textwrap.wrap(c["note"], 100)]
    return lines


def verdict_line(summary: dict[str, Any], out: Path) -> str:
    """One line that says it all, printed even with --quiet: PASS or FAIL (or INTERRUPTED), the
    scenario, how many checks passed, the faults, where the results are."""
    checks, faults = summary["checks"], summary["faults"]
    failed = sum(not c["passed"] for c in checks)
    unrecovered = [f for f in faults if not f["recovered"] and f["kind"] != "interrupted"]
    if summary.get("interrupted"):
        verdict, what = "INTERRUPTED", "stopped before its end, no verdict"
    else:
        verdict = "PASS" if summary["passed"] else "FAIL"
        what = f"{len(checks) - failed} of {len(checks)} checks passed" if checks else "no checks"
        if cut := sum(bool(c.get("no_verdict")) for c in checks):
            what += f" ({cut} cut short, no verdict)"
    recovered = sum(bool(f["recovered"]) for f in faults)
    fault_text = (
        f"{len(unrecovered)} fault{'s' if len(unrecovered) != 1 else ''} ({unrecovered[0]['role']} "
        f"{unrecovered[0]['kind']} at t = {unrecovered[0]['time']:.3f} s)"
        if unrecovered
        else "no faults"
        if not recovered
        else ""
    )
    if recovered:
        fault_text += f"{', ' if fault_text else ''}{recovered} recovered fault{'s' if recovered != 1 else ''}"
    return f"{verdict}  {summary['scenario']}: {what}, {fault_text}; results in {out}"


def _print_summary(summary: dict[str, Any], out: Path, *, quiet: bool = False) -> None:
    """The check table, faults and figures; with `quiet` the verdict line alone."""
    from frobot.bridge.cosim import late_ticks_text, lateness

    if not quiet:
        stopped_at = summary["timing"]["sim_time_s"] if summary.get("interrupted") else None
        for line in check_table(summary["checks"], stopped_at=stopped_at):
            print(line)
        for f in summary["faults"]:
            back = " (recovered)" if f["recovered"] else ""
            print(f"  FAULT {f['role']} {f['kind']} at t = {f['time']:.3f} s{back}: {f['detail']}")
        rt = summary.get("realtime_stats")
        if rt:
            misses = ", ".join(f"{role} {n}" for role, n in rt["deadline_misses"].items())
            print(
                f"  real time: jitter p50 {lateness(rt['jitter_p50_ms'])}, p99 {lateness(rt['jitter_p99_ms'])}, "
                f"max {rt['jitter_max_ms']:.1f} ms, {rt['misses_over_5ms']} ticks over 5 ms late; "
                f"deadline misses: {misses or 'none'}"
            )
            overrun = any(f["kind"] == "overrun" for f in summary["faults"])  # (its detail says it)
            if rt["misses_over_5ms"] and not overrun:  # where the late ticks' time went, as far as known
                print(f"  {late_ticks_text(rt)}")
            sched = {r: h.get("scheduling", "unknown") for r, h in summary.get("hosts", {}).items()}
            if len(set(sched.values())) == 1:
                print(f"  scheduling: {next(iter(sched.values()))}, all")
            elif sched:
                print("  scheduling: " + ", ".join(f"{r} {v}" for r, v in sched.items()))
        timing = summary["timing"]
        rtf = timing.get("real_time_factor")
        speed = f" ({rtf:.1f}x real time)" if rtf is not None else ""
        print(
            f"  {timing['sim_time_s']:g} s simulated in {timing['wall_time_s']:.2f} s{speed}, "
            f"{summary.get('rejected_total', 0)} messages rejected"
        )
    print(verdict_line(summary, out), flush=True)


def _load(args: argparse.Namespace):
    from frobot.bridge.scenario import load

    return load(args.scenario, args.set or [])


def _run_id(text: str) -> str:
    """--run-id: one chunk of the Zenoh key space (frobot/<run-id>/...) that fits the wire's
    32-byte run id field."""
    import re

    from frobot.bridge.scenario_yaml import short_repr
    from frobot.controllers.protocol import RUN_ID_BYTES

    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_-]*", text, re.ASCII) or len(text) > RUN_ID_BYTES:
        raise argparse.ArgumentTypeError(
            f"an identifier of at most {RUN_ID_BYTES} characters (ASCII letters, "
            f"digits, _ and -, starting with a letter or digit), got {short_repr(text)}"
        )
    return text


def _seconds(text: str) -> float:
    """--wait: a positive, finite number of seconds (argparse names the option and exits 2)."""
    import math

    try:
        x = float(text)
    except ValueError:
        x = math.nan
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return x


def _priority(text: str) -> int:
    if not text.isdigit() or int(text) > 99:
        raise argparse.ArgumentTypeError(f"a whole number in [0, 99], got {text!r}")
    return int(text)


def _default_out(scenario) -> Path:
    return Path("results") / scenario.name


def _cannot_write(out: Path) -> str | None:
    """Why `out` cannot hold a run's results, or None: said before anything runs, as bad input
    (a read-only or missing file system, a file in its path). Tried by writing a file in it; the
    folders made for that are removed again (a run refused later leaves nothing behind)."""
    import tempfile

    made = [p for p in [out, *out.parents] if not p.exists()]
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as e:
        return f"--out {out}: {e.strerror or e}: expected a folder this process can write in"
    finally:
        for p in made:  # deepest first
            try:
                p.rmdir()
            except OSError:
                pass
    return None


def cmd_run(args: argparse.Namespace) -> int:
    from frobot.bridge.run import check_inproc, run_inproc, run_local, stop_on_sigterm

    scenario = _load(args)
    if args.transport == "inproc" and not args.netns:
        check_inproc(scenario)  # (before the header: a refused run says nothing of running)
    out = Path(args.out) if args.out else _default_out(scenario)
    if why := _cannot_write(out):
        _err(why)
        return EXIT_BAD_INPUT
    if not args.quiet:
        print(
            f"frobot run {scenario.name}: {scenario.duration:g} s, step {scenario.step:g} s, "
            f"transport {args.transport}{', real time' if args.realtime else ''}",
            file=sys.stderr,
        )
    if args.netns:
        from frobot.bridge.run import run_netns

        summary = run_netns(
            Path(args.scenario),
            args.set or [],
            scenario,
            out,
            realtime=args.realtime,
            quiet=args.quiet,
            run_id=args.run_id,
            mcap=not args.no_mcap,
        )
    else:
        runner = run_inproc if args.transport == "inproc" else run_local
        # run_local handles SIGTERM itself; run_inproc leaves the process's signals to its caller
        # (a sweep calls it in threads): here, SIGTERM (and Ctrl-C, also in a background job) end
        # the run as interrupted, its summary and run.mcap written
        with stop_on_sigterm() if runner is run_inproc else nullcontext():
            summary = runner(
                scenario,
                out,
                realtime=args.realtime,
                quiet=args.quiet,
                run_id=args.run_id,
                mcap=not args.no_mcap,
                view=args.view,
            )
    _print_summary(summary, out, quiet=args.quiet)
    return EXIT_OK if summary["passed"] else EXIT_FAILED


def cmd_sweep(args: argparse.Namespace) -> int:
    from frobot.bridge.cluster import ClusterError, check_address
    from frobot.bridge.run import stop_on_sigterm
    from frobot.bridge.sweep import PointError, plan, run_sweep, sweep_folder

    if args.cluster is not None and args.jobs is not None:
        _err("sweep: --jobs (local processes) or --cluster (a Dask cluster), not both")
        return EXIT_BAD_INPUT
    if args.cluster is not None and check_address(args.cluster):
        _err(f"sweep: --cluster {args.cluster}: expected {check_address(args.cluster)}")
        return EXIT_BAD_INPUT
    if args.jobs is not None and args.jobs < 1:
        _err(f"sweep: --jobs {args.jobs}: expected a number of processes, 1 or more")
        return EXIT_BAD_INPUT
    planned = plan(args.scenario, args.set or [], plot=args.plot)  # (every point checked: exit 2 before any runs)
    scenario_name = planned.base.name  # (a --set name=... too)
    out = Path(args.out) if args.out else sweep_folder(scenario_name)
    if why := _cannot_write(out):
        _err(f"sweep: {why}")
        return EXIT_BAD_INPUT
    try:
        with stop_on_sigterm():  # SIGTERM as Ctrl-C: the points done are kept, with their tables
            summary = run_sweep(
                args.scenario,
                args.set or [],
                out,
                jobs=args.jobs or 2,
                cluster=args.cluster,
                quiet=args.quiet,
                point_plots=args.point_plots,
                plot=args.plot,
                planned=planned,
            )
    except ClusterError as e:
        _err(f"sweep: {e}")
        return EXIT_FAILED
    except PointError as e:  # (the tables are written: sweep.json says which points were not run)
        _err(f"sweep: {e}; the points done are in the tables in {out}")
        print(f"FAIL  {scenario_name}: stopped by a point that could not be run; results in {out}")
        return EXIT_FAILED
    if summary["interrupted"]:
        n, total = len(summary["points"]), len(summary["points"]) + len(summary["not_run"])
        print(
            f"INTERRUPTED  {scenario_name}: stopped with {n} of {total} points done, no verdict; "
            f"the tables in {out} hold those ({len(summary['not_run'])} not run: sweep.json's not_run)"
        )
        return EXIT_FAILED
    if not args.quiet:
        t = summary["timing"]
        print(
            f"  {len(summary['points'])} points, {t['sim_time_s']:g} s simulated in {t['wall_time_s']:.1f} s "
            f"on {t['backend']} ({t['sim_s_per_wall_s']:.1f} simulated s per wall s)"
        )
        if summary["cut_short"]:
            n, total = len(summary["cut_short"]), len(summary["points"])
            print(f"  the spread is of {total - n} of {total} points: {n} ended early (sweep.json's cut_short)")
        shown = summary["report"] or [k for k in summary["spread"] if k.startswith("check_")]
        for name, s in summary["spread"].items():
            if name in shown:
                print(
                    f"  {name:28s} mean {s['mean']:<10.4g} std {s['std']:<10.3g} "
                    f"range [{s['min']:.4g}, {s['max']:.4g}]  p5-p95 [{s['p5']:.4g}, {s['p95']:.4g}]"
                )
        tables = "sweep.csv" + (", sweep.parquet" if summary["parquet"] else "")
        print(f"  table {out}/{{{tables}}}, plot {out / 'sweep.png'}")
    passed = sum(p["passed"] for p in summary["points"])  # the verdict line, --quiet too (as frobot run's)
    print(
        f"{'PASS' if summary['passed'] else 'FAIL'}  {scenario_name}: {passed} of "
        f"{len(summary['points'])} points passed; results in {out}"
    )
    return EXIT_OK if summary["passed"] else EXIT_FAILED


def cmd_bridge(args: argparse.Namespace) -> int:
    from frobot.bridge.run import run_bridge

    scenario = _load(args)
    out = Path(args.out) if args.out else _default_out(scenario)
    if why := _cannot_write(out):
        _err(why)
        return EXIT_BAD_INPUT
    conf = _zenoh_config(args, default_listen=[DEFAULT_LISTEN])
    summary = run_bridge(
        scenario,
        out,
        zenoh_config=conf,
        run_id=args.run_id,
        realtime=args.realtime,
        quiet=args.quiet,
        mcap=not args.no_mcap,
        view=args.view,
    )
    _print_summary(summary, out, quiet=args.quiet)
    return EXIT_OK if summary["passed"] else EXIT_FAILED


def cmd_export_ssp(args: argparse.Namespace) -> int:
    from frobot.bridge.ssp import export_ssp

    scenario = _load(args)
    out = export_ssp(scenario, Path(args.out), version=args.ssp_version)
    if not args.quiet:
        fmu = "FroBot-fmi2.fmu (FMI 2.0)" if args.ssp_version == "1.0" else "FroBot.fmu (FMI 3.0)"
        print(f"{out}: SSP {args.ssp_version}, {fmu} with {len(scenario.plant)} parameters of {scenario.name}")
    return EXIT_OK


def _params(assignments: list[str]) -> dict[str, Any]:
    import yaml

    from frobot.bridge.scenario_yaml import UnsafeYaml, safe_load, short_repr

    out = {}
    for a in assignments or []:
        key, sep, value = a.partition("=")
        if not sep or not key:
            raise ValueError(f"--param {short_repr(a)}: expected name=value")
        try:
            out[key] = safe_load(value)
        except (yaml.YAMLError, UnsafeYaml) as e:
            problem = getattr(e, "problem", None) or e
            raise ValueError(f"--param {short_repr(a)}: expected name=value, the value in YAML ({problem})") from None
    return out


def cmd_controller(args: argparse.Namespace) -> int:
    from frobot.controllers.host import HostMismatch, serve
    from frobot.controllers.roles import role
    from frobot.controllers.sdk import implementation

    roles, impls = args.role.split(","), args.impl.split(",")
    try:
        if len(roles) != len(impls) or len(set(roles)) != len(roles):
            raise ValueError(
                f"ROLE {args.role} --impl {args.impl}: one implementation per role, each role once "
                "(e.g. motor,speed --impl pid,fuzzy_pid)"
            )
        classes = {}
        for r, i in zip(roles, impls):
            role(r)  # a KeyError naming the roles
            classes[r] = implementation(r, i)
        params = _params(args.param)
    except (KeyError, ValueError) as e:
        _err(str(e.args[0]))
        return EXIT_BAD_INPUT
    by_role: dict[str, dict[str, Any]] = {r: {} for r in roles}
    for name, value in params.items():  # with several roles: --param ROLE.NAME=VALUE
        owner, dot, pname = name.partition(".")
        if len(roles) > 1 and not (dot and owner in by_role):
            _err(f"--param {name}: with several roles, ROLE.NAME=VALUE (ROLE one of {', '.join(roles)})")
            return EXIT_BAD_INPUT
        by_role[owner if len(roles) > 1 else roles[0]][pname if len(roles) > 1 else name] = value
    try:
        for r, cls in classes.items():
            cls.check_params(by_role[r])  # --param values, before joining
    except (ValueError, TypeError) as e:
        _err(f"--param: {e}")
        return EXIT_BAD_INPUT
    conf = _zenoh_config(args, connect_timeout=args.wait)
    # Ctrl-C ends it (its tokens go: a `left` fault), also when a script started it in the
    # background, which leaves SIGINT ignored
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return serve(
            roles,
            impls,
            run_id=args.run_id,
            zenoh_config=conf,
            params=by_role if len(roles) > 1 else by_role[roles[0]],
            wait=args.wait,
            quiet=args.quiet,
            connect=args.connect,
            stay=args.stay,
            max_priority=args.max_priority,
        )
    except HostMismatch as e:
        _err(f"controller {args.role}: {e}")
        return EXIT_BAD_INPUT


def cmd_router(args: argparse.Namespace) -> int:
    from frobot.bridge.run import run_router

    conf = _zenoh_config(args, mode="router", default_listen=[DEFAULT_LISTEN])
    return run_router(conf, quiet=args.quiet)


def cmd_plant_build(args: argparse.Namespace) -> int:
    from frobot.plant.build import DEFAULT_OUT, BuildError, build_fmus

    try:
        build_fmus(args.out or DEFAULT_OUT, quiet=False)
    except BuildError as e:
        _err(f"plant build: {e}")
        return EXIT_FAILED
    return EXIT_OK


def cmd_plant_params(args: argparse.Namespace) -> int:
    """The FMU's parameters: name, default, unit, range, meaning (plant/variables.py)."""
    from frobot.bridge.plots import limits_text
    from frobot.plant.variables import VARIABLES

    params = [v for v in VARIABLES if v.causality == "parameter"]
    unknown = [n for n in args.names or [] if n not in {v.name for v in params}]
    if unknown:
        _err(f"plant params: {', '.join(unknown)}: not a parameter of the FroBot FMU (frobot plant params lists them)")
        return EXIT_BAD_INPUT
    shown = [v for v in params if not args.names or v.name in args.names]
    print(f"{'name':<20} {'default':>10}  {'unit':<10} {'range':<18} description")
    for v in shown:
        unit = "" if v.unit == "1" else v.unit
        span = limits_text(v.min, v.max) if v.min is not None or v.max is not None else "any"
        if v.type == "Int32":  # (its limits in full: 2147483647, not 2.14748e+09)
            span = f"[{int(v.min)}, {int(v.max)}]" if v.min is not None and v.max is not None else span
            span += ", whole"
        print(f"{v.name:<20} {_shown(v.start):>10}  {unit:<10} {span:<18} {v.description}")
    print("Set one in a scenario under `plant:` or with --set plant.NAME=VALUE; an empty unit is dimensionless.")
    return EXIT_OK


def cmd_bench(args: argparse.Namespace) -> int:
    from frobot.bench.exchange_host import add_exchange_host
    from frobot.bench.figures import run_all

    results = add_exchange_host(run_all(quick=args.quick), quick=args.quick)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return EXIT_OK


def cmd_certs(args: argparse.Namespace) -> int:
    from frobot.bridge.certs import make_set

    try:
        written = make_set(
            args.out,
            router_listen=args.router_listen,
            router_connect=args.router_connect,
            hosts=args.host or [],
            replace=args.force,
        )
    except FileExistsError as e:
        _err(str(e))
        return EXIT_BAD_INPUT
    except RuntimeError as e:
        _err(str(e))
        return EXIT_FAILED
    print(f"certificates and Zenoh configurations in {args.out}:")
    for p in written:
        print(f"  {p}")
    return EXIT_OK


def cmd_schema(args: argparse.Namespace) -> int:
    from frobot.bridge.scenario_schema import json_schema

    text = json.dumps(json_schema(), indent=2) + "\n"
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)  # (as export-ssp's --out)
        Path(args.out).write_text(text)
    else:
        sys.stdout.write(text)
    return EXIT_OK


def _shown(value: Any) -> str:
    """A parameter's value as a scenario writes it."""
    import json

    if isinstance(value, float):
        return f"{value:.6g}"
    return json.dumps(value) if isinstance(value, (bool, dict, list, type(None))) else str(value)


def cmd_list(args: argparse.Namespace) -> int:
    """Every role's ports (unit, range, meaning) and every implementation's parameters (default,
    range with unit, meaning); defaults from the plant model are shown at the plant's defaults."""
    from frobot.controllers.roles import ROLES
    from frobot.controllers.sdk import Controller, available, implementation

    if args.role and args.role not in ROLES:
        _err(f"unknown role {args.role!r} (roles: {', '.join(ROLES)})")
        return EXIT_BAD_INPUT
    for name, r in ROLES.items():
        if args.role and name != args.role:
            continue
        print(f"{name} (period {r.period * 1e3:g} ms): {r.description}")
        for title, ports in (("inputs", r.inputs), ("outputs", r.outputs)):
            print(f"  {title}:")
            for port in ports:
                span = f"[{port.min:g}, {port.max:g}]" if port.max < float("inf") else ""
                size = f" x{port.size}" if port.size > 1 else ""
                print(f"    {port.name + size:<14} {port.unit:<6} {span:<22} {port.description}")
        for impl in available(name):
            try:
                cls = implementation(name, impl)
                defaults = cls.check_params({})
            except (Exception, SystemExit) as e:  # a broken plugin must not hide the others
                print(f"  {impl}: cannot be loaded: {e.args[0] if isinstance(e, KeyError) else e}")
                continue
            doc = (cls.__doc__ or "").strip().splitlines()
            print(f"  {impl}" + (f": {doc[0]}" if doc and cls.__doc__ is not Controller.__doc__ else ""))
            for pname, d in cls.declarations().items():
                value = _shown(defaults[pname]) + (" (plant)" if d.model else "")
                print(f"      {pname:<14} {value:<18} {d.expected():<36} {d.doc}")
        print()
    print("A default marked (plant) comes from the controller's `plant` parameter over the plant's defaults.")
    return EXIT_OK


IP_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")  # address host:port
OTHER_PROTOCOLS = ("unixsock-stream", "unixpipe", "serial", "vsock")


def endpoint(text: str) -> str:
    """A Zenoh endpoint, PROTOCOL/ADDRESS[#...]: checked here so that a typo is exit 2 with what
    was expected, not Zenoh's message with a Rust source path."""
    proto, sep, address = text.partition("/")
    address = address.split("#")[0].split("?")[0]
    expected = f"PROTOCOL/HOST:PORT with PROTOCOL one of {', '.join(IP_PROTOCOLS)} (e.g. tcp/10.0.0.2:7447)"
    if not sep or not address or proto not in IP_PROTOCOLS + OTHER_PROTOCOLS:
        raise argparse.ArgumentTypeError(f"{text!r}: expected {expected}")
    if proto in IP_PROTOCOLS:
        host, colon, port = address.rpartition(":")
        if not colon or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
            raise argparse.ArgumentTypeError(f"{text!r}: expected {expected}, the port 0..65535")
    return text


def tls_endpoint(text: str) -> str:
    """An endpoint of the secured router: TLS, or its mutual authentication is not there."""
    endpoint(text)
    if not text.startswith("tls/"):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a tls/HOST:PORT endpoint (the router's links are TLS)")
    return text


def host_name(text: str) -> str:
    """A host name or address for a certificate's subject alternative names."""
    bare = text.strip("[]")
    if not bare or any(c in bare for c in "/ \t@") or len(bare) > 253:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a host name or an IP address")
    return text


def _network_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--connect",
        action="append",
        type=endpoint,
        metavar="ENDPOINT",
        help="Zenoh endpoint to connect to, e.g. tcp/10.0.0.2:7447 (repeatable)",
    )
    p.add_argument(
        "--listen",
        action="append",
        type=endpoint,
        metavar="ENDPOINT",
        help="Zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447 for every interface (repeatable; "
        f"default: none when connecting, else {DEFAULT_LISTEN} for the bridge and router)",
    )
    p.add_argument("--zenoh-config", metavar="FILE", help="a standard Zenoh JSON5 configuration file")
    p.add_argument(
        "--low-latency",
        action="store_true",
        help="Zenoh's low-latency transport: a fifth faster per exchange, messages under 30 kB "
        "(ours are); `frobot run` uses it. Not for peers that may start before their router",
    )


def _scenario_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--out", help="result folder (default: results/<scenario name>)")
    p.add_argument(
        "--set",
        action="append",
        metavar="PATH=VALUE",
        help="override a scenario field, e.g. --set plant.slope=0.05 (repeatable)",
    )
    p.add_argument("--realtime", action="store_true", help="pace ticks to the wall clock, hold the latest commands")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--no-mcap", action="store_true", help="no run.mcap beside timeseries.csv")
    p.add_argument(
        "--view",
        nargs="?",
        const="127.0.0.1:8765",
        metavar="[HOST:]PORT",
        help="serve the run live as a Foxglove WebSocket (default 127.0.0.1:8765); best with --realtime",
    )


def view_address(text: str | None, *, netns: bool = False) -> str | None:
    """--view [HOST:]PORT as "HOST:PORT" (loopback when no host is given), checked before
    anything runs: a port in 0..65535 (0: any free one) where this process can listen; a port
    already taken is bad input, not a fault an hour into the run. ValueError names the option."""
    if not text:
        return None
    if netns:
        raise ValueError("--view: not with --netns (the bridge's host is not reachable from here)")
    view = text if ":" in text else f"127.0.0.1:{text}"
    host, _, port = view.rpartition(":")
    if not port.isdigit() or not host:
        raise ValueError(f"--view {text!r}: expected [HOST:]PORT, e.g. 127.0.0.1:8765")
    if int(port) > 65535:
        raise ValueError(f"--view {text!r}: expected a port in 0..65535 (0: any free one), got {port}")
    import socket

    try:
        with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            probe.bind((host.strip("[]"), int(port)))
    except (OSError, OverflowError) as e:
        reason = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
        raise ValueError(f"--view {view}: cannot listen there ({reason})") from None
    return view


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="frobot", description="FroBot co-simulation")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("run", help="run a scenario on this machine (embedded Zenoh on loopback)")
    _scenario_options(p)
    p.add_argument(
        "--transport",
        choices=["zenoh", "inproc"],
        default="zenoh",
        help="zenoh: one process per controller (default); inproc: controllers in this process",
    )
    p.add_argument("--run-id", type=_run_id, help="run id (default: scenario name and a random suffix)")
    p.add_argument(
        "--netns",
        action="store_true",
        help="each process on a host of its own (Linux network namespaces; root): link faults are real",
    )
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("sweep", help="run a scenario at many points in parallel (in-process controllers)")
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument(
        "--set",
        action="append",
        metavar="PATH=V1,V2,...",
        help="an axis of the sweep (several values) or an override (one value); repeatable",
    )
    p.add_argument("--jobs", type=int, help="parallel runs in local processes (default 2)")
    p.add_argument(
        "--cluster",
        metavar="ADDRESS",
        help="run the points on a Dask cluster: a scheduler's address (tcp://HOST:8786) or local:N "
        "(a LocalCluster of N worker processes); same results as --jobs",
    )
    p.add_argument(
        "--plot",
        metavar="COLUMN",
        action="append",
        help="draw this column of the table (check_0, a sweep metric, ...) against the parameters (repeatable)",
    )
    p.add_argument(
        "--out", help="result folder (default: results/<scenario name>, plus _sweep unless it ends in sweep)"
    )
    p.add_argument(
        "--point-plots",
        action="store_true",
        help="also draw every point's own plots (slower: plotting a short point costs more than running it)",
    )
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("bridge", help="run only the plant side of a scenario; controllers join over Zenoh")
    _scenario_options(p)
    _network_options(p)
    p.add_argument(
        "--run-id", type=_run_id, default="frobot", help="run id shared with the controllers (default: frobot)"
    )
    p.set_defaults(func=cmd_bridge)

    p = sub.add_parser("controller", help="run controller implementations in one process (a controller host)")
    p.add_argument("role", help="motor, speed, steering or fins; several comma-separated: one process for them")
    p.add_argument("--impl", required=True, help="implementation name (see `frobot list`), one per role")
    p.add_argument("--run-id", type=_run_id, default="frobot", help="run id of the bridge to join (default: frobot)")
    p.add_argument(
        "--param",
        action="append",
        metavar="NAME=VALUE",
        help="override a parameter (repeatable); ROLE.NAME=VALUE with several roles",
    )
    p.add_argument(
        "--wait",
        type=_seconds,
        default=60.0,
        help="seconds to wait for the bridge (default 60; with --stay, between runs as long as it takes)",
    )
    p.add_argument(
        "--stay",
        action="store_true",
        help="when the bridge's run ends, wait for the next bridge on the run id instead of exiting",
    )
    p.add_argument(
        "--max-priority",
        type=_priority,
        default=10,
        metavar="N",
        help="the highest SCHED_FIFO priority a real-time run may give this process, 0-99 (default 10; 0: never)",
    )
    p.add_argument("--quiet", action="store_true")
    _network_options(p)
    p.set_defaults(func=cmd_controller)

    p = sub.add_parser("router", help=f"run a Zenoh router (default listen {DEFAULT_LISTEN}, loopback only)")
    p.add_argument("--quiet", action="store_true")
    _network_options(p)
    p.set_defaults(func=cmd_router)

    p = sub.add_parser("plant", help="the FroBot FMU")
    plant_sub = p.add_subparsers(dest="plant_command", required=True)
    b = plant_sub.add_parser("build", help="build FroBot.fmu (FMI 3.0) and FroBot-fmi2.fmu (FMI 2.0)")
    b.add_argument("--out", help="output folder (default: plant/build)")
    b.set_defaults(func=cmd_plant_build)
    b = plant_sub.add_parser("params", help="the FMU's parameters with default, unit, range and meaning")
    b.add_argument("names", nargs="*", metavar="NAME", help="only these parameters")
    b.set_defaults(func=cmd_plant_params)

    p = sub.add_parser("bench", help="benchmarks, printed side by side")
    p.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    p.add_argument("--quick", action="store_true", help="fewer repetitions")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("certs", help="make a development certificate set (mutual TLS, access control)")
    p.add_argument("--out", required=True, help="folder for the CA, the certificates and the .json5 files")
    p.add_argument(
        "--router-listen",
        type=tls_endpoint,
        default="tls/0.0.0.0:7448",
        help="the router's endpoint (default tls/0.0.0.0:7448)",
    )
    p.add_argument(
        "--router-connect",
        type=tls_endpoint,
        default="tls/localhost:7448",
        help="how the others reach the router (default tls/localhost:7448)",
    )
    p.add_argument(
        "--host",
        action="append",
        type=host_name,
        help="a host name or address the certificates are valid for (repeatable)",
    )
    p.add_argument("--force", action="store_true", help="replace a CA already in --out (its certificates stop working)")
    p.set_defaults(func=cmd_certs)

    p = sub.add_parser("schema", help="the JSON Schema of scenario files (for editors: docs/scenarios.md)")
    p.add_argument("--out", metavar="FILE", help="write it to FILE instead of printing it")
    p.set_defaults(func=cmd_schema)

    p = sub.add_parser("export-ssp", help="the plant and a scenario's plant parameters as an SSP package")
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--out", required=True, metavar="FILE.ssp", help="the package to write")
    p.add_argument(
        "--ssp-version",
        choices=["1.0", "2.0"],
        default="1.0",
        help="1.0: FroBot-fmi2.fmu (FMI 2.0, default); 2.0: FroBot.fmu (FMI 3.0)",
    )
    p.add_argument("--set", action="append", metavar="PATH=VALUE", help="override a scenario field (repeatable)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_export_ssp)

    p = sub.add_parser("list", help="roles, their ports and implementations, with every parameter")
    p.add_argument("role", nargs="?", help="only this role")
    p.set_defaults(func=cmd_list)
    return parser


def main(argv: list[str] | None = None) -> int:
    from frobot.bridge.scenario import ScenarioError
    from frobot.controllers.net import ConfigError

    args = build_parser().parse_args(argv)
    for stream in (sys.stdout, sys.stderr):  # a path the terminal's encoding lacks is escaped, not a crash
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")
    try:  # a crash in native code (the FMU, Zenoh) prints every thread's Python stack
        faulthandler.enable()
    except (AttributeError, ValueError, RuntimeError):  # stderr no file (pytest's capture), or closed (2>&-)
        pass
    exit_with_parent()
    try:
        if hasattr(args, "view"):
            args.view = view_address(args.view, netns=getattr(args, "netns", False))
    except ValueError as e:
        _err(str(e))
        return EXIT_BAD_INPUT
    try:
        return args.func(args)
    except ScenarioError as e:
        _err(str(e))
        return EXIT_BAD_INPUT
    except ConfigError as e:
        _err(str(e))
        return EXIT_BAD_INPUT
    except IsADirectoryError as e:  # a folder where a file is to be written
        _err(f"{e.filename}: {e.strerror}: expected a file's path there (a folder stands in its place)")
        return EXIT_BAD_INPUT
    except (FileExistsError, NotADirectoryError) as e:  # --out and the like
        _err(f"{e.filename}: {e.strerror}: expected a folder to write in (or a file's path for --out FILE)")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        _err("interrupted")
        return EXIT_FAILED
    except BrokenPipeError as e:
        if _reader_gone(sys.stdout):  # `frobot list | head -1`: the reader has what it wanted; quiet, as `ls | head`
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # the exit's flush writes nowhere
            return EXIT_SIGPIPE
        try:  # another pipe (stderr's, a socket's): a fault, said where it still can be
            _err(str(e))
        except OSError:
            pass
        return EXIT_FAILED
    except Exception as e:  # a fault that ended the run: say what, exit 1
        from frobot.bridge.links import StartError
        from frobot.bridge.plant import PlantError

        if isinstance(e, (StartError, PlantError, TimeoutError, ConnectionError)):
            _err(str(e))
            if isinstance(e, StartError) and hasattr(args, "scenario"):  # the verdict line, as for a run
                print(f"FAIL  {Path(args.scenario).stem}: did not start, no results (summary.json says why)")
            return EXIT_FAILED
        if isinstance(e, OSError) and e.strerror:  # a full disk, a folder we may not write in: no bug of ours
            _err(f"{e.filename or 'writing'}: {e.strerror}")
            return EXIT_FAILED
        raise


def _reader_gone(stream) -> bool:
    """True when `stream` is a pipe whose reading end is closed (poll says POLLERR)."""
    try:
        poller = select.poll()
        poller.register(stream.fileno(), select.POLLOUT)
        return any(events & select.POLLERR for _, events in poller.poll(0))
    except (OSError, ValueError, AttributeError):  # no file descriptor (a test's StringIO)
        return False


def console() -> None:
    """The `frobot` command: main(), then out without the interpreter's teardown. Everything a
    command writes is closed when main returns; what is left are Zenoh's Rust threads, and a
    teardown beside them is a known way for a Python extension to crash after the work is done
    (the plant container of a correct run once exited 139 in CI, where is not known: the
    faulthandler now says)."""
    code = main()
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:  # (None: started with it closed, >&-)
                stream.flush()
        except BrokenPipeError:  # a reader that went away before the last of it
            code = EXIT_SIGPIPE if stream is sys.stdout else code
        except OSError:  # a full disk, say: what was written is not all there
            code = EXIT_FAILED if stream is sys.stdout and not code else code
    os._exit(code if isinstance(code, int) else 0)  # (as sys.exit: None is 0)


if __name__ == "__main__":
    console()
