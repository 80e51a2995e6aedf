"""The deadline of controllers that run in the bridge's own process (`--transport inproc`, sweeps).

Over Zenoh a controller silent for `faults.reply_timeout` is a `deadline` fault: the bridge stops
waiting. In the bridge's process nobody waits: the bridge itself is inside the controller's
`step`, and a step that never returns would hang the run (and a sweep's point) for good. So a
thread looks at the running thread's stack four times per limit and, when it has been inside
one call of a controller's step (or reset) for the limit, raises `StepOverran` there, in the
controller's code. In the main thread by a signal (the first real-time one, which a
controller's own `signal.alarm` does not use), whose handler raises it: that also ends a wait
in C (a sleep, a lock). In another thread (a Dask worker's, `frobot sweep --cluster`) by
CPython's asynchronous exception, which takes effect at the thread's next Python instruction:
a loop in Python is cut, a wait in C only once it returns. Nothing is done per tick: the stack
is read from outside. A step stopped in a debugger (pdb, breakpoint()) is left alone: its wait
is the user's.
"""

from __future__ import annotations

import bdb
import ctypes
import signal
import sys
import threading
import time
from types import CodeType, FrameType

WATCH_SIGNAL = getattr(signal, "SIGRTMIN", signal.SIGALRM)


class StepOverran(BaseException):
    """Raised in a controller's step (or reset) that ran past its limit. A BaseException, so
    that a controller's own `except Exception` does not swallow it. (No arguments: CPython's
    asynchronous exception is raised as the class.)"""


class StepWatch:
    """Watch the calls of `callers` (code objects of the link's methods) made in the thread
    that called start(): one that has been in a callee of `callees` (code objects of the
    controllers' methods) for `limit` wall seconds is cut short; `overrun_s` then says how long
    it had been seen there. Started by start(), ended by stop()."""

    def __init__(self, callers: set[CodeType], callees: set[CodeType]):
        self.callers, self.callees = callers, callees
        self.limit = 5.0  # wall s (set_limit)
        self.overrun_s = 0.0
        self._target: FrameType | None = None  # the call to cut short, once overrun (main thread)
        self._stop = False
        self._wake = threading.Event()  # a new limit, or stop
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

    def set_limit(self, seconds: float) -> None:
        """For the calls from now on (the watch looks again at once)."""
        self.limit = seconds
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

    def _in_callee(self, frame: FrameType | None) -> FrameType | None:
        """The caller's frame, when `frame` is inside one of its callees (a controller's code)
        and no debugger traces it."""
        child = None
        while frame is not None:
            if isinstance(getattr(frame.f_trace, "__self__", None), bdb.Bdb):
                return None  # (pdb, ipdb: a user at the prompt)
            if frame.f_code in self.callers:
                return frame if child is not None and child.f_code in self.callees else None
            child, frame = frame, frame.f_back
        return None

    def _watch(self) -> None:
        seen: FrameType | None = None  # (held, so that a new call cannot be the same object)
        since = 0.0
        while True:
            self._wake.wait(self.limit / 4)
            self._wake.clear()
            if self._stop:
                return
            call = self._in_callee(sys._current_frames().get(self._watched))
            now = time.monotonic()
            if call is None or call is not seen:
                seen, since = call, now
                continue
            if now - since >= self.limit:  # (it began before it was first seen: at least this long)
                self.overrun_s = now - since
                if self._by_signal:
                    self._target = call
                    signal.pthread_kill(self._watched, WATCH_SIGNAL)
                else:
                    self._raise_in_watched(call)

    def _raise_in_watched(self, call: FrameType) -> None:
        """StepOverran at the watched thread's next Python instruction; taken back if the call
        has returned meanwhile (the bridge's own code would get it: a crash)."""
        set_async_exc = ctypes.pythonapi.PyThreadState_SetAsyncExc
        set_async_exc(ctypes.c_ulong(self._watched), ctypes.py_object(StepOverran))
        if self._in_callee(sys._current_frames().get(self._watched)) is not call:
            set_async_exc(ctypes.c_ulong(self._watched), None)

    def _interrupt(self, signum: int, frame: FrameType | None) -> None:
        """In the main thread: cut the call short if it is still in the controller's code (it
        may have returned since the watch looked)."""
        target = self._target
        if target is None or self._in_callee(frame) is not target:
            return
        self._target = None
        raise StepOverran
