"""A friction observer: the joint torques the arm model does not explain, estimated every servo
cycle from the generalized momentum, so the servo can cancel them (the thesis's friction
compensation recommendation, section 6.2, without a friction model's switching on the sign of
a noisy velocity).

With the arm dynamics of eq. 3.19 written for the momentum p = I(q) q_d, and I_dot = C + C^T
for Pinocchio's Coriolis matrix C(q, q_d),

    dp/dt = tau + tau_ext - beta(q, q_d),      beta = S(q) - C(q, q_d)^T q_d,

where tau is the motor torque sent and tau_ext every torque the model leaves out. The residual

    r(t) = K_O [p(t) - p(0) - integral_0^t (tau + r - beta) ds]

obeys dr/dt = K_O (tau_ext - r): a first-order estimate of tau_ext with bandwidth K_O (1/s),
needing no joint acceleration (De Luca and Mattone's generalized-momentum observer). tau_ext
is the contact, -J^T F_int (F_int the wrench the tool applies, measured by the wrist sensor),
plus d, the joint friction and the model's errors (its gravity, inertia). The contact is
measured, so it goes in with the known torques,

    r(t) = K_O [p(t) - p(0) - integral_0^t (tau - J^T F_int + r - beta) ds],

and r estimates d alone, through the same first-order lag (adding J^T F_int to an estimate of
tau_ext instead would pass the contact's transients straight into the command). The
compensation cancels it: tau_comp = -r, each joint's bounded by ``limit_Nm``. A stuck
joint's static friction is seen as whatever holds it, so cancelling it lets the law's own
demand move the joint (no breakaway is pushed at a joint whose law asks for nothing).

Units: SI (N m, N m s, rad/s); runs at the servo rate, discrete (forward Euler over the
servo period, the motor torque of the cycle before held over it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from forcer.errors import ConfigError

__all__ = ["MomentumObserver", "ObserverState"]


@dataclass
class ObserverState:
    """The observer's state (the servo's :class:`~forcer.coordinator.state.State` carries the
    same fields): started, p(0), the integral and the residual r (N m)."""

    observer_started: bool = False
    observer_p0: np.ndarray = field(default_factory=lambda: np.zeros(6))
    observer_integral: np.ndarray = field(default_factory=lambda: np.zeros(6))
    observer_residual_Nm: np.ndarray = field(default_factory=lambda: np.zeros(6))


class MomentumObserver:
    """The generalized-momentum residual of a six-joint model (anything with ``inertia``,
    ``coriolis_matrix``, ``gravity`` and ``jacobian``: a :class:`~forcer.model.puma560.Puma560`).
    It holds no state: :meth:`compensation` advances the state it is given (an
    :class:`ObserverState`, or the servo's state, which has the same fields).

    Args:
        model: the controller's arm model.
        gain_per_s: K_O, the estimate's bandwidth (1/s).
        period_s: the servo period.
        limit_Nm: per joint, the largest compensation torque (6 values, N m).
    """

    def __init__(self, model, gain_per_s: float, period_s: float, limit_Nm) -> None:
        if not gain_per_s > 0 or not period_s > 0 or gain_per_s * period_s >= 1.0:
            raise ConfigError(
                f"friction observer: gain {gain_per_s!r} 1/s and period "
                f"{period_s!r} s must be > 0 with gain x period < 1"
            )
        self.model, self.gain, self.dt = model, float(gain_per_s), float(period_s)
        self.limit_Nm = np.asarray(limit_Nm, dtype=float)

    def compensation(self, state, q, qd, tau_sent_Nm, F_int_W, gravity_Nm) -> np.ndarray:
        """One cycle: update r (in ``state``) with the torque sent and the contact measured
        over the last period, return -r bounded (N m, to add to the next command); the first
        cycle of a state not started takes its momentum as p(0). ``gravity_Nm``: the model's
        S(q), which the servo cycle has already computed."""
        m = self.model
        p = m.inertia(q) @ qd
        if not state.observer_started:
            state.observer_started, state.observer_p0 = True, p
            state.observer_integral = np.zeros(6)
            state.observer_residual_Nm = np.zeros(6)
            return np.zeros(6)
        beta = gravity_Nm - m.coriolis_matrix(q, qd).T @ qd
        contact = m.jacobian(q).T @ np.asarray(F_int_W, dtype=float)
        state.observer_integral = (
            state.observer_integral
            + (np.asarray(tau_sent_Nm, dtype=float) - contact + state.observer_residual_Nm - beta)
            * self.dt
        )
        state.observer_residual_Nm = self.gain * (p - state.observer_p0 - state.observer_integral)
        return np.clip(-state.observer_residual_Nm, -self.limit_Nm, self.limit_Nm)
