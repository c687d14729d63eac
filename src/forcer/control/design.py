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

__all__ = [
    "ContactForceLoop",
    "DesignCheck",
    "check_design",
    "contact_directions",
    "contact_force_loop",
    "free_response",
    "quasi_static_force",
    "settling_time_s",
    "target_dynamics",
]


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
        raise ConfigError(
            f"wn = {wn_rad_s:g} rad/s with K = {K_N_per_m:g} N/m gives M = {M:g} "
            "kg: no finite positive target mass; allowed: wn with 0 < K / wn^2 "
            "< inf"
        )
    return M, B


def free_response(M: float, B: float, K: float, t_s) -> np.ndarray:
    """e(t) / e(0) of the designed dynamics after a set-point step: eq. 3.9 with F_int = 0 and
    v0 = 0 gives M e'' + B e' + K e = 0 for e = x0 - x, from rest (e'(0) = 0). With
    sigma = B / 2M and w^2 = K / M - sigma^2:

        e / e0 = exp(-sigma t) (cos(w t) + sigma sin(w t) / w)       (w^2 > 0)

    with cosh, sinh for w^2 < 0 and the limit 1 + sigma t at w = 0 (critical damping), each
    written so it stays exact near zeta = 1; the overdamped form as exp((|w| - sigma) t)
    times bounded factors, so it does not overflow at long times (|w| < sigma).
    """
    if not (M > 0 and K > 0 and B >= 0):
        raise ConfigError(f"need M > 0, K > 0, B >= 0; got {M}, {B}, {K}")
    t = np.asarray(t_s, dtype=float)
    sigma = B / (2.0 * M)
    w2 = K / M - sigma * sigma
    x = math.sqrt(abs(w2)) * t
    if w2 >= 0:
        cos, sin_over_x = np.cos(x), np.sinc(x / math.pi)  # sin(x) / x, 1 at 0
    else:
        # exp(-sigma t) cosh x = exp(x - sigma t) (1 + exp(-2x)) / 2, and
        # exp(-sigma t) sinh(x) / x = exp(x - sigma t) (1 - exp(-2x)) / (2x)
        small = x < 1e-6
        decay = np.exp(x - sigma * t)
        one_minus_over_x = np.where(
            small, 2.0 - 2.0 * x, -np.expm1(-2.0 * x) / np.where(small, 1.0, x)
        )
        return 0.5 * decay * ((1.0 + np.exp(-2.0 * x)) + sigma * t * one_minus_over_x)
    return np.exp(-sigma * t) * (cos + sigma * t * sin_over_x)


