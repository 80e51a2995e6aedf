"""`frobot sweep --cluster`: the points as tasks of a Dask distributed cluster.

`local:N` starts a LocalCluster on this machine (N worker processes, one thread each: the FMU is
C behind ctypes, and a point is one sequential loop); anything else is a Dask scheduler's address
(`tcp://HOST:8786`, `tls://...`). The workers need the frobot package installed (the same image
or `pip install`), nothing else: each point's scenario travels as text and its result folder
comes back as bytes, so no shared filesystem is assumed.

Worker loss is Dask's: a point whose worker dies is run again on another worker (up to the
scheduler's `distributed.scheduler.allowed-failures`, 3 by default); the client takes each
point's result once, from its future.
"""

from __future__ import annotations

import re
import secrets
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from distributed import Client, LocalCluster

LOCAL = re.compile(r"local:(\d+)")


class ClusterError(RuntimeError):
    """The cluster could not be reached, or its workers cannot run these points as this client would."""


def check_address(address: str) -> str | None:
    """None when `--cluster` names a cluster, else what was expected."""
    m = LOCAL.fullmatch(address)
    if m:
        return None if int(m.group(1)) >= 1 else "local:N with N >= 1 workers"
    if re.fullmatch(r"(tcp|tls|inproc|ucx|ws|wss)://\S+", address):
        return None
    return "local:N (a LocalCluster of N worker processes) or a scheduler address, e.g. tcp://HOST:8786"


def fingerprint() -> tuple[str, str]:
    """What makes a worker's numbers the client's: the frobot version and the FMU's source hash."""
    from importlib.metadata import version

    from frobot.plant.build import source_hash

    return version("frobot"), source_hash()


def _quiet_at_close() -> None:
    """On a worker of our LocalCluster, before it is closed: its distributed loggers say only
    what is critical (its errors while the points ran were said when they came)."""
    import logging

    for name in ["distributed", *(n for n in logging.root.manager.loggerDict if n.startswith("distributed."))]:
        logging.getLogger(name).setLevel(logging.CRITICAL)


@contextmanager
def _ctrl_c_not_inherited() -> Iterator[None]:
    """SIGINT ignored while our LocalCluster's processes start: they keep it ignored (Python
    takes SIGINT over only where it was not), and the workers they start later too. A terminal's
    Ctrl-C reaches the whole process group; the sweep's own process ends the sweep and closes the
    cluster, and its workers print no KeyboardInterrupt traceback each. A Ctrl-C while the
    cluster starts (a second or two) is not taken. (Outside the main thread signals cannot be
    set: as they are, then.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)


class DaskRunner:
    """Runs calls of one function on a Dask cluster; results in completion order."""

    def __init__(self, address: str, *, connect_timeout: float = 10.0):
        self.address, self.timeout = address, connect_timeout
        self.cluster: LocalCluster | None = None
        self.client: Client | None = None
        # our LocalCluster's points run in here, removed when it closes: a worker that dies in a
        # point (killed, or ended by the cluster's close after a Ctrl-C) cannot remove its
        # point's folder itself (a remote cluster's points: in their machine's temporary folder)
        self.scratch: str | None = None

    def __enter__(self) -> DaskRunner:
        import logging

        from distributed import Client, LocalCluster

        m = LOCAL.fullmatch(self.address)
        try:
            if m:
                with _ctrl_c_not_inherited():
                    self.cluster = LocalCluster(
                        n_workers=int(m.group(1)),
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=None,
                        silence_logs=logging.ERROR,
                    )
                self.client = Client(self.cluster)
                self.scratch = tempfile.mkdtemp(prefix="frobot-sweep-")
            else:
                self.client = Client(self.address, timeout=self.timeout)
        except OSError as e:
            self.__exit__(None, None, None)
            raise ClusterError(f"--cluster {self.address}: no Dask scheduler answered ({e})") from None
        try:
            theirs = self._client.run(fingerprint)
        except Exception as e:  # a worker without frobot cannot even unpickle the call
            self.__exit__(None, None, None)
            raise ClusterError(
                f"--cluster {self.address}: a worker cannot run frobot ({type(e).__name__}: {e})"
            ) from None
        ours = fingerprint()
        differ = sorted(w for w, f in theirs.items() if tuple(f) != ours)
        if differ:
            self.__exit__(None, None, None)
            raise ClusterError(
                f"--cluster {self.address}: workers {', '.join(differ)} have another frobot or FMU "
                f"source than this client (version {ours[0]}, source {ours[1][:12]}); install the same"
            )
        return self

    @property
    def _client(self) -> Client:
        if self.client is None:
            raise RuntimeError("DaskRunner: use it in a with block")
        return self.client

    @property
    def workers(self) -> int:
        return len(self._client.nthreads())

    @property
    def label(self) -> str:
        n = self.workers
        return f"dask {self.address} ({n} worker{'s' if n != 1 else ''})"

    def warm_up(self, call: dict[str, Any]) -> None:
        from frobot.bridge.sweep import warm

        self._client.run(warm, call)  # on every worker

    def map(
        self, fn: Callable[..., dict[str, Any]], calls: list[dict[str, Any]]
    ) -> Iterator[tuple[int, dict[str, Any]]]:
        """(index of the call, its result) as each finishes. A failed call raises PointError."""
        from distributed import as_completed

        from frobot.bridge.sweep import PointError

        token = secrets.token_hex(4)  # several sweeps may share one scheduler
        futures = {
            self._client.submit(fn, key=f"frobot-point-{token}-{i:05d}", pure=False, **kw, scratch=self.scratch): i
            for i, kw in enumerate(calls)
        }
        try:
            for f in as_completed(futures):
                i = futures[f]
                try:
                    result = f.result()
                except Exception as e:  # KilledWorker after too many worker losses, or the point's own error
                    raise PointError(calls[i]["name"], e) from e
                f.release()
                yield i, result
        finally:
            self._client.cancel(list(futures))

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            if self.cluster is not None and exc[0] is None:
                try:  # a worker's heartbeat may race our scheduler's close: an ERROR and a traceback
                    self.client.run(_quiet_at_close)  # on stderr after a sweep that went well
                except Exception:
                    pass
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        if self.scratch is not None:
            shutil.rmtree(self.scratch, ignore_errors=True)
            self.scratch = None
