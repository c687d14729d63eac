"""The six-DOF impedance law against Pinocchio (its own inverse inertia and forward dynamics),
finite differences, and the 2-DOF law it generalises."""

import math

import numpy as np
import pinocchio as pin
import pytest

from forcer import Puma560
from forcer.control.impedance import ImpedanceGains, impedance_coefficients, simplified_law_torque
from forcer.control.impedance6 import (Gains6, SingularityRobustness, SixDofLaw,
                                       orientation_error, quasi_static_wrench, rotation_matrix,
                                       rotation_vector)
from forcer.errors import ConfigError

D = np.deg2rad
# a tool-down pose away from every singularity: q2 + q3 + q5 = 180 deg, q5 = 30 deg
PRESS_Q = D([0.0, 0.0, 150.0, 0.0, 30.0, 0.0])


_ARM = Puma560.from_preset("thesis")


@pytest.fixture(scope="module")
def arm():
    return _ARM


def _gains(task_frame="world", R_WF=None):
    return Gains6(K=[300, 200, 400, 20, 15, 10], B=[150, 100, 160, 3, 2, 1],
                  M=[20, 15, 25, 0.5, 0.4, 0.3], task_frame=task_frame, R_WF=R_WF)


def _regular_q(rng, n):
    """Joint vectors near the press pose, far from every singularity: |q5| >= 20 deg and the
    smallest singular value of J (rotations scaled by 0.35 m) above 0.05."""
    out = []
    while len(out) < n:
        q = PRESS_Q + rng.normal(0, 0.3, 6)
        J = _ARM.jacobian(q) * np.array([1, 1, 1, 0.35, 0.35, 0.35])[:, None]
        if abs(q[4]) > D(20) and np.linalg.svd(J, compute_uv=False)[-1] > 0.05:
            out.append(q)
    return out


def test_cartesian_inertia_is_pinocchios_J_Minv_JT_inverse(arm, rng):
    law = SixDofLaw(arm, _gains())
    for q in _regular_q(rng, 20):
        J = arm.jacobian(q)
        pin.computeMinverse(arm.dynamics.model, arm.dynamics.data, q)
        Minv = np.triu(arm.dynamics.data.Minv) + np.triu(arm.dynamics.data.Minv, 1).T
        Lam, mass, damping = law.cartesian_inertia(J, arm.inertia(q))
        assert damping == 0.0 and mass < law.robustness.damping_mass_kg
        np.testing.assert_allclose(Lam, np.linalg.inv(J @ Minv @ J.T), rtol=1e-9, atol=1e-9)
        # the kinetic energy of a tool twist v is that of the joint rates that produce it
        v = rng.normal(size=6)
        qd = np.linalg.solve(J, v)
        assert 0.5 * v @ Lam @ v == pytest.approx(0.5 * qd @ arm.inertia(q) @ qd, rel=1e-9)


def test_jacobian_dot_qd_is_the_finite_difference_of_J_along_qd(rng):
    h = 1e-6
    for preset, payload in (("thesis", "thesis"), ("corke-1994", None)):
        model = Puma560.from_preset(preset, payload=payload)
        for _ in range(10):
            q, qd = rng.uniform(-2, 2, 6), rng.normal(size=6)
            fd = (model.jacobian(q + h * qd) - model.jacobian(q - h * qd)) / (2 * h) @ qd
            np.testing.assert_allclose(model.jacobian_dot_qd(q, qd), fd, atol=1e-7)


def test_rotation_vector_is_the_log_of_the_exponential(rng):
    for _ in range(200):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(0, math.pi - 1e-6)
        R = rotation_matrix(angle * axis)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(rotation_vector(R), angle * axis, atol=1e-9)
    # past pi the shorter rotation is taken (the quaternion sign rule): 200 deg about z is
    # 160 deg about -z
    np.testing.assert_allclose(rotation_vector(rotation_matrix([0, 0, D(200)])),
                               [0, 0, -D(160)], atol=1e-12)
    np.testing.assert_allclose(rotation_vector(np.eye(3)), 0.0, atol=0)
    tiny = np.array([1e-9, -2e-9, 3e-10])
    np.testing.assert_allclose(rotation_vector(rotation_matrix(tiny)), tiny, rtol=1e-6)


