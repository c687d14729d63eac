"""The demo's plan: what `forcer demo` runs, its longer version and its smoke test, read from
the experiment registry without running anything."""

import pytest

from forcer.organizer.demo import demo_plan
from forcer.organizer.registry import DEFAULT_REGISTRY

# the thesis's tables and findings of chapter 5 and the recommendations of chapter 6 the
# README names, and the refuelling task
NAMED = ("force-accuracy", "timing", "stationary", "linear", "circular", "velocity-effects",
         "compliance-active", "compliance-passive", "plate-press", "sample-time",
         "velocity-term", "friction-id", "friction-compensation", "refuel", "refuel-elevation")


def test_the_demo_runs_every_named_experiment_and_the_refuelling_sweep():
    plan = demo_plan(DEFAULT_REGISTRY)
    assert set(NAMED) <= {item.experiment for item in plan}
    folders = [item.folder for item in plan]
    assert len(folders) == len(set(folders))
    trials = [item for item in plan if item.sweep]
    assert {item.sweep for item in trials} == {"sweep-refuel"}
    # the six-DOF law (the README's headline), on a seed its settings were not tuned on
    assert all("task.law=six-dof" in item.overrides for item in trials)
    assert len({item.trial.seed for item in trials}) == len(trials)     # a seed a trial
    assert all(item.folder == f"sweep-refuel/{item.trial.folder}" for item in trials)
    assert DEFAULT_REGISTRY.get("refuel").demo_sweep.seed != 1
    draws = {o.split("=")[0] for o in trials[0].overrides}
    assert {"task.port_dx_m", "task.port_dy_m", "task.elevation_error_deg",
            "task.azimuth_error_deg"} <= draws


def test_every_need_is_a_job_that_does_not_wait_for_its_dependant():
    plan = demo_plan(DEFAULT_REGISTRY)
    by_folder = {item.folder: item for item in plan}
    needing = [item for item in plan if item.needs]
    assert needing, "friction-compensation reuses friction-id's identification"
    for item in needing:
        for need in item.needs:
            assert need in by_folder and item.folder not in by_folder[need].needs
        assert all("{demo}" not in o or o.endswith(f"{{demo}}/{item.needs[0]}")
                   for o in item.overrides)


def test_full_makes_the_longer_versions_and_quick_the_smoke_test():
    plan, full, quick = (demo_plan(DEFAULT_REGISTRY), demo_plan(DEFAULT_REGISTRY, full=True),
                         demo_plan(DEFAULT_REGISTRY, quick=True))
    sweep = DEFAULT_REGISTRY.get("refuel").demo_sweep
    assert sum(1 for i in plan if i.sweep) == sweep.trials < sum(1 for i in full if i.sweep) \
        == sweep.full_trials == 50
    elevation = {i.folder: i.overrides for i in full}["refuel-elevation"]
    assert elevation[-1] == "trials=10"
    assert not any(i.sweep for i in quick)
    assert all("duration_s=1.0" in i.overrides for i in quick
               if DEFAULT_REGISTRY.get(i.experiment).scenario is not None)
    assert {i.experiment for i in quick} < {i.experiment for i in plan}


@pytest.mark.parametrize("quick, full", [(False, False), (True, False), (False, True)])
def test_every_job_has_a_positive_cost(quick, full):
    assert all(item.cost_s > 0 for item in demo_plan(DEFAULT_REGISTRY, quick, full))
