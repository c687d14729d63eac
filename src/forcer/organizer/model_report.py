"""Facts about a parameter set that users compare with the thesis: tool poses at the thesis's
test poses, and the joint-2 gravity torque range (thesis section 3.1.5: -0.72 to 62.5 N m with
no load)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forcer.control import trajectory
from forcer.model.payload import load_payload
from forcer.model.puma560 import Puma560

__all__ = [
    "GravityExtremes",
    "chapter5_joint2_gravity",
    "chapter5_test_poses",
    "face_force_loop_table",
    "joint2_gravity_over_ranges",
    "model_summary",
]

THESIS_JOINT2_GRAVITY_NM = (-0.72, 62.5)


@dataclass(frozen=True)
class GravityExtremes:
    """Smallest and largest joint-2 holding torque and where they occur (q2, q3 in deg)."""

    min_Nm: float
    min_at_deg: tuple[float, float]
    max_Nm: float
    max_at_deg: tuple[float, float]


def _extremes(values: np.ndarray, q23_deg: np.ndarray) -> GravityExtremes:
    i_min, i_max = int(np.argmin(values)), int(np.argmax(values))
    return GravityExtremes(
        float(values[i_min]), tuple(q23_deg[i_min]), float(values[i_max]), tuple(q23_deg[i_max])
    )


def joint2_gravity_over_ranges(arm: Puma560, step_deg: float = 0.5) -> GravityExtremes:
    """Joint-2 gravity torque S1 over the whole joint-2 and joint-3 ranges (joints 1, 4, 5, 6
    at zero), on a grid of ``step_deg``, from the exact planar closed form."""
    planar = arm.planar()
    lim = np.rad2deg(arm.joint_limits_rad)
    q2 = np.arange(lim[1, 0], lim[1, 1] + 1e-9, step_deg)
    q3 = np.arange(lim[2, 0], lim[2, 1] + 1e-9, step_deg)
    grid = np.array([(a, b) for a in q2 for b in q3])
    values = np.array([planar.gravity(np.deg2rad(p))[0] for p in grid])
    return _extremes(values, grid)


def chapter5_test_poses(arm: Puma560, n_points: int = 200) -> np.ndarray:
    """(n, 2) joint angles (q2, q3) in rad of the chapter-5 test motions for an arm carrying
    the thesis tool: the stationary pose and the linear and circular paths (elbow up)."""
    planar = arm.planar()
    poses = [np.deg2rad(trajectory.STATIONARY_POSE_DEG[1:3])]
    for path in (trajectory.linear_path_xz(n_points), trajectory.circle_path_xz(n_points)):
        poses.extend(planar.inverse_position(x, z, elbow="up") for x, z in path)
    return np.array(poses)


def chapter5_joint2_gravity(arm: Puma560, poses: np.ndarray) -> GravityExtremes:
    """Joint-2 gravity torque of ``arm`` over the given (q2, q3) poses (joints 1, 4-6 at 0)."""
    planar = arm.planar()
    values = np.array([planar.gravity(p)[0] for p in poses])
    return _extremes(values, np.rad2deg(poses))


def model_summary(arm: Puma560) -> str:
    """A plain-text summary of an arm's parameter set and the thesis comparisons."""
    p = arm.parameters
    lines = [
        f"parameter set: {p.name} ({p.description})",
        f"  file: {p.source}",
        f"  gravity: {p.gravity_m_s2} m/s^2",
        f"  payload: {arm.payload.name if arm.payload else 'none'}"
        f" (tool length {arm.tool_length_m:.5f} m)",
        "  link masses (kg): " + ", ".join(f"{link.mass_kg:g}" for link in p.links),
        "  rotor inertias Jm G^2 (kg m^2): "
        + ", ".join(f"{d.armature_kg_m2:.3f}" for d in p.drives),
        "tool tip at the thesis poses (m):",
    ]
    for label, pose in (
        ("stationary", trajectory.STATIONARY_POSE_DEG),
        ("start of linear/circle", trajectory.START_POSE_DEG),
        ("ready", (0.0, -90.0, 90.0, 0.0, 0.0, 0.0)),
    ):
        x, y, z = arm.fkine(np.deg2rad(pose))[:3, 3]
        lines.append(f"  {label:24s} q = {pose} deg -> ({x:+.5f}, {y:+.5f}, {z:+.5f})")
    bare = Puma560(p, None)
    full = joint2_gravity_over_ranges(bare)
    tooled = Puma560(p, load_payload("thesis"))
    tests = chapter5_joint2_gravity(bare, chapter5_test_poses(tooled))
    lo, hi = THESIS_JOINT2_GRAVITY_NM
    lines += [
        "joint-2 gravity torque, no payload (thesis: -0.72 to 62.5 N m; test poses solved with the"
        " thesis tool):",
        f"  over the joint-2/3 ranges: {full.min_Nm:+.2f} N m at (q2, q3) = "
        f"{_deg(full.min_at_deg)} to {full.max_Nm:+.2f} N m at {_deg(full.max_at_deg)}",
        f"  over the chapter-5 motions: {tests.min_Nm:+.2f} to {tests.max_Nm:+.2f} N m",
        f"  largest over the ranges vs thesis: {full.max_Nm:.2f} vs {hi} N m "
        f"({100 * (full.max_Nm / hi - 1):+.1f} %)",
    ]
    return "\n".join(lines)


