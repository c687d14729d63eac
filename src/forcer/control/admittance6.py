"""Six-degree-of-freedom impedance realised by admittance (position-based impedance): the
target dynamics of :mod:`forcer.control.impedance6` integrated into a commanded tool pose,
which a stiff joint-space loop with an integral holds the arm at.

Hogan's law (eq. 3.20) makes the arm's own dynamics behave as the target impedance by
computing torques from the arm model; it counts on every joint moving when its torque asks it
to. Through a joint's friction it does not: on the PUMA's waist (about 25 N m of Coulomb
friction at the link, 34 N at the tool tip) a 1000 N/m impedance cannot place the tip across
a 1.27 mm clearance (docs/refuel.md). The admittance form keeps the same desired dynamics
(eq. 3.9 in six dimensions, as impedance6 writes it)

    M (dv_c/dt) = K e_c + B (v0 - v_c) - F_int,     e_c = (p0 - p_c, log(R0 R_c^T))

but integrates them, from the measured interface wrench F_int (N, N m; the wrench the tool
applies, about the tool tip, world axes), into a commanded pose (p_c, R_c) and twist v_c
(semi-implicit Euler at the servo period: v_c first, then the pose with the new v_c; the
orientation by the exponential map, R_c <- exp([w_c dt]x) R_c). The arm is then put at that
pose in joint space: q_c follows (p_c, R_c) by one Newton step a cycle from the last q_c
(q_c += J(q_c)^-1 (the pose error at q_c); q_c_dot = J(q_c)^-1 v_c; the manipulability stop
of the impedance law's singularity robustness, evaluated at q_c, keeps J invertible), and
each joint is driven by

    tau = S(q) + Kp (q_c - q) + Kv (q_c_dot - q_d) + i,   di/dt = Kp (q_c - q) / T_i

with ``i`` each joint's integral of its position error, bounded by the controller model's
breakaway friction (the integral takes out friction and gravity-model error; the bound keeps
a joint held against a wall from winding up past what friction can explain). At rest in
contact the commanded pose satisfies K e_c = F_int exactly as Hogan's law does (steady
press K e), and the arm sits at the commanded pose to within its joints' stick-slip step.

Stability in stiff contact: the joint loop's stiffness at the tip (k_q, about 5-50 kN/m with
the wrist PD's 60 rad/s) in series with the surface's closes a loop through the admittance;
per servo period dt the commanded pose moves by about k_q dt / B per metre of penetration, so
B must be well above k_q dt (a few hundred N s/m at 2 ms), and M above B dt for the explicit
integration. The refuelling task's admittance gains (data/tasks/refuel-6dof-admittance.toml)
are chosen so; the thesis's 2.5 kg and 100 N s/m are not.

Units: SI. No simulator: the model is the controller's own (fkine, jacobian, gravity).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from forcer.control.impedance6 import Gains6, LawOutput, SixDofLaw, orientation_error
from forcer.control.joint_pd import JointPD
from forcer.errors import ConfigError
from forcer.spatial import rotation_matrix

__all__ = ["AdmittanceLaw", "AdmittanceState"]


@dataclass
class AdmittanceState:
    """The admittance's state (the servo's :class:`~forcer.coordinator.state.State` carries
    the same fields): the commanded tool pose p_c_W, R_c_W and twist v_c_W (world axes), the
    commanded joints q_c_rad and their rates qd_c_rad_s, each joint's integral (N m)."""

    p_c_W: np.ndarray = field(default_factory=lambda: np.zeros(3))
    R_c_W: np.ndarray = field(default_factory=lambda: np.eye(3))
    v_c_W: np.ndarray = field(default_factory=lambda: np.zeros(6))
    q_c_rad: np.ndarray = field(default_factory=lambda: np.zeros(6))
    qd_c_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(6))
    integral_Nm: np.ndarray = field(default_factory=lambda: np.zeros(6))


