"""Real-time scheduling (controllers/scheduling.py): a `--realtime` run puts the bridge's and the
controllers' threads under SCHED_FIFO where the system allows it, says so in summary.json and on
the console, and says why not where it does not."""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from frobot.controllers import scheduling
from frobot.controllers.host import Host
from test_cosim_zenoh import FROBOT, ROOT, frobot, short_scenario


def fifo_allowed(priority: int) -> bool:
    """Whether a process of this user may take SCHED_FIFO at `priority` (asked of a child)."""
    probe = f"import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param({priority}))"
    return subprocess.run([sys.executable, "-c", probe], capture_output=True).returncode == 0


def policies(tids: list[int]) -> set[int]:
    return {os.sched_getscheduler(tid) for tid in tids}


@pytest.fixture
def threads():
    """Three more threads in this process, alive for the test."""
    stop = threading.Event()
    ts = [threading.Thread(target=stop.wait) for _ in range(3)]
    for t in ts:
        t.start()
    yield [t.native_id for t in ts]
    stop.set()
    for t in ts:
        t.join()


def test_raise_priority_takes_every_thread_and_restore_gives_them_back(threads):
    tids = scheduling.threads()
    assert set(threads) <= tids
    assert scheduling.raise_priority(0) == scheduling.NORMAL == scheduling.current()
    assert policies(tids) == {os.SCHED_OTHER} and not scheduling.raised()  # 0: left alone
    said = scheduling.raise_priority(3)
    try:
        if fifo_allowed(3):
            assert said == "SCHED_FIFO 3" == scheduling.current() and scheduling.raised()
            assert policies(tids) == {os.SCHED_FIFO}  # Zenoh's threads are threads like these
            assert {os.sched_getparam(t).sched_priority for t in tids} == {3}
        else:
            assert said.startswith("normal (SCHED_FIFO 3 not permitted: it needs CAP_SYS_NICE")
            assert policies(tids) == {os.SCHED_OTHER}
    finally:
        scheduling.restore()
    assert policies(tids) == {os.SCHED_OTHER} and scheduling.current() == scheduling.NORMAL
    assert not scheduling.raised()


def test_a_refused_thread_leaves_every_thread_as_it_was(threads, monkeypatch):
    """All or nothing: when the system refuses one thread, those raised before it go back (the
    refusal stubbed for the third thread; the first two are raised for real where allowed)."""
    real = os.sched_setscheduler
    calls = []

    def refuse_third(tid, policy, param):
        calls.append((tid, policy))
        if policy == os.SCHED_FIFO and sum(p == os.SCHED_FIFO for _, p in calls) == 3:
            raise PermissionError(1, "Operation not permitted")
        return real(tid, policy, param)

    monkeypatch.setattr(os, "sched_setscheduler", refuse_third)
    said = scheduling.raise_priority(2)
    assert said == (
        "normal (SCHED_FIFO 2 not permitted: it needs CAP_SYS_NICE (root normally has it; a container with "
        "cap_add SYS_NICE) or `ulimit -r 2`)"
    )
    assert policies(scheduling.threads()) == {os.SCHED_OTHER} and not scheduling.raised()
    assert [p for _, p in calls].count(os.SCHED_FIFO) == 3  # two raised for real, then the refusal


CHILD = """
import json, sys, threading
from frobot.controllers import scheduling
ev = threading.Event(); t = threading.Thread(target=ev.wait); t.start()
said = scheduling.raise_priority(int(sys.argv[1]))
during = sorted({scheduling._policy(tid) for tid in scheduling.threads()})
scheduling.restore()
after = sorted({scheduling._policy(tid) for tid in scheduling.threads()})
ev.set(); t.join()
print(json.dumps({"said": said, "during": during, "after": after}))
"""


ROOT_ONLY = "needs root: chrt at any priority, and a CAP_SYS_NICE to drop (CI runs as root)"


@pytest.mark.skipif(os.geteuid() != 0, reason=ROOT_ONLY)
def test_a_process_under_chrt_keeps_its_own_scheduling():
    """What the user gave the process (`chrt`, `chrt -R` too) wins when it is as high, comes
    back after the run when ours was higher, and is what a refusal reports."""

    def child(*prefix: str, priority: int = 10) -> dict:
        r = subprocess.run([*prefix, sys.executable, "-c", CHILD, str(priority)], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout)

    fifo, other = os.SCHED_FIFO, os.SCHED_OTHER
    assert child() == {"said": "SCHED_FIFO 10", "during": [[fifo, 10]], "after": [[other, 0]]}  # the control
    assert child("chrt", "-f", "20") == {"said": "SCHED_FIFO 20", "during": [[fifo, 20]], "after": [[fifo, 20]]}
    assert child("chrt", "-R", "-f", "20")["said"] == "SCHED_FIFO 20"  # reset-on-fork is still FIFO 20
    assert child("chrt", "-f", "5") == {"said": "SCHED_FIFO 10", "during": [[fifo, 10]], "after": [[fifo, 5]]}
    refused = child("chrt", "-f", "5", "setpriv", "--bounding-set=-sys_nice")
    assert refused["said"].startswith("SCHED_FIFO 5 (SCHED_FIFO 10 not permitted: it needs CAP_SYS_NICE")
    assert refused["during"] == refused["after"] == [[fifo, 5]]


