"""The rotational half of the six-DOF sign proof and the misalignment test: a flat
tool face (the 8 cm square pad, plant.tool_face_half_width_m = 0.04) pressed on a stiff
frictionless face at the non-singular tool-down pose (0, 0, 150, 0, 30, 0) deg.

- six-dof-rotational-press: the face horizontal, the orientation set point tilted theta =
  2 deg about world y (and x); the face holds the pad flat, so Hogan's law must press the
  moment K_rot theta on it (within 5 %, the acceptance).
- misalignment: the face tilted alpha = 4 and 2 deg about world y, the orientation set point
  untilted; the pad seats flat, and the restoring moment is K_rot alpha about the tilt axis
  (within 5 %), turning the tool back towards its set point.

The closed forms here are written from the scenario's numbers alone (not the summary's)."""

import math

import numpy as np
import pytest

from forcer.organizer.registry import (DEFAULT_REGISTRY, MISALIGNMENTS, REPRODUCED,
                                       ROTATIONAL_PRESSES)
from forcer.organizer.runner import run
from forcer.organizer.scenario import load_run_config


def _moment_checks(result, expected_W_Nm, K_rot):
    assert result.stop is None
    contact = result.summary["contact"]
    assert contact["in_contact_fraction"] == 1.0
    F = result.history.array("F_int", slice(-1000, None))
    moment = F[:, 3:].mean(axis=0)
    size = np.linalg.norm(expected_W_Nm)
    along = moment @ expected_W_Nm / size
    print(f"\nmoment {np.round(moment, 4)} N m, along the expected {along:.4f} N m against "
          f"K_rot theta = {size:.4f} N m ({100 * (along / size - 1):+.2f} %); normal force "
          f"{contact['normal_force_mean_N']:.2f} N")
    assert along == pytest.approx(size, rel=0.05)
    assert np.linalg.norm(moment - along * expected_W_Nm / size) < 0.02 * size
    # Hogan's statics, M = K_rot e with the logged orientation error: tighter still
    e = result.history.array("pose_error_W", slice(-1000, None))[:, 3:].mean(axis=0)
    assert along == pytest.approx(K_rot * e @ expected_W_Nm / size, rel=0.01)
    assert DEFAULT_REGISTRY.get(result.config.name).verdict(result, {}).status == REPRODUCED
    return contact


@pytest.mark.slow
@pytest.mark.parametrize("axis", ["y", "x"])
def test_rotational_press_gives_K_rot_theta(axis):
    result = run(load_run_config("six-dof-rotational-press", list(ROTATIONAL_PRESSES[axis])))
    K_rot, theta = 20.0, math.radians(2.0)
    expected = K_rot * theta * np.eye(3)["xyz".index(axis)]
    contact = _moment_checks(result, expected, K_rot)
    assert contact["normal_force_mean_N"] == pytest.approx(300.0 * 0.10, rel=0.02)


@pytest.mark.slow
@pytest.mark.parametrize("tilt", ["4deg", "2deg"])
def test_misalignment_restoring_moment_is_K_rot_alpha(tilt):
    result = run(load_run_config("misalignment", list(MISALIGNMENTS[tilt])))
    K_rot, alpha = 10.0, math.radians(float(tilt[0]))
    # the face's normal leans towards -x: n = (-sin a, 0, cos a); the seated tool is turned
    # by alpha about z x n (along -y) from its set point, so the error, and the moment the
    # tool presses on the face, are K_rot alpha along +y
    expected = np.array([0.0, K_rot * alpha, 0.0])
    _moment_checks(result, expected, K_rot)
    # seated: the tool's axis lies along -n within 0.1 deg
    e = result.history.array("pose_error_W", slice(-1000, None))[:, 3:].mean(axis=0)
    assert math.degrees(abs(e[1] - alpha)) < 0.1


@pytest.mark.slow
def test_misalignment_beyond_the_pads_moment_stays_on_the_edge():
    """With K_rot = 20 N m/rad the 4 deg face needs K_rot alpha = 1.40 N m to seat the pad,
    more than the normal force's moment about the pad's edge: the tool stays on that edge and
    presses F_n a (a = 0.04 m), not K_rot alpha; Hogan's statics K_rot e still hold."""
    result = run(load_run_config("misalignment", ["controller.six_dof.K_rot_Nm_per_rad=20",
                                                  "controller.six_dof.B_rot_N_m_s_per_rad=8.9443"]))
    assert result.stop is None
    contact = result.summary["contact"]
    moment = result.history.array("F_int", slice(-1000, None))[:, 3:].mean(axis=0)
    edge = contact["normal_force_mean_N"] * 0.04
    print(f"\nmoment {moment[1]:.4f} N m against F_n a = {edge:.4f} N m and K_rot alpha = "
          f"{20 * math.radians(4):.4f} N m")
    assert moment[1] == pytest.approx(edge, rel=0.01)
    assert moment[1] < 0.9 * 20 * math.radians(4)
    assert abs(contact["moment"]["statics_relative_difference"]) < 0.01
    assert DEFAULT_REGISTRY.get("misalignment").verdict(result, {}).status != REPRODUCED