SIX_DOF_POSE_DEG = (0.0, 0.0, 150.0, 0.0, 30.0, 0.0)


def face_force_loop_table(
    arm: Puma560,
    q_deg=SIX_DOF_POSE_DEG,
    M_kg: float = 20.0,
    M_rot_kg_m2=(0.4, 0.5, 0.75, 1.0, 2.0),
    elevations_deg=(90.0, 88.0, 86.0),
) -> str:
    """The force loop of Hogan's term restricted to what a flat tool face held flat on a face
    constrains (normal, two tilts; :func:`forcer.control.design.contact_force_loop`) at the
    six-DOF pose, for target inertias M (translations) and M_rot, on faces whose normal
    leans towards -x at the given elevations (90: horizontal). Prints the eigenvalues of
    I - Lambda_c N^T M^-1 N and the spectral radius, and the six-axis check beside it."""
    from forcer.control.design import contact_directions, contact_force_loop
    from forcer.control.impedance6 import Gains6, SixDofLaw

    q = np.radians(q_deg)
    law = SixDofLaw(arm, Gains6(K=np.ones(6), B=np.zeros(6), M=np.ones(6)))
    Lam = law.cartesian_inertia(arm.jacobian(q), arm.inertia(q))[0]
    lines = [
        f"force loop of a flat tool face held flat, q = {tuple(q_deg)} deg, M = {M_kg:g} kg "
        "(eigenvalues of I - Lambda_c N^T M^-1 N; inside the unit circle: settles)"
    ]
    for M_rot in M_rot_kg_m2:
        Minv = np.diag(1.0 / np.array([M_kg] * 3 + [M_rot] * 3))
        every = np.abs(np.linalg.eigvals(np.eye(6) - Lam @ Minv)).max()
        parts = []
        for elevation in elevations_deg:
            e = np.radians(elevation)
            loop = contact_force_loop(
                Lam, Minv, contact_directions([-np.cos(e), 0.0, np.sin(e)], True)
            )
            values = ", ".join(f"{v:.3f}" for v in np.sort(loop.eigenvalues.real))
            parts.append(f"elevation {elevation:g}: {values} (radius {loop.spectral_radius:.3f})")
        lines.append(
            f"  M_rot {M_rot:g} kg m^2: "
            + "; ".join(parts)
            + f"; every axis constrained: radius {every:.2f}"
        )
    return "\n".join(lines)


def _deg(pair: tuple[float, float]) -> str:
    return f"({pair[0]:.1f}, {pair[1]:.1f}) deg"
