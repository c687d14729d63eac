"""The Table 5.2 experiment: what each error source does, and the multi-pose remedy."""

import numpy as np
import pytest

from forcer.sensing.accuracy import (TABLE_5_2_THESIS, ErrorSources, defect_study,
                                     force_accuracy_experiment)


def test_encoder_offsets_alone_give_tenths_of_a_newton_not_the_thesis_4_to_6():
    result = force_accuracy_experiment(calibration="ready-pose", seed=1)
    print("\n" + result.table())
    force, moment = result.max_abs()
    assert force < 0.3 and moment < 0.1
    assert np.max(np.abs(TABLE_5_2_THESIS[2, :, :3])) > 4.0


def test_multi_pose_with_offset_estimation_brings_every_case_to_noise_level():
    sources = ErrorSources(encoder_offsets_deg=[0, 0, 0, 2.0, -1.5, -2.0], samples_per_reading=400)
    ready = force_accuracy_experiment(sources=sources, calibration="ready-pose", seed=2)
    multi = force_accuracy_experiment(sources=sources, calibration="multi-pose", seed=2)
    print("\n" + ready.table() + "\n" + multi.table())
    # ready-pose calibration leaves the offsets' error where joints 4-6 moved (case 3) ...
    assert np.any(np.abs(ready.errors[2]) > ready.noise_level)
    # ... the multi-pose calibration finds the offsets and removes it everywhere
    np.testing.assert_allclose(multi.estimated_offsets_deg,
                               np.tile([-2.0, 1.5, 2.0], (2, 1)), atol=0.25)
    assert np.all(np.abs(multi.errors) <= multi.noise_level)


def test_bias_drift_shows_everywhere_but_a_wrist_load_only_where_the_wrist_turned():
    study = defect_study(seed=3)
    print("\n" + study.table())
    drift = study.rows["bias drift 3.7 N (Fy), -5.3 N (Fz), 1.5 N m (Mz)"]
    cable = study.rows["wrist load 2.8, 4.0 N and 1.1 N m per rad of q6"]
    thesis = study.rows["thesis Table 5.2"]
    assert drift[0, 0] > 4.0                          # drift spoils even the calibration pose
    assert cable[0, 0] < 0.1 and cable[3, 0] < 0.1    # a wrist load does not ...
    assert cable[2, 0] > 4.0 and cable[2, 1] > 1.2    # ... except where q6 turned (case 3)
    assert cable[2, 0] == pytest.approx(thesis[2, 0], rel=0.3)
    offsets = study.rows["encoder offsets +2 deg (j4), -2 deg (j6)"]
    assert np.all(offsets[:, 0] < 0.3)               # offsets alone: tenths of a newton at most
