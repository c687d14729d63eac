"""No safety check stops a shipped scenario that should run to the end: every scenario of the
registry, as the demo runs it, at full length. (The thesis's printed sign on the stiff plate
is the one run meant to end on a stop: the JR3 saturates, as in the thesis.)"""

import pytest

from forcer.organizer.registry import DEFAULT_REGISTRY
from forcer.organizer.runner import run
from forcer.organizer.scenario import load_run_config

EXPECTED_STOPS = {("compliance-active", "thesis-law"): "MAXFOR"}

RUNS = [(e.scenario, d.suffix, d.overrides) for e in DEFAULT_REGISTRY if e.scenario is not None
        for d in (e.demo or ()) if (e.name, d.suffix) not in EXPECTED_STOPS]
RUNS += [(e.scenario, "", ()) for e in DEFAULT_REGISTRY if e.scenario is not None and not e.demo]


@pytest.mark.slow
@pytest.mark.parametrize("scenario, suffix, overrides", RUNS,
                         ids=[f"{s}-{x}" if x else s for s, x, _ in RUNS])
def test_a_shipped_scenario_runs_to_the_end(scenario, suffix, overrides):
    result = run(load_run_config(scenario, list(overrides)))
    assert result.stop is None, result.stop_reason


@pytest.mark.slow
def test_the_printed_sign_on_the_stiff_plate_ends_on_maxfor():
    result = run(load_run_config("compliance-active", ["controller.force_term=thesis"]))
    assert "MAXFOR" in result.stop_reason
