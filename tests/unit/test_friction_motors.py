"""Joint friction V(q_dot) and the motor torque <-> current conversion."""

import numpy as np
import pytest

from forcer import ModelInputError, Puma560

# Joint-side equivalents of Corke & Armstrong-Helouvry (puma560-parameters.md section 3)
B_JOINT = [5.802, 9.497, 3.980, 0.412, 0.427, 0.216]
TC_PLUS = [24.73, 13.59, 7.09, 0.852, 0.666, 0.304]
TC_MINUS = [-27.24, -7.66, -5.64, -1.285, -1.043, -0.805]


@pytest.fixture(scope="module")
def corke():
    return Puma560.from_preset("corke-1994")


def test_joint_side_friction_matches_the_reference_table(corke):
    f = corke.friction_model
    np.testing.assert_allclose(f.viscous_Nm_s_per_rad, B_JOINT, rtol=2e-3)
    np.testing.assert_allclose(f.coulomb_positive_Nm, TC_PLUS, rtol=2e-3)
    np.testing.assert_allclose(f.coulomb_negative_Nm, TC_MINUS, rtol=2e-3)


def test_friction_opposes_motion_with_the_level_of_its_direction(corke):
    qd = np.array([0.5, -0.5, 1e-9, 0.0, -2.0, 3.0])
    tau = corke.friction(qd)
    f = corke.friction_model
    expected = f.viscous_Nm_s_per_rad * qd + np.array([
        f.coulomb_positive_Nm[0], f.coulomb_negative_Nm[1], f.coulomb_positive_Nm[2], 0.0,
        f.coulomb_negative_Nm[4], f.coulomb_positive_Nm[5]])
    np.testing.assert_allclose(tau, expected)
    assert np.all(np.sign(tau[qd != 0]) == np.sign(qd[qd != 0]))   # actuator must push along qd
    with pytest.raises(ModelInputError):
        corke.friction([0.0, 1.0])


def test_stribeck_curve_runs_from_static_to_coulomb(corke):
    f = corke.friction_model
    assert np.all(f.static_positive_Nm >= f.coulomb_positive_Nm)
    assert np.all(f.static_negative_Nm <= f.coulomb_negative_Nm)
    tiny = np.full(6, 1e-7)
    np.testing.assert_allclose(f.stribeck_torque(tiny), f.static_positive_Nm, rtol=1e-4)
    np.testing.assert_allclose(f.stribeck_torque(-tiny), f.static_negative_Nm, rtol=1e-4)
    fast = np.full(6, 1.0)   # 100 Stribeck velocities: the static bump has gone
    np.testing.assert_allclose(f.stribeck_torque(fast), f.torque(fast), rtol=1e-9)
    np.testing.assert_allclose(f.stribeck_torque(np.zeros(6)), 0.0)


def test_motor_conversion_round_trips_and_respects_gear_direction(corke):
    m = corke.motors
    tau = np.array([10.0, -20.0, 5.0, 1.0, -1.0, 0.5])
    current = m.torque_to_current(tau)
    np.testing.assert_allclose(m.current_to_torque(current), tau, rtol=1e-12)
    # joints 1 and 3 have negative gear ratios: a positive joint torque needs negative current
    assert current[0] < 0 and current[1] < 0 and current[2] < 0 and current[3] > 0
    np.testing.assert_allclose(m.current_to_torque(np.ones(6)),
                               m.gear_ratio * m.torque_constant_Nm_per_A)


def test_current_limits_give_the_stated_peak_torques(corke):
    np.testing.assert_allclose(corke.motors.torque_limit_Nm,
                               [97.6, 186.4, 89.4, 24.2, 20.1, 21.3], rtol=1e-3)


def test_the_arm_can_hold_itself_up_within_its_current_limits(corke):
    """Static holding torque over random poses stays below the torque limits."""
    rng = np.random.default_rng(3)
    lower, upper = corke.joint_limits_rad.T
    worst = max(np.max(np.abs(corke.gravity(q)) / corke.motors.torque_limit_Nm)
                for q in rng.uniform(lower, upper, size=(200, 6)))
    assert worst < 0.5
