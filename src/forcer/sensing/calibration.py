"""Calibration of the force pipeline: the thesis's two procedures and a multi-pose least
squares that goes beyond them, and the Calibration record they produce (the pipeline
imports it from here; this module does not import the pipeline).

* Ready pose (eq. 3.61-3.65): constants from one pose where 0R6 = I.
* Sensed mass (eq. 3.66-3.72): tool hanging down, then pointing up.
* Multi-pose least squares: at many poses out of contact the averaged measurement is
  ``F_m = F_c + [M u; p x u]`` with u = R_WS^T g_W the gravity vector in sensor axes, M the
  sensed mass and p = M c its first moment about So. That is linear in (F_c, M, p); encoder
  offsets of joints 4-6 enter through R_WS and are found by Gauss-Newton on the residual of
  the linear fit (variable projection).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forcer.errors import CalibrationError, ModelInputError, SensorFault
from forcer.sensing.jr3 import AXES

__all__ = [
    "Calibration",
    "MultiPoseResult",
    "PoseReadings",
    "default_calibration_poses_deg",
    "fit_multi_pose",
    "ready_pose_constants",
    "sensed_mass_from_two_readings",
]

GRAVITY_DIRECTION_W = np.array([0.0, 0.0, -1.0])


@dataclass(frozen=True)
class Calibration:
    """What calibration determines (sensor-frame constants and the sensed tool).

    Attributes:
        constants_So_S: F_c of eq. 3.38, per axis (N, N m), sensor frame about So.
        sensed_mass_kg: MTS = MTool + Mss (eq. 3.66).
        sensed_cg_Tt_S: centre of gravity of MTS from the tool tip, sensor axes (m); the
            thesis's is (0, 0, -Lcgs).
        joint_offsets_rad: encoder offsets (6,) to add to measured joint angles before 0R6 is
            computed (zero unless a multi-pose calibration estimated them).
        method: how it was obtained.
    """

    constants_So_S: np.ndarray
    sensed_mass_kg: float
    sensed_cg_Tt_S: np.ndarray
    joint_offsets_rad: np.ndarray
    method: str = "none"

    def __post_init__(self) -> None:
        # a frozen record: its arrays are read-only copies (the pipeline caches them)
        for name, shape in (
            ("constants_So_S", (6,)),
            ("sensed_cg_Tt_S", (3,)),
            ("joint_offsets_rad", (6,)),
        ):
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise ModelInputError(
                    f"Calibration.{name} must be {shape[0]} finite numbers, got {value}"
                )
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "sensed_mass_kg", float(self.sensed_mass_kg))


def _mean_counts(counts) -> np.ndarray:
    array = np.asarray(counts, dtype=float)
    if array.ndim == 1:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != 6 or array.shape[0] == 0:
        raise SensorFault(f"calibration readings must be (6,) or (n, 6) counts, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise SensorFault("calibration readings contain non-finite counts")
    return array.mean(axis=0)


def ready_pose_constants(
    counts, count_size, sensed_mass_kg: float, gravity_m_s2: float
) -> np.ndarray:
    """Eq. 3.65: F_c = F_m + [0, 0, MTS g, 0, 0, 0] from readings at the ready pose."""
    constants = _mean_counts(counts) * count_size
    constants[2] += sensed_mass_kg * gravity_m_s2
    return constants


def sensed_mass_from_two_readings(
    counts_down, counts_up, count_size, tool_mass_kg: float, gravity_m_s2: float
) -> tuple[float, float]:
    """Eq. 3.71-3.72: (Fcz in N, Mss in kg) from the tool hanging straight down
    (Fmz = Fcz + (MTool + Mss) g) and pointing straight up (Fmz = Fcz - (MTool + Mss) g)."""
    down = _mean_counts(counts_down)[2] * count_size[2]
    up = _mean_counts(counts_up)[2] * count_size[2]
    if down <= up:
        raise CalibrationError(
            f"sensed-mass procedure: Fz hanging down ({down:.3f} N) must "
            f"exceed Fz pointing up ({up:.3f} N); check the two poses"
        )
    fcz = 0.5 * (down + up)
    mss = (down - up) / (2.0 * gravity_m_s2) - tool_mass_kg
    return fcz, mss


def default_calibration_poses_deg() -> np.ndarray:
    """24 poses for the multi-pose calibration: links 1-3 at (0, -90, 0) deg (forearm
    horizontal), the wrist over q4 in (-90, 0, 90, 150), q5 in (-60, 60), q6 in (-120, 0, 120)
    deg. The forearm is horizontal because a vertical joint-4 axis (as at the ready pose)
    makes a joint-4 offset invisible to gravity; q5 stays away from 0, where the joint-4 and
    joint-6 axes line up and their offsets cannot be told apart."""
    poses = [
        (0.0, -90.0, 0.0, q4, q5, q6)
        for q4 in (-90.0, 0.0, 90.0, 150.0)
        for q5 in (-60.0, 60.0)
        for q6 in (-120.0, 0.0, 120.0)
    ]
    return np.array(poses)


@dataclass(frozen=True)
class PoseReadings:
    """Readings at one calibration pose: the measured joint angles (rad, 6) and the counts of
    many samples (n, 6) taken there, out of contact and at rest."""

    q: np.ndarray
    counts: np.ndarray


@dataclass(frozen=True)
class MultiPoseResult:
    """Outcome of :func:`fit_multi_pose`.

    Attributes:
        calibration: the fitted calibration (constants, sensed mass and centre of gravity,
            encoder offsets).
        residual_rms: per-axis RMS of the fit residuals (N, N m).
        expected_rms: per-axis residual expected from noise and rounding (N, N m).
        offsets_deg: estimated encoder offsets of joints 4, 5, 6 (deg; zero if not estimated).
        n_poses: how many poses were used.
    """

    calibration: Calibration
    residual_rms: np.ndarray
    expected_rms: np.ndarray
    offsets_deg: np.ndarray
    n_poses: int

    def summary(self) -> str:
        c = self.calibration
        lines = [
            f"multi-pose calibration from {self.n_poses} poses",
            "  constants F_c: "
            + ", ".join(f"{a} {v:+.4f}" for a, v in zip(AXES, c.constants_So_S)),
            f"  sensed mass {c.sensed_mass_kg:.5f} kg, centre of gravity from the tip "
            f"{np.array2string(c.sensed_cg_Tt_S, precision=5)} m",
            "  encoder offsets (deg, joints 4-6): "
            + np.array2string(self.offsets_deg, precision=3),
            "  residual RMS / expected: "
            + ", ".join(
                f"{a} {r:.4f}/{e:.4f}"
                for a, r, e in zip(AXES, self.residual_rms, self.expected_rms)
            ),
        ]
        return "\n".join(lines)


def _design(u_S: np.ndarray) -> np.ndarray:
    """Rows of F_m = F_c + [M u; p x u] for every pose: (6 n, 10) over (F_c, M, p)."""
    n = len(u_S)
    A = np.zeros((6 * n, 10))
    for k, u in enumerate(u_S):
        rows = slice(6 * k, 6 * k + 6)
        A[rows, :6] = np.eye(6)
        A[6 * k : 6 * k + 3, 6] = u
        ux, uy, uz = u
        # p x u = -[u]x p
        A[6 * k + 3 : 6 * k + 6, 7:10] = -np.array([[0.0, -uz, uy], [uz, 0.0, -ux], [-uy, ux, 0.0]])
    return A


def fit_multi_pose(
    pipeline,
    poses: list[PoseReadings],
    estimate_offsets: bool = False,
    max_residual_ratio: float = 5.0,
    min_poses: int = 12,
) -> MultiPoseResult:
    """Least-squares calibration from many poses (see the module docstring).

    Args:
        pipeline: the ForcePipeline being calibrated (its arm, sensor scale, LTS and g).
        poses: readings at each pose; at least ``min_poses`` (12), spread over joints 4-6.
        estimate_offsets: also estimate constant encoder offsets of joints 4, 5, 6.
        max_residual_ratio: refuse when any axis's residual RMS exceeds this many times what
            noise and rounding explain.

    Raises CalibrationError for too few or degenerate poses, or a poor fit.
    """
    if len(poses) < min_poses:
        raise CalibrationError(
            f"multi-pose calibration needs at least {min_poses} poses, got {len(poses)}"
        )
    count_size = pipeline.spec.count_size
    g = pipeline.gravity_m_s2
    q_measured = np.array([np.asarray(p.q, dtype=float) for p in poses])
    if q_measured.shape != (len(poses), 6) or not np.all(np.isfinite(q_measured)):
        raise ModelInputError("every calibration pose needs 6 finite joint angles")
    samples = [np.asarray(p.counts, dtype=float) for p in poses]
    means = np.array([_mean_counts(s) for s in samples]) * count_size
    y = means.reshape(-1)
    # What noise and rounding leave in a pose mean, per axis.
    noise_std = (
        np.sqrt(
            np.mean([s.var(axis=0, ddof=1) if len(s) > 1 else np.zeros(6) for s in samples], axis=0)
        )
        * count_size
    )
    n_samples = min(len(s) for s in samples)
    expected = pipeline.spec.mean_reading_std(noise_std, n_samples)

    def gravity_in_sensor(offsets_456: np.ndarray) -> np.ndarray:
        q = q_measured.copy()
        q[:, 3:] += offsets_456
        return np.array([pipeline.arm.fkine(qk)[:3, :3].T @ (g * GRAVITY_DIRECTION_W) for qk in q])

    def solve(offsets_456: np.ndarray):
        A = _design(gravity_in_sensor(offsets_456))
        x, *_ = np.linalg.lstsq(A / weights[:, None], y / weights, rcond=None)
        return x, (y - A @ x) / weights, A

    weights = np.tile(expected, len(poses))
    offsets = np.zeros(3)
    x, residual, A = solve(offsets)
    _check_conditioning(
        A / weights[:, None],
        "the poses' gravity directions are too alike to "
        "separate the sensor bias from the tool's weight; spread joints 4-6",
    )
    if estimate_offsets:
        for _ in range(20):
            h = 1e-6
            J = np.column_stack([(solve(offsets + h * e)[1] - residual) / h for e in np.eye(3)])
            _check_conditioning(
                J,
                "encoder offsets of joints 4-6 are not observable from these "
                "poses (with q5 near 0 the joint-4 and joint-6 axes line up)",
            )
            step, *_ = np.linalg.lstsq(J, -residual, rcond=None)
            offsets = offsets + step
            x, residual, A = solve(offsets)
            if np.max(np.abs(step)) < 1e-9:
                break
    rms = np.sqrt(np.mean((residual.reshape(-1, 6) * expected) ** 2, axis=0))
    ratio = rms / expected
    if np.any(ratio > max_residual_ratio):
        worst = int(np.argmax(ratio))
        raise CalibrationError(
            f"multi-pose calibration fits poorly: {AXES[worst]} residual RMS {rms[worst]:.4f} is "
            f"{ratio[worst]:.1f} x what noise and rounding explain (limit {max_residual_ratio}); "
            "is the tool touching something, or are encoder offsets present (estimate_offsets)?"
        )
    mass = x[6]
    if mass <= 0:
        raise CalibrationError(
            f"multi-pose calibration found a sensed mass of {mass:.4f} kg; "
            "the readings do not show the tool's weight"
        )
    cg_So_S = x[7:10] / mass
    cg_Tt_S = cg_So_S - np.array([0.0, 0.0, pipeline.sensor_to_tip_m])
    calibration = Calibration(
        constants_So_S=x[:6].copy(),
        sensed_mass_kg=float(mass),
        sensed_cg_Tt_S=cg_Tt_S,
        joint_offsets_rad=np.concatenate([np.zeros(3), offsets]),
        method=f"multi-pose least squares ({len(poses)} poses"
        + (", encoder offsets)" if estimate_offsets else ")"),
    )
    return MultiPoseResult(calibration, rms, expected, np.rad2deg(offsets), len(poses))


def _check_conditioning(matrix: np.ndarray, message: str, limit: float = 1e6) -> None:
    singular = np.linalg.svd(matrix, compute_uv=False)
    if singular[-1] <= singular[0] / limit:
        raise CalibrationError(
            f"degenerate calibration poses: {message} "
            f"(condition number {singular[0] / max(singular[-1], 1e-300):.3g})"
        )