def test_orientation_error_is_the_rotation_onto_the_target_in_world_axes(rng):
    for _ in range(50):
        R = rotation_matrix(rng.normal(size=3))
        w = rng.normal(size=3)
        w *= rng.uniform(0, 3.0) / np.linalg.norm(w)
        R0 = rotation_matrix(w) @ R                          # R0 = exp(w) R
        np.testing.assert_allclose(orientation_error(R0, R), w, atol=1e-9)
        Q, P = rotation_matrix(rng.normal(size=3)), rotation_matrix(rng.normal(size=3))
        # a change of world frame rotates the error; a common tool offset leaves it alone
        np.testing.assert_allclose(orientation_error(Q @ R0, Q @ R), Q @ w, atol=1e-9)
        np.testing.assert_allclose(orientation_error(R0 @ P, R @ P), w, atol=1e-9)
    # small angles: the error equals the axis-angle the (small) rotation was made from, and
    # its rate is minus the angular velocity when the tool turns away from a fixed target
    R = rotation_matrix([0.3, -0.2, 0.5])
    omega, dt = np.array([0.4, 0.1, -0.3]), 1e-6
    np.testing.assert_allclose(orientation_error(R, rotation_matrix(omega * dt) @ R) / dt,
                               -omega, rtol=1e-6)


def test_law_at_rest_on_target_gives_gravity_and_in_contact_the_statics(arm, rng):
    for term in ("hogan", "thesis", "passive", "stiffness"):
        law = SixDofLaw(arm, _gains(), term)
        for q in _regular_q(rng, 5):
            X = arm.fkine(q)
            out = law.torque(q, np.zeros(6), X[:3, 3], X[:3, :3], np.zeros(6), np.zeros(6))
            np.testing.assert_allclose(out.tau, arm.gravity(q), atol=1e-9)
            np.testing.assert_allclose(out.error_W, 0.0, atol=1e-12)
    for term in ("hogan", "stiffness"):
        law = SixDofLaw(arm, _gains(), term)
        for q in _regular_q(rng, 5):
            X = arm.fkine(q)
            w = rng.normal(0, 0.05, 3)
            p0, R0 = X[:3, 3] + rng.normal(0, 0.05, 3), rotation_matrix(w) @ X[:3, :3]
            e = np.concatenate([p0 - X[:3, 3], w])
            F = _gains().K * e                       # F_int = K e: the designed statics
            out = law.torque(q, np.zeros(6), p0, R0, np.zeros(6), F)
            np.testing.assert_allclose(out.tau, arm.gravity(q) + arm.jacobian(q).T @ F,
                                       atol=1e-8)


@pytest.mark.parametrize("task_frame", ["world", "tool", "fixed"])
def test_the_closed_loop_has_the_target_dynamics_in_six_axes(arm, rng, task_frame):
    """The law fed to Pinocchio's forward dynamics (ABA, with the environment's torque
    -J^T F_int) gives the tool acceleration M^-1 [K e + B (v0 - v) - F_int] exactly (Hogan's
    term), and M^-1 [K e + B (v0 - v)] - Lambda^-1 F_int without force feedback ("passive"),
    in the task frame's axes."""
    R_WF = rotation_matrix([0.2, -0.5, 1.0]) if task_frame == "fixed" else None
    gains = _gains(task_frame, R_WF)
    for q in _regular_q(rng, 5):
        qd = rng.normal(0, 0.3, 6)
        X = arm.fkine(q)
        p0, R0 = X[:3, 3] + rng.normal(0, 0.03, 3), rotation_matrix(rng.normal(0, 0.1, 3)) @ X[:3, :3]
        v0, F = rng.normal(0, 0.1, 6), rng.normal(0, 5, 6)
        J = arm.jacobian(q)
        R = np.eye(3) if task_frame == "world" else (X[:3, :3] if task_frame == "tool" else R_WF)
        R6 = np.kron(np.eye(2), R)
        for term in ("hogan", "passive"):
            out = SixDofLaw(arm, gains, term).torque(q, qd, p0, R0, v0, F)
            qdd = pin.aba(arm.dynamics.model, arm.dynamics.data, q, qd, out.tau - J.T @ F)
            a_F = R6.T @ (J @ qdd + arm.jacobian_dot_qd(q, qd))        # in task axes
            spring_F = gains.K * (R6.T @ out.error_W) + gains.B * (R6.T @ (v0 - J @ qd))
            if term == "hogan":
                expected = (spring_F - R6.T @ F) / gains.M
            else:
                Lam_inv = J @ np.linalg.solve(arm.inertia(q), J.T)
                expected = spring_F / gains.M - R6.T @ Lam_inv @ F
            np.testing.assert_allclose(a_F, expected, atol=1e-8)


