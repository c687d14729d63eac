"""History buffers: named channels with units, appended every servo cycle and flushed to disk
incrementally (CSV, at most ``flush_every`` rows or ``flush_seconds`` old), so an abort, an
exception or a killed process leaves everything up to the last flush. ``close`` also writes the
whole history as .npz."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["History"]


class History:
    """Channels: name -> (width, unit). Each row is one servo cycle."""

    def __init__(self, channels: dict[str, tuple[int, str]], folder: str | Path | None,
                 servo_period_s: float, flush_seconds: float = 0.1) -> None:
        self.channels = dict(channels)
        self.folder = Path(folder) if folder is not None else None
        self.flush_every = max(1, int(round(flush_seconds / servo_period_s)))
        self._rows: list[np.ndarray] = []
        self._unflushed = 0
        self.events: list[dict] = []
        self._columns = [f"{name}[{i}]" if width > 1 else name
                         for name, (width, _) in self.channels.items() for i in range(width)]
        self._width = len(self._columns)
        if self.folder is not None:
            self.folder.mkdir(parents=True, exist_ok=True)
            units = [unit for _, (width, unit) in self.channels.items() for _ in range(width)]
            header = ",".join(f"{c} ({u})" for c, u in zip(self._columns, units))
            self._csv = (self.folder / "history.csv").open("w")
            self._csv.write(header + "\n")
            self._csv.flush()

    def append(self, **values) -> None:
        """One row; every channel must be given."""
        row = np.empty(self._width)
        i = 0
        for name, (width, _) in self.channels.items():
            row[i:i + width] = values[name]
            i += width
        self._rows.append(row)
        self._unflushed += 1
        if self._unflushed >= self.flush_every:
            self.flush()

    def event(self, kind: str, time_s: float, detail: str) -> None:
        """A stop or other event, kept beside the channels (written at every flush)."""
        self.events.append({"kind": kind, "time_s": time_s, "detail": detail})
        self.flush()

    def flush(self) -> None:
        if self.folder is None:
            self._unflushed = 0
            return
        for row in self._rows[len(self._rows) - self._unflushed:]:
            self._csv.write(",".join(f"{v:.9g}" for v in row) + "\n")
        self._csv.flush()
        self._unflushed = 0
        (self.folder / "events.json").write_text(json.dumps(self.events, indent=1))

    def array(self, name: str) -> np.ndarray:
        """One channel over all rows so far."""
        start = 0
        for channel, (width, _) in self.channels.items():
            if channel == name:
                data = np.array(self._rows)[:, start:start + width] if self._rows else \
                    np.empty((0, width))
                return data[:, 0] if width == 1 else data
            start += width
        raise KeyError(f"no channel {name!r}; channels: {', '.join(self.channels)}")

    def close(self) -> None:
        """Flush, write history.npz and close the CSV."""
        self.flush()
        if self.folder is None:
            return
        self._csv.close()
        arrays = {name: self.array(name) for name in self.channels}
        np.savez(self.folder / "history.npz", **arrays,
                 units=np.array([f"{n}:{u}" for n, (_, u) in self.channels.items()]))
