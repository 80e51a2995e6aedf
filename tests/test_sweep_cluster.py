"""`frobot sweep --cluster` on real Dask processes: a `dask scheduler` and two `dask worker`s on
loopback, each its own process, against `frobot sweep --jobs 2` on the same points.

The same files, byte for byte, whichever runs the points; only what measures the machine may
differ (wall times, process ids, which worker ran a point). A worker killed (SIGKILL) while it
runs a point: the sweep completes, every point once, the same files."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OMEGA = ROOT / "scenarios" / "land" / "omega_in_sweep.yaml"
ROBUST = ROOT / "scenarios" / "land" / "robust_speed_steps.yaml"
DASK = Path(sys.executable).parent / "dask"
MEASURED = {"timing", "pid", "worker"}  # what measures the machine, not the simulation


def frobot(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "frobot.bridge.cli", *args], capture_output=True, text=True, cwd=ROOT, timeout=timeout
    )


class Cluster:
    """A scheduler and workers, each a process, on 127.0.0.1; workers without a nanny, so that
    SIGKILL of a worker's process is the loss of that worker."""

    def __init__(self, tmp: Path, workers: int = 2, preload: list[str] = ()):
        self.file = tmp / "scheduler.json"
        self.logs = tmp
        self.scheduler = self._start(
            "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(self.file)
        )
        deadline = time.monotonic() + 60
        while not self.file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        self.address = json.loads(self.file.read_text())["address"]
        self.workers = [
            self._start(
                "worker",
                "--scheduler-file",
                str(self.file),
                "--nthreads",
                "1",
                "--no-nanny",
                "--no-dashboard",
                "--host",
                "127.0.0.1",
                "--name",
                f"w{i}",
                *(["--preload", preload[i]] if i < len(preload) and preload[i] else []),
                log=f"worker{i}",
            )
            for i in range(workers)
        ]
        from distributed import Client

        self.client = Client(self.address, timeout=30)
        self.client.wait_for_workers(workers, timeout=120)

    def _start(self, *args: str, log: str | None = None) -> subprocess.Popen:
        out = open(self.logs / f"{log or args[0]}.log", "w")
        return subprocess.Popen(
            [str(DASK), *args], stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, cwd=self.logs
        )

    def worker_address(self, i: int) -> str:
        return next(a for a, w in self.client.scheduler_info()["workers"].items() if w["name"] == f"w{i}")

    def close(self) -> None:
        self.client.close()
        for p in self.workers + [self.scheduler]:
            if p.poll() is None:
                p.terminate()
        for p in self.workers + [self.scheduler]:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()


@pytest.fixture
def cluster(tmp_path, fmus):
    logs = tmp_path / "processes"
    logs.mkdir()
    c = Cluster(logs)
    yield c
    c.close()


def _plain(node):
    if isinstance(node, dict):
        return {k: _plain(v) for k, v in node.items() if k not in MEASURED}
    if isinstance(node, list):
        return [_plain(v) for v in node]
    return node


def assert_same_results(a: Path, b: Path) -> list[str]:
    """Every file of sweep folder a is in b with the same bytes; the JSON files the same but for
    the machine's measurements. The relative paths compared."""
    files = sorted(p.relative_to(a).as_posix() for p in a.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(b).as_posix() for p in b.rglob("*") if p.is_file())
    for rel in files:
        x, y = (a / rel).read_bytes(), (b / rel).read_bytes()
        if rel.endswith(".json"):
            assert _plain(json.loads(x)) == _plain(json.loads(y)), rel
        else:
            assert x == y, rel
    return files


SETS = ["--set", "setpoints.omega_in=0.78,1.56,2.34", "--set", "duration=3", "--set", "checks.0.window=[1.5, 3]"]


def test_cluster_writes_the_files_jobs_writes(cluster, tmp_path):
    ref = frobot("sweep", str(OMEGA), *SETS, "--jobs", "2", "--point-plots", "--out", str(tmp_path / "jobs"))
    assert ref.returncode in (0, 1), ref.stderr
    r = frobot(
        "sweep", str(OMEGA), *SETS, "--cluster", cluster.address, "--point-plots", "--out", str(tmp_path / "dask")
    )
    assert r.returncode == ref.returncode, r.stderr
    files = assert_same_results(tmp_path / "jobs", tmp_path / "dask")
    assert {
        "sweep.csv",
        "sweep.parquet",
        "sweep.json",
        "sweep.png",
        "00_omega_in=0.78/timeseries.csv",
        "00_omega_in=0.78/summary.json",
        "00_omega_in=0.78/plots/speed.png",
    } <= set(files)
    s = json.loads((tmp_path / "dask" / "sweep.json").read_text())
    assert s["timing"]["backend"] == f"dask {cluster.address} (2 workers)" and s["timing"]["workers"] == 2
    assert len({d["worker"] for d in s["details"]}) == 2  # both workers ran points
    lines = [ln for ln in r.stderr.splitlines() if "points," in ln]  # the progress, a line per point off a terminal
    assert [ln.split("] ")[1].split(" points")[0] for ln in lines] == ["1/3", "2/3", "3/3"]
    assert all("simulated s per wall s" in ln for ln in lines)
    # positive controls of the comparison: one number of one point, or one JSON field that is not a measurement
    for rel, old, new in (
        ("01_omega_in=1.56/timeseries.csv", b"\n0.5", b"\n0.6"),
        ("02_omega_in=2.34/summary.json", b'"interrupted": false', b'"interrupted": true'),
    ):
        shutil.rmtree(tmp_path / "other", ignore_errors=True)
        shutil.copytree(tmp_path / "dask", tmp_path / "other")
        data = (tmp_path / "other" / rel).read_bytes()
        assert old in data
        (tmp_path / "other" / rel).write_bytes(data.replace(old, new, 1))
        with pytest.raises(AssertionError):
            assert_same_results(tmp_path / "jobs", tmp_path / "other")


