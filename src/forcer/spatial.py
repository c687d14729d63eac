"""Rigid transforms and mass properties in plain numpy.

Names follow the monogram convention: ``X_AB`` is the pose of frame B in frame A (4x4), ``p_AB``
the position of B's origin in A.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "combine_mass_properties",
    "dh_fixed_part",
    "dh_transform",
    "translation_z",
    "transform_mass_properties",
]


def dh_transform(q: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard Denavit-Hartenberg link transform ``Rz(q) Tz(d) Tx(a) Rx(alpha)`` (4x4)."""
    cq, sq, ca, sa = np.cos(q), np.sin(q), np.cos(alpha), np.sin(alpha)
    return np.array([
        [cq, -sq * ca, sq * sa, a * cq],
        [sq, cq * ca, -cq * sa, a * sq],
        [0.0, sa, ca, d],
        [0.0, 0.0, 0.0, 1.0],
    ])


def dh_fixed_part(d: float, a: float, alpha: float) -> np.ndarray:
    """The joint-independent part ``Tz(d) Tx(a) Rx(alpha)`` of a DH transform (4x4)."""
    return dh_transform(0.0, d, a, alpha)


def translation_z(length: float) -> np.ndarray:
    """Pure translation along z (4x4)."""
    X = np.eye(4)
    X[2, 3] = length
    return X


def transform_mass_properties(X_AB: np.ndarray, mass: float, com_B: np.ndarray,
                              inertia_B: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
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
    mass = sum(m for m, _, _ in bodies)
    if mass <= 0.0:
        return 0.0, np.zeros(3), sum(i for _, _, i in bodies)
    com = sum(m * c for m, c, _ in bodies) / mass
    inertia = np.zeros((3, 3))
    for m, c, i in bodies:
        r = c - com
        inertia += i + m * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
    return mass, com, inertia
