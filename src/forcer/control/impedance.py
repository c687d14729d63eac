"""Hogan's impedance law for links 2 and 3 (thesis 3.1.4-3.1.6, Appendix A), in the thesis's
coefficient form.

Desired dynamics (eq. 3.9): F_int = K (x0 - x) + B (v0 - v) - M dv/dt, with F_int the force the
tool applies to the environment, so the environment's torque on the links is -J^T F_int.
Solving with the arm dynamics (eq. 3.19) for the actuator torques gives

    tau = I J^-1 M^-1 [K (x0 - L(q)) + B (v0 - J q_d)] + S(q) + V(q_d)
          + (J^T - I J^-1 M^-1) F_int - I J^-1 J_dot q_d + C(q, q_d)        (Hogan, eq. 3.20)

The simplified law (eq. 3.21) drops C, J_dot and v0; with IJM = I J^-1 M^-1,
IJMBJ = IJM B J and the force term FT it is

    tau = IJM K (x0 - L(q)) + S(q) - IJMBJ q_d + FT F_int (+ V(q_d), added by the servo)

The thesis's first recommendation (section 6.2) puts the commanded-velocity term of eq. 3.20
back: + IJM B v0, with v0 the set point's velocity (the option ``velocity_term``).

Force terms (``FORCE_TERMS``): "hogan" FT = +(J^T - IJM), the designed behaviour (default);
"thesis" FT = -(J^T + IJM), as eq. 3.20-3.21 and CIMPG2VAX 2.0 print it (the SIGN WARNING of
thesis-notes.md: stable, but the steady force is K d / (1 + 2 M / Lambda)); "positive"
FT = +(J^T + IJM), positive force feedback, which diverges on a stiff surface (kept to prove
it); "passive" FT = 0, the passive-compliance law of section 5.4.2.

Units: x, z in m; forces N; torques N m; the law runs at the servo rate, the coefficients at
the Parallel processor's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forcer.control.design import target_dynamics
from forcer.errors import ConfigError

__all__ = [
    "FORCE_TERMS",
    "ImpedanceCoefficients",
    "ImpedanceGains",
    "full_law_torque",
    "impedance_coefficients",
    "simplified_law_torque",
]

FORCE_TERMS = ("hogan", "thesis", "positive", "passive")


@dataclass(frozen=True)
class ImpedanceGains:
    """Diagonal target impedance along world x and z: K (N/m), B (N s/m), M (kg)."""

    K: np.ndarray
    B: np.ndarray
    M: np.ndarray

    def __post_init__(self) -> None:
        for name in ("K", "B", "M"):
            value = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (2,)).copy()
            if (
                not np.all(np.isfinite(value))
                or np.any(value < 0)
                or (name != "B" and np.any(value <= 0))
            ):
                raise ConfigError(f"impedance {name} must be positive and finite, got {value}")
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def from_design(cls, wn_rad_s: float, zeta: float, K_N_per_m: float) -> ImpedanceGains:
        """Gains from (wn, zeta, K), the same on both axes (eq. 3.14-3.15)."""
        M, B = target_dynamics(wn_rad_s, zeta, K_N_per_m)
        return cls(K=np.full(2, K_N_per_m), B=np.full(2, B), M=np.full(2, M))


@dataclass(frozen=True)
class ImpedanceCoefficients:
    """The Parallel processor's 14 numbers, computed from (q2, q3) = ``q23``:
    IJM (2x2), IJMBJ (2x2), the force term (2x2) and S (2)."""

    q23: np.ndarray
    IJM: np.ndarray
    IJMBJ: np.ndarray
    force_term: np.ndarray
    S: np.ndarray

    def as_vector(self) -> np.ndarray:
        """The 14 numbers in CIMPG2VAX order: IJM, IJMBJ, force term (row-major), S."""
        return np.concatenate(
            [self.IJM.ravel(), self.IJMBJ.ravel(), self.force_term.ravel(), self.S]
        )


def _force_term(kind: str, J: np.ndarray, IJM: np.ndarray) -> np.ndarray:
    if kind == "hogan":
        return J.T - IJM
    if kind == "thesis":
        return -(J.T + IJM)
    if kind == "positive":
        return J.T + IJM
    if kind == "passive":
        return np.zeros((2, 2))
    raise ConfigError(f"force term {kind!r} is not one of {', '.join(FORCE_TERMS)}")


def impedance_coefficients(
    planar, q23, gains: ImpedanceGains, force_term: str = "hogan", model: str = "exact"
) -> ImpedanceCoefficients:
    """IJM = I J^-1 M^-1, IJMBJ = IJM B J, the force term and S(q) at q23 (eq. 3.21).

    ``model`` picks I and S: "exact" (closed forms of the parameter set) or "thesis" (the
    printed eq. 3.32-3.35). Raises SingularityError near the 2-DOF singularity.
    """
    q23 = np.asarray(q23, dtype=float)
    if model == "exact":
        I, S = planar.inertia(q23), planar.gravity(q23)
    elif model == "thesis":
        I, S = planar.inertia_thesis(q23), planar.gravity_thesis(q23)
    else:
        raise ConfigError(f"model must be 'exact' or 'thesis', got {model!r}")
    J = planar.jacobian(q23)
    IJM = I @ planar.inverse_jacobian(q23) / gains.M  # column j scaled by 1/M_j
    IJMBJ = (IJM * gains.B) @ J
    return ImpedanceCoefficients(q23.copy(), IJM, IJMBJ, _force_term(force_term, J, IJM), S)


def simplified_law_torque(
    c: ImpedanceCoefficients, gains: ImpedanceGains, x0_xz, x_xz, qd23, F_int_xz, v0_xz=None
) -> np.ndarray:
    """Eq. 3.21 without V: IJM K (x0 - x) + S - IJMBJ q_d + FT F_int (N m, joints 2-3); given
    the set point's velocity ``v0_xz`` (m/s), with eq. 3.20's commanded-velocity term
    IJM B v0 (the recommendation of section 6.2)."""
    target = gains.K * (np.asarray(x0_xz) - np.asarray(x_xz))
    if v0_xz is not None:
        target = target + gains.B * np.asarray(v0_xz)
    return c.IJM @ target + c.S - c.IJMBJ @ np.asarray(qd23) + c.force_term @ np.asarray(F_int_xz)


def full_law_torque(
    planar, q23, qd23, gains: ImpedanceGains, x0_xz, v0_xz, F_int_xz, force_term: str = "hogan"
) -> np.ndarray:
    """Eq. 3.20 (A.20) without V, every term computed from the present state (exact model):
    I J^-1 M^-1 [K (x0 - x) + B (v0 - J q_d)] + S + FT F_int - I J^-1 J_dot q_d + C."""
    q23 = np.asarray(q23, dtype=float)
    qd23 = np.asarray(qd23, dtype=float)
    I = planar.inertia(q23)
    J = planar.jacobian(q23)
    IJ = I @ planar.inverse_jacobian(q23)
    IJM = IJ / gains.M
    x = planar.position(q23)
    target = gains.K * (np.asarray(x0_xz) - x) + gains.B * (np.asarray(v0_xz) - J @ qd23)
    return (
        IJM @ target
        + planar.gravity(q23)
        + _force_term(force_term, J, IJM) @ F_int_xz
        - IJ @ (planar.jacobian_dot(q23, qd23) @ qd23)
        + planar.coriolis(q23, qd23)
    )
