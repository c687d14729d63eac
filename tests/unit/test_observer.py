"""The friction observer (forcer.control.observer) on the controller's own model: the arm's
dynamics (eq. 3.19) integrated with a known disturbance torque and a known contact wrench; the
residual must converge on the disturbance alone, at the observer's first-order rate."""

import numpy as np
import pytest

from forcer.control.observer import MomentumObserver, ObserverState
from forcer.errors import ConfigError
from forcer.model.puma560 import Puma560


def _simulate(arm, observer, state, q, qd, tau, d, F_int, dt, steps):
    """Semi-implicit Euler of I q_dd = tau + d - J^T F_int - C q_d - S; the observer sees tau
    and F_int, never d. Returns the residual after every step."""
    residuals = []
    for _ in range(steps):
        observer.compensation(state, q, qd, tau, F_int, arm.gravity(q))
        residuals.append(state.observer_residual_Nm.copy())
        qdd = np.linalg.solve(arm.inertia(q), tau + d - arm.jacobian(q).T @ F_int
                              - arm.coriolis(q, qd) - arm.gravity(q))
        qd = qd + dt * qdd
        q = q + dt * qd
    observer.compensation(state, q, qd, tau, F_int, arm.gravity(q))
    residuals.append(state.observer_residual_Nm.copy())
    return np.array(residuals)


@pytest.mark.parametrize("moving", [False, True])
def test_the_residual_converges_on_the_disturbance_and_not_on_the_contact(moving):
    arm = Puma560.from_preset("thesis")
    dt, gain = 1e-4, 50.0
    observer, state = MomentumObserver(arm, gain, dt, limit_Nm=np.full(6, 100.0)), ObserverState()
    q = np.radians([10.0, -110.0, 15.0, 5.0, -30.0, 10.0])
    qd = np.radians([20.0, -10.0, 15.0, 30.0, -20.0, 40.0]) if moving else np.zeros(6)
    d = np.array([-24.7, 13.6, -7.1, 0.9, -0.8, 0.5])         # friction-sized, N m
    F_int = np.array([5.0, -3.0, 20.0, 0.2, -0.1, 0.3])        # the tool pushing on a surface
    tau = arm.gravity(q) + np.array([3.0, -5.0, 4.0, 0.2, 0.1, -0.1])
    residuals = _simulate(arm, observer, state, q, qd, tau, d, F_int, dt, steps=2000)   # 0.2 s
    t = dt * np.arange(len(residuals))
    # first order: r(t) = d (1 - exp(-K_O t)), to the Euler steps' accuracy
    expected = np.outer(1.0 - np.exp(-gain * t), d)
    np.testing.assert_allclose(residuals, expected, atol=0.01 * np.abs(d).max())
    # within 0.01 N m (the contact alone puts tens of N m on joints 1-3: J^T F_int)
    np.testing.assert_allclose(residuals[-1], d, atol=0.01)
    assert np.abs(arm.jacobian(q).T @ F_int).max() > 10.0
    # the compensation cancels it, within the bound
    comp = observer.compensation(state, q, qd, tau, F_int, arm.gravity(q))
    assert np.all(np.abs(comp) <= 100.0)


def test_the_compensation_is_bounded_per_joint_and_bad_gains_are_refused():
    arm = Puma560.from_preset("thesis")
    limit = np.array([5.0, 5.0, 5.0, 0.5, 0.5, 0.5])
    observer, state = MomentumObserver(arm, 50.0, 1e-4, limit_Nm=limit), ObserverState()
    q = np.radians([0.0, -110.0, 15.0, 0.0, -30.0, 0.0])
    _simulate(arm, observer, state, q, np.zeros(6), arm.gravity(q), np.full(6, 30.0), np.zeros(6),
              1e-4, 2000)
    comp = observer.compensation(state, q, np.zeros(6), arm.gravity(q), np.zeros(6),
                                 arm.gravity(q))
    np.testing.assert_array_equal(np.abs(comp), limit)
    for gain, period in ((0.0, 1e-3), (50.0, 0.0), (600.0, 0.002)):
        with pytest.raises(ConfigError, match="friction observer"):
            MomentumObserver(arm, gain, period, limit)
