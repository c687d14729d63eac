"""Trajectories: set-point tables with N linear interpolations between set points (a set
point lasts N + 1 servo cycles, thesis section 4.4), and the exact geometry of the chapter-5
test motions (thesis-notes.md section 7; Tables 5.4-5.6), in the world xz plane of links 2-3.
"""

from __future__ import annotations

import numpy as np

from forcer.errors import ConfigError

__all__ = [
    "THESIS_MAX_SET_POINTS",
    "load_set_points_csv",
    "validate_table",
    "Interpolator",
    "SetPointTable",
    "CIRCLE_CENTRE_XZ_M",
    "CIRCLE_RADIUS_M",
    "LINEAR_X_M",
    "LINEAR_Z_END_M",
    "LINEAR_Z_START_M",
    "START_POSE_DEG",
    "STATIONARY_POSE_DEG",
    "circle_path_xz",
    "linear_path_xz",
    "with_path_velocities",
]

STATIONARY_POSE_DEG = (0.0, -135.0, 135.0, 0.0, 0.0, 0.0)  # Table 5.4 (tip X -0.32565, Z 1.1439)
START_POSE_DEG = (0.0, -115.0, 0.0, 0.0, 0.0, 0.0)  # start of the linear and circle tests
LINEAR_X_M = -0.9339  # the linear test runs straight down
LINEAR_Z_START_M = 0.01853
LINEAR_Z_END_M = -0.33086
CIRCLE_CENTRE_XZ_M = (-0.934, -0.156)
CIRCLE_RADIUS_M = 0.175  # starts at the top, moving +X


def linear_path_xz(n_points: int) -> np.ndarray:
    """(n, 2) tool positions (x, z) of the linear test, evenly spaced from start to end."""
    z = np.linspace(LINEAR_Z_START_M, LINEAR_Z_END_M, n_points)
    return np.column_stack([np.full(n_points, LINEAR_X_M), z])


def circle_path_xz(n_points: int) -> np.ndarray:
    """(n, 2) tool positions (x, z) once round the test circle, from the top towards +X."""
    theta = np.linspace(0.0, 2.0 * np.pi, n_points)
    cx, cz = CIRCLE_CENTRE_XZ_M
    return np.column_stack(
        [cx + CIRCLE_RADIUS_M * np.sin(theta), cz + CIRCLE_RADIUS_M * np.cos(theta)]
    )


THESIS_MAX_SET_POINTS = 1000  # the Servo processor's memory: 1000 x 6 set points


class SetPointTable:
    """Set points (n, 2) of the tool tip (x, z) in m, with the matching velocity table (n, 2)
    in m/s that the full law uses (zeros if not given).

    Args:
        positions_xz: the set points.
        velocities_xz: commanded velocities at the set points.
        thesis_limit: refuse more than 1000 set points, as the thesis's Servo processor.
    """

    def __init__(self, positions_xz, velocities_xz=None, thesis_limit: bool = False) -> None:
        positions = np.asarray(positions_xz, dtype=float)
        if positions.ndim != 2 or positions.shape[1] != 2 or len(positions) == 0:
            raise ConfigError(
                f"set points must be an (n, 2) array of (x, z), got {positions.shape}"
            )
        if not np.all(np.isfinite(positions)):
            raise ConfigError("set points must be finite")
        if thesis_limit and len(positions) > THESIS_MAX_SET_POINTS:
            raise ConfigError(
                f"{len(positions)} set points; the thesis's Servo processor held at "
                f"most {THESIS_MAX_SET_POINTS}"
            )
        velocities = (
            np.zeros_like(positions)
            if velocities_xz is None
            else np.asarray(velocities_xz, dtype=float)
        )
        if velocities.shape != positions.shape or not np.all(np.isfinite(velocities)):
            raise ConfigError("the velocity table must be finite and match the set points")
        self.positions_xz, self.velocities_xz = positions, velocities
        self.velocities_given = velocities_xz is not None
        self.thesis_limit = thesis_limit


def with_path_velocities(table: SetPointTable, seconds_per_set_point: float) -> SetPointTable:
    """The table with the velocities of its own path where none were given: the commanded
    velocity v0 the set points move at, (p[i+1] - p[i-1]) / (2 dt) inside, (p[1] - p[0]) / dt
    at the first and 0 at the last (x0 stays there), dt = (N + 1) Ts. A table with given
    velocities (a CSV with vx_m_s, vz_m_s) is returned as it is."""
    p = table.positions_xz
    if table.velocities_given or len(p) < 2:
        return table
    dt = float(seconds_per_set_point)
    v = np.zeros_like(p)
    v[0] = (p[1] - p[0]) / dt
    v[1:-1] = (p[2:] - p[:-2]) / (2 * dt)
    return SetPointTable(p, v, thesis_limit=table.thesis_limit)


