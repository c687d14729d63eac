"""Soak: an hour of simulated time at a 1 ms servo on the plate, pressing and lifting off every
8 s (forcer.experiments.soak), through the normal runner, so the history streams to disk
(3.6 million rows). Reports the resident memory at 1, 10 and 60 simulated minutes (goal: flat
within 10 % from 10 to 60 min), the disk the run folder took, and the drift checks (time base,
interpolation index, history length, lift-off, press force first against last).

    python3 benchmarks/soak.py [--minutes 60]

The hour takes about 40 s wall on the compiled core and 1.4 GB of disk (docs/fuzzing.md). The
run goes to a temporary folder, deleted at the
end. Memory as benchmarks/memory.py reads it:
the peak is ``ru_maxrss`` (here of this process, sampled while it runs); the current
resident set is VmRSS from /proc/self/status.
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

from forcer.experiments.soak import drift_checks, run_soak

MARKS_MIN = (1, 10, 60)
FLAT = 0.10                   # peak at 60 min at most 10 % above the peak at 10 min


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far (MB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def rss_mb() -> float:
    """Resident memory of this process now (MB)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def folder_mb(folder: Path) -> float:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file()) / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=60.0,
                        help="simulated minutes (a multiple of 2 s; default 60)")
    args = parser.parse_args()
    marks = sorted({m for m in MARKS_MIN if m < args.minutes} | {args.minutes})
    samples: dict[float, tuple[float, float]] = {}
    wall = time.perf_counter()

    with tempfile.TemporaryDirectory(prefix="forcer-soak-") as tmp:
        run_folder = Path(tmp) / "run"

        def progress(simulated_s: float) -> None:
            minutes = simulated_s / 60.0
            if any(abs(minutes - m) < 1e-9 for m in marks):
                samples[round(minutes, 6)] = (rss_mb(), peak_rss_mb())
            if abs(minutes - round(minutes)) < 1e-9:
                print(f"  {minutes:5.0f} min simulated, {time.perf_counter() - wall:7.1f} s "
                      f"wall, RSS {rss_mb():6.1f} MB, peak {peak_rss_mb():6.1f} MB, history "
                      f"{(run_folder / 'history.f64').stat().st_size / 1e6:7.1f} MB", flush=True)

        print(f"soak: {args.minutes:g} simulated minutes of the plate press at a 1 ms servo, "
              f"in {tmp}", flush=True)
        ran = time.perf_counter()
        result = run_soak(args.minutes, tmp, progress)
        end_wall = time.perf_counter() - ran
        end_peak = peak_rss_mb()
        disk = folder_mb(run_folder)
        sizes = ", ".join(f"{p.name} {p.stat().st_size / 1e6:.0f} MB"
                          for p in sorted(run_folder.iterdir()) if p.stat().st_size > 1e6)
        checks = drift_checks(result.config, result.history)
        if result.stop is not None:
            print(f"the run stopped: {result.stop.reason}")

    print(f"\nran {result.history.rows} servo cycles in {end_wall:.0f} s wall "
          f"(the summary at the end included); run folder {disk / 1e3:.2f} GB "
          f"({sizes}), deleted")
    print(f"\n{'simulated min':>14s} {'RSS MB':>8s} {'peak RSS MB':>12s}")
    for minutes in sorted(samples):
        now, peak = samples[minutes]
        print(f"{minutes:14g} {now:8.1f} {peak:12.1f}")
    print(f"{'after closing':>14s} {'':8s} {end_peak:12.1f}  (history closed, summary written)")
    if 10 in samples and args.minutes > 10:
        last = max(samples)
        ratio = samples[last][1] / samples[10][1]
        verdict = "flat" if ratio <= 1 + FLAT else "NOT flat"
        print(f"verdict: peak RSS at {last:g} min is {ratio:.3f} x that at 10 min: {verdict} "
              f"(goal: within {100 * FLAT:.0f} %)")
    else:
        print("verdict: none (the memory goal compares 10 minutes with a longer run)")
    print("\ndrift checks:")
    for check in checks:
        print(f"  {'ok  ' if check.ok else 'FAIL'} {check.name}: {check.detail}")
    if result.stop is not None or not all(c.ok for c in checks):
        sys.exit(1)


if __name__ == "__main__":
    main()
