"""Full 6-DOF rigid-body dynamics of the PUMA 560 through Pinocchio.

The Pinocchio model is built from a :class:`Puma560Parameters` set and an optional
:class:`Payload` (no second copy of any number). Joint i rotates about z_{i-1}; its Pinocchio
joint frame coincides with DH frame i-1 at q_i = 0, and link i (given in DH frame i) hangs off it
through the fixed part ``Tz(d_i) Tx(a_i) Rx(alpha_i)`` of the DH transform. The payload is rigidly
attached to link 6 at the flange (DH frame 6), its centre of gravity ``cg_from_flange_m`` along
the tool axis. The reflected rotor inertias Jm G^2 are Pinocchio's ``armature``.

Eq. 3.19: ``tau = I(q) q_dd + C(q, q_d) + V(q_d) + S(q)``; this module gives I, C and S (the
friction V is in :mod:`forcer.model.friction`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from forcer.model.parameters import Puma560Parameters
from forcer.model.payload import Payload
from forcer.spatial import dh_fixed_part, translation_z

__all__ = ["RigidBodyDynamics"]

TOOL_FRAME = "tool_tip"


class RigidBodyDynamics:
    """Inertia, Coriolis and gravity of the whole arm (Pinocchio; C++ speed).

    Not thread-safe: it owns one Pinocchio ``Data`` workspace.
    """

    def __init__(self, params: Puma560Parameters, payload: Payload | None) -> None:
        model = pin.Model()
        model.name = f"puma560-{params.name}"
        model.gravity = pin.Motion(np.array([0.0, 0.0, -params.gravity_m_s2, 0.0, 0.0, 0.0]))
        parent = 0
        X_parent_joint = pin.SE3.Identity()
        for i in range(6):
            joint = model.addJoint(parent, pin.JointModelRZ(), X_parent_joint, f"joint{i + 1}")
            X_joint_link = dh_fixed_part(params.d_m[i], params.a_m[i], params.alpha_rad[i])
            link = params.links[i]
            inertia = pin.Inertia(link.mass_kg, np.array(link.com_m), np.array(link.inertia_kg_m2))
            model.appendBodyToJoint(joint, inertia, pin.SE3(X_joint_link))
            parent = joint
            X_parent_joint = pin.SE3(X_joint_link)
        X_joint6_flange = X_parent_joint.homogeneous
        tool_length = 0.0
        if payload is not None:
            X_joint6_cg = X_joint6_flange @ translation_z(payload.cg_from_flange_m)
            model.appendBodyToJoint(
                parent,
                pin.Inertia(payload.mass_kg, np.zeros(3), np.array(payload.inertia_about_cg_kg_m2)),
                pin.SE3(X_joint6_cg),
            )
            tool_length = payload.tool_length_m
        X_joint6_tip = X_joint6_flange @ translation_z(tool_length)
        model.addFrame(pin.Frame(TOOL_FRAME, parent, pin.SE3(X_joint6_tip), pin.FrameType.OP_FRAME))
        model.armature = np.array([d.armature_kg_m2 for d in params.drives])
        self.model = model
        self.data = model.createData()
        self.tool_frame_id = model.getFrameId(TOOL_FRAME)

    def inertia(self, q: np.ndarray) -> np.ndarray:
        """I(q) of eq. 3.19: 6x6 joint-space inertia, rotor inertias included (kg m^2)."""
        upper = pin.crba(self.model, self.data, q)
        return np.triu(upper) + np.triu(upper, 1).T

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """S(q) of eq. 3.19: joint torques that hold the arm and payload still (N m)."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q_d) of eq. 3.19: Coriolis and centrifugal joint torques (N m)."""
        return pin.computeCoriolisMatrix(self.model, self.data, q, qd) @ qd

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q_d) as a matrix (C q_d is :meth:`coriolis`), the one with I_dot = C + C^T."""
        return pin.computeCoriolisMatrix(self.model, self.data, q, qd).copy()

    def tool_pose(self, q: np.ndarray) -> np.ndarray:
        """Pose of the tool tip in world, X_WT (4x4), from Pinocchio (a cross-check of fkine)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.tool_frame_id].homogeneous.copy()

    def tool_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian of the tool tip, world-aligned, rows (v, w) (6x6)."""
        return pin.computeFrameJacobian(
            self.model, self.data, q, self.tool_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        ).copy()

    def tool_jacobian_dot_qd(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """J_dot q_d of the tool tip (6; m/s^2, rad/s^2; world axes, rows (a, alpha)): the
        classical acceleration of the tip point with q_dd = 0, so that d/dt (J q_d) =
        J q_dd + J_dot q_d."""
        pin.forwardKinematics(self.model, self.data, q, qd, np.zeros(self.model.nv))
        return pin.getFrameClassicalAcceleration(
            self.model, self.data, self.tool_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        ).vector.copy()