@dataclass
class AdmittanceLaw:
    """The six-DOF target impedance as an admittance on a stiff joint-space loop. It holds no
    state: :meth:`reset` and :meth:`torque` set and advance the state they are given (an
    :class:`AdmittanceState`, or the servo's state, which has the same fields).

    Attributes:
        impedance: the six-DOF impedance law whose target dynamics (its gains) and
            singularity measure (its Cartesian inertia's largest effective mass, for the
            manipulability stop) are used.
        joint_pd: the joint-space loop's PD gains.
        integral_time_s: T_i of the joints' integral.
        integral_bound_Nm: each joint's integral bound (6, > 0).
        dt_s: the servo period the admittance is integrated by (s).
    """

    impedance: SixDofLaw
    joint_pd: JointPD
    integral_time_s: float
    integral_bound_Nm: np.ndarray
    dt_s: float

    def __post_init__(self) -> None:
        if not self.dt_s > 0:
            raise ConfigError(f"admittance dt_s must be > 0, got {self.dt_s!r}")
        if not self.integral_time_s > 0:
            raise ConfigError(
                f"admittance integral_time_s must be > 0, got {self.integral_time_s!r}"
            )
        bound = np.asarray(self.integral_bound_Nm, dtype=float)
        if bound.shape != (6,) or not np.all(np.isfinite(bound)) or not np.all(bound >= 0):
            raise ConfigError(
                f"admittance integral_bound_Nm must be 6 finite values >= 0, got "
                f"{self.integral_bound_Nm!r}"
            )
        self.integral_bound_Nm = bound

    @property
    def gains(self) -> Gains6:
        return self.impedance.gains

    def reset(self, state, q) -> None:
        """Start the commanded pose at the arm's pose ``q`` (at rest), the integral at zero."""
        q = np.asarray(q, dtype=float)
        X = self.impedance.model.fkine(q)
        state.p_c_W, state.R_c_W = X[:3, 3].copy(), X[:3, :3].copy()
        state.v_c_W = np.zeros(6)
        state.q_c_rad, state.qd_c_rad_s = q.copy(), np.zeros(6)
        state.integral_Nm = np.zeros(6)

    def torque(self, state, q, qd, p0_W, R0_W, v0_W, F_int_W) -> LawOutput:
        """One servo cycle (the impedance law's arguments, and the admittance's ``state``,
        advanced): the admittance integrated by ``dt_s`` from the interface wrench F_int_W,
        the commanded joints moved onto the commanded pose, the joint loop's torques.
        ``error_W`` is the measured pose's error from the target (p0, R0), as the impedance
        law's. ``state`` must have been :meth:`reset`."""
        dt_s = self.dt_s
        s = state
        m, law = self.impedance.model, self.impedance
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        p0_W = np.asarray(p0_W, dtype=float)
        # the admittance (eq. 3.9 in six dimensions), the commanded pose's own error
        K_W, B_W, Minv_W = self.gains.in_world(s.R_c_W)
        e_c = np.concatenate([p0_W - s.p_c_W, orientation_error(R0_W, s.R_c_W)])
        accel = Minv_W @ (
            K_W @ e_c + B_W @ (np.asarray(v0_W, float) - s.v_c_W) - np.asarray(F_int_W, dtype=float)
        )
        s.v_c_W = s.v_c_W + accel * dt_s
        s.p_c_W = s.p_c_W + s.v_c_W[:3] * dt_s
        s.R_c_W = rotation_matrix(s.v_c_W[3:] * dt_s) @ s.R_c_W
        # the commanded joints onto the commanded pose: one Newton step from the last
        X_c = m.fkine(s.q_c_rad)
        gap = np.concatenate([s.p_c_W - X_c[:3, 3], orientation_error(s.R_c_W, X_c[:3, :3])])
        J_c = m.jacobian(s.q_c_rad)
        _, mass, damping = law.cartesian_inertia(J_c, m.inertia(s.q_c_rad))
        if mass > (law.robustness.stop_mass_kg or np.inf):
            # the manipulability stop follows from the output; no step through J^-1 here
            g = m.gravity(q)
            return LawOutput(g, np.zeros(6), mass, damping, g)
        solved = np.linalg.solve(J_c, np.stack([gap, s.v_c_W], axis=1))
        s.q_c_rad = s.q_c_rad + solved[:, 0]
        s.qd_c_rad_s = solved[:, 1]
        # the stiff joint loop with its bounded integral
        error_q = s.q_c_rad - q
        bound = self.integral_bound_Nm
        s.integral_Nm = np.clip(
            s.integral_Nm + self.joint_pd.kp * error_q * dt_s / self.integral_time_s, -bound, bound
        )
        g = m.gravity(q)
        tau = (
            g + self.joint_pd.kp * error_q + self.joint_pd.kv * (s.qd_c_rad_s - qd) + s.integral_Nm
        )
        X = m.fkine(q)
        error = np.concatenate([p0_W - X[:3, 3], orientation_error(R0_W, X[:3, :3])])
        return LawOutput(tau, error, mass, damping, g)
