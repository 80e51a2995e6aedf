"""run.mcap written by a process of its own (bridge/mcap_process.py) for long and real-time runs:
the same file as the bridge's own thread writes, a readable file when the bridge is killed, and
a run that ends when the writer is gone. Real runs, a real writer process, the real FMU."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from frobot.bridge import mcap_log, mcap_process
from frobot.bridge.run import run_inproc, run_local
from frobot.bridge.scenario import load

ROOT = Path(__file__).resolve().parents[1]
FIGURE8 = ROOT / "scenarios" / "land" / "figure8.yaml"
KILL_STOP = ROOT / "scenarios" / "faults" / "kill_stop.yaml"


def contents(path: Path) -> tuple[list, list]:
    """Every message (topic, log time, bytes) in the file's order, and every attachment but
    summary.json (it records the wall clock)."""
    with open(path, "rb") as f:
        messages = [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages(log_time_order=False)]
    with open(path, "rb") as f:
        attached = [(a.name, a.log_time, a.data) for a in make_reader(f).iter_attachments() if a.name != "summary.json"]
    return messages, attached


@pytest.fixture
def writers(monkeypatch) -> list[mcap_process.McapProcess]:
    """The writer processes started (their bridge's side), in order."""
    made: list[mcap_process.McapProcess] = []
    init = mcap_process.McapProcess.__init__

    def recording(self, *a, **kw):
        init(self, *a, **kw)
        made.append(self)

    monkeypatch.setattr(mcap_process.McapProcess, "__init__", recording)
    return made


def test_the_writer_process_writes_what_the_bridges_thread_writes(tmp_path, monkeypatch, writers):
    """kill_stop over Zenoh (a `left` fault in /log, its entry changed after it was recorded),
    once with run.mcap written in the bridge's thread, once by the writer process (as every run
    over a network's is): the same messages in the same order, the same attachments."""
    sc = load(KILL_STOP, ["duration=4"])
    as_shipped = mcap_log.in_process_of_its_own
    monkeypatch.setattr(mcap_log, "in_process_of_its_own", lambda bridge: False)
    thread = run_local(sc, tmp_path / "thread", quiet=True)
    assert not writers  # the control: in the thread
    monkeypatch.setattr(mcap_log, "in_process_of_its_own", as_shipped)
    process = run_local(sc, tmp_path / "process", quiet=True)
    assert len(writers) == 1 and writers[0].proc is None  # a writer did it, and was closed
    assert [f["kind"] for f in thread["faults"]] == [f["kind"] for f in process["faults"]] == ["left"]
    ours, theirs = contents(tmp_path / "process" / "run.mcap"), contents(tmp_path / "thread" / "run.mcap")
    assert ours == theirs
    assert any(t == "/log" and b"fault: motor left" in d for t, _, d in ours[0])
    csv = np.genfromtxt(tmp_path / "process" / "timeseries.csv", delimiter=",", names=True)["time"]
    assert [t for topic, t, _ in ours[0] if topic == "/plant/outputs"] == [round(t * 1e9) for t in csv]


def test_a_long_run_and_a_real_time_run_hand_their_rows_to_the_writer(tmp_path, writers):
    """figure8 over 30 s (3001 rows, over PROCESS_ROWS) in batches of 64; 0.3 s in real time, each row at
    once (the tick hands it over, it does not encode it); a short lockstep run in the thread (the control)."""
    run_inproc(load(FIGURE8, ["duration=0.3", "checks=[]", "plots=[]"]), tmp_path / "short", quiet=True)
    assert not writers
    run_inproc(load(FIGURE8, ["duration=30", "checks=[]", "plots=[]"]), tmp_path / "long", quiet=True)
    run_inproc(load(FIGURE8, ["duration=0.3", "checks=[]", "plots=[]"]), tmp_path / "rt", quiet=True, realtime=True)
    assert [len(w.batch) for w in writers] == [mcap_log.BATCH_ROWS, 1]
    for name, rows in (("long", 3001), ("rt", 31)):
        messages, _ = contents(tmp_path / name / "run.mcap")
        times = [t for topic, t, _ in messages if topic == "/plant/outputs"]
        csv = np.genfromtxt(tmp_path / name / "timeseries.csv", delimiter=",", names=True)["time"]
        assert times == [round(t * 1e9) for t in csv] and len(times) == rows, name


def test_a_sigkilled_run_leaves_a_readable_run_mcap(tmp_path):
    """SIGKILL of `frobot run` in the middle of a long run: the writer sees its pipe end and
    finishes run.mcap with the rows it was given, so the file reads to its end with its index.
    (Written in the bridge's thread, such a file ended in a half chunk: reading its messages
    failed with RecordLengthLimitExceeded.)"""
    out = tmp_path / "k"
    args = ["--set", "duration=400", "--set", "checks=[]", "--set", "plots=[]"]
    run = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "frobot.bridge.cli",
            "run",
            str(FIGURE8),
            "--transport",
            "inproc",
            "--quiet",
            "--out",
            str(out),
            *args,
        ],
        cwd=ROOT,
    )
    csv = out / "timeseries.csv"
    while not (csv.exists() and csv.stat().st_size > 200_000):
        assert run.poll() is None
        time.sleep(0.02)
    run.send_signal(signal.SIGKILL)
    run.wait()
    rows = len(csv.read_text().splitlines()) - 1
    deadline = time.monotonic() + 20
    while True:  # the writer finishes on its own, a moment later
        try:
            with open(out / "run.mcap", "rb") as f:
                reader = make_reader(f)
                assert reader.get_summary() is not None
                times = [m.log_time for _, c, m in reader.iter_messages() if c.topic == "/plant/outputs"]
            break
        except Exception:
            assert time.monotonic() < deadline, "run.mcap not finished 20 s after the kill"
            time.sleep(0.2)
    assert 0 < len(times) and times == [i * 10_000_000 for i in range(len(times))]  # every row to there, in order
    assert rows >= 1000 and len(times) >= 64  # (the rows still queued in the killed bridge are lost with it)


