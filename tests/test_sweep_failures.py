"""A sweep whose points cannot run or fail: bad input before anything runs, a failed point in the
table beside the others, and the points done kept when the engine loses a worker. Real `frobot
sweep` processes, real worker processes, the real FMU."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FROBOT = [sys.executable, "-m", "frobot.bridge.cli"]
KILL_STOP = ROOT / "scenarios" / "faults" / "kill_stop.yaml"
STRAIGHT = ROOT / "scenarios" / "water" / "straight.yaml"
OMEGA = ROOT / "scenarios" / "land" / "omega_in_sweep.yaml"


def frobot(*args) -> subprocess.CompletedProcess:
    return subprocess.run(FROBOT + [str(a) for a in args], capture_output=True, text=True, cwd=ROOT, timeout=300)


def table(out: Path) -> list[dict[str, str]]:
    with open(out / "sweep.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_a_sweep_of_a_scenario_with_injected_faults_is_bad_input(tmp_path):
    """Its points run in-process, where faults are not injected: exit 2 before any runs, naming
    the field. Before, the worker's error could not be sent back: BrokenProcessPool, blamed on
    the first point, and no table. Without the injections it runs (the control)."""
    sets = ["--set", "duration=3", "--set", "setpoints.omega_in=1.0,1.17", "--quiet"]
    r = frobot("sweep", KILL_STOP, "--jobs", "1", "--out", tmp_path / "bad", *sets)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert "kill_stop.yaml: faults.inject: no injected faults in a sweep (setpoints.omega_in=1.0)" in r.stderr
    assert not (tmp_path / "bad").exists()
    ok = frobot("sweep", KILL_STOP, "--jobs", "1", "--out", tmp_path / "ok", *sets, "--set", "faults.inject=[]")
    assert ok.returncode in (0, 1) and "Traceback" not in ok.stderr, ok.stderr
    assert [row["point"] for row in table(tmp_path / "ok")] == ["00_omega_in=1", "01_omega_in=1.17"]


def test_a_point_that_raises_is_a_failed_row_and_the_others_are_kept(tmp_path):
    """One of three points cannot design its LQR fin controller (no pectoral area: no control
    authority): that row says why, the two others are tabulated as they ran, exit 1. Before, the
    sweep stopped there and wrote no table at all."""
    out = tmp_path / "s"
    r = frobot(
        "sweep", STRAIGHT, "--jobs", "2", "--out", out, "--set", "duration=1", "--set", "checks=[]",
        "--set", "controllers.fins.impl=lqr", "--set", "controllers.fins.params.plant.pectoral_area=0.03,0.02,0",
    )  # fmt: skip
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    rows = table(out)
    assert [(row["point"], row["passed"]) for row in rows] == [
        ("00_pectoral_area=0.03", "True"),
        ("01_pectoral_area=0.02", "True"),
        ("02_pectoral_area=0", "False"),
    ]
    assert rows[0]["v_final"] and not rows[2]["v_final"]  # the points that ran have their metrics
    assert "could not take this run's config: LinAlgError" in rows[2]["error"] and not rows[0]["error"]
    s = json.loads((out / "sweep.json").read_text())
    assert s["passed"] is False and s["not_run"] == [] and "error" not in s
    point = json.loads((out / "02_pectoral_area=0" / "summary.json").read_text())
    assert point["error"].startswith("did not start: controller fins could not take this run's config")
    assert "FAIL  02_pectoral_area=0: StartError: controller fins" in r.stdout
    assert (out / "sweep.png").stat().st_size > 1000


def test_a_worker_killed_mid_sweep_keeps_the_points_done_with_their_tables(tmp_path):
    """SIGKILL of the sweep's worker process while it runs the second point: the engine's
    failure is said (exit 1), and the first point stays in sweep.csv and sweep.json, the others
    named as not run. Before, nothing but the first point's folder was left."""
    out = tmp_path / "s"
    cmd = [*FROBOT, "sweep", str(OMEGA), "--jobs", "1", "--out", str(out), "--quiet", "--set", "duration=150"]
    sweep = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (out / "00_omega_in=0.78" / "summary.json").exists():
        assert sweep.poll() is None and time.monotonic() < deadline, sweep.stderr.read() if sweep.poll() else ""
        time.sleep(0.05)
    time.sleep(0.3)  # the second point under way
    kids = subprocess.run(["ps", "-o", "pid=", "--ppid", str(sweep.pid)], capture_output=True, text=True).stdout
    workers = [p for p in map(int, kids.split()) if b"spawn_main" in Path(f"/proc/{p}/cmdline").read_bytes()]
    assert len(workers) == 1  # (not multiprocessing's resource tracker)
    os.kill(workers[0], signal.SIGKILL)
    _, err = sweep.communicate(timeout=120)
    assert sweep.returncode == 1 and "Traceback" not in err, err
    assert "the points done are in the tables in" in err
    assert [row["point"] for row in table(out)] == ["00_omega_in=0.78"]
    s = json.loads((out / "sweep.json").read_text())
    assert s["passed"] is False and "BrokenProcessPool" in s["error"]
    assert s["not_run"] == ["01_omega_in=1.17", "02_omega_in=1.56", "03_omega_in=1.95", "04_omega_in=2.34"]


