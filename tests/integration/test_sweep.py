"""forcer sweep: the plan depends on the sweep seed only, every trial is a run folder, the
executors agree, and bad input is refused before anything is written."""

import json

import pytest

from forcer.cli import main
from forcer.errors import ConfigError
from forcer.organizer.metrics import describe
from forcer.organizer.results import load_run
from forcer.organizer.sweep import (default_draws, parse_grid, parse_uniform, plan_trials,
                                    run_sweep)
from tests.integration.test_refuel import _assert_seated, _deepest_seat

GRID = {"controller.K_N_per_m": ["200", "400"]}
UNIFORM = {"plant.scene.friction": (0.0, 0.3)}
BASE = ("duration_s=0.3",)


def _outcomes(record):
    """Each trial's outcome without its wall time."""
    return {t["index"]: ({k: v for k, v in t["outcome"].items() if k != "wall_s"},
                         t["overrides"]) for t in record["trials"]}


def test_the_plan_is_drawn_from_the_sweep_seed_alone():
    a = plan_trials(GRID, UNIFORM, 3, seed=7, base_overrides=BASE)
    assert len(a) == 6 and a == plan_trials(GRID, UNIFORM, 3, seed=7, base_overrides=BASE)
    assert a != plan_trials(GRID, UNIFORM, 3, seed=8, base_overrides=BASE)
    assert [t.overrides[1] for t in a] == ["controller.K_N_per_m=200"] * 3 + \
        ["controller.K_N_per_m=400"] * 3
    draws = [float(t.overrides[2].split("=")[1]) for t in a]
    assert all(0.0 <= d < 0.3 for d in draws) and len(set(draws)) == 6
    assert len({t.seed for t in a}) == 6 and all(t.overrides[-1] == f"seed={t.seed}" for t in a)


def test_serial_and_local_pool_give_the_same_trials(tmp_path):
    planned = plan_trials(GRID, UNIFORM, 1, seed=3, base_overrides=BASE)
    serial = run_sweep("plate-press", tmp_path / "serial", planned, "serial")
    pool = run_sweep("plate-press", tmp_path / "pool", planned, "local", workers=2)
    assert _outcomes(serial) == _outcomes(pool)
    saved = load_run(tmp_path / "pool")
    assert saved.kind == "experiment" and saved.summary["done"] == 2
    assert {p.name for p in saved.figures} >= {"sweep_tracking_z_rms_m.png"}
    trial = load_run(tmp_path / "pool" / "trial-0001")
    assert trial.record["overrides"] == list(planned[1].overrides)
    assert trial.summary["contact"]["normal_force_mean_N"] == pytest.approx(
        pool["trials"][1]["outcome"]["numbers"]["contact.normal_force_mean_N"])


@pytest.mark.slow
def test_ray_gives_the_same_ten_refuelling_trials_as_the_local_pool(tmp_path):
    """The same 10 trials of `forcer sweep refuel --set task.law=six-dof` (its own
    draws of the port's pose errors) give identical outcomes, timing apart, on the local pool
    and on Ray, and each success is a seat by the simulation's own reading."""
    import ray                  # a test dependency (pyproject's test extra)

    planned = plan_trials({}, parse_uniform(default_draws("refuel")), 10, seed=1,
                          base_overrides=("task.law=six-dof",))
    pool = run_sweep("refuel", tmp_path / "pool", planned, "local", workers=2)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        on_ray = run_sweep("refuel", tmp_path / "ray", planned, "ray")
    finally:
        ray.shutdown()
    assert _outcomes(pool) == _outcomes(on_ray)
    assert on_ray["complete"] and len(on_ray["trials"]) == 10
    # each success the task claims is a seat in the simulation: the history's deepest
    # sample through the plant's kinematics, inside the bore, the latch joint engaged
    seated = [t for t in pool["trials"] if t["outcome"]["numbers"]["success"]]
    assert seated
    for t in seated:
        _assert_seated(*_deepest_seat(tmp_path / "pool" / t["folder"]))
    # the trials drew their own port errors, each inside the sweep's bounds
    for t in planned:
        draws = dict(item.split("=") for item in t.overrides[1:-1])
        assert set(draws) == {"task.port_dx_m", "task.port_dy_m", "task.elevation_error_deg",
                              "task.azimuth_error_deg"}
        assert abs(float(draws["task.port_dx_m"])) <= 0.01
        assert abs(float(draws["task.azimuth_error_deg"])) <= 4.0


