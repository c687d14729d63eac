"""History buffers (the thesis's post-test data), streamed to disk as the run goes.

Each row is one servo cycle: named channels, each with a width and a unit per column. Rows go
into a preallocated chunk; a full chunk (``rows_per_flush`` rows, 1 s of servo time by
default) is appended to ``history.f64`` (raw little-endian float64 rows, append-only) and the
chunk is reused, so memory stays flat however long the run. ``history.json`` describes the
columns and says whether the history was closed; a run killed without warning leaves every
flushed row readable (:mod:`forcer.organizer.results` reads it and says it is truncated).

Channels computed only for the log (the six-joint tool tip) are ``derived``: filled at flush
time, vectorised over the chunk, from the columns of another channel, never in the Python
servo cycle (the compiled loop, which writes whole rows in place, may fill them itself:
``wrote(n, derived=True)``).

``close`` flushes and marks ``history.json`` complete (with the row count): the stream is the
history, and ``forcer export DIR --csv`` / ``--npz`` convert it (:mod:`forcer.organizer.export`).
Every JSON file is written atomically (a temporary file, then a rename), so a kill never leaves
a half-written one.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forcer.errors import ChannelError, ForcerError

__all__ = ["Channel", "History", "HISTORY_FORMAT", "read_columns", "write_json_atomic"]

HISTORY_FORMAT = "forcer-history-1"
_READ_ROWS = 20_000  # rows per chunk when reading the stream


@dataclass(frozen=True)
class Channel:
    """One logged quantity.

    Attributes:
        name: channel name (``F_int``, ``q``, ...).
        units: one unit per column (``("N", "N", "N", "N m", "N m", "N m")``).
        description: what it is, frame included.
        components: column suffixes (default ``0, 1, ...``; none for a scalar channel).
        derived_from: for a derived channel, the channel its values are computed from.
    """

    name: str
    units: tuple[str, ...]
    description: str = ""
    components: tuple[str, ...] | None = None
    derived_from: str | None = None

    @property
    def width(self) -> int:
        return len(self.units)

    @property
    def columns(self) -> list[str]:
        if self.width == 1 and self.components is None:
            return [self.name]
        parts = self.components or tuple(str(i) for i in range(self.width))
        return [f"{self.name}_{p}" for p in parts]


def read_columns(path: Path, width: int, columns: slice, rows: range) -> np.ndarray:
    """The rows ``rows`` (a range with step >= 1) of the columns ``columns`` of a row stream
    of ``width`` float64 columns, read in chunks (memory: the result plus one chunk, whatever
    the file's size)."""
    step = rows.step
    out = np.empty((len(rows), columns.stop - columns.start))
    per_chunk = max(1, _READ_ROWS // step) * step  # whole steps per chunk
    with Path(path).open("rb") as stream:
        stream.seek(rows.start * width * 8)
        filled = 0
        for first in range(rows.start, rows.stop, per_chunk):
            count = min(per_chunk, rows.stop - first)
            chunk = np.fromfile(stream, dtype="<f8", count=count * width).reshape(-1, width)
            picked = chunk[::step, columns]
            out[filled : filled + len(picked)] = picked
            filled += len(picked)
    return out


def row_range(rows: slice, n: int) -> range:
    """The rows a slice selects out of ``n`` (step >= 1)."""
    selected = range(n)[rows]
    if selected.step < 1:
        raise ForcerError("a history is read forwards: the row step must be >= 1")
    return selected


def write_json_atomic(path: Path, data) -> None:
    """Write JSON to ``path`` through a temporary file and a rename (never half-written)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=1, default=float))
    os.replace(tmp, path)


class History:
    """Rows of channels, streamed in chunks.

    Args:
        channels: the logged channels, in column order.
        folder: where the stream goes; None keeps the rows in memory (short runs in tests).
        rows_per_flush: chunk size in rows.
        derive: for each derived channel, a function of the source channel's (n, width)
            block returning the (n, derived width) block (vectorised).
        meta: extra facts for ``history.json`` (the servo period, ...).
    """

    def __init__(
        self,
        channels: list[Channel],
        folder: str | Path | None,
        rows_per_flush: int,
        derive: dict[str, Callable] | None = None,
        meta: dict | None = None,
    ) -> None:
        self.channels = {c.name: c for c in channels}
        self.folder = Path(folder) if folder is not None else None
        self.rows_per_flush = max(1, int(rows_per_flush))
        self._slices: dict[str, slice] = {}
        start = 0
        for c in channels:
            self._slices[c.name] = slice(start, start + c.width)
            start += c.width
        self.width = start
        self.columns = [col for c in channels for col in c.columns]
        self.units = [u for c in channels for u in c.units]
        self._derive: list[tuple[slice, slice, Callable]] = []
        for name, fn in (derive or {}).items():
            source = self.channels[name].derived_from
            if source is None:
                raise ForcerError(f"a function for channel {name!r}, which is not derived")
            self._derive.append((self._slices[name], self._slices[source], fn))
        missing = [c.name for c in channels if c.derived_from and c.name not in (derive or {})]
        if missing:
            raise ForcerError(f"derived channels without a function: {missing}")
        # a scalar channel is written by index (cheaper than a one-element slice)
        self._logged = [
            self._slices[c.name].start if c.width == 1 else self._slices[c.name]
            for c in channels
            if c.derived_from is None
        ]
        self._chunk = np.zeros((self.rows_per_flush, self.width))
        self._fill = 0
        self._derived_to = 0  # chunk rows whose derived channels are filled
        self.rows = 0  # rows appended so far
        self.events: list[dict] = []
        self.closed = False
        self._memory: list[np.ndarray] = []  # folder None: flushed chunks
        self.meta = dict(meta or {})
        if self.folder is not None:
            self.folder.mkdir(parents=True, exist_ok=True)
            self._stream = (self.folder / "history.f64").open("wb", buffering=0)
            self._write_header(complete=False)
            write_json_atomic(self.folder / "events.json", self.events)

    # -- the servo cycle's side ---------------------------------------------------------------
    def append(self, *values) -> None:
        """One row: the logged (non-derived) channels' values in channel order."""
        row = self._chunk[self._fill]
        for s, v in zip(self._logged, values):
            row[s] = v
        self._fill += 1
        self.rows += 1
        if self._fill == self.rows_per_flush:
            self.flush()

    def rows_buffer(self) -> tuple[np.ndarray, int]:
        """The chunk being filled and its first free row: a compiled loop writes whole rows
        there in place (every logged column), then says how many with :meth:`wrote`."""
        return self._chunk, self._fill

    def column(self, name: str) -> int:
        """The first column of the channel ``name`` in a row."""
        return self._slices[name].start

    def derived_channels(self) -> list[str]:
        """The derived channels (filled at flush time from another channel)."""
        return [name for name, channel in self.channels.items() if channel.derived_from]

    def derive_function(self, name: str):
        """The function that fills the derived channel ``name`` at flush time, or None."""
        return next((fn for target, _, fn in self._derive if target == self._slices[name]), None)

    def wrote(self, n: int, derived: bool = False) -> None:
        """``n`` rows were written into :meth:`rows_buffer` from its free row on;
        ``derived``: with every derived channel filled too (as its function would)."""
        if not 0 <= n <= self.rows_per_flush - self._fill:
            raise ForcerError(
                f"{n} rows do not fit the {self.rows_per_flush - self._fill} "
                "free rows of the history chunk"
            )
        if derived:
            self._fill_derived()  # the rows appended before these
            self._derived_to = self._fill + n
        self._fill += n
        self.rows += n
        if self._fill == self.rows_per_flush:
            self.flush()

    def event(self, kind: str, time_s: float, detail: str) -> None:
        """A stop or other event, kept beside the channels (events.json, rewritten
        atomically)."""
        self.events.append({"kind": kind, "time_s": time_s, "detail": detail})
        self.flush()
        if self.folder is not None:
            write_json_atomic(self.folder / "events.json", self.events)

    def flush(self) -> None:
        """Fill the derived channels of the pending rows and append them to the stream."""
        if self._fill == 0:
            return
        self._fill_derived()
        block = self._chunk[: self._fill]
        if self.folder is None:
            self._memory.append(block.copy())
        else:
            data = np.ascontiguousarray(block, dtype="<f8").data.cast("B")
            while data:  # an unbuffered write may take part of it
                data = data[self._stream.write(data) :]
        self._fill = self._derived_to = 0

    def _fill_derived(self) -> None:
        """The derived channels of the pending rows not filled yet, vectorised."""
        block = self._chunk[self._derived_to : self._fill]
        if len(block):
            for target, source, fn in self._derive:
                block[:, target] = np.reshape(fn(block[:, source]), (len(block), -1))
        self._derived_to = self._fill

    # -- reading back -------------------------------------------------------------------------
    def array(self, name: str, rows: slice = slice(None)) -> np.ndarray:
        """One channel over the rows so far (flushed or not); 1-D for a scalar channel.
        ``rows``: a slice of rows, e.g. ``slice(-1000, None)``."""
        if name not in self._slices:
            raise ChannelError(f"no channel {name!r}; channels: {', '.join(self.channels)}")
        self.flush()
        s = self._slices[name]
        selected = row_range(rows, self.rows)
        if self.folder is None:
            data = (
                np.concatenate([chunk[:, s] for chunk in self._memory])
                if self._memory
                else np.empty((0, s.stop - s.start))
            )
            data = data[selected.start : selected.stop : selected.step]
        else:
            data = read_columns(self.folder / "history.f64", self.width, s, selected)
        return data[:, 0] if data.shape[1] == 1 else data

    # -- the end --------------------------------------------------------------------------------
    def close(self) -> None:
        """Flush and mark the history complete. Closing twice does nothing."""
        if self.closed:
            return
        self.flush()
        self.closed = True
        if self.folder is None:
            return
        self._stream.close()
        self._write_header(complete=True)

    def _write_header(self, complete: bool) -> None:
        assert self.folder is not None  # only a history with a folder has a header
        header = {
            "format": HISTORY_FORMAT,
            "complete": complete,
            "rows": self.rows if complete else None,
            "dtype": "<f8",
            "width": self.width,
            "rows_per_flush": self.rows_per_flush,
            "channels": [
                {
                    "name": c.name,
                    "units": list(c.units),
                    "columns": c.columns,
                    "description": c.description,
                }
                for c in self.channels.values()
            ],
            **self.meta,
        }
        write_json_atomic(self.folder / "history.json", header)