def settling_time_s(
    M: float, B: float, K: float, band: float = 0.02, horizon_s: float = 100.0
) -> float:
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
            contact (None without a Cartesian inertia); with ``constrained`` directions, of
            the loop restricted to them (:func:`contact_force_loop`). The argument holds when
            the contact settles within one servo period (a stiff surface, a slow servo): F(k) =
            (I - Lambda M^-1) F(k-1) + ..., since the arm barely moves; a soft contact or a
            fast servo can stay stable beyond it (a 1 ms servo on the simulated aluminium
            plate does, with the thesis's M).
        safe_mass_kg: the smallest target mass per axis that keeps that loop inside the unit
            circle (Lambda_ii / 2; with ``constrained``, per constrained direction,
            (Lambda_c)_ii / 2), or None.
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


def check_design(
    M, B, K, servo_period_s: float, cartesian_inertia=None, axes=("x", "z"), constrained=None
) -> DesignCheck:
    """Check a diagonal (M, B, K) design (scalars or per axis) at a servo period.

    ``cartesian_inertia`` is the arm's Cartesian inertia Lambda at the tool along ``axes``
    (2x2 in x, z; for the six-DOF law 6x6 in the task frame, rotations in kg m^2 against
    M in kg m^2), for the force-loop check; ``constrained`` (n x c, e.g. from
    :func:`contact_directions`, in the same axes) restricts that check to the directions the
    contact constrains (:func:`contact_force_loop`).
    """
    n = len(axes)
    M, B, K = (np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy() for v in (M, B, K))
    if np.any(M <= 0) or np.any(K <= 0) or np.any(B < 0) or servo_period_s <= 0:
        raise ConfigError("M and K must be positive, B non-negative, the servo period positive")
    wn = np.sqrt(K / M)
    zeta = B / (2.0 * M * wn)
    pole_pairs = []
    for w, z in zip(wn, zeta):
        root = cmath.sqrt(complex(z * z - 1.0))
        pole_pairs.append([-z * w + w * root, -z * w - w * root])
    poles = np.array(pole_pairs)
    sigma_limit = -0.1 / servo_period_s
    warnings = []
    for axis, row in zip(axes, poles):
        worst = min(p.real for p in row)
        if worst < sigma_limit:
            warnings.append(
                f"{axis}: pole at sigma = {worst:.2f} 1/s is left of -0.1/Ts = "
                f"{sigma_limit:.2f} 1/s; the sampled system will not behave as "
                "designed (section 5.2.2)"
            )
    slow = np.array([max(p.real for p in row) for row in poles])
    settling = np.where(slow < 0, 4.0 / np.abs(slow), math.inf)
    eigenvalues = safe = None
    if cartesian_inertia is not None:
        Lam = np.asarray(cartesian_inertia, dtype=float)
        if constrained is None:
            eigenvalues = np.linalg.eigvals(np.eye(n) - Lam @ np.diag(1.0 / M))
            safe = np.diag(Lam) / 2.0
        else:
            loop = contact_force_loop(Lam, np.diag(1.0 / M), constrained)
            eigenvalues, safe, Lam = loop.eigenvalues, loop.safe_mass, loop.cartesian_inertia
            M = np.diag(np.linalg.inv(loop.target_inverse_mass))
        if np.any(np.abs(eigenvalues) >= 1.0):
            warnings.append(
                f"force loop: (I - Lambda M^-1) has eigenvalues {np.round(eigenvalues, 3)} "
                f"outside the unit circle: with M = {np.round(M, 3)} kg against the arm's "
                f"Cartesian inertia diag {np.round(np.diag(Lam), 2)} kg, on a contact stiff "
                f"enough to settle within one servo period the force chatters at half the servo "
                f"rate; M above {np.round(safe, 2)} kg is safe"
            )
    return DesignCheck(
        wn,
        zeta,
        poles,
        sigma_limit,
        np.exp(poles * servo_period_s),
        settling,
        1.0 / (20.0 * servo_period_s),
        eigenvalues,
        safe,
        warnings,
    )


def contact_directions(normal_W, bears_moment: bool) -> np.ndarray:
    """The directions a frictionless flat contact with outward normal ``normal_W`` (3,
    world) constrains, as orthonormal columns in the six-DOF axes (x, y, z, rx, ry, rz): a
    point (or an edge-free tip) only the normal, 6 x 1; a flat tool face held flat on it also
    the rotations about the two axes in the face, 6 x 3. Sliding along the face and turning
    about its normal stay free (friction 0.01 here, ignored)."""
    n = np.asarray(normal_W, dtype=float)
    n = n / np.linalg.norm(n)
    N = [np.concatenate([n, np.zeros(3)])]
    if bears_moment:
        u = np.cross([0.0, 0.0, 1.0], n)
        u = np.array([1.0, 0.0, 0.0]) if np.linalg.norm(u) < 1e-9 else u / np.linalg.norm(u)
        for axis in (u, np.cross(n, u)):
            N.append(np.concatenate([np.zeros(3), axis]))
    return np.column_stack(N)


@dataclass(frozen=True)
class ContactForceLoop:
    """The one-period force loop on a stiff contact, restricted to the directions it
    constrains (see :func:`contact_force_loop`).

    Attributes:
        constrained: N, the constrained directions (6 x c, orthonormal columns).
        cartesian_inertia: Lambda_c = (N^T Lambda^-1 N)^-1, the arm's inertia as the contact
            feels it (c x c; kg, kg m, kg m^2 blocks).
        target_inverse_mass: N^T M^-1 N (c x c).
        eigenvalues: of I - Lambda_c N^T M^-1 N.
        spectral_radius: the largest |eigenvalue| (below 1: the loop settles).
        safe_mass: (Lambda_c)_ii / 2 per constrained direction (kg or kg m^2).
    """

    constrained: np.ndarray
    cartesian_inertia: np.ndarray
    target_inverse_mass: np.ndarray
    eigenvalues: np.ndarray
    spectral_radius: float
    safe_mass: np.ndarray


def contact_force_loop(cartesian_inertia, Minv, constrained) -> ContactForceLoop:
    """The sampled force loop of Hogan's term on a stiff contact that constrains only the
    directions N (6 x c; :func:`contact_directions`), from the arm's Cartesian inertia Lambda
    (6 x 6) and the target's inverse inertia M^-1 (6 x 6, same axes).

    The arm obeys Lambda a = W - F (W the law's wrench, F the contact's, along N: F = N f);
    Hogan's term commands W = Lambda M^-1 (K e + B (v0 - v) - N f_m) + N f_m with f_m the
    force measured one period earlier. A contact stiff enough to stop the arm within a period
    keeps N^T a = 0, so f = f_m + Lambda_c N^T M^-1 (K e + ... - N f_m) with
    Lambda_c = (N^T Lambda^-1 N)^-1: f(k) = (I - Lambda_c N^T M^-1 N) f(k - 1) + ... .
    With N = I (every axis constrained) this is the six-axis check's I - Lambda M^-1; for a
    point contact along z it is 1 - Lambda_c / M_z with Lambda_c = 1 / (Lambda^-1)_zz, not
    Lambda_zz: the free directions let the arm give way, so the contact feels less inertia.
    """
    Lam = np.asarray(cartesian_inertia, dtype=float)
    N = np.asarray(constrained, dtype=float)
    if Lam.shape != (6, 6) or N.ndim != 2 or N.shape[0] != 6 or not 1 <= N.shape[1] <= 6:
        raise ConfigError(
            f"contact force loop: need a 6 x 6 Cartesian inertia and 6 x c "
            f"constrained directions (1 <= c <= 6), got {Lam.shape} and {N.shape}"
        )
    Lam_c = np.linalg.inv(N.T @ np.linalg.solve(Lam, N))
    Mc_inv = N.T @ np.asarray(Minv, dtype=float) @ N
    eigenvalues = np.linalg.eigvals(np.eye(N.shape[1]) - Lam_c @ Mc_inv)
    return ContactForceLoop(
        N, Lam_c, Mc_inv, eigenvalues, float(np.abs(eigenvalues).max()), np.diag(Lam_c) / 2.0
    )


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
    A = np.asarray(cartesian_inertia, dtype=float) / M  # Lambda M^-1 (columns scaled)
    Ke = K * np.asarray(error_xz, dtype=float)
    if force_term == "hogan":
        return Ke
    if force_term == "thesis":
        return np.linalg.solve(A + 2.0 * np.eye(2), A @ Ke)
    if force_term == "passive":
        return A @ Ke
    raise ConfigError(f"no statics for force term {force_term!r}; use hogan, thesis or passive")
