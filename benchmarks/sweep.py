"""The refuelling sweep: ``forcer sweep refuel --trials 50 --seed 1`` (the port's
pose errors drawn within +-1 cm in x and y and +-4 deg in elevation and azimuth), six-DOF law
by default (its admittance realisation; ``--law six-dof-torque`` the torque form), on the
local process pool. Prints the wall time of the whole sweep, the success
rate, and the pool's speed-up as a ratio in the same run: the sum of the trials' own wall
times over the sweep's wall time (at most the number of workers).

    python3 benchmarks/sweep.py [--trials 50] [--seed 1] [--law six-dof] [--workers N]

The sweep goes to a temporary folder, deleted at the end (``--keep DIR`` keeps it there).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from forcer.organizer.sweep import (check_trials, default_draws, parse_uniform, plan_trials,
                                    run_sweep)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=50)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--law", default="six-dof", choices=["six-dof", "six-dof-torque",
                                                             "two-dof"])
    parser.add_argument("--workers", type=int, default=None,
                        help="pool size (default: the machine's CPU count)")
    parser.add_argument("--keep", default=None, help="write the sweep here and keep it")
    args = parser.parse_args()
    planned = plan_trials({}, parse_uniform(default_draws("refuel")), args.trials, args.seed,
                          (f"task.law={args.law}",))
    check_trials("refuel", planned)
    workers = args.workers or os.cpu_count() or 1
    print(f"refuel sweep: {args.trials} trials, seed {args.seed}, {args.law} law, local pool "
          f"of {workers}", flush=True)
    with tempfile.TemporaryDirectory(prefix="forcer-sweep-") as tmp:
        out = Path(args.keep) if args.keep else Path(tmp) / "sweep"
        wall = time.perf_counter()
        record = run_sweep("refuel", out, planned, "local", workers,
                           progress=lambda done, total: print(
                               f"  {done}/{total} trials, {time.perf_counter() - wall:.0f} s",
                               flush=True))
        wall = time.perf_counter() - wall
        phases = json.loads((out / "summary.json").read_text())["failures_by_phase"]
    outcomes = [t["outcome"] for t in record["trials"]]
    successes = sum(bool(o["numbers"].get("success")) for o in outcomes)
    trial_s = sum(o["wall_s"] for o in outcomes)
    print(f"wall time {wall:.0f} s for {len(outcomes)} trials ({wall / len(outcomes):.1f} s a "
          f"trial); success {successes}/{len(outcomes)} ({100 * successes / len(outcomes):.0f} %)")
    print("failures by phase: " + (", ".join(f"{p} {n}" for p, n in sorted(phases.items()))
                                   or "none"))
    print(f"pool speed-up: trials' own wall times {trial_s:.0f} s / sweep wall {wall:.0f} s = "
          f"{trial_s / wall:.2f}x on {workers} workers")


if __name__ == "__main__":
    main()
