"""Calibration: the thesis's sensed-mass procedure and the multi-pose least squares."""

import numpy as np
import pytest

from forcer import CalibrationError, Puma560
from forcer.sensing import ForcePipeline, JR3Defects, JR3Sensor, JR3Spec
from forcer.sensing.calibration import PoseReadings, default_calibration_poses_deg
from tests.sensing_helpers import transducer_wrench

D = np.deg2rad
SPEC = JR3Spec()
BIAS = np.array([1.5, -2.0, 3.0, 0.1, -0.15, 0.05])


@pytest.fixture(scope="module")
def arm():
    return Puma560.from_preset("thesis")


def _sensor(seed=0, noise_counts=1.0):
    return JR3Sensor(defects=JR3Defects(bias=BIAS, noise_std=noise_counts * SPEC.count_size),
                     seed=seed)


def _readings(arm, sensor, q_measured, offsets_rad=np.zeros(6), n=100, F_env=None):
    q_true = q_measured - offsets_rad
    wrench = transducer_wrench(arm, q_true, F_env)
    return np.array([sensor.convert(wrench)[0] for _ in range(n)])


def _poses(arm, sensor, offsets_rad=np.zeros(6), poses_deg=None, n=100):
    poses_deg = default_calibration_poses_deg() if poses_deg is None else poses_deg
    return [PoseReadings(D(q), _readings(arm, sensor, D(q), offsets_rad, n)) for q in poses_deg]


def test_sensed_mass_procedure_finds_mss_and_the_z_constant(arm):
    pipeline = ForcePipeline.thesis(arm)
    sensor = _sensor()
    down = D([0, 0, 180, 0, 0, 0])        # forearm and tool hanging straight down
    up = D([0, -90, 90, 0, 0, 0])         # the ready pose, tool straight up
    np.testing.assert_allclose(arm.fkine(down)[:3, 2], [0, 0, -1], atol=1e-12)
    cal = pipeline.calibrate_sensed_mass(_readings(arm, sensor, down, n=400),
                                         _readings(arm, sensor, up, n=400),
                                         tool_mass_kg=arm.payload.tool_mass_kg)
    # 400 samples of 1-count noise: the mass is good to about 0.0004 kg (1 sd)
    assert cal.sensed_mass_kg - arm.payload.tool_mass_kg == pytest.approx(0.0771, abs=0.0015)
    assert cal.sensed_mass_kg == pytest.approx(0.37651, abs=0.0015)
    assert cal.constants_So_S[2] == pytest.approx(BIAS[2], abs=0.01)
    with pytest.raises(CalibrationError, match="must exceed"):
        pipeline.calibrate_sensed_mass(_readings(arm, sensor, up), _readings(arm, sensor, down),
                                       tool_mass_kg=0.29941)


def test_multi_pose_recovers_bias_mass_and_centre_of_gravity(arm):
    pipeline = ForcePipeline.thesis(arm)
    result = pipeline.calibrate_multi_pose(_poses(arm, _sensor(1)))
    cal = result.calibration
    np.testing.assert_allclose(cal.constants_So_S[:3], BIAS[:3], atol=0.01)
    np.testing.assert_allclose(cal.constants_So_S[3:], BIAS[3:], atol=0.002)
    assert cal.sensed_mass_kg == pytest.approx(arm.payload.sensed_mass_kg, rel=0.005)
    np.testing.assert_allclose(cal.sensed_cg_Tt_S, [0, 0, -arm.payload.sensed_cg_from_tip_m],
                               atol=0.003)
    assert np.all(result.residual_rms < 2 * result.expected_rms)
    assert "residual RMS / expected" in result.summary()
    assert pipeline.calibration is cal


@pytest.mark.parametrize("seed", range(4))
def test_multi_pose_recovers_encoder_offsets_up_to_2_deg(arm, seed):
    rng = np.random.default_rng(100 + seed)
    offsets_deg = np.concatenate([np.zeros(3), rng.uniform(-2, 2, 3)])
    pipeline = ForcePipeline.thesis(arm)
    result = pipeline.calibrate_multi_pose(_poses(arm, _sensor(seed), D(offsets_deg)),
                                           estimate_offsets=True)
    # the offsets to add to the readings are minus the reading errors
    np.testing.assert_allclose(result.offsets_deg, -offsets_deg[3:], atol=0.25)
    print(f"\nseed {seed}: true {np.round(-offsets_deg[3:], 3)} deg, found "
          f"{np.round(result.offsets_deg, 3)} deg")


def test_too_few_poses_are_refused(arm):
    poses = _poses(arm, _sensor(), poses_deg=default_calibration_poses_deg()[:11])
    with pytest.raises(CalibrationError, match="at least 12 poses, got 11"):
        ForcePipeline.thesis(arm).calibrate_multi_pose(poses)


def test_one_pose_repeated_is_degenerate(arm):
    poses = _poses(arm, _sensor(), poses_deg=np.tile([0, -90, 90, 0, 0, 0], (12, 1)))
    with pytest.raises(CalibrationError, match="gravity directions are too alike"):
        ForcePipeline.thesis(arm).calibrate_multi_pose(poses)


def test_offsets_are_unobservable_with_q5_at_zero(arm):
    poses_deg = np.array([(0, -90, 0, q4, 0, q6) for q4 in (-90, 0, 90, 150)
                          for q6 in (-120, 0, 120)] * 2, dtype=float)
    poses = _poses(arm, _sensor(), poses_deg=poses_deg)
    with pytest.raises(CalibrationError, match="not observable"):
        ForcePipeline.thesis(arm).calibrate_multi_pose(poses, estimate_offsets=True)


def test_a_poor_fit_is_refused(arm):
    sensor = _sensor(3)
    poses = _poses(arm, sensor)
    touching = PoseReadings(poses[5].q, _readings(arm, sensor, poses[5].q,
                                                  F_env=np.array([0, 0, 3.0, 0, 0, 0])))
    poses[5] = touching   # the tool rests on something at one pose
    with pytest.raises(CalibrationError, match="fits poorly"):
        ForcePipeline.thesis(arm).calibrate_multi_pose(poses)


def test_uncorrected_encoder_offsets_are_a_poor_fit(arm):
    poses = _poses(arm, _sensor(4), D([0, 0, 0, 2, 0, -2]))
    with pytest.raises(CalibrationError, match="estimate_offsets"):
        ForcePipeline.thesis(arm).calibrate_multi_pose(poses)


def test_calibration_does_not_import_the_pipeline():
    """No import circle: calibration.py imports neither the pipeline nor the package; the
    pipeline imports Calibration from it, and the public names are the same objects."""
    import ast

    import forcer.sensing.calibration as calibration
    import forcer.sensing.pipeline as pipeline
    from forcer.sensing import Calibration

    tree = ast.parse(open(calibration.__file__).read())
    imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    imported |= {a.name for node in ast.walk(tree) if isinstance(node, ast.Import)
                 for a in node.names}
    assert not {"forcer.sensing", "forcer.sensing.pipeline"} & imported
    assert Calibration is calibration.Calibration is pipeline.Calibration
