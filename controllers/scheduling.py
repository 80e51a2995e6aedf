"""Real-time scheduling for a `--realtime` run: every thread of this process under SCHED_FIFO.

On a loaded machine the default scheduler lets the bridge's tick and a controller's reply wait
behind any other process; under SCHED_FIFO they run first. Measured on our 2-core VM in 10 s
runs (docs/performance.md): the motor controller's late replies fell to an eighth to a third,
and beside one busy process constant_swing had 13 ticks more than 5 ms late instead of 358
(medians). Linux allows it with CAP_SYS_NICE (root normally has it) or up to `ulimit -r`; where
it is not allowed the run goes on as it was and says so.

Every thread, not only the caller: Zenoh's threads, which receive and send the messages, are
started before the tick loop, and a thread keeps the policy it was started with. What each
thread had before is kept, and `restore()` gives it back: a process started under `chrt` keeps
its own scheduling after the run.
"""

from __future__ import annotations

import os
from pathlib import Path

NORMAL = "normal"

_saved: dict[int, tuple[int, int]] = {}  # thread id -> (policy, priority) before raise_priority


def threads() -> set[int]:
    """The ids of this process's threads (Zenoh's too), from /proc."""
    return {int(p.name) for p in Path("/proc/self/task").iterdir()}


def _policy(tid: int = 0) -> tuple[int, int]:
    """(policy, priority), without the SCHED_RESET_ON_FORK flag (`chrt -R`)."""
    return os.sched_getscheduler(tid) & ~getattr(os, "SCHED_RESET_ON_FORK", 0), os.sched_getparam(tid).sched_priority


def current() -> str:
    """This thread's scheduling: "SCHED_FIFO 10", "SCHED_RR 5" or "normal"."""
    policy, priority = _policy()
    names = {getattr(os, n): n for n in ("SCHED_FIFO", "SCHED_RR") if hasattr(os, n)}
    return f"{names[policy]} {priority}" if policy in names else NORMAL


def raise_priority(priority: int) -> str:
    """Put every thread of this process under SCHED_FIFO at `priority` (1-99), unless this thread
    is already real-time at that priority or above (then nothing changes: the user's `chrt`
    wins). 0: change nothing. Returns what holds now, for the summary: "SCHED_FIFO 10", or what
    this thread has with the reason when it could not be done (all threads then as they were)."""
    if priority <= 0 or not hasattr(os, "SCHED_FIFO"):
        return current() if priority <= 0 else f"{current()} (SCHED_FIFO {priority}: not on this system)"
    restore()  # raised already (a host serving its next run): from what the threads had first
    try:
        before = _policy()
        if before[0] in (os.SCHED_FIFO, os.SCHED_RR) and before[1] >= priority:
            return current()
        first, seen = threads(), set[int]()
        while True:  # again until no new thread appeared meanwhile (Zenoh starts some lazily)
            new = threads() - seen
            if not new:
                break
            for tid in new:
                seen.add(tid)
                try:  # a thread started meanwhile may have inherited the new policy already
                    _saved.setdefault(tid, _policy(tid) if tid in first else before)
                    os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
                except ProcessLookupError:  # a thread that ended meanwhile
                    _saved.pop(tid, None)
    except OSError as e:  # PermissionError, or no /proc: all or nothing
        restore()
        why = "not permitted" if isinstance(e, PermissionError) else f"failed ({e})"
        return (
            f"{current()} (SCHED_FIFO {priority} {why}: it needs CAP_SYS_NICE (root normally has it; a "
            f"container with cap_add SYS_NICE) or `ulimit -r {priority}`)"
        )
    return current()


def raised() -> bool:
    """Whether raise_priority changed this process's threads (and restore() has not yet run)."""
    return bool(_saved)


def restore() -> None:
    """Every thread back to what it had before raise_priority (a thread started since: to what
    the first thread had), e.g. after the tick loop: writing the results and the plots needs no
    priority over the rest of the machine."""
    if not _saved:
        return
    fallback = _saved.get(os.getpid(), next(iter(_saved.values())))
    try:
        for tid in threads():
            policy, priority = _saved.get(tid, fallback)
            try:
                os.sched_setscheduler(tid, policy, os.sched_param(priority))
            except OSError:  # a thread gone, or one that will not go back: the others still do
                pass
    except OSError:
        pass
    _saved.clear()


# --- what the scheduling could not help: the machine's own time, read around the tick loop ------


def cpu_steal_s() -> float | None:
    """CPU time the hypervisor has taken from this (virtual) machine since it booted, s, all its
    CPUs together: /proc/stat's `steal` (Linux; None where it cannot be read). While a CPU's
    steal grows, that CPU runs no thread of this machine, however it is scheduled."""
    try:
        with open("/proc/stat") as f:
            return steal_of(f.readline(), os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError):
        return None


def steal_of(cpu_line: str, ticks_per_s: int) -> float:
    """The steal of /proc/stat's first line ("cpu user nice system idle iowait irq softirq
    steal ..."; in clock ticks), s. ValueError when it is not that line."""
    fields = cpu_line.split()
    if len(fields) < 9 or fields[0] != "cpu":
        raise ValueError(f"not /proc/stat's cpu line: {cpu_line[:60]!r}")
    return int(fields[8]) / ticks_per_s


def run_delay_s() -> float | None:
    """How long the calling thread has waited runnable for a CPU of this machine since it started,
    s: /proc/thread-self/schedstat's second field (Linux; None where there is none). What grows
    it is contention inside the machine (threads of the same or a higher priority), which
    SCHED_FIFO is there to keep from the tick."""
    try:
        with open("/proc/thread-self/schedstat") as f:
            return int(f.read().split()[1]) / 1e9
    except (OSError, ValueError, IndexError):
        return None
