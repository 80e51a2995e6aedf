"""The deadline of controllers that run in the bridge's own process (`--transport inproc`, sweeps).

Over Zenoh a controller silent for `faults.reply_timeout` is a `deadline` fault: the bridge notes
it and, under policy `wait`, waits up to `faults.max_wait` more for the reply. In the bridge's
process nobody waits: the bridge itself is inside the controller's `step`, and a step that never
returns would hang the run (and a sweep's point) for good. So a thread looks at the running
thread's stack four times per limit. A controller call (a step, or its making and reset) seen
for `note_after` seconds is noted (`late`: the link turns it into the same deadline fault once
the step returns); one seen for `cut_after` seconds is cut short: `StepOverran` is raised in the
controller's code. In the main thread by a signal (the first real-time one, which a controller's
own `signal.alarm` does not use), whose handler raises it: that also ends a wait in C (a sleep, a
lock). In another thread (a Dask worker's, `frobot sweep --cluster`) by CPython's asynchronous
exception, which takes effect at the thread's next Python instruction: a loop in Python is cut, a
wait in C only once it returns. A controller that catches StepOverran and goes on is cut again
each look, and after `cut_after` + 1 s more the process ends (nothing else can stop a thread that
swallows every exception). Nothing is done per tick: the stack is read from outside. A step
stopped in a debugger (pdb, breakpoint()) is left alone: its wait is the user's.
"""

from __future__ import annotations

import bdb
import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from types import CodeType, FrameType

WATCH_SIGNAL = getattr(signal, "SIGRTMIN", signal.SIGALRM)
_LAST_WORDS: list[Callable[[], None]] = []  # before_exit's


def before_exit(fn: Callable[[], None]) -> Callable[[], None]:
    """Have `fn` called (from the watch's thread, the run's thread held in a controller) before
    a watch ends the process: the rows taken so far written. Returns what takes it back."""
    _LAST_WORDS.append(fn)
    return lambda: _LAST_WORDS.remove(fn)


class StepOverran(BaseException):
    """Raised in a controller's step (or reset) that ran past its limit. A BaseException, so
    that a controller's own `except Exception` does not swallow it. (No arguments: CPython's
    asynchronous exception is raised as the class.)"""


class StepWatch:
    """Watch the calls of `callers` (code objects of the link's methods) made in the thread
    that called start(), and what they call: a callee in a file of `ours` (the link's own
    helpers) is never cut, any other is a controller's. Started by start(), ended by stop()."""

    def __init__(self, callers: set[CodeType], ours: set[str]):
        self.callers, self.ours = callers, ours
        self.note_after = self.cut_after = 5.0  # wall s (set_limits)
        self.late: tuple[str, float] | None = None  # (role, s seen) of a call past note_after: for the link to take
        self.cut = False  # StepOverran was raised in it
        self._target: FrameType | None = None  # the controller's call to cut short (main thread)
        self._stop = False
        self._wake = threading.Event()  # new limits, or stop
        self._thread: threading.Thread | None = None
        self._previous: object = None

    def start(self) -> None:
        if self._thread is not None:
            return
        self._watched = threading.get_ident()
        self._by_signal = threading.current_thread() is threading.main_thread()
        if self._by_signal:
            self._previous = signal.signal(WATCH_SIGNAL, self._interrupt)
        self._thread = threading.Thread(target=self._watch, name="frobot-step-watch", daemon=True)
        self._thread.start()

    def set_limits(self, note_after: float, cut_after: float) -> None:
        """For the calls from now on (the watch looks again at once); note_after <= cut_after."""
        self.note_after, self.cut_after = note_after, max(note_after, cut_after)
        self.late, self.cut = None, False
        self._wake.set()

    def stop(self) -> None:
        if self._thread is None:
            return
        self._stop = True
        self._wake.set()
        self._thread.join()
        self._thread = None
        if self._by_signal:
            signal.signal(WATCH_SIGNAL, self._previous)  # type: ignore[arg-type]

    def _stepping(self, frame: FrameType | None) -> tuple[FrameType, FrameType] | None:
        """(the link's call, the controller's call in it) when `frame` is inside a controller's
        code that no debugger traces."""
        child = None
        while frame is not None:
            if isinstance(getattr(frame.f_trace, "__self__", None), bdb.Bdb):
                return None  # (pdb, ipdb: a user at the prompt)
            if frame.f_code in self.callers:
                return (frame, child) if child is not None and child.f_code.co_filename not in self.ours else None
            child, frame = frame, frame.f_back
        return None

    def _watch(self) -> None:
        seen: FrameType | None = None  # the controller's call (held: a new call cannot be the same object)
        since = 0.0
        while True:
            self._wake.wait(min(max(self.note_after / 4, 0.01), 60.0))
            self._wake.clear()
            if self._stop:
                return
            got = self._stepping(sys._current_frames().get(self._watched))
            now = time.monotonic()
            if got is None or got[1] is not seen:
                seen, since = (got[1] if got else None), now
                continue
            call, step = got
            seconds = now - since  # (it began before it was first seen: at least this long)
            role = str(call.f_locals.get("role", call.f_locals.get("name")))  # (the link's loop variable)
            if seconds >= self.note_after:
                self.late = (role, seconds)
            if seconds >= 2 * self.cut_after + 1.0 and self.cut:
                print(
                    f"frobot: the {role} controller's step goes on {seconds:.3g} s after it was cut short (it "
                    "catches every exception): the process ends; timeseries.csv has the rows written so far, "
                    "summary.json says incomplete",
                    file=sys.stderr,
                    flush=True,
                )
                for fn in list(_LAST_WORDS):
                    try:
                        fn()
                    except Exception as e:  # (the process ends all the same)
                        print(f"frobot: {type(e).__name__}: {e}", file=sys.stderr, flush=True)
                os._exit(1)
            if seconds >= self.cut_after:
                if self._by_signal:
                    self._target = step
                    signal.pthread_kill(self._watched, WATCH_SIGNAL)
                else:
                    self._raise_in_watched(step)

    def _raise_in_watched(self, step: FrameType) -> None:
        """StepOverran at the watched thread's next Python instruction; taken back if the call
        has returned meanwhile (the bridge's own code would get it: a crash)."""
        set_async_exc = ctypes.pythonapi.PyThreadState_SetAsyncExc
        set_async_exc(ctypes.c_ulong(self._watched), ctypes.py_object(StepOverran))
        got = self._stepping(sys._current_frames().get(self._watched))
        if got is None or got[1] is not step:
            set_async_exc(ctypes.c_ulong(self._watched), None)
        else:
            self.cut = True

    def _interrupt(self, signum: int, frame: FrameType | None) -> None:
        """In the main thread: cut the call short if it is still in the controller's code (it
        may have returned since the watch looked)."""
        target = self._target
        got = self._stepping(frame)
        if target is None or got is None or got[1] is not target:
            return
        self._target = None
        self.cut = True
        raise StepOverran
