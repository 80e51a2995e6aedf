"""run.mcap written by a process of its own, beside the bridge (`python -m frobot.bridge.mcap_process`).

The tick loop hands it each logged row (the bus as it was at the row, as bytes) and goes on; the
writer turns the rows into run.mcap's messages with McapLog, on another core. The same messages
in the same order as McapLog in the bridge's thread (a test compares them): the writer is given
the rows in the same batches, and the faults as they stand when the bridge would have written
each batch itself. figure8 in-process (85 s) then runs about as fast with run.mcap as with
`--no-mcap`, where in the thread run.mcap cost it a quarter of its speed (docs/performance.md).

The writer runs in a session of its own, so a Ctrl-C or a SIGTERM to the run's process group
does not cut it: it ends when the bridge closes the pipe. When the bridge dies (SIGKILL, a
crash), the pipe closes too and the writer finishes run.mcap with the rows it was given, so the
file stays readable.
"""

from __future__ import annotations

import fcntl
import os
import pickle
import queue
import signal
import struct
import subprocess
import sys
import threading
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

FRAME = struct.Struct("<BQ")  # a message on the pipe: its kind, then its length in bytes
START, ROWS, FAULTS, CLOSE = range(4)
F_SETPIPE_SZ = 1031  # fcntl: Linux's pipe size (a batch of figure8's rows is about 100 kB)
QUEUE_BATCHES = 64  # batches the bridge may be ahead of the writer before it waits for it
STALL_S = 10.0  # a writer that takes no batch for this long is stalled (SIGSTOPped, say): the run ends
CLOSE_TIMEOUT_S = 30.0  # for the writer to write what it was given, once the run is over (it takes ~1 s)


class WriterError(ConnectionError):
    """run.mcap's writer process is gone, stalled, or did not finish the file (said on one line)."""


# the writer's niceness over the bridge's: on a machine of few cores the tick loop and the
# controllers go first
WRITER_NICE = 10
READY = b"R"  # the writer's word on its stdout once it has opened run.mcap