def test_force_term_agrees_with_the_2dof_law_in_the_plane(arm):
    """The 2-DOF law (eq. 3.21, Hogan's term) and the six-DOF law, same K along x and z, at
    the 2-DOF law's pose (joints 1, 4, 5, 6 at zero): at rest with F_int = K e in x, z both
    command S + J^T F on joints 2 and 3, exactly, and a change of F_int moves the torque of
    joints 2-3 by the same J^T part. The rest of the force term, -IJM F = -J^T Lambda M^-1 F,
    differs: the 2-DOF Lambda is that of the arm with the wrist locked, the six-DOF Lambda that
    of the free arm (here also damped: q5 = 0 is the wrist singularity), so the two laws agree
    in their closed-loop response (-M^-1 F along x and z, the previous test and
    test_control.py) rather than in that matrix; the plate press measures both as K d."""
    planar = arm.planar()
    gains2 = ImpedanceGains(K=300.0, B=[150.0, 160.0], M=[20.0, 25.0])
    gains6 = Gains6(K=[300, 300, 300, 20, 20, 20], B=[150, 150, 160, 3, 3, 3],
                    M=[20, 20, 25, 0.5, 0.5, 0.5])
    law6 = SixDofLaw(arm, gains6, "hogan", SingularityRobustness(stop_mass_kg=None))
    for q23 in (D([-115.0, 10.0]), D([-60.0, 120.0]), D([0.0, 150.0])):
        q = np.array([0.0, q23[0], q23[1], 0.0, 0.0, 0.0])
        X = arm.fkine(q)
        x = planar.position(q23)
        np.testing.assert_allclose(X[[0, 2], 3], x, atol=1e-12)
        e_xz = np.array([0.02, -0.05])
        F = np.array([300 * e_xz[0], 0, 300 * e_xz[1], 0, 0, 0])
        c = impedance_coefficients(planar, q23, gains2)
        tau2 = simplified_law_torque(c, gains2, x + e_xz, x, np.zeros(2), F[[0, 2]])
        p0 = X[:3, 3] + np.array([e_xz[0], 0, e_xz[1]])
        tau6 = law6.torque(q, np.zeros(6), p0, X[:3, :3], np.zeros(6), F).tau
        np.testing.assert_allclose(tau6[1:3], tau2, atol=1e-9)
        np.testing.assert_allclose(tau6, arm.gravity(q) + arm.jacobian(q).T @ F, atol=1e-9)
        # the J^T part of the force term on joints 2-3 is the 2-DOF law's, to the digit
        np.testing.assert_allclose(arm.jacobian(q)[[0, 2]][:, 1:3], planar.jacobian(q23),
                                   atol=1e-12)


