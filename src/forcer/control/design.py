"""Design helpers for the impedance law: target dynamics from (wn, zeta, K) and the
discrete-time checks of thesis section 5.2.2, plus the sampled force-feedback loop.

Eq. 3.14-3.15: wn = sqrt(K / M), 2 zeta wn = B / M, so M = K / wn^2 and B = 2 zeta wn M.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, field

import numpy as np

from forcer.errors import ConfigError

__all__ = ["DesignCheck", "check_design", "free_response", "quasi_static_force",
           "settling_time_s", "target_dynamics"]


def target_dynamics(wn_rad_s: float, zeta: float, K_N_per_m: float) -> tuple[float, float]:
    """(M kg, B N s/m) for a natural frequency, damping ratio and stiffness (eq. 3.14-3.15).

    Table 5.4: (7.0, 1.0, 300) -> (6.122, 85.714); Table 5.5: (10.0, 1.15, 300) -> (3.0, 69.0).
    """
    if not (wn_rad_s > 0 and zeta >= 0 and K_N_per_m > 0):
        raise ConfigError(f"need wn > 0, zeta >= 0, K > 0; got {wn_rad_s}, {zeta}, {K_N_per_m}")
    wn2 = wn_rad_s**2
    M = K_N_per_m / wn2 if wn2 > 0 else math.inf
    B = 2.0 * zeta * wn_rad_s * M
    if not (math.isfinite(M) and math.isfinite(B) and M > 0):
        raise ConfigError(f"wn = {wn_rad_s:g} rad/s with K = {K_N_per_m:g} N/m gives M = {M:g} "
                          "kg: no finite positive target mass; allowed: wn with 0 < K / wn^2 "
                          "< inf")
    return M, B


def free_response(M: float, B: float, K: float, t_s) -> np.ndarray:
    """e(t) / e(0) of the designed dynamics after a set-point step: eq. 3.9 with F_int = 0 and
    v0 = 0 gives M e'' + B e' + K e = 0 for e = x0 - x, from rest (e'(0) = 0). With
    sigma = B / 2M and w^2 = K / M - sigma^2:

        e / e0 = exp(-sigma t) (cos(w t) + sigma sin(w t) / w)       (w^2 > 0)

    with cosh, sinh for w^2 < 0 and the limit 1 + sigma t at w = 0 (critical damping), each
    written so it stays exact near zeta = 1.
    """
    if not (M > 0 and K > 0 and B >= 0):
        raise ConfigError(f"need M > 0, K > 0, B >= 0; got {M}, {B}, {K}")
    t = np.asarray(t_s, dtype=float)
    sigma = B / (2.0 * M)
    w2 = K / M - sigma * sigma
    x = math.sqrt(abs(w2)) * t
    if w2 >= 0:
        cos, sin_over_x = np.cos(x), np.sinc(x / math.pi)          # sin(x) / x, 1 at 0
    else:
        small = x < 1e-6
        cos = np.cosh(x)
        sin_over_x = np.where(small, 1.0 + x * x / 6.0, np.sinh(x) / np.where(small, 1.0, x))
    return np.exp(-sigma * t) * (cos + sigma * t * sin_over_x)


def settling_time_s(M: float, B: float, K: float, band: float = 0.02,
                    horizon_s: float = 100.0) -> float:
    """When the designed free response (:func:`free_response`) last leaves +-band of zero
    (default 2 %), to 0.1 ms, within ``horizon_s`` (inf if it never settles there)."""
    t = np.arange(0.0, horizon_s, 1e-4)
    outside = np.nonzero(np.abs(free_response(M, B, K, t)) > band)[0]
    if len(outside) and outside[-1] == len(t) - 1:
        return math.inf
    return float(t[outside[-1] + 1]) if len(outside) else 0.0


@dataclass(frozen=True)
class DesignCheck:
    """What a design does when sampled at ``servo_period_s`` (per Cartesian axis: x, z for
    the 2-DOF law; x, y, z, rx, ry, rz for the six-DOF law).

    Attributes:
        wn_rad_s, zeta: the continuous design, per axis.
        poles_s: s-plane poles per axis (2 each).
        sigma_limit: -0.1 / Ts; poles left of it break the continuous design (section 5.2.2).
        poles_z: the sampled design's z-plane poles, exp(s Ts).
        settling_time_s: 4 / |sigma| of the slower pole, per axis.
        structural_limit_Hz: the highest controllable structural mode, 1 / (20 Ts).
        force_loop_eigenvalues: of (I - Lambda M^-1), the one-period force loop on a stiff
            contact (None without a Cartesian inertia). The argument holds when the contact
            settles within one servo period (a stiff surface, a slow servo): F(k) =
            (I - Lambda M^-1) F(k-1) + ..., since the arm barely moves; a soft contact or a
            fast servo can stay stable beyond it (a 1 ms servo on the simulated aluminium
            plate does, with the thesis's M).
        safe_mass_kg: the smallest target mass per axis that keeps that loop inside the unit
            circle (Lambda_ii / 2), or None.
        warnings: plain-language warnings.
    """

    wn_rad_s: np.ndarray
    zeta: np.ndarray
    poles_s: np.ndarray
    sigma_limit: float
    poles_z: np.ndarray
    settling_time_s: np.ndarray
    structural_limit_Hz: float
    force_loop_eigenvalues: np.ndarray | None
    safe_mass_kg: np.ndarray | None
    warnings: list = field(default_factory=list)


def check_design(M, B, K, servo_period_s: float, cartesian_inertia=None,
                 axes=("x", "z")) -> DesignCheck:
    """Check a diagonal (M, B, K) design (scalars or per axis) at a servo period.

    ``cartesian_inertia`` is the arm's Cartesian inertia Lambda at the tool along ``axes``
    (2x2 in x, z; for the six-DOF law 6x6 in the task frame, rotations in kg m^2 against
    M in kg m^2), for the force-loop check.
    """
    n = len(axes)
    M, B, K = (np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy() for v in (M, B, K))
    if np.any(M <= 0) or np.any(K <= 0) or np.any(B < 0) or servo_period_s <= 0:
        raise ConfigError("M and K must be positive, B non-negative, the servo period positive")
    wn = np.sqrt(K / M)
    zeta = B / (2.0 * M * wn)
    poles = []
    for w, z in zip(wn, zeta):
        root = cmath.sqrt(complex(z * z - 1.0))
        poles.append([-z * w + w * root, -z * w - w * root])
    poles = np.array(poles)
    sigma_limit = -0.1 / servo_period_s
    warnings = []
    for axis, row in zip(axes, poles):
        worst = min(p.real for p in row)
        if worst < sigma_limit:
            warnings.append(f"{axis}: pole at sigma = {worst:.2f} 1/s is left of -0.1/Ts = "
                            f"{sigma_limit:.2f} 1/s; the sampled system will not behave as "
                            "designed (section 5.2.2)")
    slow = np.array([max(p.real for p in row) for row in poles])
    settling = np.where(slow < 0, 4.0 / np.abs(slow), math.inf)
    eigenvalues = safe = None
    if cartesian_inertia is not None:
        Lam = np.asarray(cartesian_inertia, dtype=float)
        eigenvalues = np.linalg.eigvals(np.eye(n) - Lam @ np.diag(1.0 / M))
        safe = np.diag(Lam) / 2.0
        if np.any(np.abs(eigenvalues) >= 1.0):
            warnings.append(
                f"force loop: (I - Lambda M^-1) has eigenvalues {np.round(eigenvalues, 3)} outside "
                f"the unit circle: with M = {np.round(M, 3)} kg against the arm's Cartesian inertia "
                f"diag {np.round(np.diag(Lam), 2)} kg, on a contact stiff enough to settle within "
                f"one servo period the force chatters at half the servo rate; M above "
                f"{np.round(safe, 2)} kg is safe")
    return DesignCheck(wn, zeta, poles, sigma_limit, np.exp(poles * servo_period_s), settling,
                       1.0 / (20.0 * servo_period_s), eigenvalues, safe, warnings)


def quasi_static_force(force_term: str, cartesian_inertia, M, K, error_xz) -> np.ndarray:
    """F_int (x, z) at rest in contact, from the closed-loop statics of each law.

    At rest the law's torque equals S + J^T F (the arm holds the contact), so with
    A = Lambda M^-1 (Lambda = J^-T I J^-1 the Cartesian inertia) and e = x0 - x:

    - "hogan", +(J^T - IJM): A (K e - F) = 0, so F = K e;
    - "thesis", -(J^T + IJM): A K e = (2 I + A) F, so F = (2 I + A)^-1 A K e, which is
      K e / (1 + 2 M / Lambda) on one axis;
    - "passive", no force term: F = A K e (the arm's inertia over the target's, times K e;
      the wrist's PD compliance comes on top where the load bends the wrist).
    """
    M = np.broadcast_to(np.asarray(M, dtype=float), (2,))
    K = np.broadcast_to(np.asarray(K, dtype=float), (2,))
    A = np.asarray(cartesian_inertia, dtype=float) / M        # Lambda M^-1 (columns scaled)
    Ke = K * np.asarray(error_xz, dtype=float)
    if force_term == "hogan":
        return Ke
    if force_term == "thesis":
        return np.linalg.solve(A + 2.0 * np.eye(2), A @ Ke)
    if force_term == "passive":
        return A @ Ke
    raise ConfigError(f"no statics for force term {force_term!r}; use hogan, thesis or passive")
