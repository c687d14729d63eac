"""The headline numbers (headline_numbers.toml) as summary.json reports them, against their
closed forms at the documented agreement."""

import tomllib
from pathlib import Path

import numpy as np
import pytest

from forcer.control.design import quasi_static_force
from forcer.model.puma560 import Puma560
from forcer.organizer.runner import run
from forcer.organizer.scenario import load_run_config

CASES = tomllib.loads((Path(__file__).parent / "headline_numbers.toml").read_text())["case"]


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=[c["name"] for c in CASES])
def test_headline_number(case):
    config = load_run_config("plate-press", case["overrides"])
    result = run(config)
    assert result.stop is None
    contact = result.summary["contact"]
    assert contact["in_contact_fraction"] == 1.0
    assert abs(contact["relative_difference"]) <= case["prediction_rel"], contact
    if "d_m" in case:
        planar = Puma560.from_preset(config.controller.parameter_set,
                                     payload=config.payload).planar()
        Lam = planar.cartesian_inertia(np.deg2rad(config.trajectory.start_q_deg)[1:3])
        closed_form = -quasi_static_force(config.controller.force_term, Lam,
                                          config.controller.gains.M,
                                          config.controller.gains.K, [0.0, -case["d_m"]])[1]
        assert contact["normal_force_mean_N"] == pytest.approx(closed_form, rel=case["rel"])