def test_quasi_static_wrench_of_each_term():
    Lam = np.diag([30.0, 20.0, 10.0, 1.0, 2.0, 0.5])
    Minv = np.diag(1 / np.array([20.0, 20.0, 20.0, 0.5, 0.5, 0.5]))
    K = np.diag([300.0] * 3 + [20.0] * 3)
    e = np.array([0.0, 0.0, 0.05, 0.01, 0.0, 0.0])
    np.testing.assert_allclose(quasi_static_wrench("hogan", Lam, Minv, K, e), K @ e)
    # one axis: K e / (1 + 2 M / Lambda), as the 2-DOF closed form
    thesis = quasi_static_wrench("thesis", Lam, Minv, K, e)
    assert thesis[2] == pytest.approx(15.0 / (1 + 2 * 20 / 10.0))
    np.testing.assert_allclose(quasi_static_wrench("passive", Lam, Minv, K, e), Lam @ Minv @ K @ e)


def _sweep_q5(arm, law, q5_deg):
    """Largest |tau - S| (N m) over q5 for a fixed 1 cm / 1 deg error on every axis and a
    small joint rate, and the damping used at each q5."""
    worst, dampings = 0.0, []
    for q5 in q5_deg:
        q = np.array([0.0, 0.0, D(150.0), 0.0, D(q5), 0.0])
        X = arm.fkine(q)
        p0 = X[:3, 3] + 0.01
        R0 = rotation_matrix(np.full(3, D(1.0))) @ X[:3, :3]
        out = law.torque(q, np.full(6, 0.05), p0, R0, np.zeros(6), np.zeros(6))
        assert np.all(np.isfinite(out.tau))
        worst = max(worst, float(np.abs(out.tau - arm.gravity(q)).max()))
        dampings.append(out.damping)
    return worst, np.array(dampings)


TORQUE_BOUND_NM = 6.0     # documented in docs/coordinator.md: the sweep measures 3.6 N m (3.2 at q5 = 30)


def test_damped_inverse_keeps_the_torque_bounded_through_the_wrist_singularity(arm):
    q5 = np.linspace(-3.0, 3.0, 61)             # passes q5 = 0 exactly
    robust = SixDofLaw(arm, _gains(), "hogan", SingularityRobustness(stop_mass_kg=None))
    bare = SixDofLaw(arm, _gains(), "hogan",
                     SingularityRobustness(damping_mass_kg=1e15, stop_mass_kg=None))
    worst, dampings = _sweep_q5(arm, robust, q5)
    print(f"\nlargest |tau - S| for |q5| <= 3 deg: {worst:.2f} N m damped, "
          f"{_sweep_q5(arm, bare, q5[q5 != 0])[0]:.1f} N m undamped")
    assert worst < TORQUE_BOUND_NM
    assert _sweep_q5(arm, bare, q5[q5 != 0])[0] > 10 * TORQUE_BOUND_NM     # the spike it removes
    assert np.all(dampings > 0)                 # within 3 deg the arm is past 500 kg
    # 30 deg away no damping, and the law is the exact one
    assert _sweep_q5(arm, robust, [30.0])[1][0] == 0.0


def test_damping_starts_at_its_documented_threshold(arm):
    """lambda = 0 exactly while the largest effective mass 1 / mu_min is below
    damping_mass_kg, positive beyond; the damped Lambda has no effective (scaled) mass above
    it."""
    law = SixDofLaw(arm, _gains(), robustness=SingularityRobustness(damping_mass_kg=500.0))
    L = law.robustness.length_scale_m
    S = np.diag([1, 1, 1, L, L, L])
    masses = []
    for q5 in np.linspace(0.5, 15.0, 60):
        q = np.array([0.0, 0.0, D(150.0), 0.0, D(q5), 0.0])
        Lam, mass, damping = law.cartesian_inertia(arm.jacobian(q), arm.inertia(q))
        masses.append(mass)
        assert (damping > 0) == (mass > 500.0)
        Lam_s = np.linalg.inv(S) @ Lam @ np.linalg.inv(S)
        assert np.linalg.eigvalsh(Lam_s).max() <= 500.0 * (1 + 1e-9)
    assert max(masses) > 1e4 and min(masses) < 500.0      # the sweep crosses the threshold


