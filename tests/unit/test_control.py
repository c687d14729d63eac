"""Control laws and design helpers against hand-derived values and exact dynamics."""

import numpy as np
import pytest

from forcer import Puma560
from forcer.control.design import check_design, target_dynamics
from forcer.control.impedance import (ImpedanceGains, full_law_torque, impedance_coefficients,
                                      simplified_law_torque)
from forcer.control.joint_pd import JMIN_KG_M2, JointPD, friction_compensation
from forcer.organizer.scenario import builtin_scenarios, load_run_config

D = np.deg2rad


@pytest.fixture(scope="module")
def planar():
    return Puma560.from_preset("thesis").planar()


@pytest.mark.parametrize("wn, zeta, M, B", [(7.0, 1.0, 6.122, 85.714), (10.0, 1.15, 3.0, 69.0)])
def test_target_dynamics_give_the_chapter_5_tables(wn, zeta, M, B):
    m, b = target_dynamics(wn, zeta, 300.0)
    assert round(m, 3) == M and round(b, 3) == B


@pytest.mark.parametrize("name, wn, zeta", [("stationary", 7.0, 1.0), ("linear", 10.0, 1.15),
                                            ("circular", 7.0, 1.0),
                                            ("velocity-effects", 10.0, 1.15)])
def test_shipped_chapter_5_files_give_back_their_design(name, wn, zeta):
    assert name in builtin_scenarios()
    g = load_run_config(name).controller.gains
    check = check_design(g.M, g.B, g.K, 0.014)
    np.testing.assert_allclose(check.wn_rad_s, wn, rtol=1e-4)
    np.testing.assert_allclose(check.zeta, zeta, rtol=1e-4)


def test_sampling_rule_and_structural_limit_at_14_ms():
    slow = check_design(6.122, 85.714, 300.0, 0.014)          # Table 5.4: poles at -7 1/s
    assert slow.sigma_limit == pytest.approx(-7.142857, rel=1e-6)
    assert not slow.warnings
    assert slow.structural_limit_Hz == pytest.approx(3.5714, rel=1e-4)
    assert slow.settling_time_s == pytest.approx(4 / 6.943, rel=1e-3)
    np.testing.assert_allclose(np.abs(slow.poles_z), np.exp(slow.poles_s.real * 0.014))
    fast = check_design(3.0, 69.0, 300.0, 0.014)              # Table 5.5: a pole at -17.2 1/s
    assert any("left of -0.1/Ts" in w for w in fast.warnings)


def test_force_loop_check_names_the_safe_mass():
    Lam = np.diag([25.0, 6.0])
    check = check_design(6.122, 85.714, 300.0, 0.014, cartesian_inertia=Lam)
    np.testing.assert_allclose(sorted(check.force_loop_eigenvalues.real),
                               sorted([1 - 25 / 6.122, 1 - 6 / 6.122]))
    assert any("M above [12.5  3. ] kg" in w for w in check.warnings)
    assert not check_design(13.0, 85.0, 300.0, 0.014, cartesian_inertia=Lam).warnings


def test_coefficients_are_the_papers_products(planar):
    gains = ImpedanceGains(K=300.0, B=[80.0, 60.0], M=[6.0, 4.0])
    q = D([-115.0, 10.0])
    c = impedance_coefficients(planar, q, gains)
    I, J = planar.inertia(q), planar.jacobian(q)
    np.testing.assert_allclose(c.IJM @ np.diag(gains.M) @ J, I, atol=1e-12)      # IJM = I J^-1 M^-1
    np.testing.assert_allclose(c.IJMBJ, c.IJM @ np.diag(gains.B) @ J, atol=1e-12)
    np.testing.assert_allclose(c.force_term, J.T - c.IJM, atol=1e-12)
    np.testing.assert_allclose(c.S, planar.gravity(q))
    thesis = impedance_coefficients(planar, q, gains, force_term="thesis")
    np.testing.assert_allclose(thesis.force_term, -(J.T + c.IJM), atol=1e-12)
    assert c.as_vector().shape == (14,)


