"""The soak run: the plate press at a 1 ms servo for a long time, pressing on the plate and
lifting off every few seconds, through the normal runner (so the history streams to disk), and
the checks that nothing drifts over it. Used by benchmarks/soak.py (an hour, with the memory
figures) and tests/integration/test_soak.py (two minutes, the checks only).

The set points alternate, each held for one row of the table and interpolated to the next:
above the plate, above, in the plate, in the plate, ... (:data:`PATTERN`), so one press cycle
is four rows: hold above, go down, hold in the plate, come up. The plate is frictionless (the
rough plate's stick-slip is chaotic, so its force would differ from press to press for a
reason that is not drift).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forcer.control.trajectory import load_set_points_csv
from forcer.errors import ConfigError
from forcer.organizer.runner import RunResult, run
from forcer.organizer.scenario import RunConfig, load_run_config
from forcer.sensing.jr3 import JR3Spec

__all__ = [
    "ABOVE_M",
    "PRESS_M",
    "PATTERN",
    "Check",
    "drift_checks",
    "hold_forces",
    "run_soak",
    "soak_config",
]

SURFACE_Z_M = -0.83857  # the plate-press scenario's plate surface (and start tool tip)
PLATE_X_M = 0.45212  # ... and its x
ABOVE_M = 0.010  # the lifted set point, above the surface
PRESS_M = 0.020  # the pressing set point, into the surface: K d = 6 N
ROW_S = 2.0  # how long one set point lasts (interpolations + 1 servo cycles)
PATTERN = (ABOVE_M, ABOVE_M, -PRESS_M, -PRESS_M)  # heights of one press cycle's rows
FORCE_WINDOW_S = 0.5  # the press force: mean over the end of a hold in the plate
# first press against the last: the JR3's resolution along z (half a count, 0.054 N). Without
# sensor noise the arm settles each press on one of a few neighbouring encoder states, so the
# press force differs from press to press by about 0.01 N; a drift would grow past this.
FORCE_TOLERANCE_N = float(JR3Spec().resolution[2])
LIFTED_FORCE_N = 0.05  # above the plate: no contact


def soak_config(minutes: float, folder: str | Path) -> RunConfig:
    """The soak scenario for ``minutes`` simulated minutes (a whole number of set points);
    its set-point table is written to ``folder``/set_points.csv."""
    seconds = 60.0 * minutes
    rows = round(seconds / ROW_S)
    if rows < len(PATTERN) or abs(rows * ROW_S - seconds) > 1e-9:
        raise ConfigError(
            f"soak: {minutes} minutes; allowed: a whole number of {ROW_S:g} s "
            f"set points, at least {len(PATTERN)} (one press cycle)"
        )
    folder = Path(folder)
    table = folder / "set_points.csv"
    with table.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["x_m", "z_m"])
        for row in range(rows):
            writer.writerow([repr(PLATE_X_M), repr(SURFACE_Z_M + PATTERN[row % len(PATTERN)])])
    return load_run_config(
        "plate-press",
        [
            f"duration_s={seconds!r}",
            "controller.servo_period_us=1000",
            "controller.interrupt_us=1000",
            "sensor.cycle_us=1000",
            "plant.scene.friction=0",
            "trajectory.kind=csv",
            f'trajectory.csv="{table}"',
            f"trajectory.interpolations={round(ROW_S * 1000) - 1}",
        ],
    )


def run_soak(minutes: float, folder: str | Path, progress=None) -> RunResult:
    """Run the soak scenario into ``folder``/run (``progress``: called with the simulated
    seconds done, as :func:`~forcer.organizer.runner.run` does)."""
    config = soak_config(minutes, folder)
    return run(config, Path(folder) / "run", progress=progress)


@dataclass(frozen=True)
class Check:
    """One drift check: what, whether it held, and the figures."""

    name: str
    ok: bool
    detail: str


def _rows_per_set_point(config: RunConfig) -> int:
    return config.trajectory.interpolations + 1


def hold_forces(config: RunConfig, history, row: int) -> np.ndarray:
    """The force on the plate (N, positive pushing on it: -F_int z) at the end of every
    complete hold that starts at row ``row`` of a press cycle (0: above the plate, 2: in it):
    the mean over its last FORCE_WINDOW_S."""
    per = _rows_per_set_point(config)
    window = config.clock().servo_cycles(FORCE_WINDOW_S)
    forces = []
    for start in range(row * per, history.rows - per + 1, per * len(PATTERN)):
        end = start + per
        forces.append(-history.array("F_int", slice(end - window, end))[:, 2].mean())
    return np.array(forces)


def drift_checks(config: RunConfig, history) -> list[Check]:
    """Whether the soak run drifted: the time base, the interpolation index, the history
    length and the press force, first press against the last. ``history``: anything with
    ``rows`` and ``array(name, rows)`` (a live History or a saved run's)."""
    clock = config.clock()
    expected_rows = clock.servo_cycles(config.duration_s)
    per = _rows_per_set_point(config)
    n_set_points = expected_rows // per
    checks = [
        Check(
            "history length",
            history.rows == expected_rows,
            f"{history.rows} rows, expected {expected_rows} servo cycles",
        )
    ]
    n = history.rows
    ticks = np.arange(n)
    t = history.array("t")
    expected_t = ticks * clock.servo_us * 1e-6  # as Clock.time_s derives it
    last = clock.time_s(expected_rows - 1)
    checks.append(
        Check(
            "time base",
            n > 0 and bool(np.array_equal(t, expected_t)) and float(t[-1]) == last,
            f"t = tick * {clock.servo_us} us exactly on every row "
            f"({int(np.count_nonzero(t != expected_t))} rows differ); last t "
            f"{float(t[-1]) if n else None!r} s, expected {last!r} s",
        )
    )
    index = history.array("set_point")
    expected_index = np.minimum(ticks // per, n_set_points - 1)
    wrong = np.flatnonzero(index != expected_index)
    # x0 on the first cycle of every set point is that set point, exactly
    table = load_set_points_csv(config.trajectory.csv).positions_xz
    starts = history.array("x0", slice(0, None, per))
    x0_ok = starts.shape == table.shape and bool(np.array_equal(starts, table))
    checks.append(
        Check(
            "interpolation index",
            n > 0 and wrong.size == 0 and index[-1] == n_set_points - 1 and x0_ok,
            f"set_point = tick // {per} on every row ({wrong.size} rows differ); ends at "
            f"{int(index[-1]) if n else None}, expected {n_set_points - 1}; x0 at the start of "
            f"each of the {len(table)} set points is that set point: {x0_ok}",
        )
    )
    lifted = hold_forces(config, history, 0)
    checks.append(
        Check(
            "lift-off",
            len(lifted) > 0 and bool(np.abs(lifted).max() <= LIFTED_FORCE_N),
            f"{len(lifted)} holds above the plate; largest force there "
            f"{np.abs(lifted).max() if len(lifted) else float('nan'):.2e} N (allowed "
            f"{LIFTED_FORCE_N:g} N: out of contact)",
        )
    )
    forces = hold_forces(config, history, 2)
    if len(forces) < 2:
        checks.append(Check("press force", False, f"{len(forces)} complete presses; need 2"))
        return checks
    spread = forces.max() - forces.min()
    first_last = abs(forces[-1] - forces[0])
    checks.append(
        Check(
            "press force",
            bool(first_last <= FORCE_TOLERANCE_N),
            f"{len(forces)} presses; first {forces[0]:.6f} N, last {forces[-1]:.6f} N, difference "
            f"{first_last:.4f} N (allowed {FORCE_TOLERANCE_N:.4f} N, the JR3's resolution); spread "
            f"over all {spread:.4f} N; K d = {config.controller.gains.K[1] * PRESS_M:.3f} N",
        )
    )
    return checks