def test_a_point_a_fault_ended_early_is_left_out_of_the_spread(tmp_path):
    """Two points of 2 s, 30 V on the legs; in the second the plant diverges (stiff stops, 10 ms
    substeps) at 0.085 s (the currents' square integral, i2t, overflows first; the leg angle
    would at 0.12 s) and the run ends there: its checks are of 0.085 s of data. Its row says how
    far it ran and why; the spread is of the point that ran to its end (before, of both, and the
    table did not say). The first point is the positive control."""
    out = tmp_path / "s"
    r = frobot(
        "sweep", ROOT / "scenarios" / "land" / "constant_swing.yaml", "--jobs", "2", "--out", out,
        "--set", "duration=2", "--set", "plant.max_substep=0.01", "--set", "controllers={}",
        "--set", "setpoints={u_motor_l: 30, u_motor_r: 30}",
        "--set", "checks=[{kind: mean, signal: v, min: -9, max: 9}]", "--set", "plant.k_stop=2000,1e9",
    )  # fmt: skip
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    rows = table(out)
    assert [(row["point"], row["sim_time_s"], row["faults"]) for row in rows][0] == ("00_k_stop=2000", "2.0", "")
    assert float(rows[1]["sim_time_s"]) < 1.0 and rows[1]["faults"].startswith("plant fault at t = 0.085")
    s = json.loads((out / "sweep.json").read_text())
    assert s["cut_short"] == ["01_k_stop=1e+09"] and s["spread"]["check_0"]["n"] == 1
    assert s["spread"]["check_0"]["mean"] == float(rows[0]["check_0"])
    assert "the spread is of 1 of 2 points: 1 ended early" in r.stdout
    assert r.stdout.splitlines()[-1] == f"FAIL  constant_swing: 1 of 2 points passed; results in {out}"


@pytest.mark.parametrize("engine", [["--jobs", "2"], ["--cluster", "local:1"]], ids=["jobs", "dask"])
def test_a_point_whose_controller_hangs_is_a_failed_row_and_the_sweep_goes_on(tmp_path, engine):
    """A user's motor controller (an installed plugin: a dist-info with its entry point, on
    PYTHONPATH) whose step never returns in one point of three: that point is cut short after
    faults.reply_timeout, a `deadline` fault in its row, and the others run to the end, in local
    processes and on a Dask cluster (whose workers run points in threads: no signal there).
    Before, the worker was stuck in that point for good and the sweep never ended."""
    site = tmp_path / "site"
    (site / "stuck_plugin-0.1.dist-info").mkdir(parents=True)
    (site / "stuck_plugin-0.1.dist-info" / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: stuck-plugin\nVersion: 0.1\n"
    )
    (site / "stuck_plugin-0.1.dist-info" / "entry_points.txt").write_text(
        "[frobot.controllers]\nmotor.stuck = stuck_plugin:Stuck\n"
    )
    (site / "stuck_plugin.py").write_text(
        "import time\n"
        "from frobot.controllers.motor import PidMotor\n\n\n"
        "class Stuck(PidMotor):\n"
        "    params = {**PidMotor.params, 'stuck_at': 100.0}\n\n"
        "    def step_vector(self, t, x):\n"
        "        while t >= self.p['stuck_at']:\n"
        "            time.sleep(0.01)  # for ever\n"
        "        return super().step_vector(t, x)\n"
    )
    out = tmp_path / "s"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])}
    cmd = [
        *FROBOT, "sweep", str(OMEGA), *engine, "--out", str(out), "--quiet",
        "--set", "duration=1", "--set", "checks=[]", "--set", "faults.reply_timeout=1",
        "--set", "setpoints.omega_in=1.17", "--set", "controllers.motor.impl=stuck",
        "--set", "controllers.motor.params.stuck_at=100,0.4,100",
    ]  # fmt: skip
    t0 = time.monotonic()
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    assert time.monotonic() - t0 < 120
    rows = table(out)
    assert [(row["point"], row["passed"]) for row in rows] == [
        ("00_stuck_at=100", "True"),
        ("01_stuck_at=0.4", "False"),
        ("02_stuck_at=100", "True"),
    ], rows
    assert rows[1]["faults"] == "motor deadline at t = 0.4 s" and not rows[0]["faults"], rows
    assert float(rows[1]["sim_time_s"]) < 0.5 <= float(rows[0]["sim_time_s"]), rows


def test_the_verdict_line_names_the_scenario_as_the_sets_leave_it(tmp_path):
    """`--set name=...` renames the scenario of every point; the verdict line said the file's
    name all the same (it loaded the file again without the sets). The control: without it,
    the file's own name."""
    sets = [
        "--jobs",
        "1",
        "--quiet",
        "--set",
        "duration=0.5",
        "--set",
        "checks=[]",
        "--set",
        "setpoints.omega_in=1.0,1.2",
    ]
    r = frobot("sweep", OMEGA, "--out", tmp_path / "a", *sets, "--set", "name=renamed")
    assert r.stdout.startswith("PASS  renamed: 2 of 2 points passed"), r.stdout + r.stderr
    r = frobot("sweep", OMEGA, "--out", tmp_path / "b", *sets)
    assert r.stdout.startswith("PASS  omega_in_sweep: 2 of 2 points passed"), r.stdout + r.stderr
