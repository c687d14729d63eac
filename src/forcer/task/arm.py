"""What the refuelling task needs of the arm, and the coordinator's Servo processor behind it.

The task reads the arm (:class:`Reading`: the tool pose from all six encoders, the tip as the
law sees it, the interface force F_int) and commands it in chunks of servo cycles: a
straight-line ramp of the impedance law's set point x0 from one point to the next, with the
pose the six-DOF law holds for y and the orientation; and, for the abort, a joint-space move
to a tool pose. :class:`ServoArm` does this through the Servo processor's own calls
(``run_impedance``, ``move_to``); the unit tests drive the task through a kinematic fake of
the same calls.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forcer.control.trajectory import Interpolator, SetPointTable

__all__ = ["Reading", "ServoArm"]


@dataclass(frozen=True)
class Reading:
    """The arm after a chunk.

    Attributes:
        t_s: the simulated (servo) time.
        X_WT: the tool pose in world (4 x 4), from all six encoders (full kinematics).
        x_law_W_m: the tip as the impedance law sees it (world x, y, z): under the 2-DOF law
            links 2-3 in the arm's plane (y from X_WT), under the six-DOF law X_WT's.
        F_int: the interface force at the tip, world (N, N m; the wrench on the environment).
    """

    t_s: float
    X_WT: np.ndarray
    x_law_W_m: np.ndarray
    F_int: np.ndarray


class ServoArm:
    """The Servo processor as the task's arm.

    Args:
        servo: the coordinator's Servo processor, at the start pose, its law ready.
        q_hold_rad: the start pose (default: where the encoders are): under the 2-DOF law the
            set points of the PD joints 1, 4, 5, 6; under the six-DOF law the pose whose y
            and orientation are held first.

    Attributes:
        law: the servo's law (``simplified``, ``full``: the 2-DOF law; ``six-dof``).
        servo_period_s: the servo period.
        sensor_to_tip_m: LTS, the sensor centre to the tool tip (the controller model's
            payload, Table 4.2).
        stiffness_W_N_per_m: the law's translational stiffness K in world at the start pose
            (3 x 3; under the 2-DOF law diag(Kx, Kx, Kz): y is not commanded).
        start_hold_W: the tool pose at the start pose (4 x 4).
    """

    def __init__(self, servo, q_hold_rad=None) -> None:
        self.servo = servo
        q_start = servo.hw.read_encoders() if q_hold_rad is None else q_hold_rad
        self.q_hold = np.asarray(q_start, dtype=float).copy()
        self.law = servo.config.law
        self.servo_period_s = servo.config.clock.servo_period_s
        self.sensor_to_tip_m = servo.model.payload.sensor_to_tip_m
        self.start_hold_W = servo.model.fkine(self.q_hold)
        if self.law == "six-dof":
            R = servo.model.fkine(self.q_hold)[:3, :3]
            self.stiffness_W_N_per_m = servo.config.six_dof.gains.in_world(R)[0][:3, :3]
        else:
            Kx, Kz = np.asarray(servo.config.gains.K, dtype=float)
            self.stiffness_W_N_per_m = np.diag([Kx, Kx, Kz])

    def read(self) -> Reading:
        servo = self.servo
        q = servo.hw.read_encoders()
        X = servo.model.fkine(q)
        x = np.asarray(X[:3, 3], dtype=float)
        x_law = np.asarray(servo.tool_xz(), dtype=float)
        return Reading(
            servo.config.clock.time_s(servo.tick),
            X,
            np.array([x_law[0], x[1], x_law[1]]),
            np.asarray(servo.F_int, dtype=float),
        )

    def run_chunk(self, x0_from_W_m, x0_to_W_m, n_cycles: int, hold_W=None) -> None:
        """``n_cycles`` servo cycles of the impedance law, x0 (x, z) ramping from
        ``x0_from_W_m`` to ``x0_to_W_m``; ``hold_W`` (six-DOF law): the held pose (its y and
        orientation), else the PD joints hold the start pose."""
        table = SetPointTable([x0_from_W_m[[0, 2]], x0_to_W_m[[0, 2]]])
        interpolator = Interpolator(table, max(0, n_cycles - 1))
        if hold_W is not None:
            self.servo.run_impedance(interpolator, n_cycles, hold_pose_W=hold_W)
        else:
            self.servo.run_impedance(interpolator, n_cycles, self.q_hold)

    def move_to_pose(self, X_WT, duration_s: float, settle_s: float) -> None:
        """Leave the law: joint PD (the coordinator's move) to the joints of the tool pose
        ``X_WT`` over ``duration_s``, then hold for ``settle_s``. ModelInputError if no
        joints give that pose."""
        q = self.servo.hw.read_encoders()
        self.servo.move_to(self.servo.model.inverse_pose(X_WT, q), duration_s, settle_s=settle_s)