def test_hogan_law_is_at_rest_exactly_where_F_int_equals_K_error(planar):
    """With q_d = 0 and F_int = K (x0 - x), eq. 3.21 with Hogan's term gives S + J^T F: the
    torque that holds the arm against gravity and the contact, i.e. the designed statics."""
    gains = ImpedanceGains.from_design(7.0, 1.0, 300.0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = D([-115.0, 0.0]) + rng.normal(0, 0.2, 2)
        x = planar.position(q)
        x0 = x + rng.normal(0, 0.05, 2)
        F = gains.K * (x0 - x)
        c = impedance_coefficients(planar, q, gains)
        tau = simplified_law_torque(c, gains, x0, x, np.zeros(2), F)
        np.testing.assert_allclose(tau, planar.gravity(q) + planar.jacobian(q).T @ F, atol=1e-9)


def test_full_law_produces_the_target_acceleration(planar):
    """Substituting eq. 3.20 into the links 2-3 dynamics I qdd + C + S = tau - J^T F_int gives
    the Cartesian acceleration M^-1 [K (x0 - x) + B (v0 - v) - F_int] exactly."""
    gains = ImpedanceGains(K=[300.0, 200.0], B=[80.0, 50.0], M=[6.0, 3.0])
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = D([-115.0, 0.0]) + rng.normal(0, 0.2, 2)
        qd, x0, v0, F = rng.normal(0, 0.5, 2), rng.normal(-0.9, 0.1, 2), rng.normal(0, 0.1, 2), \
            rng.normal(0, 5, 2)
        tau = full_law_torque(planar, q, qd, gains, x0, v0, F)
        J = planar.jacobian(q)
        qdd = np.linalg.solve(planar.inertia(q),
                              tau - J.T @ F - planar.coriolis(q, qd) - planar.gravity(q))
        a = J @ qdd + planar.jacobian_dot(q, qd) @ qd
        x, v = planar.position(q), J @ qd
        target = (gains.K * (x0 - x) + gains.B * (v0 - v) - F) / gains.M
        np.testing.assert_allclose(a, target, atol=1e-9)
    # with the arm at rest and v0 = 0 the full and simplified laws agree
    q = D([-115.0, 10.0])
    c = impedance_coefficients(planar, q, gains)
    x0, F = np.array([-0.9, 0.0]), np.array([1.0, -2.0])
    np.testing.assert_allclose(full_law_torque(planar, q, np.zeros(2), gains, x0, np.zeros(2), F),
                               simplified_law_torque(c, gains, x0, planar.position(q), np.zeros(2), F),
                               atol=1e-9)


def test_joint_pd_gains_follow_eq_3_79():
    pd = JointPD.from_design(10.0, 0.7)
    np.testing.assert_allclose(pd.kp, JMIN_KG_M2 * 100.0)
    np.testing.assert_allclose(pd.kv, 2 * 0.7 * 10.0 * JMIN_KG_M2)
    np.testing.assert_allclose(pd.torque(np.zeros(6), np.full(6, 0.1), np.full(6, -0.2)),
                               -pd.kp * 0.1 + pd.kv * 0.2)


def test_friction_compensation_deadband_and_stiction():
    f = Puma560.from_preset("corke-1994").friction_model
    qd = np.array([0.0, 0.001, 0.01, -0.01, 0.5, 0.0])
    comp = friction_compensation(f, qd)
    assert comp[0] == 0 and comp[1] == 0                       # inside the deadband
    np.testing.assert_allclose(comp[2:5], f.torque(qd)[2:5])
    with_stiction = friction_compensation(f, qd, stiction=True,
                                          torque_demand=np.array([1, -1, 0, 0, 0, -1.0]))
    assert with_stiction[0] == f.static_positive_Nm[0]
    assert with_stiction[1] == f.static_negative_Nm[1]
    assert with_stiction[5] == f.static_negative_Nm[5]


def test_stiction_push_waits_for_a_demand_beyond_the_gravity_error_band():
    # at rest the push goes with the demand only where |demand| > band: inside the band the
    # demand may be the model's own gravity error, not a wish to move
    f = Puma560.from_preset("corke-1994").friction_model
    rest = np.zeros(6)
    band = np.array([0.0, 3.0, 1.0, 0.0, 0.0, 0.0])
    demand = np.array([0.5, 2.9, -1.1, 0.0, -0.2, 0.0])
    comp = friction_compensation(f, rest, stiction=True, torque_demand=demand,
                                 demand_band_Nm=band)
    assert comp[0] == f.static_positive_Nm[0]     # no band: any demand
    assert comp[1] == 0.0                         # 2.9 N m inside a 3 N m band
    assert comp[2] == f.static_negative_Nm[2]     # -1.1 beyond a 1 N m band
    assert comp[4] == f.static_negative_Nm[4] and comp[3] == comp[5] == 0.0
    moving = np.full(6, 0.1)                      # moving: the band plays no part
    np.testing.assert_allclose(friction_compensation(f, moving, stiction=True,
                                                     torque_demand=demand, demand_band_Nm=band),
                               f.torque(moving))


def test_a_target_mass_that_is_not_finite_is_refused():
    from forcer.control.design import target_dynamics
    from forcer.errors import ConfigError

    for wn in (1e-200, float("nan"), float("inf"), 0.0):
        with pytest.raises(ConfigError):
            target_dynamics(wn, 1.0, 300.0)


def test_a_toml_file_that_is_not_utf8_is_refused(tmp_path):
    from forcer.config import load_toml
    from forcer.errors import ConfigError

    bad = tmp_path / "bad.toml"
    bad.write_bytes(b'name = "\xff\xfe"\n')
    with pytest.raises(ConfigError, match="bad.toml: not UTF-8 text"):
        load_toml(bad)
