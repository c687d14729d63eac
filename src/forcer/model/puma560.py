"""The PUMA 560 model: forward kinematics (0T6 extended to the tool tip), the geometric
Jacobian, and the full dynamics and friction of eq. 3.19.

Units: joint angles in rad, SI elsewhere. World frame W = DH frame 0 of the thesis (Fig. 4.2):
origin on the waist axis at shoulder height, z up, gravity along -z.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from forcer.errors import ModelInputError
from forcer.model.dynamics import RigidBodyDynamics
from forcer.model.friction import FrictionModel, MotorModel
from forcer.model.parameters import Puma560Parameters, load_parameters, preset_path
from forcer.model.payload import Payload, load_payload
from forcer.spatial import dh_transform, rotation_vector

__all__ = ["Puma560", "as_joint_vector"]

_DEFAULT_PAYLOAD = "thesis"


def as_joint_vector(values, name: str = "q") -> np.ndarray:
    """``values`` as a finite float array of shape (6,), or a ModelInputError saying why not."""
    array = np.asarray(values, dtype=float)
    if array.shape != (6,):
        raise ModelInputError(f"{name} must have shape (6,), got {array.shape}")
    if not np.isfinite(array).all():
        raise ModelInputError(f"{name} must be finite, got {array}")
    return array


class Puma560:
    """A PUMA 560 arm built from one parameter set, with an optional payload.

    Build it with :meth:`from_preset` or :meth:`from_file`. The thesis payload (Table 4.2:
    JR3 transducer plus nozzle tool) is attached by default; ``payload=None`` gives the bare arm
    with the tool point at the joint-6 flange.
    """

    def __init__(self, parameters: Puma560Parameters, payload: Payload | None) -> None:
        self.parameters = parameters
        self.payload = payload
        self.tool_length_m = payload.tool_length_m if payload is not None else 0.0
        self.gravity_m_s2 = parameters.gravity_m_s2
        self.joint_limits_rad = parameters.joint_limits_rad
        self.friction_model = FrictionModel.from_parameters(parameters)
        # per joint: the measured bound on this set's gravity error (N m, 0: not measured)
        self.gravity_error_Nm = np.array([d.gravity_error_Nm for d in parameters.drives])
        self.gravity_error_Nm.setflags(write=False)
        self.motors = MotorModel.from_parameters(parameters)
        self.dynamics = RigidBodyDynamics(parameters, payload)

    # -- construction ----------------------------------------------------------------------
    @classmethod
    def from_preset(
        cls, name: str = "thesis", payload: str | Path | Payload | None = _DEFAULT_PAYLOAD
    ) -> Puma560:
        """A shipped parameter set by name (``"thesis"``, ``"corke-1994"``)."""
        return cls.from_file(preset_path(name), payload=payload)

    @classmethod
    def from_file(
        cls, path: str | Path, payload: str | Path | Payload | None = _DEFAULT_PAYLOAD
    ) -> Puma560:
        """A parameter set from a TOML file in the format of ``forcer/data/puma560``."""
        if payload is not None and not isinstance(payload, Payload):
            payload = load_payload(payload)
        return cls(load_parameters(path), payload)

    def __repr__(self) -> str:
        payload = self.payload.name if self.payload is not None else None
        return f"Puma560(parameters={self.parameters.name!r}, payload={payload!r})"

    # -- kinematics ------------------------------------------------------------------------
    def link_poses(self, q) -> list[np.ndarray]:
        """Poses X_W1 ... X_W6 of the DH link frames in world (frame 6 at the flange), by the
        plain DH product A_1 ... A_6: the reference the Pinocchio kinematics are tested against."""
        q = as_joint_vector(q)
        p = self.parameters
        X = np.eye(4)
        poses = []
        for i in range(6):
            X = X @ dh_transform(q[i], p.d_m[i], p.a_m[i], p.alpha_rad[i])
            poses.append(X)
        return poses

    def fkine(self, q) -> np.ndarray:
        """Pose of the tool tip in world, X_WT (4x4): the thesis's 0T6 (eq. 3.22) extended by
        the tool length along a. Its rotation block is the [n s a] matrix 0R6.

        Computed by Pinocchio (about 1 us); ``link_poses`` is the plain DH reference it is
        tested against."""
        return self.dynamics.tool_pose(as_joint_vector(q))

    def tool_tip_positions(self, q_rows) -> np.ndarray:
        """Tool-tip positions in world (n, 3) for n joint vectors (n, 6) at once: the plain DH
        product A_1 ... A_6 (eq. 3.22) and the tool length along a, vectorised over the rows
        (for logs and plots, where a per-row ``fkine`` would cost a call per row)."""
        q_rows = np.asarray(q_rows, dtype=float)
        if q_rows.ndim != 2 or q_rows.shape[1] != 6:
            raise ModelInputError(f"q_rows must have shape (n, 6), got {q_rows.shape}")
        p = self.parameters
        ct, st = np.cos(q_rows), np.sin(q_rows)  # (n, 6): every joint at once
        ca, sa = np.cos(p.alpha_rad), np.sin(p.alpha_rad)
        A = np.zeros((len(q_rows), 6, 4, 4))
        A[..., 0, 0], A[..., 0, 1], A[..., 0, 2], A[..., 0, 3] = ct, -st * ca, st * sa, p.a_m * ct
        A[..., 1, 0], A[..., 1, 1], A[..., 1, 2], A[..., 1, 3] = st, ct * ca, -ct * sa, p.a_m * st
        A[..., 2, 1], A[..., 2, 2], A[..., 2, 3] = sa, ca, p.d_m
        A[..., 3, 3] = 1.0
        X = A[:, 0]
        for i in range(1, 6):
            X = X @ A[:, i]
        return X[:, :3, 3] + self.tool_length_m * X[:, :3, 2]

    def jacobian(self, q) -> np.ndarray:
        """Geometric Jacobian of the tool tip in world (6x6), rows (vx, vy, vz, wx, wy, wz):
        column i is (z_{i-1} x (p_tip - o_{i-1}), z_{i-1}) (eq. 3.28 for all six joints)."""
        return self.dynamics.tool_jacobian(as_joint_vector(q))

    def inverse_pose(self, X_target, q_start, iterations: int = 30) -> np.ndarray:
        """Joints near ``q_start`` that put the tool tip at ``X_target`` (4x4, world): Newton on
        all six joints with the geometric Jacobian (eq. 3.28) and the pose error (position;
        log(R_target R^T)), to 1e-9. ModelInputError if it does not get there."""
        X_target = np.asarray(X_target, dtype=float)
        q = as_joint_vector(q_start).copy()
        for _ in range(iterations):
            X = self.fkine(q)
            error = np.concatenate(
                [X_target[:3, 3] - X[:3, 3], rotation_vector(X_target[:3, :3] @ X[:3, :3].T)]
            )
            if np.abs(error).max() < 1e-9:
                return q
            q = q + np.linalg.lstsq(self.jacobian(q), error, rcond=None)[0]
        raise ModelInputError(
            f"inverse_pose: no joints within 1e-9 of the pose after "
            f"{iterations} Newton steps from q = {np.degrees(q_start)} deg"
        )

    def jacobian_dot_qd(self, q, qd) -> np.ndarray:
        """J_dot q_d (6): the tool tip's acceleration (linear, angular; world axes) at
        q_dd = 0, for the Coriolis term of the Cartesian laws."""
        return self.dynamics.tool_jacobian_dot_qd(as_joint_vector(q), as_joint_vector(qd, "qd"))

    def within_limits(self, q) -> bool:
        """True if every joint angle lies inside its range (limits included)."""
        q = as_joint_vector(q)
        lower, upper = self.joint_limits_rad[:, 0], self.joint_limits_rad[:, 1]
        return bool(np.all((q >= lower) & (q <= upper)))

    # -- dynamics (eq. 3.19) ---------------------------------------------------------------
    def inertia(self, q) -> np.ndarray:
        """I(q): 6x6 joint-space inertia with the reflected rotor inertias (kg m^2)."""
        return self.dynamics.inertia(as_joint_vector(q))

    def gravity(self, q) -> np.ndarray:
        """S(q) of eq. 3.19: the joint torques the actuators must supply to hold the arm and
        payload still (N m)."""
        return self.dynamics.gravity(as_joint_vector(q))

    def coriolis(self, q, qd) -> np.ndarray:
        """C(q, q_d) of eq. 3.19: Coriolis and centrifugal torques (N m)."""
        return self.dynamics.coriolis(as_joint_vector(q), as_joint_vector(qd, "qd"))

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """C(q, q_d) as a 6x6 matrix, with I_dot = C + C^T (for the friction observer)."""
        return self.dynamics.coriolis_matrix(as_joint_vector(q), as_joint_vector(qd, "qd"))

    def friction(self, qd) -> np.ndarray:
        """V(q_d) of eq. 3.19: Coulomb + viscous friction torque while moving, as a torque the
        actuators must supply (same sign as q_d; N m). See ``friction_model`` for stiction."""
        return self.friction_model.torque(as_joint_vector(qd, "qd"))

    # -- the thesis's 2-DOF closed forms ---------------------------------------------------
    def planar(self, singularity_margin_deg: float = 2.0):
        """Closed forms for links 2 and 3 with joints 1, 4, 5, 6 at zero (thesis 3.1.6)."""
        from forcer.model.planar import PlanarArm

        return PlanarArm(self, singularity_margin_deg=singularity_margin_deg)
