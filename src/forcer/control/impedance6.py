"""Six-degree-of-freedom Cartesian impedance for all six joints: Hogan's law (thesis eq. 3.20,
Appendix A) for n = 6, in the operational-space form with the Cartesian inertia Lambda(q).

Desired dynamics (eq. 3.9 in six dimensions, a0 = 0 as in the thesis):

    M (dv/dt) = K e + B (v0 - v) - F_int

with the pose error e = (p0 - p, log(R0 R^T)) (m, rad; world axes), the twist v = J q_d
(tool-tip velocity and angular velocity, world axes), the target twist v0, and F_int the
wrench the tool applies to the environment (N, N m; about the tool tip, world axes: the
force pipeline's F_int), so the environment's torque on the joints is -J^T F_int. With the
arm dynamics I(q) q_dd + C(q, q_d) + S(q) = tau - J^T F_int (eq. 3.19) and dv/dt = J q_dd +
J_dot q_d, solving for tau gives eq. 3.20 for six joints:

    tau = I J^-1 M^-1 [K e + B (v0 - v)] + S + C + (J^T - I J^-1 M^-1) F_int - I J^-1 J_dot q_d

and, since I J^-1 = J^T Lambda with Lambda = (J I^-1 J^T)^-1 (J square), the standard
operational-space (Khatib) form this module computes:

    tau = J^T [Lambda M^-1 (K e + B (v0 - v)) - Lambda J_dot q_d] + C + S + FT F_int

Force terms FT (``FORCE_TERMS``, the same names and signs as the 2-DOF law of
:mod:`forcer.control.impedance`, whose signs the plate press proved): "hogan"
J^T (1 - Lambda M^-1) = (J^T - IJM) (default); "thesis" -J^T (1 + Lambda M^-1) as eq. 3.20
prints it; "positive" +J^T (1 + Lambda M^-1) (diverges on a stiff surface); "passive" 0 (the
thesis's passive compliance: steady press Lambda M^-1 K e). One more law shape,
"stiffness", is the peers' Cartesian PD with gravity (no inertia shaping, no force
feedback, no Coriolis terms): tau = J^T [K e + B (v0 - v)] + S; at rest it also presses K e.

Orientation error: e_rot = log(R0 R^T), the rotation vector (axis times angle, |e_rot| <= pi)
of the rotation that takes the present tool orientation R = R_WT onto the target R0, in world
axes (left/spatial form). It is exact (not a small-angle form): R0 = exp([e_rot]x) R. The log
goes through the unit quaternion with the sign rule w >= 0 (the shorter of the two rotations,
no jump at small angles). Never Euler-angle differences.

Task frame: K, B, M are diagonal per axis (x, y, z, rx, ry, rz) in a frame F: "world"
(R_WF = 1), "tool" (R_WF = R_WT, the present tool orientation: the impedance turns with the
tool) or "fixed" (a given constant R_WF, e.g. a port axis). In world axes each is
R6 diag(.) R6^T with R6 = diag(R_WF, R_WF).

Singularity-robust Cartesian inertia (damped least squares). Rotations are scaled to lengths
by ``length_scale_m`` (S = diag(1, 1, 1, L, L, L)), so that Lambda_s^-1 = S J I^-1 J^T S has
eigenvalues mu_i in 1/kg (mu_i = 1 / the effective mass along eigen-direction i). With
mu_0 = 1 / ``damping_mass_kg`` and the damping schedule

    lambda^2 = max(0, mu_0^2 - mu_min^2)           (Chiaverini's form with lambda_max = mu_0)

Lambda_s = U diag(mu_i / (mu_i^2 + lambda^2)) U^T and Lambda = S Lambda_s S. Away from
singularities (mu_min >= mu_0) lambda = 0 and Lambda is exactly (J I^-1 J^T)^-1; below, the
stiffest direction's mass is mu_min / mu_0^2, which falls linearly to 0 at the singularity, so
no effective mass exceeds ``damping_mass_kg`` and J^T Lambda stays bounded (the law gives up
the singular direction instead of commanding huge torques). The manipulability limit
``stop_mass_kg`` (if set) stops the arm where the undamped largest effective mass 1 / mu_min
exceeds it. For the PUMA's wrist singularity (q5 = 0) with the thesis tool, L = 0.35 m: 1/mu_min
is about 3.1 kg / sin^2(q5) near it (500 kg at |q5| = 4.5 deg, 2500 kg at 2 deg).

Units: SI; the law runs at the servo rate, every term from the present state (no Parallel
processor lag).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from forcer.control.design import target_dynamics
from forcer.errors import ConfigError
from forcer.spatial import rotation_matrix, rotation_vector

if TYPE_CHECKING:
    from forcer.model.puma560 import Puma560

__all__ = [
    "FORCE_TERMS",
    "TASK_FRAMES",
    "Gains6",
    "LawOutput",
    "SingularityRobustness",
    "SixDofLaw",
    "flat_contact_orientation_error",
    "orientation_error",
    "quasi_static_wrench",
    "rotation_matrix",
    "rotation_vector",
]

FORCE_TERMS = ("hogan", "thesis", "positive", "passive", "stiffness")
TASK_FRAMES = ("world", "tool", "fixed")
AXES = ("x", "y", "z", "rx", "ry", "rz")


# -- rotations ------------------------------------------------------------------------------
def orientation_error(R_target, R) -> np.ndarray:
    """e_rot = log(R_target R^T) (rad, world axes): the rotation taking R onto R_target,
    R_target = exp([e_rot]x) R. Changing the world frame by Q maps it to Q e_rot; a common tool
    offset (R_target P, R P) leaves it unchanged."""
    return rotation_vector(np.asarray(R_target) @ np.asarray(R).T)


def flat_contact_orientation_error(R_target, R_start, normal_W) -> np.ndarray:
    """The orientation error log(R_target R_flat^T) (rad, world axes) with the tool's flat
    end held flat on a face of outward normal ``normal_W``: R_flat is the start orientation
    R_start turned by the smallest rotation that takes the tool axis (its z column, pointing
    out of the tool's end) onto -n. Hogan's law then presses the moment K_rot times it (the
    rotational press: R_start already flat, R_target tilted by theta, error theta; a face
    tilted by alpha under an untilted target: error alpha about the face's tilt axis, the
    sign turning the tool back). The error has no part along n (no twist about the normal)."""
    a = np.asarray(R_start, dtype=float)[:, 2]
    b = -np.asarray(normal_W, dtype=float) / np.linalg.norm(normal_W)
    axis = np.cross(a, b)
    s = float(np.linalg.norm(axis))
    w = axis / s * math.atan2(s, float(a @ b)) if s > 1e-12 else np.zeros(3)
    return orientation_error(R_target, rotation_matrix(w) @ np.asarray(R_start, dtype=float))


# -- configuration ---------------------------------------------------------------------------
def _positive6(name: str, value, allow_zero: bool) -> np.ndarray:
    array = np.broadcast_to(np.asarray(value, dtype=float), (6,)).copy()
    ok = np.all(np.isfinite(array)) and (np.all(array >= 0) if allow_zero else np.all(array > 0))
    if not ok:
        raise ConfigError(
            f"six-dof impedance {name} must be 6 finite values "
            f"{'>= 0' if allow_zero else '> 0'} (x, y, z, rx, ry, rz), got {array}"
        )
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class Gains6:
    """Diagonal target impedance per axis (x, y, z, rx, ry, rz) in the task frame.

    Attributes:
        K: N/m (translations), N m/rad (rotations).
        B: N s/m, N m s/rad.
        M: kg, kg m^2.
        task_frame: "world", "tool" or "fixed".
        R_WF: the fixed task frame's orientation in world (3x3), for "fixed" only.
    """

    K: np.ndarray
    B: np.ndarray
    M: np.ndarray
    task_frame: str = "world"
    R_WF: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("K", "B", "M"):
            object.__setattr__(self, name, _positive6(name, getattr(self, name), name == "B"))
        if self.task_frame not in TASK_FRAMES:
            raise ConfigError(
                f"six-dof task_frame {self.task_frame!r} is not allowed; allowed: "
                f"{', '.join(TASK_FRAMES)}"
            )
        if self.task_frame == "fixed":
            R = np.asarray(self.R_WF, dtype=float) if self.R_WF is not None else None
            if (
                R is None
                or R.shape != (3, 3)
                or not np.all(np.isfinite(R))
                or not np.allclose(R @ R.T, np.eye(3), atol=1e-9)
                or not np.linalg.det(R) > 0
            ):
                raise ConfigError(
                    "six-dof task_frame 'fixed' needs R_WF, a 3x3 rotation matrix "
                    f"(orthonormal, det +1), got {self.R_WF!r}"
                )
            R = R.copy()
            R.setflags(write=False)
            object.__setattr__(self, "R_WF", R)
        elif self.R_WF is not None:
            raise ConfigError(
                f"six-dof R_WF is only for task_frame 'fixed', not {self.task_frame!r}"
            )

    @classmethod
    def from_design(
        cls,
        wn_rad_s: float,
        zeta: float,
        K_N_per_m: float,
        wn_rot_rad_s: float,
        zeta_rot: float,
        K_rot_Nm_per_rad: float,
        task_frame: str = "world",
        R_WF=None,
    ) -> Gains6:
        """Gains from (wn, zeta, K) per kind of axis, the same on the three of each (eq. 3.14-
        3.15)."""
        M, B = target_dynamics(wn_rad_s, zeta, K_N_per_m)
        M_rot, B_rot = target_dynamics(wn_rot_rad_s, zeta_rot, K_rot_Nm_per_rad)
        return cls(
            K=np.repeat([K_N_per_m, K_rot_Nm_per_rad], 3),
            B=np.repeat([B, B_rot], 3),
            M=np.repeat([M, M_rot], 3),
            task_frame=task_frame,
            R_WF=R_WF,
        )

    def R_WF_now(self, R_WT: np.ndarray) -> np.ndarray:
        """The task frame's orientation in world at the present tool orientation."""
        if self.task_frame == "world":
            return np.eye(3)
        if self.task_frame == "tool":
            return R_WT
        assert self.R_WF is not None  # "fixed": __post_init__ required it
        return self.R_WF

    def in_world(self, R_WT: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(K_W, B_W, M^-1_W): the 6x6 gains in world axes, R6 diag(.) R6^T."""
        R = self.R_WF_now(R_WT)
        R6 = np.zeros((6, 6))
        R6[:3, :3] = R6[3:, 3:] = R
        return ((R6 * self.K) @ R6.T, (R6 * self.B) @ R6.T, (R6 / self.M) @ R6.T)


@dataclass(frozen=True)
class SingularityRobustness:
    """The damped-least-squares Cartesian inertia and the manipulability limit (see the module
    docstring for the schedule).

    Attributes:
        length_scale_m: L, the length one radian counts as when rotations and translations are
            compared (default 0.35 m, about the thesis tool's length).
        damping_mass_kg: damping starts where the largest effective (scaled) Cartesian mass
            1 / mu_min exceeds it; no effective mass of the damped Lambda exceeds it.
        stop_mass_kg: SafetyStop where 1 / mu_min exceeds it (None: never; the damped law is
            bounded through the singularity). Default 1e5 kg: |q5| below about 0.3 deg.
    """

    length_scale_m: float = 0.35
    damping_mass_kg: float = 500.0
    stop_mass_kg: float | None = 1e5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.length_scale_m) and self.length_scale_m > 0):
            raise ConfigError(
                f"six-dof length_scale_m must be > 0 and finite, got {self.length_scale_m!r}"
            )
        if not (math.isfinite(self.damping_mass_kg) and self.damping_mass_kg > 0):
            raise ConfigError(
                f"six-dof damping_mass_kg must be > 0 and finite, got {self.damping_mass_kg!r}"
            )
        if self.stop_mass_kg is not None and not (self.stop_mass_kg > self.damping_mass_kg):
            raise ConfigError(
                f"six-dof stop_mass_kg must be above damping_mass_kg "
                f"({self.damping_mass_kg:g} kg) or None, got {self.stop_mass_kg!r}"
            )


@dataclass(frozen=True)
class LawOutput:
    """One evaluation of the six-DOF law.

    Attributes:
        tau: joint torques (N m, 6).
        error_W: pose error (p0 - p in m, log(R0 R^T) in rad), world axes.
        effective_mass_kg: 1 / mu_min, the largest effective (scaled) Cartesian mass of the
            undamped Lambda (the manipulability measure the limits use).
        damping: lambda of the DLS schedule (1/kg; 0 away from singularities).
        gravity_Nm: S(q), the model's gravity torques in ``tau`` (for a friction
            compensation that needs the torque beyond gravity).
    """

    tau: np.ndarray
    error_W: np.ndarray
    effective_mass_kg: float
    damping: float
    gravity_Nm: np.ndarray


@dataclass
class SixDofLaw:
    """The six-DOF impedance law on the controller's arm model (a
    :class:`~forcer.model.puma560.Puma560`: its ``fkine``, ``jacobian``, ``inertia``,
    ``coriolis``, ``gravity`` and ``jacobian_dot_qd``).

    Attributes:
        model: the controller's arm model.
        gains: the target impedance.
        force_term: one of FORCE_TERMS.
        robustness: the DLS schedule and the manipulability limit.
    """

    model: Puma560
    gains: Gains6
    force_term: str = "hogan"
    robustness: SingularityRobustness = field(default_factory=SingularityRobustness)

    def __post_init__(self) -> None:
        if self.force_term not in FORCE_TERMS:
            raise ConfigError(
                f"six-dof force term {self.force_term!r} is not one of {', '.join(FORCE_TERMS)}"
            )
        L = self.robustness.length_scale_m
        self._S = np.array([1.0, 1.0, 1.0, L, L, L])

    def cartesian_inertia(self, J: np.ndarray, I: np.ndarray) -> tuple[np.ndarray, float, float]:
        """(Lambda, 1 / mu_min, lambda): the damped Cartesian inertia at the tool tip (world
        axes; kg, kg m, kg m^2 blocks), the largest effective scaled mass and the damping."""
        S = self._S
        Js = J * S[:, None]
        inverse = Js @ np.linalg.solve(I, Js.T)  # Lambda_s^-1 = S J I^-1 J^T S
        inverse = 0.5 * (inverse + inverse.T)
        mu, U = np.linalg.eigh(inverse)
        mu_min = max(float(mu[0]), 0.0)
        mu_0 = 1.0 / self.robustness.damping_mass_kg
        damping2 = max(0.0, mu_0 * mu_0 - mu_min * mu_min)
        mu = np.maximum(mu, 0.0)
        scaled = (U * (mu / (mu * mu + damping2) if damping2 > 0 else 1.0 / mu)) @ U.T
        mass = math.inf if mu_min <= 0.0 else 1.0 / mu_min
        return scaled * np.outer(S, S), mass, math.sqrt(damping2)

    def torque(self, q, qd, p0_W, R0_W, v0_W, F_int_W) -> LawOutput:
        """The law's joint torques for the state (q, q_d), the target pose (p0_W, R0_W), the
        target twist v0_W (6) and the interface wrench F_int_W (6, about the tool tip)."""
        m = self.model
        X_WT = m.fkine(q)
        R_WT = X_WT[:3, :3]
        error = np.empty(6)
        error[:3] = np.asarray(p0_W, dtype=float) - X_WT[:3, 3]
        error[3:] = orientation_error(R0_W, R_WT)
        J = m.jacobian(q)
        v = J @ qd
        K_W, B_W, Minv_W = self.gains.in_world(R_WT)
        spring = K_W @ error + B_W @ (np.asarray(v0_W, dtype=float) - v)
        g = m.gravity(q)
        I = m.inertia(q)
        Lam, mass, damping = self.cartesian_inertia(J, I)
        term = self.force_term
        if term == "stiffness":
            return LawOutput(J.T @ spring + g, error, mass, damping, g)
        F = np.asarray(F_int_W, dtype=float)
        LMinv = Lam @ Minv_W
        wrench = LMinv @ spring - Lam @ m.jacobian_dot_qd(q, qd)
        if term == "hogan":
            wrench += F - LMinv @ F
        elif term == "thesis":
            wrench -= F + LMinv @ F
        elif term == "positive":
            wrench += F + LMinv @ F
        return LawOutput(J.T @ wrench + m.coriolis(q, qd) + g, error, mass, damping, g)


def quasi_static_wrench(force_term: str, cartesian_inertia, Minv_W, K_W, error_W) -> np.ndarray:
    """F_int (6, world) at rest in contact, from the closed-loop statics (the six-DOF
    :func:`forcer.control.design.quasi_static_force`): at rest the law's torque equals
    S + J^T F, so with A = Lambda M^-1: "hogan" and "stiffness" F = K e; "thesis"
    F = (2 + A)^-1 A K e; "passive" F = A K e."""
    Ke = np.asarray(K_W) @ np.asarray(error_W, dtype=float)
    A = np.asarray(cartesian_inertia) @ np.asarray(Minv_W)
    if force_term in ("hogan", "stiffness"):
        return Ke
    if force_term == "thesis":
        return np.linalg.solve(A + 2.0 * np.eye(6), A @ Ke)
    if force_term == "passive":
        return A @ Ke
    raise ConfigError(
        f"no statics for force term {force_term!r}; use hogan, stiffness, thesis or passive"
    )
