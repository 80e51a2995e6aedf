"""Two checkouts side by side: the exchange, constant_swing, figure8 in-process and real-time
figures of each, alternated round by round in fresh processes, and the median of each figure.

    python -m frobot.bench.versus BEFORE_PYTHON AFTER_PYTHON [ROUNDS] [--only SET,SET] [--json FILE]

Each PYTHON is the interpreter of a checkout's own venv (e.g. a `git worktree` of the old
commit with `make install` run in it), so each side imports its own code. On a 2-core virtual
machine one run's figures move by a third from the next; alternating and taking medians is
what makes a before/after comparison mean something (docs/performance.md).
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
from pathlib import Path
from string import Template
from typing import Any

# what each side runs: one figure set per call, printed as one JSON line (the old code may lack
# a newer keyword, so the call adapts); $names are the sizes
FIGURES = {
    "exchange": (
        "from frobot.bench.exchange_host import exchange_host as e; import json; "
        "r = e($count, 1) if 'repeats' in e.__code__.co_varnames else e($count); "
        "print(json.dumps({k: r[k] / r['raw_rtt_us'] for k in ('1x1', '1x4', '2x2', '4x1')} "
        "| {'raw_rtt_us': r['raw_rtt_us']}))"
    ),
    "swing": (
        "from frobot.bench.exchange_host import swing_ticks; import json; r = swing_ticks($swing_s, 1); "
        "print(json.dumps({'ours_us': r['ours']['tick_us'], 'raw_us': r['raw']['tick_us'], "
        "'ratio': r['ours_over_raw']}))"
    ),
    # issue 19 part 0's figure as `frobot bench` took it up to session 23 (not pinned: an older
    # checkout cannot pin its controller process): the mean exchange of ours over Zenoh
    # (constant_swing, every check, the whole log) against the raw zenoh-python loop's
    "part0": (
        "from frobot.bench.peers import fmpy_zenoh, ours; from frobot.plant.build import ensure_fmus; import json; "
        "r = fmpy_zenoh(ensure_fmus()[0], $swing_s); o = ours($swing_s, 'zenoh'); "
        "print(json.dumps({'raw_us': r['exchange_us'], 'ours_us': o['exchange_us'], "
        "'ratio': o['exchange_us'] / r['exchange_us']}))"
    ),
    "inproc": (
        "from frobot.bench.figures import inproc_paths, FIGURE8; from frobot.plant.build import ensure_fmus; "
        "import json; r = inproc_paths(ensure_fmus()[0], $inproc_s, FIGURE8, 1); "
        "print(json.dumps({k: r[k] for k in ('vectors', 'vectors_no_mcap', 'bare')} | "
        "{'vectors_over_bare': r['vectors'] / r['bare'], 'no_mcap_over_bare': r['vectors_no_mcap'] / r['bare']}))"
    ),
    # `frobot run --realtime` as a user starts it, over Zenoh: constant_swing (one motor
    # controller process) and figure8 (one process per role); how late the ticks were
    "realtime": (
        "import json, subprocess, sys, tempfile; from pathlib import Path; import frobot.bench as b; "
        "land = Path(b.__file__).resolve().parents[1] / 'scenarios' / 'land'; out = {}\n"
        "for name in ('constant_swing', 'figure8'):\n"
        "    with tempfile.TemporaryDirectory() as tmp:\n"
        "        subprocess.run([sys.executable, '-m', 'frobot.bridge.cli', 'run', str(land / (name + '.yaml')), "
        "'--realtime', '--quiet', '--out', tmp, '--set', 'duration=$realtime_s', '--set', 'checks=[]', "
        "'--set', 'plots=[]'], capture_output=True, timeout=$realtime_s + 120)  # exit 1 on late replies\n"
        "        rt = json.loads((Path(tmp) / 'summary.json').read_text())['realtime_stats']\n"
        "    out |= {name + '_over_5ms': rt['misses_over_5ms'], name + '_p99_ms': rt['jitter_p99_ms'], "
        "name + '_max_ms': rt['jitter_max_ms'], name + '_motor_late': rt['deadline_misses']['motor']}\n"
        "print(json.dumps(out))"
    ),
}


def _run(python: str, code: str) -> dict[str, float]:
    out = subprocess.run([python, "-c", code], capture_output=True, text=True, timeout=900, check=False)
    lines = [line for line in out.stdout.splitlines() if line.startswith("{")]
    if out.returncode or not lines:
        raise RuntimeError(f"{python}: exit {out.returncode}: {out.stderr[-400:]}")
    return json.loads(lines[-1])


FULL = {"count": 3000, "swing_s": 5.0, "inproc_s": 10.0, "realtime_s": 10.0}
QUICK = {"count": 200, "swing_s": 0.5, "inproc_s": 1.0, "realtime_s": 0.5}  # for the test: it runs, not what it says


def versus(
    before: str, after: str, rounds: int = 4, sizes: dict[str, float] = FULL, only: list[str] | None = None
) -> dict[str, Any]:
    """{side: {figure set: {figure: median}}}, with every run under "runs". sizes: exchanges
    per layout (count), the simulated seconds of constant_swing, figure8 and the real-time runs.
    only: the figure sets to run (default all)."""
    sets = {name: FIGURES[name] for name in (only or FIGURES)}  # KeyError names an unknown set
    sides = {"before": before, "after": after}
    runs: dict[str, dict[str, list[dict[str, float]]]] = {s: {f: [] for f in sets} for s in sides}
    for i in range(rounds):
        order = list(sides) if i % 2 == 0 else list(reversed(sides))  # neither side always first
        for name, code in sets.items():
            for side in order:
                runs[side][name].append(_run(sides[side], Template(code).substitute(sizes)))
    medians = {
        side: {name: {k: statistics.median(r[k] for r in rs) for k in rs[0]} for name, rs in figs.items()}
        for side, figs in runs.items()
    }
    return {"rounds": rounds, "pythons": sides, "medians": medians, "runs": runs}


def print_versus(r: dict[str, Any]) -> None:
    print(f"median of {r['rounds']} alternating rounds: before | after")
    for name in r["medians"]["before"]:
        for k, before in r["medians"]["before"][name].items():
            after = r["medians"]["after"][name][k]
            print(f"  {name:9s} {k:20s} {before:10.3f} | {after:10.3f}")


if __name__ == "__main__":
    args = sys.argv[1:]
    out = None
    if "--json" in args:
        i = args.index("--json")
        out = Path(args[i + 1])
        del args[i : i + 2]
    only = None
    if "--only" in args:
        i = args.index("--only")
        only = args[i + 1].split(",")
        del args[i : i + 2]
    if len(args) not in (2, 3) or not set(only or ()) <= set(FIGURES):
        sys.exit(__doc__ + f"\nfigure sets: {', '.join(FIGURES)}")
    result = versus(args[0], args[1], int(args[2]) if len(args) == 3 else 4, only=only)
    print_versus(result)
    if out is not None:
        out.write_text(json.dumps(result, indent=1))
