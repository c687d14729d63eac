"""Peak resident memory of ``forcer run plate-press`` (1 ms servo) against the run length: the
streamed history keeps memory flat, so a 600 s run should peak near a 10 s one (goal: at most
300 MB for 600 s).

    python3 benchmarks/memory.py [--seconds 10 600]

Each run is a fresh ``python3 -m forcer run`` process; its peak RSS is read from the kernel
(``ru_maxrss`` of the finished child), so the figure includes writing the CSV, the npz, the
summary and the figures at the end.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time


def peak_rss_mb(duration_s: float) -> tuple[float, float]:
    """(peak RSS in MB, wall seconds) of one run of ``duration_s`` simulated seconds."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "run")
        start = time.perf_counter()
        child = subprocess.Popen([sys.executable, "-m", "forcer", "run", "plate-press", "--out",
                                  out, "--set", f"duration_s={duration_s}"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        _, status, usage = os.wait4(child.pid, 0)
        wall = time.perf_counter() - start
        if os.waitstatus_to_exitcode(status) != 0:
            sys.exit(f"the {duration_s} s run failed (exit {os.waitstatus_to_exitcode(status)})")
        size = sum(os.path.getsize(os.path.join(out, f)) for f in os.listdir(out)) / 1e6
        print(f"  {duration_s:7.0f} s simulated: {wall:6.1f} s wall, run folder {size:7.1f} MB",
              flush=True)
        return usage.ru_maxrss / 1024.0, wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, nargs="+", default=[10.0, 600.0],
                        help="run lengths in simulated seconds (the first is the baseline)")
    args = parser.parse_args()
    print("forcer run plate-press, 1 ms servo: peak resident memory")
    peaks = [(s, *peak_rss_mb(s)) for s in args.seconds]
    base = peaks[0][1]
    print(f"{'simulated s':>12s} {'peak RSS MB':>12s} {'vs first':>9s} {'wall s':>8s}")
    for seconds, mb, wall in peaks:
        print(f"{seconds:12.0f} {mb:12.1f} {mb / base:8.2f}x {wall:8.1f}")


if __name__ == "__main__":
    main()
