"""The joint-2 gravity torque beside the thesis's figure (section 3.1.5: with no load it
ranges from -0.72 to 62.5 N m). Run with -s to see the numbers."""

import math

import numpy as np
import pytest

from forcer import Puma560
from forcer.organizer.model_report import (chapter5_joint2_gravity, chapter5_test_poses,
                                           joint2_gravity_over_ranges)


def _semi_analytic_max(planar):
    """max over q2 of S1 is g * |m2 c2 + m3 c3| (the first moment of links 2-3 about the
    joint-2 axis, which q2 swings through horizontal), maximised over q3."""
    best = 0.0
    for q3 in np.linspace(-math.pi, math.pi, 20001):
        ux, uz = planar.a3 + planar.x3c, planar.z3c
        # in link-2 axes (x2 along the upper arm, z-world-plane perpendicular y2):
        moment = np.array([planar.m2 * (planar.a2 + planar.x2c)
                           + planar.m3 * (planar.a2 + ux * math.cos(q3) + uz * math.sin(q3)),
                           planar.m2 * planar.y2c
                           + planar.m3 * (ux * math.sin(q3) - uz * math.cos(q3))])
        best = max(best, planar.g * float(np.linalg.norm(moment)))
    return best


def test_joint2_gravity_beside_the_thesis_figure():
    bare = Puma560.from_preset("thesis", payload=None)
    full = joint2_gravity_over_ranges(bare, step_deg=0.5)
    tests = chapter5_joint2_gravity(bare, chapter5_test_poses(Puma560.from_preset("thesis")))
    print(f"\njoint-2 gravity, thesis set, no payload: {full.min_Nm:.2f} to {full.max_Nm:.2f} N m "
          f"over the joint ranges (max at q2, q3 = {full.max_at_deg[0]:.1f}, {full.max_at_deg[1]:.1f} deg; thesis 62.5 N m); "
          f"{tests.min_Nm:.2f} to {tests.max_Nm:.2f} N m over the chapter-5 motions "
          f"(thesis -0.72 to 62.5 N m)")
    # The grid maximum is the true maximum (the joint ranges let links 2-3 swing through it).
    assert full.max_Nm == pytest.approx(_semi_analytic_max(bare.planar()), rel=1e-3)
    # ... and the 6-DOF model agrees at that pose.
    q = np.deg2rad([0.0, *full.max_at_deg, 0.0, 0.0, 0.0])
    assert bare.gravity(q)[1] == pytest.approx(full.max_Nm, rel=1e-9)
    # The chapter-5 motions only see part of that range.
    assert full.min_Nm < tests.min_Nm < tests.max_Nm < full.max_Nm
