"""The sign proof (thesis-notes.md SIGN WARNING), by simulation: a static press on a stiff
plate with the virtual trajectory held d below it, plant = controller parameters, friction off,
1 ms servo and sensor. The steady presses of the three laws against their closed forms (at
1 %) are in headline_numbers.toml; here the cases that are not a steady press on the plate."""

import numpy as np
import pytest

from forcer.organizer.runner import run
from forcer.organizer.scenario import load_run_config

K = 300.0
SURFACE_Z = -0.83857


def _press(d_m, force_term="hogan", scene="aluminium-platform", duration=4.0):
    overrides = [f"trajectory.target_xz_m=[0.45212, {SURFACE_Z - d_m}]",
                 f"controller.force_term='{force_term}'", f"plant.scene.name='{scene}'",
                 f"duration_s={duration}"]
    if scene == "foam-platform":
        # the foam's unloaded top at the tip; its own weight sinks it 1 mm
        overrides.append(f"plant.scene.height_m={SURFACE_Z}")
    result = run(load_run_config("plate-press", overrides))
    return result, result.history.array("F_int", slice(-1000, None))[:, 2]   # the last second


@pytest.mark.slow
def test_hogans_law_on_the_foam_is_stable_and_in_series_with_it():
    k_foam = 5000.0
    d = 0.05
    result, Fz = _press(d, scene="foam-platform")
    assert result.stop_reason is None
    expected = K * d / (1 + K / k_foam)    # the foam compresses: the two springs in series
    print(f"\nfoam: {-Fz.mean():.3f} N, K d k/(K + k) = {expected:.3f} N, sd {Fz.std():.3f} N")
    assert -Fz.mean() == pytest.approx(expected, rel=0.05)
    assert Fz.std() < 0.1 * expected


@pytest.mark.slow
def test_positive_force_feedback_diverges():
    result, _ = _press(0.05, force_term="positive", duration=2.0)
    F = result.history.array("F_int")[:, 2]
    print(f"\n+(J^T + IJM): stopped after {len(F)} cycles: {result.stop_reason}")
    assert result.stop_reason is not None and "MAXFOR" in result.stop_reason
    assert np.all(np.isfinite(result.history.array("current")))
