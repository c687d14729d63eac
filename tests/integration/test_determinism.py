"""Conformance over every shipped scenario: each is registered, and the same seed gives the
same summary and the same history, apart from the wall time."""

import json

import numpy as np
import pytest

from forcer.organizer.registry import DEFAULT_REGISTRY
from forcer.organizer.results import load_run
from forcer.organizer.runner import run
from forcer.organizer.scenario import builtin_scenarios, load_run_config

# short, with sensor noise on so the seeded generator is exercised
SHORT = ["duration_s=0.5", "sensor.noise_counts=1.0"]


def test_every_shipped_scenario_is_a_registered_experiment():
    registered = {e.scenario for e in DEFAULT_REGISTRY if e.scenario is not None}
    assert set(builtin_scenarios()) <= registered


@pytest.mark.slow
@pytest.mark.parametrize("scenario", builtin_scenarios())
def test_same_seed_same_summary_and_history(tmp_path, scenario):
    summaries, histories = [], []
    for name in ("a", "b"):
        run(load_run_config(scenario, SHORT), tmp_path / name)
        saved = load_run(tmp_path / name)
        summary = dict(saved.summary)
        summary.pop("timing")
        summaries.append(json.dumps(summary, sort_keys=True))
        histories.append({c: saved.history.array(c) for c in ("q", "F_int", "current")})
    assert summaries[0] == summaries[1]
    for channel in histories[0]:
        np.testing.assert_array_equal(histories[0][channel], histories[1][channel])
    different = load_run_config(scenario, [*SHORT, "seed=1"])
    run(different, tmp_path / "c")
    assert not np.array_equal(load_run(tmp_path / "c").history.array("F_int"),
                              histories[0]["F_int"]), "the seed does nothing"