def test_a_worker_killed_mid_sweep_loses_nothing_and_counts_nothing_twice(cluster, tmp_path):
    sets = ["--set", "sweep.lhs.n=6"]
    ref = frobot("sweep", str(ROBUST), *sets, "--jobs", "2", "--out", str(tmp_path / "jobs"))
    assert ref.returncode == 0, ref.stdout + ref.stderr
    out = tmp_path / "dask"
    sweep = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "frobot.bridge.cli",
            "sweep",
            str(ROBUST),
            *sets,
            "--cluster",
            cluster.address,
            "--out",
            str(out),
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    victim = cluster.workers[0]
    address = cluster.worker_address(0)
    deadline = time.monotonic() + 300
    running: list[str] = []
    while time.monotonic() < deadline and sweep.poll() is None:
        # kill while it runs a point, after at least one point came back (the sweep is under way)
        running = [str(k) for k in cluster.client.processing().get(address, [])]
        done = [p for p in out.glob("0*") if p.is_dir()] if out.exists() else []
        if running and done:
            break
        time.sleep(0.05)
    assert running and sweep.poll() is None, "the kill never found the worker running a point mid-sweep"
    os.kill(victim.pid, signal.SIGKILL)
    victim.wait(timeout=10)
    stdout, stderr = sweep.communicate(timeout=600)
    assert sweep.returncode == 0, stdout + stderr
    assert_same_results(tmp_path / "jobs", out)
    s = json.loads((out / "sweep.json").read_text())
    assert [d["point"] for d in s["details"]] == sorted({d["point"] for d in s["details"]}) and len(s["details"]) == 6
    assert s["timing"]["sim_time_s"] == pytest.approx(6 * 20)  # every point counted once
    assert stdout.count("  PASS  ") == 6 and stdout.splitlines()[-1].startswith("PASS  robust_speed_steps: 6 of 6")
    survivor = f":{cluster.workers[1].pid}"
    for key in running:  # the points the dead worker was running came back from the other one
        i = int(key.rsplit("-", 1)[1])
        assert s["details"][i]["worker"].endswith(survivor), (key, s["details"][i]["worker"])


def test_bad_cluster_options_exit_2_and_an_absent_scheduler_exit_1(tmp_path):
    r = frobot("sweep", str(OMEGA), *SETS, "--cluster", "nowhere", "--out", str(tmp_path / "a"))
    assert r.returncode == 2 and "--cluster nowhere: expected local:N" in r.stderr
    r = frobot("sweep", str(OMEGA), *SETS, "--cluster", "local:2", "--jobs", "2", "--out", str(tmp_path / "b"))
    assert r.returncode == 2 and "not both" in r.stderr
    r = frobot("sweep", str(OMEGA), *SETS, "--cluster", "tcp://127.0.0.1:9", "--out", str(tmp_path / "c"))
    assert r.returncode == 1 and "no Dask scheduler answered" in r.stderr
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
    r = frobot("sweep", str(OMEGA), *SETS, "--cluster", "local:1", "--out", str(tmp_path / "d"))  # positive control
    assert r.returncode in (0, 1) and (tmp_path / "d" / "sweep.csv").exists(), r.stderr
    assert "on dask local:1 (1 worker)" in r.stdout


def test_a_worker_with_another_fmu_source_is_refused_before_anything_runs(tmp_path, fmus):
    """The second worker's frobot reports another FMU source hash (as a worker with an older
    checkout would): the sweep stops with exit 1 naming it, and writes nothing."""
    other = tmp_path / "other_source.py"
    other.write_text("import frobot.plant.build as b\nb.source_hash = lambda: 'an older model.c'\n")
    logs = tmp_path / "processes"
    logs.mkdir()
    c = Cluster(logs, preload=["", str(other)])
    try:
        r = frobot("sweep", str(OMEGA), *SETS, "--cluster", c.address, "--out", str(tmp_path / "out"))
        assert r.returncode == 1 and "have another frobot or FMU source" in r.stderr, r.stderr
        assert c.worker_address(1) in r.stderr and c.worker_address(0) not in r.stderr
        assert not (tmp_path / "out").exists()
    finally:
        c.close()


def test_compose_sweep_profile_has_a_scheduler_and_workers_on_the_one_image():
    import shutil

    import yaml

    if shutil.which("docker-compose") is None:
        pytest.fail("docker-compose is needed (Debian's package; .ci/run installs it)")
    r = subprocess.run(
        ["docker-compose", "-f", str(ROOT / "docker-compose.yml"), "--profile", "sweep", "config"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "DASK_WORKERS": "3"},
    )
    assert r.returncode == 0, r.stderr
    services = yaml.safe_load(r.stdout)["services"]
    scheduler, worker = services["dask-scheduler"], services["dask-worker"]
    assert scheduler["image"] == worker["image"] == services["plant"]["image"]
    assert scheduler["entrypoint"] == worker["entrypoint"] == ["dask"]
    assert scheduler["command"][0] == "scheduler" and any(p["target"] == 8786 for p in scheduler["ports"])
    assert worker["command"][:2] == ["worker", "tcp://dask-scheduler:8786"]
    assert worker["command"][worker["command"].index("--nthreads") + 1] == "1"
    assert worker["command"][worker["command"].index("--nworkers") + 1] == "3"
    assert scheduler["profiles"] == worker["profiles"] == ["sweep"]  # started only with --profile sweep
