"""Progress of a long run on stderr: one line rewritten in place on a terminal, a few plain
lines in a log.

Nothing is shown for the first :attr:`Progress.QUIET_S` seconds of wall time, so short runs
stay silent. Writing never raises: on a closed or broken stream the reporter falls silent.

The last line ends at 100 % or says why the work ended before its total:
:meth:`Progress.close` with a note for a stop, :meth:`Progress.finish` for work done (at
100 %, or "done at 38.4 s simulated of 104.0 allowed" when it needed less than the total);
leaving the ``with`` block finishes it, or notes the interruption or error that left it.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO

__all__ = ["Progress", "format_duration"]


def format_duration(seconds: float) -> str:
    """A wall-clock duration for people: ``"45 s"``, ``"1 m 05 s"``, ``"2 h 03 m"``."""
    s = max(0, round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} m {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} m"


class Progress:
    """Reports how far a run has got, with an estimate of the time left.

    Args:
        total: The amount of work, e.g. the simulated seconds of the run.
        label: What runs, shown first on every line.
        unit: The unit of ``total`` and ``done``.
        what: A word after the unit (``"12.3 / 600.0 s simulated"``); may be empty.
        stream: Where to write; ``None`` means ``sys.stderr`` at construction.
        min_interval_s: The shortest wall time between two writes; ``None`` means
            :attr:`TTY_INTERVAL_S` on a terminal and :attr:`LOG_INTERVAL_S` otherwise.
        clock: The wall clock in seconds (injectable for tests).

    On a terminal the line is rewritten with ``"\\r"``. Elsewhere a line is written when the
    run has advanced :attr:`LOG_STEP` of ``total`` since the last one and at least
    ``min_interval_s`` has passed, or after :attr:`LOG_HEARTBEAT_S` without a line.
    """

    QUIET_S = 2.0
    TTY_INTERVAL_S = 0.1
    LOG_INTERVAL_S = 5.0
    LOG_STEP = 0.1
    LOG_HEARTBEAT_S = 60.0
    BAR_WIDTH = 20

    def __init__(
        self,
        total: float,
        label: str,
        unit: str = "s",
        what: str = "simulated",
        stream: TextIO | None = None,
        min_interval_s: float | None = None,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.total, self.label, self.clock = float(total), label, clock
        self.units = f"{unit} {what}".strip()
        self.stream = sys.stderr if stream is None else stream
        try:
            self.tty = bool(self.stream.isatty())
        except (OSError, ValueError, AttributeError):
            self.tty = False
        if min_interval_s is None:
            min_interval_s = self.TTY_INTERVAL_S if self.tty else self.LOG_INTERVAL_S
        self.min_interval_s = min_interval_s
        self.start = clock()
        self.done = 0.0
        self.shown = False  # anything written yet
        self.closed = False
        self._broken = False
        self._last_write: float | None = None  # wall time of the last write
        self._last_done = 0.0  # ``done`` at the last write
        self._width = 0  # length of the line now on the terminal

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.finish()
        else:  # Ctrl-C, SIGTERM (not an Exception), or an error
            self.close("ended by an error" if issubclass(exc_type, Exception) else "interrupted")

    def _fraction(self, done: float) -> float:
        return min(max(done / self.total, 0.0), 1.0) if self.total > 0 else 1.0

    def _eta(self, elapsed: float) -> str:
        if self.done <= 0 or elapsed <= 0:
            return "ETA ?"
        return "ETA " + format_duration(elapsed * max(self.total - self.done, 0.0) / self.done)

    def _numbers(self) -> tuple[str, str]:
        """``done`` and ``total`` as shown: whole things without decimals."""
        counts = (
            float(self.total).is_integer()
            and float(self.done).is_integer()
            and self.units.split(" ")[0] in ("trials", "steps", "runs")
        )
        return (
            (f"{self.done:.0f}", f"{self.total:.0f}")
            if counts
            else (f"{self.done:.1f}", f"{self.total:.1f}")
        )

    def _status(self) -> str:
        fraction = self._fraction(self.done)
        done, total = self._numbers()
        text = f"{done} / {total} {self.units}, {100 * fraction:.0f} %"
        if not self.tty:
            return f"{self.label}: {text}"
        filled = round(self.BAR_WIDTH * fraction)
        return f"{self.label} [{'#' * filled}{'-' * (self.BAR_WIDTH - filled)}] {text}"

    def _write(self, text: str) -> None:
        if self._broken:
            return
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):  # BrokenPipeError, or a closed file
            self._broken = True

    def _tty_line(self, text: str, end: str = "") -> None:
        pad = " " * max(self._width - len(text), 0)
        self._width = len(text)
        self._write(f"\r{text}{pad}{end}")

    def update(self, done: float, total: float | None = None) -> None:
        """Records that ``done`` of ``total`` is finished and writes if it is time to.

        Args:
            done: The work finished so far, in the units of ``total``.
            total: A new total, when the work turns out longer or shorter than first said.
        """
        if self.closed:
            return
        if total is not None:
            self.total = float(total)
        self.done = float(done)
        now = self.clock()
        elapsed = now - self.start
        if elapsed < self.QUIET_S:
            return
        since = now - self._last_write if self._last_write is not None else float("inf")
        if since < self.min_interval_s:
            return
        if not self.tty:
            step = self._fraction(self.done) - self._fraction(self._last_done)
            if step < self.LOG_STEP and since < self.LOG_HEARTBEAT_S:
                return
        self._last_write, self._last_done, self.shown = now, self.done, True
        line = f"{self._status()}, {self._eta(elapsed)}"
        if self.tty:
            self._tty_line(line)
        else:
            self._write(line + "\n")

    def close(self, final_note: str | None = None, wall_s: float | None = None) -> None:
        """Ends the report: completes the line, if progress was shown, with ``final_note``
        (a run that showed nothing stays silent: its results say how it ended).

        Args:
            final_note: A last word, e.g. ``"stopped: over-force"``: why the work ended.
            wall_s: The wall time the work took as the caller measured it (the one the
                results give); default: since the reporter was made.
        """
        self._end(self._status(), final_note, wall_s)

    def finish(self, wall_s: float | None = None) -> None:
        """Ends the report of work that is done: at 100 % if ``done`` reached the total,
        else "done at DONE of TOTAL allowed" (it needed less than the total said). ``wall_s``
        as in :meth:`close`."""
        if self.done >= self.total:
            self._end(self._status(), None, wall_s)
        else:
            done, total = self._numbers()
            self._end(f"{self.label}: done at {done} {self.units} of {total} allowed", None, wall_s)

    def _end(self, status: str, final_note: str | None, wall_s: float | None) -> None:
        if self.closed:
            return
        self.closed = True
        note = f"; {final_note}" if final_note else ""
        if not self.shown:
            return
        wall = format_duration(self.clock() - self.start if wall_s is None else wall_s)
        line = f"{status}, {wall} wall time{note}"
        if self.tty:
            self._tty_line(line, end="\n")
        else:
            self._write(line + "\n")