class Interpolator:
    """Walks a set-point table: N linear interpolations between set points, so each set point
    lasts N + 1 servo cycles; after the last one it holds it.

    ``lead_in(from_xz, cycles)`` first ramps x0 from where the tool actually is to the first
    set point, so GO never starts with a jump (the arm rarely ends a joint-PD move exactly on
    the start pose when its joints stick).
    """

    def __init__(self, table: SetPointTable, interpolations: int) -> None:
        if interpolations < 0:
            raise ConfigError(f"interpolations must be >= 0, got {interpolations}")
        self.table, self.n = table, interpolations
        self.cycle = 0
        self._lead_from: np.ndarray | None = None
        self._lead_cycles = 0
        self._lead_done = 0

    def lead_in(self, from_xz, cycles: int) -> None:
        """Ramp from ``from_xz`` to the first set point over ``cycles`` servo cycles first."""
        self._lead_from = np.asarray(from_xz, dtype=float).copy()
        self._lead_cycles, self._lead_done = max(0, int(cycles)), 0

    @property
    def cycles_per_set_point(self) -> int:
        return self.n + 1

    @property
    def set_point_index(self) -> int:
        """The set point the last ``next()`` started from (the thesis saved its history once
        per set point)."""
        return max(-1, min((self.cycle - 1) // (self.n + 1), len(self.table.positions_xz) - 1))

    def next(self) -> tuple[np.ndarray, np.ndarray]:
        """(x0, v0) for this servo cycle."""
        p, v = self.table.positions_xz, self.table.velocities_xz
        if self._lead_done < self._lead_cycles:
            self._lead_done += 1
            s = self._lead_done / self._lead_cycles
            blend = s * s * (3 - 2 * s)
            return self._lead_from + blend * (p[0] - self._lead_from), np.zeros(2)
        i, j = divmod(self.cycle, self.n + 1)
        self.cycle += 1
        if i >= len(p) - 1:
            return p[-1].copy(), v[-1].copy()
        s = j / (self.n + 1)
        return p[i] + s * (p[i + 1] - p[i]), v[i] + s * (v[i + 1] - v[i])

    def block(self, cycles: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the next ``cycles`` calls of :meth:`next` would give, at once and without
        advancing (:meth:`advance` does): x0 (cycles, 2), v0 (cycles, 2) and the set-point
        index after each call (cycles,), the same numbers bit for bit (the same operations,
        element by element)."""
        p, v = self.table.positions_xz, self.table.velocities_xz
        per = self.n + 1
        x0, v0 = np.empty((cycles, 2)), np.zeros((cycles, 2))
        index = np.empty(cycles, dtype=np.int64)
        lead = min(cycles, max(0, self._lead_cycles - self._lead_done))
        if lead:
            s = np.arange(self._lead_done + 1, self._lead_done + lead + 1) / self._lead_cycles
            blend = (s * s * (3 - 2 * s))[:, None]
            x0[:lead] = self._lead_from + blend * (p[0] - self._lead_from)
            index[:lead] = self.set_point_index
        if cycles > lead:
            k = np.arange(self.cycle, self.cycle + cycles - lead)
            i, j = np.divmod(k, per)
            held = i >= len(p) - 1
            i = np.minimum(i, max(0, len(p) - 2))
            s = (j / per)[:, None]
            moving = min(len(p) - 1, 1)  # 0: one set point, always held
            x0[lead:] = np.where(held[:, None], p[-1], p[i] + s * (p[i + moving] - p[i]))
            v0[lead:] = np.where(held[:, None], v[-1], v[i] + s * (v[i + moving] - v[i]))
            index[lead:] = np.minimum(k // per, len(p) - 1)
        return x0, v0, index

    def advance(self, cycles: int) -> None:
        """Move on by ``cycles`` calls of :meth:`next` (after :meth:`block`)."""
        lead = min(cycles, max(0, self._lead_cycles - self._lead_done))
        self._lead_done += lead
        self.cycle += cycles - lead


def validate_table(
    table: SetPointTable, planar, joint_limits_rad, elbow: str = "up", source: str = "trajectory"
) -> np.ndarray:
    """Check every set point is reachable by links 2-3 on the given elbow with joints 2 and 3
    inside their ranges; return the (n, 2) joint angles. Raises ConfigError naming the first
    bad row."""
    from forcer.errors import ReachError

    lower, upper = joint_limits_rad[1:3, 0], joint_limits_rad[1:3, 1]
    angles = []
    for row, (x, z) in enumerate(table.positions_xz):
        try:
            q23 = planar.inverse_position(float(x), float(z), elbow=elbow)
        except ReachError as exc:
            raise ConfigError(
                f"{source}: set point {row} (x {x:.4f}, z {z:.4f} m) is outside "
                f"the workspace: {exc}"
            ) from None
        candidates = [q23 + 2 * np.pi * np.array([a, b]) for a in (-1, 0, 1) for b in (-1, 0, 1)]
        inside = [c for c in candidates if np.all(c >= lower) and np.all(c <= upper)]
        if not inside:
            raise ConfigError(
                f"{source}: set point {row} (x {x:.4f}, z {z:.4f} m) needs joint "
                f"angles (q2, q3) = {np.round(np.degrees(q23), 2)} deg, outside the "
                f"joint ranges "
                f"{np.round(np.degrees(joint_limits_rad[1:3]), 0).tolist()}"
            )
        angles.append(inside[0])
    return np.array(angles)


MAX_SET_POINT_SPEED_M_S = 2.0  # commanded tool speed in the velocity table
MAX_SET_POINT_JOINT_RATE_RAD_S = 4.0  # about the PUMA 560's fastest joint
# the torque limits over the arm's own inertia give joints 1 and 2 23-41 rad/s^2 at the test
# poses (before gravity takes its share), the others more
MAX_SET_POINT_JOINT_ACCEL_RAD_S2 = 20.0
MAX_CSV_SET_POINTS = 200_000


def check_set_point_rates(
    table: SetPointTable, joint_angles, seconds_per_set_point: float, source: str = "trajectory"
) -> None:
    """Refuse a table the arm cannot follow: a commanded velocity above
    MAX_SET_POINT_SPEED_M_S, consecutive set points whose joint angles (``joint_angles``
    from :func:`validate_table`) are further apart than MAX_SET_POINT_JOINT_RATE_RAD_S allows
    in the time between them (``seconds_per_set_point`` = (N + 1) Ts), or joint rates that
    change from one stretch to the next faster than MAX_SET_POINT_JOINT_ACCEL_RAD_S2.
    ConfigError names the first offending row."""
    speed = np.hypot(table.velocities_xz[:, 0], table.velocities_xz[:, 1])  # no overflow
    if len(speed) and speed.max() > MAX_SET_POINT_SPEED_M_S:
        row = int(np.argmax(speed))
        raise ConfigError(
            f"{source}: set point {row} commands {speed[row]:.3g} m/s; allowed: "
            f"at most {MAX_SET_POINT_SPEED_M_S:g} m/s"
        )
    if len(joint_angles) < 2 or not seconds_per_set_point > 0:
        return
    joint_rates = np.diff(joint_angles, axis=0) / seconds_per_set_point  # per stretch
    rates = np.abs(joint_rates).max(axis=1)
    if rates.max() > MAX_SET_POINT_JOINT_RATE_RAD_S:
        row = int(np.argmax(rates)) + 1
        raise ConfigError(
            f"{source}: set point {row} asks a joint for {rates[row - 1]:.3g} "
            f"rad/s ({seconds_per_set_point:g} s from the one before); "
            f"allowed: at most {MAX_SET_POINT_JOINT_RATE_RAD_S:g} rad/s (more "
            "interpolations or set points closer together)"
        )
    accelerations = np.abs(np.diff(joint_rates, axis=0)).max(axis=1) / seconds_per_set_point
    if len(accelerations) and accelerations.max() > MAX_SET_POINT_JOINT_ACCEL_RAD_S2:
        row = int(np.argmax(accelerations)) + 1
        raise ConfigError(
            f"{source}: at set point {row} a joint's rate changes by "
            f"{accelerations[row - 1]:.3g} rad/s^2; allowed: at most "
            f"{MAX_SET_POINT_JOINT_ACCEL_RAD_S2:g} rad/s^2 (a smoother path "
            "or more interpolations)"
        )


def load_set_points_csv(path, thesis_limit: bool = False) -> SetPointTable:
    """Set points from a CSV file with a header: columns ``x_m, z_m`` and optionally
    ``vx_m_s, vz_m_s``. Errors name the file, the row and the column."""
    import csv
    from pathlib import Path

    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            rows = list(csv.reader(handle))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot be read: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start}); allowed: a UTF-8 CSV file"
        ) from None
    except csv.Error as exc:
        raise ConfigError(
            f"{path}: not a readable CSV file ({exc}); allowed: lines of comma-separated numbers"
        ) from None
    except ValueError as exc:  # a NUL in the path
        raise ConfigError(f"{path}: cannot be read: {exc}") from None
    if not rows:
        raise ConfigError(f"{path}: empty; expected a header x_m,z_m[,vx_m_s,vz_m_s]")
    header = [h.strip() for h in rows[0]]
    allowed = (["x_m", "z_m"], ["x_m", "z_m", "vx_m_s", "vz_m_s"])
    if header not in allowed:
        raise ConfigError(f"{path}: header {header}; allowed: x_m,z_m or x_m,z_m,vx_m_s,vz_m_s")
    if len(rows) - 1 > MAX_CSV_SET_POINTS:
        raise ConfigError(
            f"{path}: {len(rows) - 1} set points; allowed: at most {MAX_CSV_SET_POINTS}"
        )
    values = []
    for number, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ConfigError(
                f"{path}: line {number} has {len(row)} values, the header {len(header)}"
            )
        try:
            parsed = [float(v) for v in row]
        except ValueError:
            raise ConfigError(f"{path}: line {number}: {row} are not all numbers") from None
        if not np.all(np.isfinite(parsed)):
            raise ConfigError(f"{path}: line {number}: {row} must be finite")
        values.append(parsed)
    if not values:
        raise ConfigError(f"{path}: no set points after the header")
    data = np.array(values)
    velocities = data[:, 2:4] if data.shape[1] == 4 else None
    try:
        return SetPointTable(data[:, :2], velocities, thesis_limit=thesis_limit)
    except ValueError as exc:
        raise ConfigError(f"{path}: {exc}") from None
