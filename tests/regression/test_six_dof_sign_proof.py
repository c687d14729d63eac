"""The six-DOF sign proof (the Z press; its target: within 2 %): a frictionless static press on the
stiff plate under the six-DOF law on all six joints, at the non-singular tool-down pose of
the six-dof-press scenario (q5 = 30 deg), the virtual trajectory held d below the surface.
Hogan's term and the stiffness law must press K d within 2 %; the printed and passive terms
their six-dimensional closed forms (from the logged pose error); positive force feedback
diverges."""

import numpy as np
import pytest

from forcer.organizer.runner import run
from forcer.organizer.scenario import load_run_config

K = 300.0
SURFACE_Z = -0.77038
X_TIP = 0.6659


def _press(d_m, force_term="hogan", duration=4.0):
    overrides = [f"trajectory.target_xz_m=[{X_TIP}, {SURFACE_Z - d_m}]",
                 f"controller.force_term='{force_term}'", f"duration_s={duration}"]
    return run(load_run_config("six-dof-press", overrides))


@pytest.mark.slow
@pytest.mark.parametrize("force_term, d_m", [("hogan", 0.01), ("hogan", 0.05),
                                             ("hogan", 0.10), ("stiffness", 0.05)])
def test_six_dof_press_gives_K_d(force_term, d_m):
    result = _press(d_m, force_term)
    assert result.stop is None
    contact = result.summary["contact"]
    print(f"\n{force_term}, d = {d_m} m: {contact['normal_force_mean_N']:.3f} N "
          f"(sd {contact['normal_force_sd_N']:.3f}), K d = {K * d_m:.3f} N")
    assert contact["in_contact_fraction"] == 1.0
    assert contact["normal_force_mean_N"] == pytest.approx(K * d_m, rel=0.02)
    # the press is along Z only: no moment builds up about the tool tip, the tool stays down
    F = result.history.array("F_int", slice(-1000, None))
    assert np.abs(F[:, 3:].mean(axis=0)).max() < 0.05
    e = result.history.array("pose_error_W", slice(-1000, None))
    assert np.degrees(np.abs(e[:, 3:]).max()) < 0.1


@pytest.mark.slow
@pytest.mark.parametrize("force_term", ["thesis", "passive"])
def test_printed_and_passive_terms_give_their_closed_forms(force_term):
    result = _press(0.05, force_term)
    assert result.stop is None
    contact = result.summary["contact"]
    print(f"\n{force_term}: {contact['normal_force_mean_N']:.3f} N against "
          f"{contact['predicted_normal_force_N']:.3f} N")
    assert contact["normal_force_mean_N"] < 0.6 * K * 0.05       # not K d: the terms differ
    assert abs(contact["relative_difference"]) < 0.01


@pytest.mark.slow
def test_six_dof_positive_force_feedback_diverges():
    result = _press(0.05, "positive", duration=2.0)
    assert result.stop_reason is not None and "MAXFOR" in result.stop_reason
    assert np.all(np.isfinite(result.history.array("current")))


@pytest.mark.slow
@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_six_dof_wall_presses_give_K_d_along_each_axis(axis):
    """The flat-face presses (six-dof-wall-press and its demo runs): a wall facing -x, one
    facing -y, the face horizontal; the set point 5 cm into it. The press is along the
    face's normal with K d within 2 % and K (x0 - x) from the logged error within 1 %; the
    other force components stay below 1 % of it."""
    from forcer.organizer.registry import WALL_PRESSES

    d_m = 0.05
    result = run(load_run_config("six-dof-wall-press", list(WALL_PRESSES[axis])))
    assert result.stop is None
    contact = result.summary["contact"]
    print(f"\n{axis} press: {contact['normal_force_mean_N']:.3f} N (sd "
          f"{contact['normal_force_sd_N']:.3f}), K d = {K * d_m:.3f} N, K (x0 - x) = "
          f"{contact['predicted_normal_force_N']:.3f} N")
    i = "xyz".index(axis)
    normal = np.zeros(3)
    normal[i] = 1.0 if axis == "z" else -1.0
    np.testing.assert_allclose(contact["normal_W"], normal, atol=1e-12)
    assert contact["in_contact_fraction"] == 1.0
    assert contact["normal_force_mean_N"] == pytest.approx(K * d_m, rel=0.02)
    assert abs(contact["relative_difference"]) < 0.01
    F = result.history.array("F_int", slice(-1000, None)).mean(axis=0)
    assert np.abs(np.delete(F[:3], i)).max() < 0.01 * K * d_m
