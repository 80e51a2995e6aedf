"""`frobot sweep --jobs` stopped half-way (SIGTERM to it, or Ctrl-C to its whole process group as
a terminal sends it): the points done are kept, with their tables, marked interrupted and without
a verdict; the points running are ended, not waited for, and leave no temporary folder behind;
an earlier sweep's files in the folder do not stay beside them."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OMEGA = ROOT / "scenarios" / "land" / "omega_in_sweep.yaml"  # five points
NAMES = ["00_omega_in=0.78", "01_omega_in=1.17", "02_omega_in=1.56", "03_omega_in=1.95", "04_omega_in=2.34"]


def sweep(out: Path, *sets: str, runner: tuple[str, str] = ("--jobs", "1")) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "frobot.bridge.cli", "sweep", str(OMEGA), *runner, "--out", str(out)]
    return subprocess.Popen(
        cmd + [a for s in sets for a in ("--set", s)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a terminal's job
    )


def stop_after_the_first_point(proc: subprocess.Popen, stop: Callable[[], None]) -> tuple[str, str, float, float]:
    """The sweep's first point awaited (its PASS line), then `stop()`, and the sweep's output:
    (stdout, stderr, seconds to the first point, seconds from the stop to the sweep's end). A
    sweep still running after (a failed assertion, a hang) is killed, its whole group."""
    started = time.monotonic()
    try:
        first = proc.stdout.readline()
        point_s = time.monotonic() - started  # the first point, with the worker's start
        assert first.strip() == f"PASS  {NAMES[0]}", first + proc.stderr.read()
        stopped = time.monotonic()
        stop()
        stdout, stderr = proc.communicate(timeout=120)
        return stdout, stderr, point_s, time.monotonic() - stopped
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def point_folders() -> set[str]:
    return {p.name for p in Path(tempfile.gettempdir()).glob("frobot-point-*")}


def sweep_folders() -> set[str]:
    return {p.name for p in Path(tempfile.gettempdir()).glob("frobot-sweep-*")}


@pytest.mark.parametrize("to_group, signum", [(False, signal.SIGTERM), (True, signal.SIGINT)], ids=["TERM", "Ctrl-C"])
def test_an_interrupted_sweep_keeps_the_points_done_and_says_it_has_no_verdict(tmp_path, to_group, signum):
    before = point_folders()
    out = tmp_path / "cut"
    (out / NAMES[4]).mkdir(parents=True)  # an earlier sweep's, in the same folder: it must not pass for this one's
    (out / NAMES[4] / "summary.json").write_text('{"passed": true}')
    (out / "07_omega_in=9").mkdir()  # one of an earlier sweep of other points (it stayed)
    (out / "07_omega_in=9" / "summary.json").write_text('{"passed": true}')
    for mine in ("2026-12-23_baseline", "99_notes"):  # not a point's name: the user's, kept
        (out / mine).mkdir()
        (out / mine / "summary.json").write_text("{}")
    (out / "sweep.png").write_bytes(b"an earlier plot")
    proc = sweep(out, "duration=600")  # about 8 s a point here: the second is running when the first is done
    stop = (lambda: os.killpg(proc.pid, signum)) if to_group else (lambda: proc.send_signal(signum))
    stdout, stderr, point_s, stopped_s = stop_after_the_first_point(proc, stop)
    assert proc.returncode == 1, stdout + stderr
    assert stdout.startswith("INTERRUPTED  omega_in_sweep: stopped with 1 of 5 points done, no verdict"), stdout
    assert "Traceback" not in stderr, stderr  # neither the sweep's nor a worker's
    assert stopped_s < 0.5 * point_s, (stopped_s, point_s)  # the running point was ended, not waited for
    s = json.loads((out / "sweep.json").read_text())
    assert (s["interrupted"], s["passed"], s["not_run"]) == (True, False, NAMES[1:])
    assert [p["point"] for p in s["points"]] == [d["point"] for d in s["details"]] == NAMES[:1]
    with open(out / "sweep.csv", newline="") as f:
        assert [row["point"] for row in csv.DictReader(f)] == NAMES[:1]
    kept = sorted(p.name for p in out.iterdir() if p.is_dir())
    assert kept == ["00_omega_in=0.78", "2026-12-23_baseline", "99_notes"]  # no half-written point, no earlier one
    assert (out / NAMES[0] / "summary.json").is_file() and (out / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    assert point_folders() <= before  # the ended point's temporary folder went with it


def test_ctrl_c_to_a_local_cluster_sweep_ends_it_without_a_traceback_or_a_folder_left(tmp_path):
    """`--cluster local:1` and a terminal's Ctrl-C, which reaches the Dask nanny and worker
    processes too: the sweep says INTERRUPTED with the point done, and no process of it prints
    a KeyboardInterrupt traceback; no point's temporary folder stays behind, nor the cluster's."""
    before, before_sweeps = point_folders(), sweep_folders()
    out = tmp_path / "cut"
    proc = sweep(out, "duration=600", runner=("--cluster", "local:1"))
    stdout, stderr, _, _ = stop_after_the_first_point(proc, lambda: os.killpg(proc.pid, signal.SIGINT))
    assert proc.returncode == 1, stdout + stderr
    assert stdout.startswith("INTERRUPTED  omega_in_sweep: stopped with 1 of 5 points done, no verdict"), stdout
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    assert [p["point"] for p in json.loads((out / "sweep.json").read_text())["points"]] == NAMES[:1]
    assert point_folders() <= before and sweep_folders() <= before_sweeps


def test_a_sweep_left_to_its_end_is_not_interrupted(tmp_path):
    """The positive control: the same sweep at its own duration (24 s) runs every point and
    gives its verdict."""
    proc = sweep(tmp_path / "whole")
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stdout + stderr
    s = json.loads((tmp_path / "whole" / "sweep.json").read_text())
    assert (s["interrupted"], s["passed"], s["not_run"]) == (False, True, [])
    assert [p["point"] for p in s["points"]] == NAMES and "INTERRUPTED" not in stdout


def test_a_worker_told_to_stop_while_it_reads_its_point_does_not_run_it(tmp_path, monkeypatch):
    """The SIGTERM that ends a worker can land while it reads its next point, before the run
    begins (it ran that point to its end before: a whole point late). Here the signal is sent
    from inside that reading; the positive control reads and runs the same point."""
    from frobot.bridge import sweep as sweep_module

    plan = sweep_module.plan(OMEGA, ["duration=0.05"], [])
    (call,) = sweep_module.point_calls(plan)[:1]
    reading = sweep_module.overridden

    def read_and_be_stopped(*args, **kwargs):
        sc = reading(*args, **kwargs)
        os.kill(os.getpid(), signal.SIGTERM)  # (the handler runs here, between two bytecodes)
        return sc

    previous = signal.signal(signal.SIGTERM, sweep_module._stop_worker)
    try:
        assert sweep_module.run_point(**call)["passed"] in (True, False)  # the control: it runs
        monkeypatch.setattr(sweep_module, "overridden", read_and_be_stopped)
        with pytest.raises(SystemExit, match="interrupted"):
            sweep_module.run_point(**call)
    finally:
        signal.signal(signal.SIGTERM, previous)
        sweep_module._Worker.stopped = sweep_module._Worker.running = False
