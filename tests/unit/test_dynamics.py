"""The 6-DOF dynamics (Pinocchio) against energy computed from our own kinematics, and the
exact links 2-3 closed forms against the 6-DOF model."""

import numpy as np
import pytest

from forcer.spatial import translation_z
from tests.conftest import full_q, random_q


def _bodies(arm, q):
    """(mass, com in world, inertia about com in world) of every body, from our own FK."""
    poses = arm.link_poses(q)
    out = []
    for X, link in zip(poses, arm.parameters.links):
        R = X[:3, :3]
        out.append((link.mass_kg, R @ link.com_m + X[:3, 3], R @ link.inertia_kg_m2 @ R.T,
                    X))
    if arm.payload is not None:
        X = poses[-1] @ translation_z(arm.payload.cg_from_flange_m)
        R = X[:3, :3]
        out.append((arm.payload.mass_kg, X[:3, 3], R @ arm.payload.inertia_about_cg_kg_m2 @ R.T,
                    X))
    return out


def _potential(arm, q):
    return arm.gravity_m_s2 * sum(m * c[2] for m, c, _, _ in _bodies(arm, q))


def _kinetic(arm, q, qd, h=1e-6):
    """Kinetic energy from central differences of every body's pose along qd."""
    plus, minus = _bodies(arm, q + h * qd), _bodies(arm, q - h * qd)
    energy = 0.0
    for (m, cp, _, Xp), (_, cm, _, Xm), (_, _, I, X) in zip(plus, minus, _bodies(arm, q)):
        v = (cp - cm) / (2 * h)
        W = (Xp[:3, :3] - Xm[:3, :3]) / (2 * h) @ X[:3, :3].T
        w = np.array([W[2, 1], W[0, 2], W[1, 0]])
        energy += 0.5 * m * v @ v + 0.5 * w @ I @ w
    armature = np.array([d.armature_kg_m2 for d in arm.parameters.drives])
    return energy + 0.5 * armature @ qd**2


def test_gravity_is_the_gradient_of_the_potential_energy(arm, rng):
    h = 1e-6
    for q in random_q(rng, arm, 10):
        grad = np.array([(_potential(arm, q + h * e) - _potential(arm, q - h * e)) / (2 * h)
                         for e in np.eye(6)])
        np.testing.assert_allclose(arm.gravity(q), grad, atol=1e-6)


def test_inertia_gives_the_kinetic_energy_of_every_body(arm, rng):
    for q in random_q(rng, arm, 10):
        qd = rng.normal(size=6)
        M = arm.inertia(q)
        np.testing.assert_allclose(M, M.T, atol=0)
        assert 0.5 * qd @ M @ qd == pytest.approx(_kinetic(arm, q, qd), rel=1e-7)


def test_coriolis_satisfies_the_energy_identity(arm, rng):
    """qd . C(q, qd) = 1/2 qd^T dM/dt qd (the skew property of M_dot - 2 C)."""
    h = 1e-6
    for q in random_q(rng, arm, 10):
        qd = rng.normal(size=6)
        M_dot = (arm.inertia(q + h * qd) - arm.inertia(q - h * qd)) / (2 * h)
        assert qd @ arm.coriolis(q, qd) == pytest.approx(0.5 * qd @ M_dot @ qd, rel=1e-6, abs=1e-9)
        np.testing.assert_allclose(arm.coriolis(q, 2 * qd), 4 * arm.coriolis(q, qd), rtol=1e-9,
                                   atol=1e-12)
        np.testing.assert_allclose(arm.coriolis(q, np.zeros(6)), 0.0, atol=1e-12)


def test_coriolis_matrix_gives_the_inertia_rate(arm, rng):
    """I_dot = C + C^T (central differences of I along qd), and C qd is the Coriolis torque:
    the property the friction observer's momentum equation rests on."""
    h = 1e-6
    for q in random_q(rng, arm, 10):
        qd = rng.normal(size=6)
        C = arm.coriolis_matrix(q, qd)
        M_dot = (arm.inertia(q + h * qd) - arm.inertia(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(C + C.T, M_dot, atol=1e-6)
        np.testing.assert_allclose(C @ qd, arm.coriolis(q, qd), atol=1e-10)


def test_exact_planar_inertia_and_gravity_equal_the_6dof_model(arm, rng):
    planar = arm.planar()
    for q in random_q(rng, arm, 100):
        q23 = q[1:3]
        M = arm.inertia(full_q(q23))[1:3, 1:3]
        g = arm.gravity(full_q(q23))[1:3]
        np.testing.assert_allclose(planar.inertia(q23), M, rtol=1e-6)
        scale = np.max(np.abs(arm.gravity(full_q([0.0, 0.0]))[1:3]))
        np.testing.assert_allclose(planar.gravity(q23), g, rtol=1e-6, atol=1e-6 * scale)
