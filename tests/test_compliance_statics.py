"""The compliance pair of section 5.4 (the circle cut by the aluminium platform) with plant
joint friction and contact friction off: the measured quasi-static forces follow each law's
closed-loop statics within 15 %."""

import pytest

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
    print(f"\n{term}: median relative error {100 * check['median_relative_error']:.1f} % over "
          f"{check['samples']} slow samples in contact")
    assert check["samples"] > 20
    assert check["median_relative_error"] < 0.15
