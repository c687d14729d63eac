"""The compliance pair of section 5.4 (the circle cut by the aluminium platform) with plant
joint friction and contact friction off: the measured quasi-static forces follow each law's
closed-loop statics (median over the slow samples in contact) within each law's agreement,
forcer.organizer.criteria.STATICS_AGREEMENT (Hogan's law 8 %, the printed term 4 %, the
passive law 15 %: the wrist's PD compliance comes on top of the passive statics where the
load bends the wrist)."""

import pytest

from forcer.organizer.criteria import STATICS_AGREEMENT
from forcer.organizer.results import load_run
from forcer.organizer.runner import run
from forcer.organizer.scenario import load_run_config
from forcer.organizer.statics import statics_check

FRICTIONLESS = ["plant.friction=none", "plant.scene.friction=0.0", "sequence=direct",
                "plant.parameter_set=thesis"]


@pytest.mark.slow
@pytest.mark.parametrize("term", ["hogan", "thesis", "passive"])
def test_quasi_static_forces_follow_the_statics(tmp_path, term):
    scenario = "compliance-passive" if term == "passive" else "compliance-active"
    result = run(load_run_config(scenario, [f"controller.force_term={term}", *FRICTIONLESS]),
                 tmp_path)
    assert result.stop_reason is None
    check = statics_check(load_run(tmp_path))
    assert check["samples"] > 20
    assert check["median_relative_error"] < STATICS_AGREEMENT[term]
