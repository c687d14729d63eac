"""The compliance pair of section 5.4 (the circle cut by the aluminium platform) with plant
joint friction and contact friction off: the measured quasi-static forces follow each law's
closed-loop statics (median over the slow samples in contact) at the agreement documented in
docs/results.md: Hogan's law 8 %, the printed term 4 %, the passive law 15 % (the wrist's PD
compliance comes on top of the passive statics where the load bends the wrist)."""

import pytest

from forcer.organizer.results import load_run
from forcer.organizer.runner import run
from forcer.organizer.scenario import load_run_config
from forcer.organizer.statics import statics_check

FRICTIONLESS = ["plant.friction=none", "plant.scene.friction=0.0", "sequence=direct",
                "plant.parameter_set=thesis"]


@pytest.mark.slow
@pytest.mark.parametrize("term, agreement", [("hogan", 0.08), ("thesis", 0.04),
                                             ("passive", 0.15)])
def test_quasi_static_forces_follow_the_statics(tmp_path, term, agreement):
    scenario = "compliance-passive" if term == "passive" else "compliance-active"
    result = run(load_run_config(scenario, [f"controller.force_term={term}", *FRICTIONLESS]),
                 tmp_path)
    assert result.stop_reason is None
    check = statics_check(load_run(tmp_path))
    assert check["samples"] > 20
    assert check["median_relative_error"] < agreement