def test_a_writer_that_dies_ends_the_run_with_its_rows_kept(tmp_path, monkeypatch):
    """The writer process killed at the 500th row: the run ends as a crash (the summary says
    run.mcap's writer stopped), timeseries.csv keeps its rows; a run without the kill passes
    (the control)."""
    monkeypatch.setattr(mcap_log, "PROCESS_ROWS", 1)
    sc = load(FIGURE8, ["duration=20", "checks=[]", "plots=[]"])
    assert run_inproc(sc, tmp_path / "ok", quiet=True)["passed"]
    add = mcap_process.McapProcess.add
    count = [0]

    def killing(self, row):
        count[0] += 1
        if count[0] == 500:
            os.kill(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        add(self, row)

    monkeypatch.setattr(mcap_process.McapProcess, "add", killing)
    with pytest.raises(mcap_process.WriterError, match="run.mcap: its writer process stopped taking rows"):
        run_inproc(sc, tmp_path / "killed", quiet=True)
    s = json.loads((tmp_path / "killed" / "summary.json").read_text())
    assert "crashed at t = " in s["error"] and "run.mcap: its writer process stopped taking rows" in s["error"]
    csv = np.genfromtxt(tmp_path / "killed" / "timeseries.csv", delimiter=",", names=True)["time"]
    assert len(csv) >= 500


def test_a_stalled_writer_ends_the_run_instead_of_holding_it(tmp_path, monkeypatch):
    """The writer SIGSTOPped mid-run: once the queue and the pipe are full the tick loop waits
    for it, at most STALL_S (here 1 s), then the run ends as a crash that says so; before, it
    waited for ever, and a Ctrl-C or SIGTERM was only noted (a row was being written)."""
    monkeypatch.setattr(mcap_log, "PROCESS_ROWS", 1)
    monkeypatch.setattr(mcap_process, "STALL_S", 1.0)
    add, count, writers = mcap_process.McapProcess.add, [0], []

    def stopping(self, row):
        count[0] += 1
        if count[0] == 100:
            os.kill(self.proc.pid, signal.SIGSTOP)
            writers.append(self.proc)
        add(self, row)

    monkeypatch.setattr(mcap_process.McapProcess, "add", stopping)
    t0 = time.monotonic()
    try:
        with pytest.raises(mcap_process.WriterError, match="its writer process took no rows for 1 s"):
            run_inproc(load(FIGURE8, ["duration=600", "checks=[]", "plots=[]"]), tmp_path / "s", quiet=True)
    finally:
        for w in writers:
            w.kill()
            w.wait()
    assert time.monotonic() - t0 < 60
    s = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert "its writer process took no rows for 1 s" in s["error"]
    assert len((tmp_path / "s" / "timeseries.csv").read_text().splitlines()) > 4000  # the rows so far kept


def test_a_writer_lost_at_the_end_is_said_and_the_verdict_stands(tmp_path, monkeypatch):
    """The writer killed after the last row, as the bridge finishes: run.mcap is not finished,
    summary.json says so in mcap_error (as a plot that could not be drawn), and the run's
    verdict, from its checks, stands. Before, a traceback, no verdict line, and a summary.json
    that said nothing of it."""
    monkeypatch.setattr(mcap_log, "PROCESS_ROWS", 1)
    close = mcap_process.McapProcess.close

    def killed_first(self, summary=None):
        if summary is not None:
            self.proc.kill()
            self.proc.wait()
        close(self, summary)

    monkeypatch.setattr(mcap_process.McapProcess, "close", killed_first)
    sc = load(FIGURE8, ["duration=2", "plots=[]", "checks=[{kind: final, signal: x, min: 0.1}]"])
    s = run_inproc(sc, tmp_path / "end", quiet=True)
    written = json.loads((tmp_path / "end" / "summary.json").read_text())
    assert written["mcap_error"].startswith("run.mcap not finished: its writer process"), written["mcap_error"]
    assert written["passed"] is s["passed"] is True and written.get("error") is None


def test_the_writer_starts_with_the_controllers_and_ends_unused_when_the_run_does_not_start(tmp_path, monkeypatch):
    """Over Zenoh run.mcap's writer process is spawned before the bridge waits for its
    controllers: when none comes, the run does not start, the writer is told nothing and ends,
    and there is no run.mcap. The control: the same bridge with its controller gets a writer
    that writes run.mcap."""
    import zenoh

    from frobot.bridge import cosim
    from frobot.bridge.links import StartError, ZenohLink
    from frobot.bridge.run import _fmu_for, spawn_controller, stop_processes
    from frobot.controllers import net

    spawned: list[subprocess.Popen] = []

    def recording() -> subprocess.Popen:
        spawned.append(mcap_process.spawn_writer())
        return spawned[-1]

    monkeypatch.setattr(cosim, "spawn_writer", recording)
    swing = ROOT / "scenarios" / "land" / "constant_swing.yaml"
    sc = load(swing, ["duration=0.2", "checks=[]", "plots=[]", "faults.start_timeout=1.0"])
    endpoint = f"tcp/127.0.0.1:{net.free_tcp_port()}"
    with zenoh.open(net.config(listen=[endpoint], low_latency=True)) as session:
        for name, with_controller in (("lonely", False), ("served", True)):
            run_id = f"{name}-{os.getpid()}"
            link = ZenohLink(session, run_id, sc.controllers, sc.step)
            procs = [spawn_controller(sc, ["motor"], run_id, endpoint, True)] if with_controller else []
            try:
                bridge = cosim.Bridge(sc, _fmu_for(sc), link, tmp_path / name, run_id=run_id, quiet=True)
                if with_controller:
                    assert bridge.run()["passed"]
                else:
                    with pytest.raises(StartError):
                        bridge.run()
            finally:
                link.close()
                stop_processes(procs)
            assert spawned[-1].poll() == 0, name  # the writer ended, at once or once the file was done
            assert (tmp_path / name / "run.mcap").exists() == with_controller, name
    assert len(spawned) == 2


def test_a_stop_before_the_first_tick_is_said_and_a_plant_that_fails_ends_the_writer(tmp_path, monkeypatch, writers):
    """A Ctrl-C or SIGTERM while the bridge waits for its writer's READY gives the summary of an
    interrupted run, as a stop during the ticks does; one while the FMU loads (after the
    controllers' start) that of a run that did not start, with no results; an FMU that does not
    load ends the writer at once (it waited for the bridge's exit). The control: the same run,
    not stopped, is not interrupted."""
    from frobot.bridge import cosim

    monkeypatch.setattr(mcap_log, "PROCESS_ROWS", 1)
    sc = load(ROOT / "scenarios" / "land" / "constant_swing.yaml", ["duration=0.2", "checks=[]", "plots=[]"])
    assert run_inproc(sc, tmp_path / "control", quiet=True)["interrupted"] is False

    def stopped(self, timeout: float = 10.0) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(mcap_process.McapProcess, "wait_ready", stopped)
    s = run_inproc(sc, tmp_path / "stopped", quiet=True)
    assert s["interrupted"] is True and s["timing"]["steps"] == 0
    assert json.loads((tmp_path / "stopped" / "summary.json").read_text())["interrupted"] is True
    assert writers[-1].proc is None  # closed: its file finished

    def no_fmu(*args, **kwargs):
        raise RuntimeError("no FMU here")

    monkeypatch.setattr(cosim, "Plant", no_fmu)
    with pytest.raises(RuntimeError, match="no FMU here"):
        run_inproc(sc, tmp_path / "no_fmu", quiet=True)
    assert len(writers) == 3 and writers[-1].proc is None  # closed, not left to the process's exit

    def stopped_while_it_loads(*args, **kwargs):  # (where a Ctrl-C lands after the controllers' start)
        raise KeyboardInterrupt

    monkeypatch.setattr(cosim, "Plant", stopped_while_it_loads)
    with pytest.raises(KeyboardInterrupt):
        run_inproc(sc, tmp_path / "stopped_loading", quiet=True)
    summary = json.loads((tmp_path / "stopped_loading" / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["error"].startswith("did not start: stopped by a signal")
    assert not (tmp_path / "stopped_loading" / "timeseries.csv").exists()  # no run: no results
    assert not (tmp_path / "stopped_loading" / "run.mcap").exists()
    assert len(writers) == 4 and writers[-1].proc is None
