"""The sign proof (thesis-notes.md SIGN WARNING), by simulation: a static press on a stiff
plate with the virtual trajectory held d below it, plant = controller parameters, friction off,
1 ms servo and sensor."""

import numpy as np
import pytest

from forcer import Puma560
from forcer.organizer.runner import run
from forcer.organizer.scenario import load_run_config

K = 300.0
SURFACE_Z = -0.83857
START = np.deg2rad([0.0, 0.0, 180.0, 0.0, 0.0, 0.0])


def _press(d_m, force_term="hogan", scene="aluminium-platform", duration=4.0):
    overrides = [f"trajectory.target_xz_m=[0.45212, {SURFACE_Z - d_m}]",
                 f"controller.force_term='{force_term}'", f"plant.scene.name='{scene}'",
                 f"duration_s={duration}"]
    if scene == "foam-platform":
        # the foam's unloaded top at the tip; its own weight sinks it 1 mm
        overrides.append(f"plant.scene.height_m={SURFACE_Z}")
    result = run(load_run_config("plate-press", overrides))
    F = result.history.array("F_int")
    return result, F[-1000:, 2]          # the last second


def _lambda_zz():
    planar = Puma560.from_preset("thesis").planar()
    return planar.cartesian_inertia(START[1:3])[1, 1]


@pytest.mark.slow
@pytest.mark.parametrize("d_m", [0.01, 0.03, 0.10])
def test_hogans_law_presses_with_K_d(d_m):
    result, Fz = _press(d_m)
    assert result.stop_reason is None
    mean = -Fz.mean()                      # F_int_z < 0: the tool pushes down
    print(f"\nHogan d = {d_m * 100:.0f} cm: {mean:.3f} N (K d = {K * d_m:.3f} N), "
          f"sd {Fz.std():.3f} N")
    assert abs(mean - K * d_m) <= max(0.05 * K * d_m, 0.2)
    assert np.all(-Fz > 0.25 * K * d_m)    # stays in contact throughout the last second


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
def test_the_thesis_printed_law_settles_at_K_d_over_1_plus_2M_over_Lambda():
    d = 0.05
    result, Fz = _press(d, force_term="thesis")
    assert result.stop_reason is None
    M = 20.0
    expected = K * d / (1 + 2 * M / _lambda_zz())
    print(f"\nthesis variant: {-Fz.mean():.3f} N, K d / (1 + 2 M / Lambda) = {expected:.3f} N")
    assert -Fz.mean() == pytest.approx(expected, rel=0.10)
    assert Fz.std() < 0.1 * expected


@pytest.mark.slow
def test_positive_force_feedback_diverges():
    result, _ = _press(0.05, force_term="positive", duration=2.0)
    F = result.history.array("F_int")[:, 2]
    print(f"\n+(J^T + IJM): stopped after {len(F)} cycles: {result.stop_reason}")
    assert result.stop_reason is not None and "MAXFOR" in result.stop_reason
    assert np.all(np.isfinite(result.history.array("current")))


@pytest.mark.slow
def test_the_passive_law_presses_with_the_arms_inertia_over_M():
    """Without force feedback the statics are IJM K e = J^T F, so F = Lambda M^-1 K e with
    Lambda = J^-T I J^-1 (the tool is axial here, so the wrist PD does not bend)."""
    d = 0.05
    result, Fz = _press(d, force_term="passive")
    assert result.stop_reason is None
    planar = Puma560.from_preset("thesis").planar()
    Lam = planar.cartesian_inertia(START[1:3])
    x = result.history.array("x_2dof")[-1000:].mean(axis=0)
    x0 = result.history.array("x0")[-1]
    predicted = (Lam @ (K * (x0 - x) / 20.0))[1]
    print(f"\npassive: {Fz.mean():.3f} N, Lambda M^-1 K e = {predicted:.3f} N")
    assert Fz.mean() == pytest.approx(predicted, rel=0.15)
