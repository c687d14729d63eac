"""Shared geometry of the simulated hardware: rotations as MuJoCo quaternions, and the
half-scale refuelling nozzle and port (Appendix B), which the tool and the UARRSI scene must
agree on."""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = [
    "INCH",
    "NOZZLE_CLEARANCE_M",
    "NOZZLE_HEAD_LENGTH_M",
    "NOZZLE_HEAD_RADIUS_M",
    "PORT_RADIUS_M",
    "quat_of",
]

INCH = 0.0254
# Half-scale UARRSI receiver port (Appendix B: 5.305 in across at full scale), straight bore.
PORT_RADIUS_M = 0.5 * 5.305 * INCH / 2.0
NOZZLE_CLEARANCE_M = 0.05 * INCH  # radial, as the mock-up nozzle was made
NOZZLE_HEAD_RADIUS_M = PORT_RADIUS_M - NOZZLE_CLEARANCE_M
NOZZLE_HEAD_LENGTH_M = 0.5 * 6.245 * INCH  # half the full-scale insertion depth


def quat_of(R: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a rotation matrix."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.asarray(R, dtype=float).reshape(-1))
    return quat