def spawn_writer() -> subprocess.Popen:
    """The writer process, started before it is told what to write (its imports take 0.2-0.3 s
    of a core: the bridge starts it before it waits for its controllers, and it gets ready
    meanwhile). Closing its stdin before McapProcess sends START ends it, writing nothing."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "frobot.bridge.mcap_process"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        start_new_session=True,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1"},  # (numpy's thread pool: nothing to compute in parallel)
    )
    try:
        os.setpriority(os.PRIO_PROCESS, proc.pid, os.getpriority(os.PRIO_PROCESS, 0) + WRITER_NICE)
    except OSError:  # (gone already: its pipe says so later)
        pass
    return proc


def abandon_writer(proc: subprocess.Popen) -> None:
    """A writer spawned for a run that did not start: told nothing, it exits, writing no file
    (killed after a second: it has nothing to finish)."""
    assert proc.stdin is not None and proc.stdout is not None
    try:
        proc.stdin.close()
    except OSError:
        pass
    try:
        proc.wait(1.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    proc.stdout.close()


class McapProcess:
    """The bridge's side: the shape of McapLog (`add(row)` for every logged row, `flush`,
    `close(summary)`), its arguments too (but no live view, which is served from the bridge).
    `writer`: a process from spawn_writer (one is spawned here otherwise)."""

    def __init__(
        self,
        path: Path,
        *,
        scenario,
        bus_values: np.ndarray,
        slices: dict[str, slice],
        plant_outputs: list[str],
        roles: dict[str, Any],
        fmu_inputs: tuple[str, ...] | list[str],
        faults: list[dict[str, Any]],
        batch_rows: int,
        writer: subprocess.Popen | None = None,
    ):
        self.bus, self.faults = bus_values, faults
        self.batch = np.empty((max(1, batch_rows), 1 + len(bus_values)))  # time, then the bus
        self.n = 0
        self.faults_sent: list[dict[str, Any]] = []
        # what McapLog reads of the scenario and the roles, as plain data: the writer imports
        # neither pydantic nor the controllers, so it starts in a fraction of a second
        config = {
            "path": str(path),
            "scenario": SimpleNamespace(
                name=scenario.name,
                path=str(scenario.path),
                raw=scenario.raw,
                setpoints=list(scenario.setpoints),
                plant=dict(scenario.plant),
                duration=scenario.duration,
            ),
            "bus_size": len(bus_values),
            "slices": slices,
            "plant_outputs": list(plant_outputs),
            "roles": {
                n: SimpleNamespace(input_names=list(r.input_names), output_names=list(r.output_names))
                for n, r in roles.items()
            },
            "fmu_inputs": list(fmu_inputs),
            "batch_rows": max(1, batch_rows),
        }
        self.proc: subprocess.Popen | None = writer or spawn_writer()
        assert self.proc.stdin is not None
        self.fd = self.proc.stdin.fileno()
        try:
            fcntl.fcntl(self.fd, F_SETPIPE_SZ, 1 << 20)
        except OSError:  # above /proc/sys/fs/pipe-max-size: the default size works, in smaller writes
            pass
        self.error: str | None = None  # why the writer stopped taking rows
        # a thread writes the pipe (os.write lets the GIL go), so the tick loop does not wait while
        # the writer starts or is behind, unless it is a whole queue behind
        self.queue: queue.Queue[bytes | None] = queue.Queue(QUEUE_BATCHES)
        self.feeder = threading.Thread(target=self._feed, name="frobot-mcap-feeder", daemon=True)
        self.feeder.start()
        self._send(START, pickle.dumps(config))

    def wait_ready(self, timeout: float = STALL_S) -> None:
        """Until the writer has opened run.mcap (at most `timeout` s): the tick loop then does not
        share the machine with its start. A writer that ends or stays silent is not waited for
        longer: the rows it then cannot take say so (WriterError)."""
        if self.proc is None or self.proc.stdout is None:
            return
        import select

        ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
        if ready:
            os.read(self.proc.stdout.fileno(), 1)  # READY, or b"" once it is gone

    def _send(self, kind: int, data: bytes) -> None:
        try:  # (bounded: a stalled writer must not hold the run, or a stop, for ever)
            self.queue.put(FRAME.pack(kind, len(data)) + data, timeout=STALL_S)
        except queue.Full:
            self.error = f"its writer process took no rows for {STALL_S:g} s"
            raise WriterError(f"run.mcap: {self.error}") from None

    def _feed(self) -> None:
        while (frame := self.queue.get()) is not None:
            if self.error is not None:
                continue  # the writer is gone: what comes is dropped (close says so)
            view = memoryview(frame)
            try:
                while view:
                    view = view[os.write(self.fd, view) :]
            except OSError as e:
                self.error = self.error or f"its writer process stopped taking rows ({e.strerror or e})"

    def add(self, row: np.ndarray) -> None:
        """The row at row[0] s, the bus as it is now: kept, and handed over with its batch."""
        b = self.batch[self.n]
        b[0] = row[0]
        b[1:] = self.bus
        self.n += 1
        if self.n == len(self.batch):
            self.flush()

    def flush(self) -> None:
        """The rows kept go to the writer, the faults as they are now before them (when McapLog
        writes a batch, it writes the faults up to each row as they are then)."""
        if self.proc is None or not self.n:
            return
        if self.error is not None:  # as McapLog's own failure would: the run ends, its rows kept
            raise WriterError(f"run.mcap: {self.error}")
        self._send_rows()

    def _send_rows(self) -> None:
        self._send_faults()
        self._send(ROWS, self.batch[: self.n].tobytes())
        self.n = 0

    def _send_faults(self) -> None:
        if self.faults != self.faults_sent:  # (a fault's entry changes after it is recorded too)
            self.faults_sent = [dict(f) for f in self.faults]
            self._send(FAULTS, pickle.dumps(self.faults_sent))

    def close(self, summary: dict[str, Any] | None = None) -> None:
        """The last rows, the faults and the summary to the writer, which finishes run.mcap; wait
        for it, at most CLOSE_TIMEOUT_S. WriterError when run.mcap could not be finished (the
        writer says why on stderr, if it can)."""
        if self.proc is None:
            return
        proc, self.proc = self.proc, None
        try:
            if self.error is None:
                if self.n:
                    self._send_rows()
                self._send_faults()  # (as they are now: the summary's)
                self._send(CLOSE, pickle.dumps(summary))
            self.queue.put(None, timeout=STALL_S)
        except (WriterError, queue.Full):
            pass
        self.feeder.join(0.0 if self.error else CLOSE_TIMEOUT_S)
        if self.feeder.is_alive():  # the writer takes nothing: stopped, or far behind
            self.error = self.error or f"its writer process took over {CLOSE_TIMEOUT_S:g} s"
            proc.kill()  # (its pipe then breaks: the feeder drops what is left, and ends at the None)
            self.queue.put(None)
            self.feeder.join()
        assert proc.stdin is not None
        try:
            proc.stdin.close()
        except OSError:  # (the writer is gone: the pipe's last bytes had nowhere to go)
            pass
        try:
            code = proc.wait(CLOSE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            code = proc.wait()
            self.error = self.error or f"its writer process took over {CLOSE_TIMEOUT_S:g} s to finish"
        if proc.stdout is not None:
            proc.stdout.close()
        if code or self.error:
            raise WriterError(f"run.mcap not finished: {self.error or f'its writer process exited {code}'}")


def _read(stream) -> tuple[int | None, bytes]:
    head = stream.read(FRAME.size)
    if len(head) < FRAME.size:
        return None, b""  # the bridge closed the pipe, or is gone
    kind, n = FRAME.unpack(head)
    data = stream.read(n)
    return (kind, data) if len(data) == n else (None, b"")


def main() -> int:
    """The writer: McapLog fed from stdin until the bridge says CLOSE or its pipe ends."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):  # it ends with the bridge's pipe
        signal.signal(sig, signal.SIG_IGN)
    from frobot.bridge.mcap_log import McapLog

    stream = sys.stdin.buffer
    kind, data = _read(stream)
    if kind != START:
        return 0  # the bridge went before it said what to write
    cfg = pickle.loads(data)
    bus = np.zeros(cfg["bus_size"])
    faults: list[dict[str, Any]] = []
    log = McapLog(
        Path(cfg["path"]),
        scenario=cfg["scenario"],
        bus_values=bus,
        slices=cfg["slices"],
        plant_outputs=cfg["plant_outputs"],
        roles=cfg["roles"],
        fmu_inputs=cfg["fmu_inputs"],
        faults=faults,
        batch_rows=cfg["batch_rows"],
    )
    try:  # (the bridge may not be listening: nothing lost)
        sys.stdout.buffer.write(READY)
        sys.stdout.buffer.flush()
    except OSError:
        pass
    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # nothing more there: no one reads it
    summary = None
    while True:
        kind, data = _read(stream)
        if kind is None or kind == CLOSE:
            summary = pickle.loads(data) if kind == CLOSE else None
            break
        if kind == FAULTS:
            faults[:] = pickle.loads(data)
        elif kind == ROWS:
            for row in np.frombuffer(data).reshape(-1, 1 + cfg["bus_size"]):
                bus[:] = row[1:]
                log.add(row)
            log.flush()  # the bridge's batch, whole: as McapLog in its thread would have written it
    log.close(summary)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except Exception as e:  # said once, plainly; the bridge's close reports the exit code
        print(f"frobot: run.mcap's writer: {type(e).__name__}: {e}", file=sys.stderr, flush=True)
        sys.exit(1)
