"""The six-DOF law's admittance realisation (forcer.control.admittance6) against its target
dynamics and statics, with an ideal joint loop (the arm put at the commanded joints every
cycle): the commanded pose is the target impedance's, and the commanded joints reach it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forcer.control.admittance6 import AdmittanceLaw, AdmittanceState
from forcer.control.design import free_response
from forcer.control.impedance6 import Gains6, SixDofLaw, orientation_error, rotation_matrix
from forcer.control.joint_pd import JointPD
from forcer.errors import ConfigError
from forcer.model.puma560 import Puma560

Q_START = np.radians([0.0, -120.0, 20.0, 0.0, -20.0, 0.0])   # the refuelling design pose
DT_S = 0.002
K = [1000.0, 1000.0, 1000.0, 20.0, 20.0, 20.0]
B = [1000.0, 1000.0, 1000.0, 30.0, 30.0, 30.0]
M = [25.0, 25.0, 25.0, 1.0, 1.0, 1.0]


def _law(bound_Nm=1.0):
    model = Puma560.from_preset("thesis")
    law = AdmittanceLaw(SixDofLaw(model, Gains6(K=K, B=B, M=M)), JointPD.from_design(60.0, 1.0),
                        0.3, np.full(6, bound_Nm), DT_S)
    state = AdmittanceState()
    law.reset(state, Q_START)
    return law, state, model


def _run_ideal(law, state, p0, R0, F, seconds):
    """Cycles with the arm at the commanded joints (an ideal joint loop); the commanded
    positions per cycle."""
    q, qd, positions = Q_START.copy(), np.zeros(6), []
    for _ in range(round(seconds / DT_S)):
        law.torque(state, q, qd, p0, R0, np.zeros(6), F)
        q, qd = state.q_c_rad.copy(), state.qd_c_rad_s.copy()
        positions.append(state.p_c_W.copy())
    return np.array(positions), q


def test_at_rest_in_contact_the_commanded_pose_presses_K_e_as_hogans_law():
    """Steady state with a constant interface wrench: K e_c = F_int (eq. 3.9 at rest, as the
    torque form's statics), and the commanded joints put the tool at the commanded pose."""
    law, state, model = _law()
    X0 = model.fkine(Q_START)
    F = np.array([5.0, -3.0, 8.0, 0.2, -0.1, 0.15])
    _, q = _run_ideal(law, state, X0[:3, 3], X0[:3, :3], F, 30.0)
    e_c = np.concatenate([X0[:3, 3] - state.p_c_W, orientation_error(X0[:3, :3], state.R_c_W)])
    np.testing.assert_allclose(np.array(K) * e_c, F, rtol=1e-4, atol=1e-6)
    X = model.fkine(q)
    assert np.linalg.norm(X[:3, 3] - state.p_c_W) < 1e-9
    assert np.linalg.norm(orientation_error(state.R_c_W, X[:3, :3])) < 1e-9


def test_a_step_of_the_target_follows_the_designed_free_response():
    """A 10 mm step of the target along y and a 3 deg turn about x in free space: the
    commanded pose follows e0 times the free response of M e'' + B e' + K e = 0 of each
    axis (the semi-implicit Euler at 2 ms: within 1 % of the step)."""
    law, state, model = _law()
    X0 = model.fkine(Q_START)
    p0 = X0[:3, 3] + np.array([0.0, 0.01, 0.0])
    R0 = rotation_matrix([math.radians(3.0), 0.0, 0.0]) @ X0[:3, :3]
    positions, q = _run_ideal(law, state, p0, R0, np.zeros(6), 3.0)
    t = DT_S * np.arange(1, len(positions) + 1)
    designed = 0.01 * free_response(M[1], B[1], K[1], t)
    assert np.abs((p0[1] - positions[:, 1]) - designed).max() < 0.01 * 0.01
    turned = orientation_error(R0, state.R_c_W)[0]
    assert abs(turned - math.radians(3.0) * free_response(M[3], B[3], K[3], t[-1:])[0]) \
        < 0.01 * math.radians(3.0)
    np.testing.assert_allclose(model.fkine(q)[:3, 3], state.p_c_W, atol=1e-8)


def test_the_joint_integral_stops_at_its_bound_when_the_arm_is_held():
    """An arm that does not move (a joint held by friction, a wall): each joint's integral
    of its position error grows and then stays at the bound, never past it."""
    law, state, model = _law(bound_Nm=0.7)
    X0 = model.fkine(Q_START)
    p0 = X0[:3, 3] + np.array([0.0, 0.005, 0.0])
    for _ in range(2000):
        out = law.torque(state, Q_START, np.zeros(6), p0, X0[:3, :3], np.zeros(6), np.zeros(6))
    assert np.all(np.abs(state.integral_Nm) <= 0.7 + 1e-15)
    assert abs(state.integral_Nm[0]) == pytest.approx(0.7)        # joint 1 carries the y move
    assert np.all(np.isfinite(out.tau))


def test_at_the_commanded_joints_at_rest_the_torque_is_gravity():
    law, state, model = _law()
    X0 = model.fkine(Q_START)
    out = law.torque(state, Q_START, np.zeros(6), X0[:3, 3], X0[:3, :3], np.zeros(6), np.zeros(6))
    np.testing.assert_allclose(out.tau, model.gravity(Q_START), atol=1e-9)


def test_bad_settings_are_refused():
    model = Puma560.from_preset("thesis")
    impedance = SixDofLaw(model, Gains6(K=K, B=B, M=M))
    with pytest.raises(ConfigError, match="integral_time_s must be > 0"):
        AdmittanceLaw(impedance, JointPD.from_design(60.0, 1.0), 0.0, np.ones(6), DT_S)
    with pytest.raises(ConfigError, match="integral_bound_Nm must be 6 finite values"):
        AdmittanceLaw(impedance, JointPD.from_design(60.0, 1.0), 0.3, np.ones(5), DT_S)

