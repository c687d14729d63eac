"""Rigid transforms and mass properties in plain numpy.

Names follow the monogram convention: ``X_AB`` is the pose of frame B in frame A (4x4), ``p_AB``
the position of B's origin in A.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "combine_mass_properties",
    "dh_fixed_part",
    "dh_transform",
    "rotation_matrix",
    "rotation_vector",
    "translation_z",
    "transform_mass_properties",
]


def dh_transform(q: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard Denavit-Hartenberg link transform ``Rz(q) Tz(d) Tx(a) Rx(alpha)`` (4x4)."""
    cq, sq, ca, sa = np.cos(q), np.sin(q), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [cq, -sq * ca, sq * sa, a * cq],
            [sq, cq * ca, -cq * sa, a * sq],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_fixed_part(d: float, a: float, alpha: float) -> np.ndarray:
    """The joint-independent part ``Tz(d) Tx(a) Rx(alpha)`` of a DH transform (4x4)."""
    return dh_transform(0.0, d, a, alpha)


def translation_z(length: float) -> np.ndarray:
    """Pure translation along z (4x4)."""
    X = np.eye(4)
    X[2, 3] = length
    return X


def transform_mass_properties(
    X_AB: np.ndarray, mass: float, com_B: np.ndarray, inertia_B: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """Express a body's centre of mass and inertia (about its COM), given in B, in frame A."""
    R_AB = X_AB[:3, :3]
    return mass, R_AB @ com_B + X_AB[:3, 3], R_AB @ inertia_B @ R_AB.T


def combine_mass_properties(
    bodies: list[tuple[float, np.ndarray, np.ndarray]],
) -> tuple[float, np.ndarray, np.ndarray]:
    """One rigid body from several, all in the same frame: (mass, com, inertia about com).

    Each body is (mass, com, inertia about its own com); the parallel-axis theorem moves every
    inertia to the combined centre of mass.
    """
    mass = float(sum(m for m, _, _ in bodies))
    if mass <= 0.0:
        return 0.0, np.zeros(3), sum((i for _, _, i in bodies), np.zeros((3, 3)))
    com = sum((m * c for m, c, _ in bodies), np.zeros(3)) / mass
    inertia = np.zeros((3, 3))
    for m, c, i in bodies:
        r = c - com
        inertia += i + m * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
    return mass, com, inertia


def _skew(w) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rotation_matrix(w) -> np.ndarray:
    """exp([w]x): the rotation by |w| rad about w / |w| (Rodrigues)."""
    w = np.asarray(w, dtype=float)
    angle = float(np.linalg.norm(w))
    W = _skew(w)
    if angle < 1e-8:
        return np.eye(3) + W + 0.5 * W @ W
    return np.eye(3) + math.sin(angle) / angle * W + (1.0 - math.cos(angle)) / angle**2 * W @ W


def rotation_vector(R) -> np.ndarray:
    """log(R): the rotation vector (axis times angle, angle in [0, pi]) of a rotation matrix,
    through its unit quaternion with w >= 0 (Shepperd's branch choice for accuracy)."""
    R = np.asarray(R, dtype=float)
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    # quaternion (w, x, y, z), from the largest of 1 + trace and the diagonal's branches
    if trace >= max(R[0, 0], R[1, 1], R[2, 2]):
        w = 0.5 * math.sqrt(max(0.0, 1.0 + trace))
        v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (4.0 * w)
    else:
        i = int(np.argmax([R[0, 0], R[1, 1], R[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 0.5 * math.sqrt(max(0.0, 1.0 + R[i, i] - R[j, j] - R[k, k]))
        v = np.zeros(3)
        v[i] = s
        v[j] = (R[j, i] + R[i, j]) / (4.0 * s)
        v[k] = (R[k, i] + R[i, k]) / (4.0 * s)
        w = (R[k, j] - R[j, k]) / (4.0 * s)
    if w < 0.0:  # the sign rule: q and -q are the same rotation
        w, v = -w, -v
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        return 2.0 * v  # angle -> 0: 2 atan2(s, w) / s -> 2
    return 2.0 * math.atan2(s, w) / s * v
