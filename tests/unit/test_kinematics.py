"""Forward kinematics, Jacobians and the links 2-3 closed forms against the thesis poses,
Pinocchio and finite differences."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forcer import ModelInputError, Puma560, ReachError, SingularityError
from tests.conftest import full_q, random_q

D = np.deg2rad

# thesis-notes.md section 1 (verified poses), tool tip in metres
THESIS_POSES = [
    ((0, -135, 135, 0, 0, 0), (-0.32565, 0.14909, 1.1439)),
    ((0, -115, 0, 0, 0, 0), (-0.9339, 0.14909, 0.0185)),
]


@pytest.mark.parametrize("q_deg, xyz", THESIS_POSES)
def test_fkine_reproduces_thesis_poses_to_a_tenth_of_a_millimetre(thesis_arm, q_deg, xyz):
    p = thesis_arm.fkine(D(q_deg))[:3, 3]
    assert np.max(np.abs(p - xyz)) < 1e-4


def test_ready_pose_aligns_the_sensor_with_the_world_and_points_the_tool_up(thesis_arm):
    X = thesis_arm.fkine(D([0, -90, 90, 0, 0, 0]))
    np.testing.assert_allclose(X[:3, :3], np.eye(3), atol=1e-12)


def test_every_thesis_pose_lies_inside_the_joint_limits(thesis_arm):
    poses = [q for q, _ in THESIS_POSES] + [
        (0, -90, 90, 0, 0, 0), (0, -90, 0, 0, 0, 0),
        (40, -120, -15, -25, 63, 75), (40, -120, -15, 0, 63, 0)]   # Table 5.2
    for q in poses:
        assert thesis_arm.within_limits(D(q)), q
    assert not thesis_arm.within_limits(D([0, 60, 0, 0, 0, 0]))   # q2 above 45 deg


def _reference_tool(arm, q):
    """Tool pose and geometric Jacobian from the plain DH chain (z_{i-1} x r, z_{i-1})."""
    poses = arm.link_poses(q)
    X_WT = poses[-1].copy()
    X_WT[:3, 3] += arm.tool_length_m * poses[-1][:3, 2]
    J = np.empty((6, 6))
    for i, X in enumerate([np.eye(4)] + poses[:-1]):
        J[:3, i] = np.cross(X[:3, 2], X_WT[:3, 3] - X[:3, 3])
        J[3:, i] = X[:3, 2]
    return X_WT, J


def test_fkine_and_jacobian_equal_the_plain_dh_chain(arm, rng):
    for q in random_q(rng, arm, 20):
        X_ref, J_ref = _reference_tool(arm, q)
        np.testing.assert_allclose(arm.fkine(q), X_ref, atol=1e-12)
        np.testing.assert_allclose(arm.jacobian(q), J_ref, atol=1e-12)


def test_jacobian_equals_finite_differences_of_fkine(arm, rng):
    h = 1e-6
    for q in random_q(rng, arm, 10):
        X0 = arm.fkine(q)
        J_fd = np.empty((6, 6))
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = h
            Xp, Xm = arm.fkine(q + dq), arm.fkine(q - dq)
            J_fd[:3, i] = (Xp[:3, 3] - Xm[:3, 3]) / (2 * h)
            W = (Xp[:3, :3] - Xm[:3, :3]) / (2 * h) @ X0[:3, :3].T   # skew(omega)
            J_fd[3:, i] = [W[2, 1], W[0, 2], W[1, 0]]
        np.testing.assert_allclose(arm.jacobian(q), J_fd, atol=1e-6)


def test_planar_position_and_jacobian_equal_the_6dof_model(arm, rng):
    planar = arm.planar()
    for q in random_q(rng, arm, 50):
        q23 = q[1:3]
        X = arm.fkine(full_q(q23))
        np.testing.assert_allclose(planar.position(q23), X[[0, 2], 3], atol=1e-9)
        assert abs(X[1, 3] - planar.d2) < 1e-12
        J6 = arm.jacobian(full_q(q23))
        np.testing.assert_allclose(planar.jacobian(q23), J6[np.ix_([0, 2], [1, 2])], atol=1e-9)


def test_planar_jacobian_equals_finite_differences(arm, rng):
    planar = arm.planar()
    h = 1e-6
    for q in random_q(rng, arm, 20):
        q23 = q[1:3]
        J_fd = np.column_stack([
            (planar.position(q23 + h * e) - planar.position(q23 - h * e)) / (2 * h)
            for e in np.eye(2)])
        np.testing.assert_allclose(planar.jacobian(q23), J_fd, atol=1e-6)


def test_inverse_jacobian_inverts_and_the_determinant_is_minus_the_printed_delta(arm, rng):
    planar = arm.planar()
    for q in random_q(rng, arm, 50):
        q23 = q[1:3]
        if planar.singularity_distance_rad(q23) < math.radians(3):
            continue
        J = planar.jacobian(q23)
        np.testing.assert_allclose(J @ planar.inverse_jacobian(q23), np.eye(2), atol=1e-9)
        det = planar.jacobian_determinant(q23)
        assert det == pytest.approx(np.linalg.det(J), rel=1e-9)
        printed_delta = planar.a2 * (planar.a3 * math.sin(q23[1]) - planar.d64 * math.cos(q23[1]))
        assert det == pytest.approx(-printed_delta, rel=1e-12)


def test_inverse_jacobian_refuses_near_the_singularity(thesis_arm):
    planar = thesis_arm.planar()   # default margin 2 deg
    singular_q3 = math.atan2(planar.d64, planar.a3)     # tan q3 = d64 / a3 -> 91.39 deg
    assert math.degrees(singular_q3) == pytest.approx(91.39, abs=0.01)
    assert abs(planar.jacobian_determinant([0.3, singular_q3])) < 1e-12
    with pytest.raises(SingularityError, match="1.39 deg from"):
        planar.inverse_jacobian(D([-90, 90]))           # the ready pose
    with pytest.raises(SingularityError):
        planar.inverse_jacobian([0.0, singular_q3 - math.pi])   # the other one, -88.61 deg
    relaxed = thesis_arm.planar(singularity_margin_deg=1.0)
    relaxed.inverse_jacobian(D([-90, 90]))              # allowed with a smaller margin


@settings(max_examples=300, deadline=None)
@given(q2=st.floats(-math.pi, math.pi), q3=st.floats(-math.pi, math.pi))
def test_inverse_position_returns_the_angles_on_both_elbows(thesis_arm, q2, q3):
    planar = thesis_arm.planar()
    if planar.singularity_distance_rad([q2, q3]) < 1e-3:
        return   # at the stretched/folded singularity the two elbows coincide
    elbow = "up" if planar.jacobian_determinant([q2, q3]) > 0 else "down"
    px, pz = planar.position([q2, q3])
    back = planar.inverse_position(px, pz, elbow=elbow)
    wrapped = np.remainder(back - np.array([q2, q3]) + math.pi, 2 * math.pi) - math.pi
    assert np.max(np.abs(wrapped)) < 1e-6   # near (1e-3 rad from) the singularity the angles are ill-conditioned
    np.testing.assert_allclose(planar.position(back), [px, pz], atol=1e-9)


@settings(max_examples=300, deadline=None)
@given(radius=st.floats(0.0, 1.0), angle=st.floats(-math.pi, math.pi),
       elbow=st.sampled_from(["up", "down"]))
def test_position_of_inverse_position_is_the_input(thesis_arm, radius, angle, elbow):
    planar = thesis_arm.planar()
    r_min, r_max = abs(planar._forearm_m - planar.a2), planar._forearm_m + planar.a2
    r = r_min + (r_max - r_min) * radius
    px, pz = r * math.cos(angle), r * math.sin(angle)
    q23 = planar.inverse_position(px, pz, elbow=elbow)
    np.testing.assert_allclose(planar.position(q23), [px, pz], atol=1e-9)
    det = planar.jacobian_determinant(q23)
    assert (det >= -1e-9) if elbow == "up" else (det <= 1e-9)


def test_inverse_position_finds_the_thesis_poses_on_the_named_elbows(thesis_arm):
    planar = thesis_arm.planar()
    np.testing.assert_allclose(planar.inverse_position(-0.32565, 1.14390, elbow="down"),
                               D([-135, 135]), atol=1e-4)
    start = planar.position(D([-115, 0]))
    np.testing.assert_allclose(planar.inverse_position(*start, elbow="up"), D([-115, 0]),
                               atol=1e-12)


def test_inverse_position_out_of_reach_says_the_reach(thesis_arm):
    planar = thesis_arm.planar()
    with pytest.raises(ReachError, match=r"reach from 0\.4\d+ to 1\.27\d+ m"):
        planar.inverse_position(2.0, 0.0)
    with pytest.raises(ReachError):
        planar.inverse_position(0.0, 0.1)
    with pytest.raises(ModelInputError, match="elbow"):
        planar.inverse_position(-0.9, 0.0, elbow="left")


def test_bad_joint_vectors_are_refused(thesis_arm):
    with pytest.raises(ModelInputError, match=r"shape \(6,\)"):
        thesis_arm.fkine([0, 0, 0])
    with pytest.raises(ModelInputError, match="finite"):
        thesis_arm.gravity([0, np.nan, 0, 0, 0, 0])
    with pytest.raises(ModelInputError, match="q23"):
        thesis_arm.planar().position([0.0, np.inf])


def test_bare_arm_tool_point_is_the_flange():
    bare = Puma560.from_preset("thesis", payload=None)
    tooled = Puma560.from_preset("thesis")
    q = D([10, -100, 30, 20, 40, 60])
    X_bare, X_tool = bare.fkine(q), tooled.fkine(q)
    np.testing.assert_allclose(X_bare[:3, :3], X_tool[:3, :3])
    np.testing.assert_allclose(X_tool[:3, 3] - X_bare[:3, 3], 0.34925 * X_bare[:3, 2], atol=1e-12)


def test_inverse_pose_returns_joints_that_give_the_pose(thesis_arm, rng):
    """Newton from a start 3 deg off finds joints whose forward kinematics give the asked
    pose (position and orientation); a pose 3 m away, out of reach, is refused."""
    for q in random_q(rng, thesis_arm, 10):
        X = thesis_arm.fkine(q)
        q_found = thesis_arm.inverse_pose(X, q + np.radians(rng.uniform(-3, 3, 6)))
        np.testing.assert_allclose(thesis_arm.fkine(q_found), X, atol=1e-8)
    far = thesis_arm.fkine(np.zeros(6))
    far[:3, 3] += 3.0
    with pytest.raises(ModelInputError, match="inverse_pose"):
        thesis_arm.inverse_pose(far, np.zeros(6))