def test_raising_again_starts_from_what_the_threads_had_first():
    """A host serving its next real-time run raises again: a lower priority is taken, and a
    thread started between the two runs (it inherited the first priority) goes back to what the
    process had, not to that."""
    if not fifo_allowed(20):
        assert scheduling.raise_priority(20).startswith("normal (SCHED_FIFO 20 not permitted")
        return
    stop = threading.Event()
    try:
        assert scheduling.raise_priority(20) == "SCHED_FIFO 20"
        late = threading.Thread(target=stop.wait)
        late.start()
        assert os.sched_getscheduler(late.native_id) == os.SCHED_FIFO  # inherited
        assert scheduling.raise_priority(5) == "SCHED_FIFO 5"
        assert {os.sched_getparam(t).sched_priority for t in scheduling.threads()} == {5}
    finally:
        scheduling.restore()
    assert policies(scheduling.threads()) == {os.SCHED_OTHER}
    stop.set()
    late.join()


def test_a_host_takes_only_a_priority_that_is_one_and_at_most_its_own_limit(monkeypatch):
    """The priority comes from the bridge's config: anything but a whole number in [0, 99] means
    normal scheduling (said), more than --max-priority is cut to it, and 0 after a real-time
    run gives the threads back."""
    said, done = [], []
    monkeypatch.setattr(scheduling, "raise_priority", lambda p: done.append(p) or f"SCHED_FIFO {p}")
    monkeypatch.setattr(scheduling, "raised", lambda: bool(done) and done[-1] != "restore")
    monkeypatch.setattr(scheduling, "restore", lambda: done.append("restore"))
    monkeypatch.setattr(scheduling, "current", lambda: "normal")
    host = SimpleNamespace(say=said.append, scheduling="normal", max_priority=10)
    for bad in ("10", 10.0, True, 100, -1, None):
        Host._schedule(host, bad)
    assert done == [] and len(said) == 6 and "not a whole number in [0, 99]" in said[0]
    Host._schedule(host, 7)  # the control: a priority that is one
    assert done == [7] and host.scheduling == "SCHED_FIFO 7"
    Host._schedule(host, 0)
    assert done == [7, "restore"] and host.scheduling == "normal"
    Host._schedule(host, 50)
    assert done == [7, "restore", 10] and "above --max-priority 10" in said[-1]
    host.max_priority = 0
    Host._schedule(host, 50)  # 0: never real-time (and the last run's priority given back)
    assert done == [7, "restore", 10, "restore"]


def test_a_realtime_run_says_how_bridge_and_controllers_were_scheduled(tmp_path: Path):
    """Over Zenoh, the bridge and a controller process: SCHED_FIFO 10 in summary.json's hosts and
    on the console where the system allows it, else normal with the reason (as root, shown
    for real by a run without CAP_SYS_NICE); realtime_priority 0 asks for nothing, and neither
    does lockstep."""
    scen = short_scenario(tmp_path, 1.0)

    def run(name: str, *args: str, prefix: tuple[str, ...] = ()) -> tuple[dict, subprocess.CompletedProcess]:
        r = subprocess.run(
            [*prefix, *FROBOT, "run", str(scen), "--out", str(tmp_path / name), *args],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=120,
        )
        summary = json.loads((tmp_path / name / "summary.json").read_text())
        assert summary["timing"]["steps"] == 1000, r.stderr  # whatever the scheduling, the whole run
        return summary["hosts"], r

    refused = "normal (SCHED_FIFO 10 not permitted: it needs CAP_SYS_NICE"
    hosts, r = run("rt", "--realtime")
    if fifo_allowed(10):
        assert hosts["plant"]["scheduling"] == hosts["motor"]["scheduling"] == "SCHED_FIFO 10"
        assert "scheduling: SCHED_FIFO 10, all" in r.stdout, r.stdout
        if os.geteuid() == 0:  # the refusal for real: root without CAP_SYS_NICE (util-linux's setpriv)
            hosts, r = run("refused", "--realtime", prefix=("setpriv", "--bounding-set=-sys_nice"))
    if os.geteuid() == 0 or not fifo_allowed(10):  # (a user with `ulimit -r 10` is never refused)
        assert hosts["plant"]["scheduling"].startswith(refused) and hosts["motor"]["scheduling"].startswith(refused)
        assert f"frobot: real time at {refused}" in r.stderr and "[motor] real time at normal" in r.stderr
    hosts, r = run("inproc", "--realtime", "--transport", "inproc")  # controllers in the bridge's process
    assert hosts["motor"]["scheduling"] == hosts["plant"]["scheduling"]
    assert hosts["plant"]["scheduling"].startswith("SCHED_FIFO 10" if fifo_allowed(10) else "normal (SCHED_FIFO 10")
    assert hosts["plant"]["plant_calls"] == "C"
    hosts, r = run("rt0", "--realtime", "--set", "realtime_priority=0")
    assert hosts["plant"]["scheduling"] == hosts["motor"]["scheduling"] == "normal"
    assert "scheduling: normal, all" in r.stdout
    hosts, _ = run("lock", "--quiet")
    assert "scheduling" not in hosts["plant"] and hosts["motor"]["scheduling"] == "normal"