def test_the_command_runs_a_sweep_and_the_report_shows_it(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "plate-press", "--grid", "controller.K_N_per_m=200,400",
                 "--set", "duration_s=0.3", "--executor", "serial", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "Sweep of plate-press: 2 of 2 trials" in printed and "trial-0001" in printed
    record = json.loads((out / "sweep.json").read_text())
    assert record["complete"] and [t["folder"] for t in record["trials"]] == [
        "trial-0000", "trial-0001"]
    # a column per swept key and per headline number, each named in words
    saved = load_run(out)
    table = saved.tables[0]
    assert table["columns"][:2] == ["trial", "stiffness K (N/m)"]
    assert [row[1] for row in table["rows"]] == [200, 400]
    assert describe("F_int_Fz_peak_N").label in table["columns"]
    assert "every trial: duration (s) = 0.3" in table["notes"]
    assert saved.summary["common_overrides"] == ["duration_s=0.3"]
    assert saved.summary["swept"] == {"controller.K_N_per_m": [200.0, 400.0]}
    assert main(["report", str(out), "--out", str(tmp_path / "report")]) == 0
    html = (tmp_path / "report" / "report.html").read_text()
    assert "Sweep of plate-press: 2 of 2 trials" in html
    assert ("<figcaption>sweep plate-press: interface force Fz, largest |Fz|, its distribution "
            "over the trials</figcaption>") in html                        # a histogram
    # the experiment's headline row, from the sweep
    assert '<a href="#sweep-plate-press">sweep: 2 of 2 trials reproduced</a>' in html


@pytest.mark.parametrize("args, message", [
    (["--grid", "controller.K_N_per_m"], "expected key.path=values"),
    (["--grid", "controller.K_N_per_m=1,,2"], "an empty value"),
    (["--uniform", "plant.scene.friction=0"], "expected key=lo,hi with two numbers"),
    (["--uniform", "plant.scene.friction=0.5,0.1"], "lo < hi"),
    (["--trials", "0"], "--trials 0: allowed 1..10000"),
    (["--grid", "controller.K_N_per_m=-5,300"], "forcer: error: --grid controller.K_N_per_m="
                                                "-5,300: controller.K_N_per_m: -5 is out of "
                                                "range"),
    (["--set", "controller.K_N_per_m=-5"], "forcer: error: --set controller.K_N_per_m=-5: "),
    (["--grid", "colour=red"], "unknown key"),
    (["--executor", "serial", "--workers", "0"], "--workers 0"),
])
def test_bad_sweeps_are_refused_before_anything_is_written(tmp_path, capsys, args, message):
    out = tmp_path / "sweep"
    assert main(["sweep", "plate-press", "--out", str(out), *args]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_parsers_keep_bracketed_values_whole():
    assert parse_grid(["trajectory.target_xz_m=[0.4, -0.9],[0.45, -0.95]"]) == {
        "trajectory.target_xz_m": ["[0.4, -0.9]", "[0.45, -0.95]"]}
    assert parse_uniform(["a.b=-1,2.5"]) == {"a.b": (-1.0, 2.5)}
    with pytest.raises(ConfigError, match="both a --grid and a --uniform key"):
        plan_trials({"a": ["1"]}, {"a": (0.0, 1.0)}, 1, 0)


def test_an_experiment_can_bring_its_own_draws():
    # forcer sweep refuel without --grid or --uniform: the port's pose errors
    assert parse_uniform(default_draws("refuel")) == {
        "task.port_dx_m": (-0.01, 0.01), "task.port_dy_m": (-0.01, 0.01),
        "task.elevation_error_deg": (-4.0, 4.0), "task.azimuth_error_deg": (-4.0, 4.0)}
    assert default_draws("plate-press") == []


@pytest.mark.slow
def test_a_refuelling_sweep_counts_its_successes(tmp_path):
    planned = plan_trials({}, {"task.elevation_error_deg": (0.0, 1.0)}, 2, seed=5)
    record = run_sweep("refuel", tmp_path, planned, "local", workers=2)
    saved = load_run(tmp_path)
    flags = [t["outcome"]["numbers"]["success"] for t in record["trials"]]
    assert saved.summary["success_rate"] == sum(flags) / 2
    table = saved.tables[0]
    assert describe("success").name in table["columns"]
    assert describe("criteria.peak_interface_force_N").label in table["columns"]
    assert describe("task.elevation_error_deg").label in table["columns"]
    assert "failure (phase: reason)" in table["columns"]
    failed = [t for t in record["trials"] if not t["outcome"]["numbers"]["success"]]
    assert sum(saved.summary["failures_by_phase"].values()) == len(failed)
    for t in record["trials"]:                  # each trial is an ordinary refuel run folder
        trial = load_run(tmp_path / t["folder"])
        assert trial.figures == []              # a sweep's trials: no figures, no video
        assert trial.summary["success"] == bool(t["outcome"]["numbers"]["success"])
        assert trial.summary["elevation_error_deg"] == pytest.approx(
            float(t["overrides"][0].split("=")[1]))
        if trial.summary["success"]:            # judged again from the simulation itself
            _assert_seated(*_deepest_seat(tmp_path / t["folder"]))
    assert any(flags)
