"""Real-time scheduling for a `--realtime` run: every thread of this process under SCHED_FIFO.

On a loaded machine the default scheduler lets the bridge's tick and a controller's reply wait
behind any other process; under SCHED_FIFO they run first. Measured on our 2-core VM in 10 s
runs (docs/performance.md): the motor controller's late replies fell to a quarter or a third,
and beside one busy process constant_swing had 13 ticks more than 5 ms late instead of 358
(medians). Linux allows it with CAP_SYS_NICE (root has it) or up to `ulimit -r`; where it is
not allowed the run goes on at normal priority and says so.

Every thread, not only the caller: Zenoh's threads, which receive and send the messages, are
started before the tick loop, and a thread keeps the policy it was started with.
"""

from __future__ import annotations

import os
from pathlib import Path

NORMAL = "normal"


def _threads() -> list[int]:
    return [int(p.name) for p in Path("/proc/self/task").iterdir()]


def current() -> str:
    """This thread's scheduling: "SCHED_FIFO 10", "SCHED_RR 5" or "normal"."""
    policy = os.sched_getscheduler(0)
    names = {getattr(os, n): n for n in ("SCHED_FIFO", "SCHED_RR") if hasattr(os, n)}
    return f"{names[policy]} {os.sched_getparam(0).sched_priority}" if policy in names else NORMAL


def raise_priority(priority: int) -> str:
    """Put every thread of this process under SCHED_FIFO at `priority` (1-99; 0: leave the
    scheduling alone). Returns what holds now, for the summary: "SCHED_FIFO 10", or "normal"
    with the reason when it could not be done (the process is then as it was)."""
    if priority <= 0:
        return current()
    if not hasattr(os, "SCHED_FIFO"):
        return f"{NORMAL} (SCHED_FIFO {priority}: not on this system)"
    done = []
    try:
        for tid in _threads():
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
                done.append(tid)
            except ProcessLookupError:  # a thread that ended meanwhile
                pass
    except PermissionError:
        for tid in done:  # all or nothing: half the threads ahead of the others helps nobody
            _normal(tid)
        return (
            f"{NORMAL} (SCHED_FIFO {priority} not permitted: it needs CAP_SYS_NICE (root has it; a container "
            f"with cap_add SYS_NICE) or `ulimit -r {priority}`)"
        )
    return f"SCHED_FIFO {priority}"


def lower_priority() -> None:
    """Every thread back under the normal scheduler (after the tick loop: writing the results
    and the plots needs no priority over the rest of the machine)."""
    for tid in _threads():
        _normal(tid)


def _normal(tid: int) -> None:
    try:
        os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
    except (ProcessLookupError, PermissionError):
        pass