def test_bad_gains_are_refused_with_what_is_allowed(arm):
    with pytest.raises(ConfigError, match="K must be 6 finite values > 0"):
        Gains6(K=[300, 300, -1, 20, 20, 20], B=1.0, M=1.0)
    with pytest.raises(ConfigError, match="allowed: world, tool, fixed"):
        Gains6(K=1.0, B=1.0, M=1.0, task_frame="base")
    with pytest.raises(ConfigError, match="3x3 rotation matrix"):
        Gains6(K=1.0, B=1.0, M=1.0, task_frame="fixed", R_WF=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ConfigError, match="is not one of"):
        SixDofLaw(arm, _gains(), "negative")
    with pytest.raises(ConfigError, match="stop_mass_kg must be above"):
        SingularityRobustness(damping_mass_kg=500.0, stop_mass_kg=100.0)


def test_design_check_covers_six_axes_and_the_six_dof_force_loop(arm):
    """check_design on the six axes: poles per axis (rotations included) and the sampled force
    loop I - Lambda M^-1 with the 6x6 Cartesian inertia at the six-dof press pose."""
    from forcer.control.design import check_design
    from forcer.control.impedance6 import AXES

    gains = Gains6(K=[300] * 3 + [20] * 3, B=[154.919] * 3 + [6.3246] * 3,
                   M=[20] * 3 + [0.5] * 3)
    Lam = SixDofLaw(arm, gains).cartesian_inertia(arm.jacobian(PRESS_Q), arm.inertia(PRESS_Q))[0]
    check = check_design(gains.M, gains.B, gains.K, 0.001, cartesian_inertia=Lam, axes=AXES)
    np.testing.assert_allclose(check.wn_rad_s, np.sqrt(gains.K / gains.M))
    np.testing.assert_allclose(check.zeta, 1.0, rtol=1e-4)
    np.testing.assert_allclose(check.safe_mass_kg, np.diag(Lam) / 2)
    assert check.safe_mass_kg[2] == pytest.approx(29.82 / 2, rel=1e-3)
    np.testing.assert_allclose(np.sort_complex(check.force_loop_eigenvalues),
                               np.sort_complex(np.linalg.eigvals(np.eye(6) - Lam / gains.M)))
    assert not any(w.startswith(("x:", "rz:")) for w in check.warnings)   # poles fine at 1 ms
    # the finding: with every axis stiffly constrained the coupled loop is far outside the unit
    # circle (|eig| 11.3 and 6.2) with M_rot = 0.5 kg m^2 against Lambda_rot up to 4.6 kg m^2;
    # the Z press is stable because a point contact constrains z only (|1 - 29.8 / 20| < 1)
    assert any(w.startswith("force loop") for w in check.warnings)
    assert abs(1 - Lam[2, 2] / gains.M[2]) < 1


