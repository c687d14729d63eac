"""Trajectories. For now: the exact geometry of the thesis's chapter-5 test motions
(thesis-notes.md section 7; tables 5.4-5.6), in the world xz plane of links 2-3.

Set-point tables, interpolation and CSV loading arrive with the coordinator.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "CIRCLE_CENTRE_XZ_M",
    "CIRCLE_RADIUS_M",
    "LINEAR_X_M",
    "LINEAR_Z_END_M",
    "LINEAR_Z_START_M",
    "START_POSE_DEG",
    "STATIONARY_POSE_DEG",
    "circle_path_xz",
    "linear_path_xz",
]

STATIONARY_POSE_DEG = (0.0, -135.0, 135.0, 0.0, 0.0, 0.0)   # Table 5.4 (tip X -0.32565, Z 1.1439)
START_POSE_DEG = (0.0, -115.0, 0.0, 0.0, 0.0, 0.0)          # start of the linear and circle tests
LINEAR_X_M = -0.9339                                        # the linear test runs straight down
LINEAR_Z_START_M = 0.01853
LINEAR_Z_END_M = -0.33086
CIRCLE_CENTRE_XZ_M = (-0.934, -0.156)
CIRCLE_RADIUS_M = 0.175                                     # starts at the top, moving +X


def linear_path_xz(n_points: int) -> np.ndarray:
    """(n, 2) tool positions (x, z) of the linear test, evenly spaced from start to end."""
    z = np.linspace(LINEAR_Z_START_M, LINEAR_Z_END_M, n_points)
    return np.column_stack([np.full(n_points, LINEAR_X_M), z])


def circle_path_xz(n_points: int) -> np.ndarray:
    """(n, 2) tool positions (x, z) once round the test circle, from the top towards +X."""
    theta = np.linspace(0.0, 2.0 * np.pi, n_points)
    cx, cz = CIRCLE_CENTRE_XZ_M
    return np.column_stack([cx + CIRCLE_RADIUS_M * np.sin(theta),
                            cz + CIRCLE_RADIUS_M * np.cos(theta)])
