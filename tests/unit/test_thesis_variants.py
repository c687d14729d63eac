"""The thesis's printed forms (eq. 3.32-3.35) against the exact closed forms of the same
parameter set, over the whole links 2-3 workspace. The gaps are printed (run with -s) and each
is checked against its explanation in the docstrings of PlanarArm.inertia_thesis and
gravity_thesis."""

import numpy as np
import pytest

from forcer import Puma560
from forcer.model.planar import TARN_LINK3

D = np.deg2rad


def _workspace(arm, step_deg=2.0):
    lim = np.rad2deg(arm.joint_limits_rad)
    return [D([a, b]) for a in np.arange(lim[1, 0], lim[1, 1] + 1e-9, step_deg)
            for b in np.arange(lim[2, 0], lim[2, 1] + 1e-9, step_deg)]


def _largest_gaps(planar, poses):
    g_scale = np.max(np.abs(planar.gravity(D([0.0, 0.0]))))
    inertia_gap = max(np.max(np.abs(planar.inertia_thesis(q) - planar.inertia(q)))
                      / np.max(np.abs(planar.inertia(q))) for q in poses)
    gravity_gap = max(np.max(np.abs(planar.gravity_thesis(q) - planar.gravity(q))) / g_scale
                      for q in poses)
    return inertia_gap, gravity_gap


@pytest.mark.parametrize("payload", ["thesis", None], ids=["payload", "bare"])
def test_printed_forms_against_exact_forms_over_the_workspace(payload):
    arm = Puma560.from_preset("thesis", payload=payload)
    planar = arm.planar()
    poses = _workspace(arm)
    inertia_gap, gravity_gap = _largest_gaps(planar, poses)
    print(f"\nthesis set, payload={payload}: largest relative gap, eq. 3.32 inertia "
          f"{100 * inertia_gap:.3f} %, eq. 3.35 gravity {100 * gravity_gap:.2e} %")
    # Gravity: with '--' read as '+', eq. 3.35 is exact for a point-mass payload on the tool
    # axis and the lumped link 3 this set carries.
    assert gravity_gap < 1e-6
    if payload is None:
        # Unloaded, only Tarn's 0.0191 m elbow offset (FGL: 0.02032) separates them.
        assert inertia_gap < 0.005
    else:
        assert 0.01 < inertia_gap < 0.05


def test_loaded_inertia_gap_is_the_payload_inertia_that_constant_k3y_leaves_out():
    arm = Puma560.from_preset("thesis")
    planar = arm.planar()
    p = arm.payload
    z_p = planar.payload_cg_along_forearm_m
    missing = (p.mass_kg * (z_p**2 - TARN_LINK3["k3y_m"] ** 2) + p.inertia_about_cg_kg_m2[1, 1])
    for q in _workspace(arm, step_deg=15.0):
        gap = planar.inertia_thesis(q) - planar.inertia(q)
        np.testing.assert_allclose(gap, -missing * np.ones((2, 2)), atol=0.012)


def test_the_other_reading_of_the_ocr_is_far_off():
    """Read with x3 on sin q3 (as the OCR's letters suggest), I11 misses by about 28 % at the
    stationary pose: that reading is physically inconsistent with eq. 3.35."""
    planar = Puma560.from_preset("thesis").planar()
    m3h, x3h, z3h = planar.loaded_link3_thesis()
    q3 = D(135.0)
    cross = x3h * np.sin(q3) + (z3h - 0.0191) * np.cos(q3)
    i11 = m3h * (0.8636 * cross + TARN_LINK3["k3y_m"] ** 2 - 0.0382 * z3h + 0.18682) + 3.5654
    exact = planar.inertia(D([-135.0, 135.0]))[0, 0]
    assert abs(i11 / exact - 1) > 0.2
    assert abs(planar.inertia_thesis(D([-135.0, 135.0]))[0, 0] / exact - 1) < 0.05