def test_contact_force_loop_restricts_the_check_to_the_constrained_directions(arm):
    """contact_force_loop: the one-period loop I - Lambda_c N^T M^-1 N with
    Lambda_c = (N^T Lambda^-1 N)^-1. Every axis constrained gives the six-axis check; a point
    contact along z feels 1 / (Lambda^-1)_zz = 11.9 kg, not Lambda_zz = 29.8 kg; a flat tool
    face held flat on a horizontal face (z, rx, ry) is inside the unit circle at M_rot =
    0.5 kg m^2 (the six-axis check said |eig| 11.3) and has no alternating mode from
    M_rot = 1 kg m^2, also on the faces tilted 2 and 4 deg, where 0.5 kg m^2 reaches 1.009."""
    from forcer.control.design import check_design, contact_directions, contact_force_loop
    from forcer.control.impedance6 import AXES

    def Minv(M_rot):
        return np.diag(1.0 / np.array([20.0] * 3 + [M_rot] * 3))

    gains = Gains6(K=[300] * 3 + [20] * 3, B=[154.919] * 3 + [6.3246] * 3,
                   M=[20] * 3 + [0.5] * 3)
    Lam = SixDofLaw(arm, gains).cartesian_inertia(arm.jacobian(PRESS_Q), arm.inertia(PRESS_Q))[0]
    every = contact_force_loop(Lam, Minv(0.5), np.eye(6))
    np.testing.assert_allclose(np.sort_complex(every.eigenvalues),
                               np.sort_complex(np.linalg.eigvals(np.eye(6) - Lam @ Minv(0.5))))
    point = contact_force_loop(Lam, Minv(0.5), contact_directions([0, 0, 1], False))
    assert point.cartesian_inertia[0, 0] == pytest.approx(1 / np.linalg.inv(Lam)[2, 2])
    assert point.cartesian_inertia[0, 0] == pytest.approx(11.90, abs=0.01)
    assert point.eigenvalues[0] == pytest.approx(1 - 11.90 / 20, abs=1e-3)
    flat = contact_directions([0, 0, 1], True)
    np.testing.assert_allclose(flat.T @ flat, np.eye(3), atol=1e-12)
    assert contact_force_loop(Lam, Minv(0.5), flat).spectral_radius == pytest.approx(0.660,
                                                                                     abs=1e-3)
    for elevation_deg, rho_05 in ((90, 0.660), (88, 0.787), (86, 1.009)):
        e = np.radians(elevation_deg)
        N = contact_directions([-np.cos(e), 0.0, np.sin(e)], True)
        assert contact_force_loop(Lam, Minv(0.5), N).spectral_radius == pytest.approx(rho_05,
                                                                                      abs=1e-3)
        chosen = contact_force_loop(Lam, Minv(1.0), N)
        assert chosen.spectral_radius == pytest.approx(0.82, abs=0.01)
        assert chosen.eigenvalues.real.min() > -0.01
        assert np.abs(chosen.eigenvalues.imag).max() < 1e-9
    check = check_design(gains.M, gains.B, gains.K, 0.001, cartesian_inertia=Lam, axes=AXES,
                         constrained=flat)
    assert not any(w.startswith("force loop") for w in check.warnings)
    Lam_c = np.linalg.inv(flat.T @ np.linalg.solve(Lam, flat))
    np.testing.assert_allclose(check.safe_mass_kg, np.diag(Lam_c) / 2)
    with pytest.raises(ConfigError, match="constrained directions"):
        contact_force_loop(Lam, Minv(0.5), np.zeros((3, 1)))


def test_flat_contact_orientation_error_is_the_set_point_tilt_or_the_face_tilt():
    """With the tool's end held flat on a face: a horizontal face and a set point tilted
    theta gives theta; an untilted set point on a face tilted alpha (normal leaning towards
    -x) gives alpha about +y (the tool turned about -y, back towards the set point), with no
    part along the normal, whatever the start orientation's turn about the tool axis."""
    from forcer.control.impedance6 import flat_contact_orientation_error, rotation_matrix

    down = np.diag([1.0, -1.0, -1.0])                 # tool z pointing down
    tilt = np.radians([0.0, 2.0, 0.0])
    np.testing.assert_allclose(flat_contact_orientation_error(rotation_matrix(tilt) @ down,
                                                              down, [0, 0, 1]), tilt, atol=1e-12)
    for turn_deg in (0.0, 37.0):
        start = down @ rotation_matrix(np.radians([0.0, 0.0, turn_deg]))
        for alpha_deg in (2.0, 4.0):
            a = math.radians(alpha_deg)
            n = np.array([-math.sin(a), 0.0, math.cos(a)])
            e = flat_contact_orientation_error(start, start, n)
            np.testing.assert_allclose(e, [0.0, a, 0.0], atol=1e-12)
            assert abs(e @ n) < 1e-12                     # e lies in the face
            # the flat orientation really has its tool axis along -n
            R_flat = rotation_matrix(-e) @ start
            np.testing.assert_allclose(R_flat[:, 2], -n, atol=1e-12)
