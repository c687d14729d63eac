"""The interface-force pipeline (thesis 3.2): every stage against hand-derived values, the
composed pipeline against ground truth, and its refusals."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forcer import ModelInputError, Puma560, SafetyStop, SensorFault
from forcer.sensing import ForcePipeline, JR3Defects, JR3Sensor, JR3Spec
from forcer.sensing.pipeline import (apply_deadband, check_limits, remove_tool_weight,
                                     rotate_to_world, scale_counts, shift_to_tool_tip,
                                     subtract_calibration)
from tests.sensing_helpers import random_rotation_pose, transducer_wrench

SPEC = JR3Spec()
D = np.deg2rad


@pytest.fixture(scope="module")
def arm():
    return Puma560.from_preset("thesis")


# -- stages ---------------------------------------------------------------------------------
def test_scale_and_subtract():
    counts = np.array([2048, -1024, 1, 0, 2047, -2048])
    F_m = scale_counts(counts, SPEC.count_size)
    np.testing.assert_allclose(F_m, [111.2, -55.6, 222.4 / 2048, 0, 8.473 * 2047 / 2048, -8.473])
    np.testing.assert_allclose(subtract_calibration(F_m, F_m), 0.0)


def test_limit_check_names_axis_value_and_limit():
    limits = SPEC.full_scale * 0.5
    check_limits(np.array([55.0, 0, 0, 0, 0, 0]), limits)
    with pytest.raises(SafetyStop, match=r"Fy = -60\.000 N exceeds the limit \+-55\.600 N"):
        check_limits(np.array([0, -60.0, 0, 0, 0, 0]), limits)
    with pytest.raises(SafetyStop, match=r"Mz = \+4\.500 N m exceeds the limit \+-4\.237 N m"):
        check_limits(np.array([0, 0, 0, 0, 0, 4.5]), limits)
    with pytest.raises(SafetyStop, match="saturated on Mx"):
        check_limits(np.zeros(6), limits, saturated=np.array([0, 0, 0, 1, 0, 0], bool))


def test_shift_to_tool_tip_by_hand_and_by_cross_product():
    F = np.array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(shift_to_tool_tip(F, 0.5), [1, 2, 3, 1.1, -0.3, 0.3])
    r = np.array([0, 0, 0.5])   # from So to the tip
    np.testing.assert_allclose(shift_to_tool_tip(F, 0.5)[3:], F[3:] - np.cross(r, F[:3]))


def test_rotate_to_world():
    Rz90 = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    np.testing.assert_allclose(rotate_to_world(np.array([1.0, 0, 0, 0, 0, 2]), Rz90),
                               [0, 1, 0, 0, 0, 2], atol=1e-15)


def test_weight_removal_by_hand_for_a_horizontal_tool():
    # tool axis a = +x world: the sensed weight hangs Lcgs behind the tip, so it pulls the tip
    # down (Fz = -W) and twists it about -y (My = -W Lcgs): eq. 3.60 with a = (1, 0, 0).
    R_WS = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])   # columns n, s, a
    W, L = 3.692, 0.20138
    F_int = remove_tool_weight(np.zeros(6), R_WS, W / 9.8062, np.array([0, 0, -L]), 9.8062)
    np.testing.assert_allclose(F_int, [0, 0, -W, 0, -W * L, 0], atol=1e-12)
    # and the tool's own weight, measured, cancels:
    F_totext = np.array([0, 0, -W, 0, -W * L, 0])
    np.testing.assert_allclose(remove_tool_weight(F_totext, R_WS, W / 9.8062,
                                                  np.array([0, 0, -L]), 9.8062), 0, atol=1e-12)


def test_deadband():
    out = apply_deadband(np.array([5.9, -6.1, 0.0, 1.9, -2.5, 2.0]), 6.0, 2.0)
    np.testing.assert_allclose(out, [0, -6.1, 0, 0, -2.5, 0])


# -- the composed pipeline -------------------------------------------------------------------
def test_contact_force_comes_out_as_the_force_the_tool_applies(arm):
    """The tool presses down on a table with 10 N and drags +x with 4 N (the table pushes it
    up and back): F_int = (+4, 0, -10) at the tip. Also a twist about the tool axis."""
    pipeline = ForcePipeline.thesis(arm)
    q = D([0, -115, 0, 0, 20, 0])
    F_env = np.array([-4.0, 0, 10.0, 0, 0, 0.3])
    sensor = JR3Sensor()
    counts, _ = sensor.convert(transducer_wrench(arm, q, F_env))
    trace = {}
    F_int = pipeline.interface_force(counts, q, trace=trace)
    np.testing.assert_allclose(F_int, -F_env, atol=0.2)
    assert set(trace) == {"F_m_So_S", "F_totext_So_S", "F_totext_Tt_S", "F_totext_Tt_W",
                          "F_int_Tt_W", "R_WS"}


@settings(max_examples=200, deadline=None)
@given(fraction=st.lists(st.floats(-0.9, 0.9), min_size=6, max_size=6))
def test_round_trip_recovers_the_wrench_within_the_rounding_bound(arm, fraction):
    pipeline = ForcePipeline.thesis(arm)
    F_So_S = np.array(fraction) * SPEC.full_scale
    F_So_S[3:] *= 0.5            # leave room so the moments stay in range
    counts, saturated = JR3Sensor().convert(F_So_S)
    assert not saturated.any()
    trace = {}
    pipeline.interface_force(counts, D([0, -90, 90, 0, 0, 0]), trace=trace)
    expected = shift_to_tool_tip(F_So_S, pipeline.sensor_to_tip_m)
    half = SPEC.resolution
    lts = pipeline.sensor_to_tip_m
    bound = np.concatenate([half[:3], half[3:] + lts * half[[1, 0, 2]] * [1, 1, 0]]) + 1e-12
    assert np.all(np.abs(trace["F_totext_Tt_S"] - expected) <= bound)


def _propagated_bound(R_WS, lts):
    """Per world axis, the largest F_int error rounding can cause (noise off)."""
    half = SPEC.resolution
    e_S = np.concatenate([half[:3], half[3:] + lts * half[[1, 0, 2]] * [1, 1, 0]])
    return np.concatenate([np.abs(R_WS) @ e_S[:3], np.abs(R_WS) @ e_S[3:]])


def test_weight_removal_over_200_orientations_noise_off(arm):
    pipeline = ForcePipeline.thesis(arm)
    sensor = JR3Sensor()
    rng = np.random.default_rng(11)
    for _ in range(200):
        q = random_rotation_pose(rng, arm)
        F_int = pipeline.interface_force(sensor.convert(transducer_wrench(arm, q))[0], q)
        bound = _propagated_bound(pipeline.sensor_rotation(q), pipeline.sensor_to_tip_m)
        assert np.all(np.abs(F_int) <= bound + 1e-12), (F_int, bound)


def test_weight_removal_over_200_orientations_noise_on(arm):
    pipeline = ForcePipeline.thesis(arm)
    noise = SPEC.count_size * np.array([4, 4, 2, 3, 3, 3])
    sensor = JR3Sensor(defects=JR3Defects(noise_std=noise), seed=5)
    rng = np.random.default_rng(12)
    z = []
    for _ in range(200):
        q = random_rotation_pose(rng, arm)
        F_int = pipeline.interface_force(sensor.convert(transducer_wrench(arm, q))[0], q)
        # propagated standard deviation: per-sample noise and (dithered) rounding, moments
        # shifted by LTS, then rotated to world
        var_S = noise**2 + SPEC.count_size**2 / 12
        lts = pipeline.sensor_to_tip_m
        var_Tt = var_S.copy()
        var_Tt[3] += lts**2 * var_S[1]
        var_Tt[4] += lts**2 * var_S[0]
        R = pipeline.sensor_rotation(q)
        # the force and moment errors correlate through LTS; their variances rotate like this:
        std_W = np.sqrt(np.concatenate([(R**2) @ var_Tt[:3], (R**2) @ var_Tt[3:]]))
        z.append(F_int / std_W)
    z = np.array(z)
    assert np.all(np.abs(z.mean(axis=0)) < 4 / np.sqrt(len(z)))   # mean within 4 standard errors
    np.testing.assert_allclose(z.std(axis=0), 1.0, atol=0.2)      # spread within 20 %


def test_ready_pose_calibration_by_hand(arm):
    pipeline = ForcePipeline.thesis(arm)
    W = pipeline.calibration.sensed_mass_kg * arm.gravity_m_s2
    readings = np.array([[10, -20, 30, 1, -2, 3], [12, -22, 32, 3, -4, 5]])   # mean 11,-21,31,2,-3,4
    cal = pipeline.calibrate_ready_pose(readings)
    expected = np.array([11, -21, 31, 2, -3, 4]) * SPEC.count_size
    expected[2] += W
    np.testing.assert_allclose(cal.constants_So_S, expected)
    assert cal.method == "ready pose"


def test_calibrated_pipeline_removes_the_sensor_bias(arm):
    pipeline = ForcePipeline.thesis(arm)
    bias = np.array([2.0, -3.0, 5.0, 0.2, -0.1, 0.05])
    sensor = JR3Sensor(defects=JR3Defects(bias=bias))
    q_ready = D([0, -90, 90, 0, 0, 0])
    pipeline.calibrate_ready_pose(sensor.convert(transducer_wrench(arm, q_ready))[0])
    q = D([10, -100, 20, 30, 40, 50])
    F_int = pipeline.interface_force(sensor.convert(transducer_wrench(arm, q))[0], q)
    assert np.max(np.abs(F_int[:3])) < 0.2 and np.max(np.abs(F_int[3:])) < 0.05


def test_bad_input_is_refused(arm):
    pipeline = ForcePipeline.thesis(arm)
    q = D([0, -90, 90, 0, 0, 0])
    for bad in ([0, 0, np.nan, 0, 0, 0], [np.inf, 0, 0, 0, 0, 0], [1, 2, 3]):
        with pytest.raises(SensorFault, match="counts must be 6 finite numbers"):
            pipeline.interface_force(bad, q)
    with pytest.raises(SensorFault, match="joint angles"):
        pipeline.interface_force(np.zeros(6), [0, np.nan, 0, 0, 0, 0])
    half_fz = ForcePipeline.thesis(arm, limit_factors=[1, 1, 0.5, 1, 1, 1])
    with pytest.raises(SafetyStop, match=r"MAXFOR: sensor load Fz = \+162\.891 N exceeds"):
        half_fz.interface_force([0, 0, 1500, 0, 0, 0], q)
    with pytest.raises(SafetyStop, match="saturated on Fx"):
        pipeline.interface_force([2047, 0, 0, 0, 0, 0], q, saturated=np.eye(6, dtype=bool)[0])
    with pytest.raises(ModelInputError, match="limit_factors"):
        ForcePipeline.thesis(arm, limit_factors=[1, 1, 0, 1, 1, 1])
    with pytest.raises(ModelInputError, match="payload"):
        ForcePipeline.thesis(Puma560.from_preset("thesis", payload=None))


def test_deadband_option(arm):
    pipeline = ForcePipeline.thesis(arm, deadband=(6.0, 2.0))
    q = D([0, -115, 0, 0, 0, 0])
    counts, _ = JR3Sensor().convert(transducer_wrench(arm, q, np.array([0, 0, 5.0, 0, 0, 0])))
    assert np.all(pipeline.interface_force(counts, q) == 0.0)
    counts, _ = JR3Sensor().convert(transducer_wrench(arm, q, np.array([0, 0, 8.0, 0, 0, 0])))
    assert pipeline.interface_force(counts, q)[2] == pytest.approx(-8.0, abs=0.2)


def test_nothing_non_finite_comes_out(arm):
    pipeline = ForcePipeline.thesis(arm)
    rng = np.random.default_rng(2)
    for _ in range(100):
        out = pipeline.interface_force(rng.integers(-2048, 2048, 6) * 0.5, random_rotation_pose(rng, arm))
        assert np.all(np.isfinite(out))


# -- the fused fast path against the staged reference --------------------------------------
def _calibrations(arm):
    from dataclasses import replace

    base = ForcePipeline.thesis(arm).calibration
    rng = np.random.default_rng(21)
    return [base,
            replace(base, constants_So_S=rng.normal(0, 3, 6), method="random constants"),
            replace(base, constants_So_S=rng.normal(0, 3, 6), sensed_cg_Tt_S=[0.01, -0.02, -0.2],
                    joint_offsets_rad=D([0.5, -0.3, 0.2, 1.0, -2.0, 3.0]), method="offsets")]


def _outcome(call):
    try:
        return call(), None
    except Exception as exc:   # noqa: BLE001  the type and message are what is compared
        return None, (type(exc), str(exc))


@pytest.mark.parametrize("deadband", [None, (6.0, 0.5)])
def test_fused_interface_force_equals_the_staged_stages(arm, deadband):
    from forcer.sensing.accuracy import TABLE_5_2_POSES_DEG

    pipeline = ForcePipeline.thesis(arm, limit_factors=[0.9, 0.9, 0.8, 0.7, 0.7, 0.7],
                                    deadband=deadband)
    rng = np.random.default_rng(9)
    poses = [D(p) for p in TABLE_5_2_POSES_DEG] + [random_rotation_pose(rng, arm)
                                                   for _ in range(30)]
    checked = errors = 0
    for calibration in _calibrations(arm):
        pipeline.calibration = calibration          # the fused path follows a new record
        for q in poses:
            for scale in (50, 900, 2047):
                counts = rng.integers(-scale, scale + 1, 6)
                saturated = rng.random(6) < 0.03
                for c, s in ((counts, None), (counts * 0.5, saturated), (counts.tolist(), None)):
                    fast_trace, staged_trace = {}, {}
                    fast = _outcome(lambda: pipeline.interface_force(c, q, s, fast_trace))
                    staged = _outcome(lambda: pipeline.interface_force_staged(c, q, s,
                                                                              staged_trace))
                    assert fast[1] == staged[1]
                    if fast[1] is not None:
                        errors += 1
                        continue
                    np.testing.assert_allclose(fast[0], staged[0], rtol=0, atol=1e-12)
                    assert fast_trace.keys() == staged_trace.keys()
                    for key in staged_trace:
                        np.testing.assert_allclose(fast_trace[key], staged_trace[key], rtol=0,
                                                   atol=1e-12, err_msg=key)
                    assert _outcome(lambda: pipeline.interface_force(c, q, s))[0].tolist() == \
                        fast[0].tolist()                             # no trace: same numbers
                    checked += 1
    assert checked > 300 and errors > 50              # both outcomes were exercised


def test_fused_interface_force_raises_the_staged_errors(arm):
    pipeline = ForcePipeline.thesis(arm, limit_factors=[1, 0.5, 0.5, 1, 1, 0.5])
    q = D([0, -90, 90, 0, 0, 0])
    cases = [([0, 0, np.nan, 0, 0, 0], q, None), ([np.inf, 0, 0, 0, 0, 0], q, None),
             ([1e308, 1e308, 0, 0, 0, 0], q, None), ([1, 2, 3], q, None),
             (np.zeros(6), [0, np.nan, 0, 0, 0, 0], None), (np.zeros(6), [0, 0, 0], None),
             ([0, 0, 1500, 0, 0, 0], q, None), ([0, -1100, 0, 0, 0, 0], q, None),
             ([0, 0, 0, 0, 0, -2047], q, None),
             ([2047, 0, 0, 0, 0, 0], q, np.eye(6, dtype=bool)[0]),
             ([0, 0, 0, 0, 0, 0], q, np.eye(6, dtype=bool)[4])]
    for counts, joints, saturated in cases:
        fast = _outcome(lambda: pipeline.interface_force(counts, joints, saturated))
        staged = _outcome(lambda: pipeline.interface_force_staged(counts, joints, saturated))
        assert staged[1] is not None and fast[1] == staged[1], (counts, joints)
        assert issubclass(fast[1][0], (SensorFault, SafetyStop))
    huge_q = [1e308, 1e308, 0, 0, 0, 0]            # finite: no error, though sum(q) is inf
    np.testing.assert_allclose(pipeline.interface_force(np.ones(6), huge_q),
                               pipeline.interface_force_staged(np.ones(6), huge_q), atol=1e-12)


# -- counts for a pose and a load (the pipeline run backwards) -----------------------------
BIAS = np.array([1.5, -2.0, 3.0, 0.1, -0.15, 0.05])


def test_counts_for_a_load_are_what_the_transducer_carries_rounded(arm):
    from forcer.sensing.accuracy import TABLE_5_2_POSES_DEG

    pipeline = ForcePipeline.thesis(arm)
    rng = np.random.default_rng(17)
    half = SPEC.count_size / 2
    L = arm.payload.sensor_to_tip_m
    # half a count per sensor axis, carried to world axes at the tip (shift, then rotation)
    bound_F = np.linalg.norm(half[:3])
    bound_M = np.linalg.norm([half[3] + L * half[1], half[4] + L * half[0], half[5]])
    poses = [D(p) for p in TABLE_5_2_POSES_DEG] + [D([0, -90, 90, 0, 0, 0])] + [
        random_rotation_pose(rng, arm) for _ in range(20)]
    for q in poses:
        for F in (np.zeros(6), np.array([0, 0, -10.0, 0, 0, 0]),
                  np.r_[rng.normal(0, 5, 3), rng.normal(0, 0.3, 3)]):
            counts = pipeline.counts_for(q, F, BIAS)
            assert counts.dtype == np.int64
            # independent ground truth: the environment pushes the tool with -F_int
            exact = (transducer_wrench(arm, q, -F) + BIAS) / SPEC.count_size
            assert np.all(np.abs(counts - exact) <= 0.5 + 1e-9)
            trace = {}
            back = pipeline.interface_force(pipeline.counts_for(q, F), q, trace=trace)
            assert np.all(np.abs(trace["F_totext_So_S"] - (exact * SPEC.count_size - BIAS))
                          <= half + 1e-9)
            assert np.linalg.norm(back[:3] - F[:3]) <= bound_F + 1e-9
            assert np.linalg.norm(back[3:] - F[3:]) <= bound_M + 1e-9


def test_counts_for_then_ready_pose_calibration_recovers_the_bias(arm):
    pipeline = ForcePipeline.thesis(arm)
    ready = D([0, -90, 90, 0, 0, 0])
    pipeline.calibrate_ready_pose(pipeline.counts_for(ready, None, BIAS))
    assert np.all(np.abs(pipeline.calibration.constants_So_S - BIAS) <= SPEC.count_size / 2)
    q = D([40, -120, -15, -25, 63, 75])
    F = pipeline.interface_force(pipeline.counts_for(q, [0, 0, -10.0, 0, 0, 0], BIAS), q)
    np.testing.assert_allclose(F, [0, 0, -10.0, 0, 0, 0], atol=0.2)


def test_counts_for_refuses_loads_beyond_full_scale_and_bad_input(arm):
    pipeline = ForcePipeline.thesis(arm)
    q = D([0, -90, 90, 0, 0, 0])
    with pytest.raises(ModelInputError, match="beyond the sensor's 12 bits"):
        pipeline.counts_for(q, [0, 0, 300.0, 0, 0, 0])
    with pytest.raises(ModelInputError, match="6 finite numbers"):
        pipeline.counts_for(q, [0, 0, np.nan, 0, 0, 0])
    with pytest.raises(ModelInputError, match="q must"):
        pipeline.counts_for([0, 0, 0], None)