def test_a_priority_out_of_range_is_a_scenario_error(tmp_path: Path):
    scen = short_scenario(tmp_path, 1.0)
    r = frobot("run", scen, "--out", tmp_path / "x", "--realtime", "--set", "realtime_priority=100")
    assert r.returncode == 2
    assert "realtime_priority" in r.stderr and "a whole number in [0, 99], got 100" in r.stderr
    assert not (tmp_path / "x").exists()


def test_steal_is_read_from_proc_stat_and_a_tick_threads_wait_from_its_schedstat():
    """cpu_steal_s: /proc/stat's steal (field 8 of the cpu line, in clock ticks); a line that is not
    that one is a ValueError, not a figure. run_delay_s: this thread's wait for a CPU. Beside two
    busy processes on its one CPU it waits about two thirds of the time (its CPU time, the
    schedstat field before, would be a third); asleep, it does not wait (the controls)."""
    assert scheduling.steal_of("cpu  10 0 5 100 0 0 0 250 0 0\n", 100) == 2.5
    for bad in ("cpu0 10 0 5 100 0 0 0 250 0 0", "intr 12 0 0", "cpu 1 2"):
        with pytest.raises(ValueError):
            scheduling.steal_of(bad, 100)
    first = scheduling.cpu_steal_s()
    assert first is not None and 0 <= first <= scheduling.cpu_steal_s()  # type: ignore[operator]
    cpu = min(os.sched_getaffinity(0))
    was = os.sched_getaffinity(0)
    before = scheduling.run_delay_s()
    time.sleep(0.2)
    assert scheduling.run_delay_s() - before < 0.05  # type: ignore[operator]  # asleep is not waiting
    spin = f"import os, time\nos.sched_setaffinity(0, {{{cpu}}})\nprint('spinning', flush=True)\n"
    spin += "t = time.perf_counter()\nwhile time.perf_counter() - t < 3: pass"
    busy = [subprocess.Popen([sys.executable, "-c", spin], stdout=subprocess.PIPE, text=True) for _ in range(2)]
    try:
        for b in busy:  # both started and spinning
            assert b.stdout is not None and b.stdout.readline() == "spinning\n"
        os.sched_setaffinity(0, {cpu})  # (this thread only: Linux's affinity is per thread)
        t = time.perf_counter()
        before = scheduling.run_delay_s()
        while time.perf_counter() - t < 0.6:  # runnable all along, one CPU for three
            pass
        waited = scheduling.run_delay_s() - before  # type: ignore[operator]
        elapsed = time.perf_counter() - t
    finally:
        os.sched_setaffinity(0, was)
        for b in busy:
            b.kill()
            b.communicate()
    assert 0.5 * elapsed < waited <= elapsed, (waited, elapsed)


def test_late_ticks_are_said_in_words_with_what_the_system_gave():
    """realtime_stats' late-tick figures on the console and in an overrun: the steal and the wait
    only where the system gave them, never a None (the bench's table prints "-")."""
    from frobot.bench.realtime_land import print_realtime_land
    from frobot.bridge.cosim import late_ticks_text

    rt = {"misses_over_5ms": 12, "misses_woken_late": 9, "cpu_steal_ms": 40.0, "tick_wait_ms": 0.25}
    said = late_ticks_text(rt)
    assert said.startswith("of the 12 ticks over 5 ms late, 9 came of a stall that began while the tick slept")
    assert "the hypervisor took 40 ms" in said and "waited 0.2 ms for a CPU" in said
    said = late_ticks_text({**rt, "cpu_steal_ms": None})
    assert "hypervisor" not in said and "waited 0.2 ms" in said
    said = late_ticks_text({**rt, "cpu_steal_ms": None, "tick_wait_ms": None})
    assert "over the loop" not in said and "None" not in said
    layout = {"jitter_p99_ms": 0.001, "jitter_max_ms": 2.0, "misses_over_5ms": 0, "misses_woken_late": 0}
    layout |= {"deadline_misses": {"motor": 1}, "requests": {"motor": 1000}, "cpu_steal_ms": None, "tick_wait_ms": None}
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        print_realtime_land(
            {
                "duration_s": 1.0,
                "per_role": layout,
                "one_host": layout,
                "load_before": (0, 0, 0),
                "load_after": (0, 0, 0),
            }
        )
    assert "None" not in printed.getvalue() and "- / - ms" in printed.getvalue()
