"""Result files: timeseries.csv written while the run goes, and summary.json. The checks are in
checks.py, the plots in plots.py."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


class TimeseriesWriter:
    """Rows go to `timeseries.csv` in blocks: a block is written and flushed to the OS once it
    holds `flush_rows` rows (one simulated second by default), so a crash of the bridge loses at
    most that. Numbers are written with 17 significant digits: they read back bit for bit.

    For the checks at the end, each block also goes, as float64, to an unlinked file beside the
    CSV, mapped back by `data()`: the bridge's memory stays flat in long runs (kept as arrays,
    the rows grew it by 10 kB per simulated second of figure8, 36 MB an hour, and joining them
    at the end doubled that)."""

    def __init__(self, path: Path, columns: Sequence[str], flush_rows: int):
        self.path = path
        self.columns = list(columns)
        self.block = np.empty((max(1, flush_rows), len(columns)))
        self.line = ",".join(["%.17g"] * len(columns))  # as np.savetxt formats a row, at 0.85 of its cost
        self.n = 0
        self.rows = 0
        self.file = open(path, "wb", buffering=0)
        self.size = self.file.write((",".join(self.columns) + "\n").encode())  # bytes of whole rows
        self.raw = tempfile.TemporaryFile(prefix=".frobot-rows-", dir=path.parent)

    def add(self, row: np.ndarray) -> None:
        self.block[self.n] = row
        self.n += 1
        if self.n == len(self.block):
            self.flush()

    def flush(self) -> None:
        if self.n:
            part = self.block[: self.n]
            line = self.line
            text = "".join([line % row + "\n" for row in map(tuple, part.tolist())])
            self._write_whole(text.encode())
            self.raw.write(part.tobytes())
            self.rows += self.n
            self.n = 0

    def _write_whole(self, data: bytes) -> None:
        """The block in as few write calls as the system takes (one, but for a short write): a
        crash leaves whole rows. A write that fails (a full disk, a file size limit) takes back
        what it wrote of the block, so the file still ends with a whole row."""
        fd, view = self.file.fileno(), memoryview(data)
        try:
            while view:
                view = view[os.write(fd, view) :]
        except OSError:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, self.size)
            raise
        self.size += len(data)

    def data(self) -> np.ndarray:
        """Every row so far, (rows, columns), read-only (mapped from the file, not copied)."""
        self.flush()
        if not self.rows:
            return np.empty((0, len(self.columns)))
        self.raw.flush()
        return np.memmap(self.raw, dtype=np.float64, mode="r", shape=(self.rows, len(self.columns)))

    def close(self) -> None:
        """Closes the CSV; data() still works (the row file goes with the writer)."""
        self.flush()
        self.file.close()


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Atomic: a reader sees the old file or the new one, never half of one."""
    tmp = path.with_suffix(".json.part")
    text = json.dumps(data, indent=2, default=_plain) + "\n"
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except OSError as e:  # (a folder in its place, a full disk): say the file meant, leave no .part
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise type(e)(e.errno, e.strerror, str(path)) from None


def _plain(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")
