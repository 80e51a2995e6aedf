"""The sha256 of timeseries.csv for every scenario file, run as `frobot run` runs it (in process
where it can, over Zenoh for the fault scenarios, on namespace hosts for a link cut).

    python tests/record_hashes.py            # rewrite tests/data/timeseries_hashes.json

The file is the reference of test_regression_hashes.py: a refactor must leave it as it is. Only
a change that means to move the numbers (a model or controller change) records it again, and
says so in its commit message.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HASHES = ROOT / "tests" / "data" / "timeseries_hashes.json"
SCENARIOS = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "scenarios").glob("*/*.yaml"))


def run_hash(rel: str) -> str:
    """Run one scenario (its sweep's base point for a sweep file); the hash of its timeseries."""
    from frobot.bridge.run import run_inproc, run_local, run_netns
    from frobot.bridge.scenario import load

    sc = load(ROOT / rel)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        if any(i.action == "cut" for i in sc.faults.inject):
            run_netns(ROOT / rel, [], sc, out, quiet=True)
        elif sc.faults.inject:
            run_local(sc, out, quiet=True)
        else:
            run_inproc(sc, out, quiet=True)
        return hashlib.sha256((out / "timeseries.csv").read_bytes()).hexdigest()


if __name__ == "__main__":
    hashes = {}
    for rel in SCENARIOS:
        hashes[rel] = run_hash(rel)
        print(rel, hashes[rel], file=sys.stderr, flush=True)
    HASHES.write_text(json.dumps(hashes, indent=1) + "\n")
