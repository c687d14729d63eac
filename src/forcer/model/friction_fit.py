"""Friction and gravity identification: the fitting maths only (no simulator, no time).

Constant-velocity sweeps of one joint (the others held) give, per stretch of the sweep, the
mean joint angle q, the mean velocity q_d and the mean actuator torque tau (current x torque
constant x gear ratio). With one joint turning, the rest of the arm is one rigid body turning
about that joint's axis, so its gravity torque is exactly ``A cos q + B sin q`` (no constant:
the torque of a weight about an axis is the weight's lever arm, which turns with q). Inertial
torques vanish at constant velocity, and the centrifugal ones too: a joint's own diagonal
inertia does not depend on its own angle. So

    tau = A cos q + B sin q + Tc+ [q_d > 0] + Tc- [q_d < 0] + B_v q_d

is linear in (A, B, Tc+, Tc-, B_v): one least-squares fit per joint, with the standard errors
of its covariance. The direction-dependent part of Coulomb friction, (Tc+ + Tc-) / 2, acts like
a constant load; only the sweep's width (well over 90 deg) separates it from gravity.

A joint at rest is held by any torque between its breakaway levels, so a static torque reading
says little about gravity on a joint with stiction. The gravity fit therefore uses quasi-static
readings: at each pose the joint crawls slowly both ways, and the mean torque less the
identified Coulomb asymmetry is the gravity torque there. Those readings fit the first moments
(m c) of links 2 and 3 by Pinocchio's joint-torque regressor, as the smallest change from a prior
parameter set (the controller's own) that explains them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from forcer.errors import ModelInputError

__all__ = ["BreakawayFit", "SweepFit", "fit_breakaway", "fit_first_moments", "fit_sweep"]


@dataclass(frozen=True)
class SweepFit:
    """One joint's sweep fit (joint side; standard errors ``*_se``).

    Attributes:
        gravity_cos_Nm, gravity_sin_Nm: the gravity torque along the sweep, A cos q + B sin q.
        coulomb_positive_Nm, coulomb_negative_Nm: Tc+ (>= 0) and Tc- (<= 0).
        viscous_Nm_s_per_rad: B_v.
        residual_rms_Nm: RMS of the fit's residuals.
        n_points: stretches fitted.
    """

    gravity_cos_Nm: float
    gravity_sin_Nm: float
    coulomb_positive_Nm: float
    coulomb_negative_Nm: float
    viscous_Nm_s_per_rad: float
    standard_errors: dict
    residual_rms_Nm: float
    n_points: int

    def gravity_Nm(self, q_rad) -> np.ndarray:
        """The fitted gravity torque at joint angle(s) q (rad)."""
        q = np.asarray(q_rad, dtype=float)
        return self.gravity_cos_Nm * np.cos(q) + self.gravity_sin_Nm * np.sin(q)

    def friction_Nm(self, qd_rad_s) -> np.ndarray:
        """The fitted Coulomb + viscous friction at velocity q_d (0 at rest)."""
        qd = np.asarray(qd_rad_s, dtype=float)
        coulomb = np.where(
            qd > 0, self.coulomb_positive_Nm, np.where(qd < 0, self.coulomb_negative_Nm, 0.0)
        )
        return coulomb + self.viscous_Nm_s_per_rad * qd


def fit_sweep(q_rad, qd_rad_s, tau_Nm) -> SweepFit:
    """Least-squares fit of the sweep model (module docstring) to stretches of constant-velocity
    sweeps: arrays of mean angle, mean velocity and mean torque, both directions present."""
    q, qd, tau = (np.asarray(a, dtype=float).ravel() for a in (q_rad, qd_rad_s, tau_Nm))
    if not (len(q) == len(qd) == len(tau)):
        raise ModelInputError(
            f"fit_sweep: q, qd and tau differ in length ({len(q)}, {len(qd)}, {len(tau)})"
        )
    if not (np.isfinite(q).all() and np.isfinite(qd).all() and np.isfinite(tau).all()):
        raise ModelInputError("fit_sweep: q, qd and tau must be finite")
    if (qd > 0).sum() < 3 or (qd < 0).sum() < 3:
        raise ModelInputError("fit_sweep: needs at least 3 stretches in each direction")
    X = np.column_stack([np.cos(q), np.sin(q), qd > 0, qd < 0, qd]).astype(float)
    coef, *_ = np.linalg.lstsq(X, tau, rcond=None)
    residual = tau - X @ coef
    dof = max(len(tau) - X.shape[1], 1)
    covariance = residual @ residual / dof * np.linalg.inv(X.T @ X)
    se = np.sqrt(np.diag(covariance))
    names = (
        "gravity_cos_Nm",
        "gravity_sin_Nm",
        "coulomb_positive_Nm",
        "coulomb_negative_Nm",
        "viscous_Nm_s_per_rad",
    )
    gravity_cos, gravity_sin, coulomb_positive, coulomb_negative, viscous = map(float, coef)
    return SweepFit(
        gravity_cos,
        gravity_sin,
        coulomb_positive,
        coulomb_negative,
        viscous,
        standard_errors=dict(zip(names, map(float, se))),
        residual_rms_Nm=float(np.sqrt(np.mean(residual**2))),
        n_points=len(tau),
    )


@dataclass(frozen=True)
class BreakawayFit:
    """Breakaway (static) friction per direction from torque ramps: the mean over the ramps
    and its spread (sample standard deviation; 0 for one ramp)."""

    static_positive_Nm: float
    static_negative_Nm: float
    static_positive_sd_Nm: float
    static_negative_sd_Nm: float
    n_positive: int
    n_negative: int


def fit_breakaway(breakaway_Nm) -> BreakawayFit:
    """Breakaway levels from the torques (net of gravity) at which ramps broke the joint free:
    positive values from ramps up, negative from ramps down."""
    values = np.asarray(breakaway_Nm, dtype=float).ravel()
    up, down = values[values > 0], values[values < 0]
    if len(up) == 0 or len(down) == 0 or not np.isfinite(values).all():
        raise ModelInputError(
            f"fit_breakaway: needs finite breakaways in both directions, got {values.tolist()}"
        )
    sd = lambda a: float(a.std(ddof=1)) if len(a) > 1 else 0.0  # noqa: E731
    return BreakawayFit(float(up.mean()), float(down.mean()), sd(up), sd(down), len(up), len(down))


def _first_moment_columns(model: pin.Model, bodies) -> np.ndarray:
    """Regressor columns of the first moments (m c_x, m c_y, m c_z) of the given joints' bodies
    (Pinocchio's parameter order per body: m, m c, I)."""
    return np.array([10 * (b - 1) + k for b in bodies for k in (1, 2, 3)])


def fit_first_moments(model: pin.Model, q_rows, joint_index, tau_Nm, bodies=(2, 3)):
    """The first moments of ``bodies`` (Pinocchio joint ids, 1-based) that explain measured
    gravity torques with the smallest change from the model's own.

    Args:
        model: the prior Pinocchio model (the controller's); its inertias are not changed.
        q_rows: (n, 6) poses; joint_index: (n,) which joint (0-based) each reading is of;
            tau_Nm: (n,) the gravity torque measured on that joint at that pose.
    Returns:
        ((len(bodies), 3) first moments m c in each body's joint frame (kg m), the RMS of the
        readings' residual before and after (N m)).
    """
    q_rows = np.asarray(q_rows, dtype=float)
    joint_index = np.asarray(joint_index, dtype=int)
    tau = np.asarray(tau_Nm, dtype=float)
    if (
        q_rows.ndim != 2
        or q_rows.shape[1] != model.nq
        or not (len(q_rows) == len(joint_index) == len(tau))
    ):
        raise ModelInputError("fit_first_moments: q_rows (n, 6), joint_index (n,) and tau (n,)")
    data = model.createData()
    zero = np.zeros(model.nv)
    prior = np.concatenate(
        [model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)]
    )
    columns = _first_moment_columns(model, bodies)
    rows = []
    for q, j in zip(q_rows, joint_index):
        Y = pin.computeJointTorqueRegressor(model, data, q, zero, zero)
        rows.append(Y[j])
    Y = np.array(rows)
    before = tau - Y @ prior
    # minimum norm: moments the readings cannot see (along a joint axis) keep the prior's
    delta, *_ = np.linalg.lstsq(Y[:, columns], before, rcond=1e-6)
    after = before - Y[:, columns] @ delta
    moments = (prior[columns] + delta).reshape(len(bodies), 3)
    return moments, float(np.sqrt(np.mean(before**2))), float(np.sqrt(np.mean(after**2)))
