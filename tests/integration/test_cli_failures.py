"""Every command-line failure a new user hit, as the user meets it: the exit code, one line
saying what is wrong, and nothing old and new mixed in the output folder. Also Ctrl-C, SIGTERM,
a broken pipe, and a toy experiment added through a registry alone."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from forcer.cli import main
from forcer.organizer.registry import Experiment, Registry, Verdict
from forcer.organizer.results import load_run

SHORT = ["--set", "duration_s=0.3"]


def _one_line_error(capsys) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("forcer: error: ")
    return lines[0]


def test_out_naming_an_existing_file_is_refused(tmp_path, capsys):
    target = tmp_path / "results.txt"
    target.write_text("keep me")
    assert main(["run", "plate-press", "--out", str(target), *SHORT]) == 2
    assert "is an existing file" in _one_line_error(capsys)
    assert target.read_text() == "keep me"


def test_out_under_a_file_is_refused(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    assert main(["run", "plate-press", "--out", str(tmp_path / "file" / "run"), *SHORT]) == 2
    assert "is under a file" in _one_line_error(capsys)


def test_out_in_an_unwritable_place_is_refused(tmp_path, capsys, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    real_access = os.access
    # as root every folder is writable, so the kernel's answer is replaced for this one folder
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: False if Path(p) == locked
                        else real_access(p, mode, **kw))
    assert main(["run", "plate-press", "--out", str(locked / "run"), *SHORT]) == 2
    assert "not writable" in _one_line_error(capsys)
    assert not (locked / "run").exists()


def test_a_non_empty_out_is_refused_and_left_as_it_was(tmp_path, capsys):
    out = tmp_path / "press"
    assert main(["run", "plate-press", "--out", str(out), *SHORT]) == 0
    capsys.readouterr()
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    assert main(["run", "plate-press", "--out", str(out), "--set", "duration_s=0.2"]) == 2
    assert "exists and is not empty; pass --overwrite" in _one_line_error(capsys)
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before


def test_overwrite_replaces_the_old_run_entirely(tmp_path, capsys):
    out = tmp_path / "press"
    assert main(["run", "plate-press", "--out", str(out), "--set", "duration_s=0.4",
                 "--set", "controller.K_N_per_m=1000"]) == 0
    (out / "stray.txt").write_text("left over from the old run")
    assert main(["run", "plate-press", "--out", str(out), "--overwrite", "--set",
                 "duration_s=0.2"]) == 0
    assert not (out / "stray.txt").exists()
    saved = load_run(out)
    assert saved.summary["controller"]["K_N_per_m"] == [300.0, 300.0]
    assert saved.record["overrides"] == ["duration_s=0.2"]
    assert saved.history.rows == 200 and abs(saved.summary["simulated_s"] - 0.2) < 1e-9


def test_a_config_error_with_overwrite_leaves_the_old_run(tmp_path, capsys):
    out = tmp_path / "press"
    assert main(["run", "plate-press", "--out", str(out), *SHORT]) == 0
    assert main(["run", "plate-press", "--out", str(out), "--overwrite", "--set",
                 "controller.K_N_per_m=-5"]) == 2
    assert "out of range" in _one_line_error(capsys)
    assert load_run(out).summary["name"] == "plate-press"


def test_report_refuses_folders_without_results(tmp_path, capsys):
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "r")]) == 2
    assert "no summary.json" in _one_line_error(capsys)
    assert not (tmp_path / "r").exists()


def _start(args, tmp_path):
    return subprocess.Popen([sys.executable, "-m", "forcer", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path)


def _wait_for_rows(out: Path, rows: int, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    stream = out / "history.f64"
    while time.monotonic() < deadline:
        if stream.exists() and stream.stat().st_size >= rows * 8 * 41:
            return
        time.sleep(0.01)
    raise AssertionError(f"{stream} did not reach {rows} rows")


@pytest.mark.parametrize("signum, code, said", [(signal.SIGINT, 130, "Ctrl-C (SIGINT)"),
                                                (signal.SIGTERM, 143, "SIGTERM")])
def test_a_signal_stops_the_run_saves_it_and_exits_128_plus_the_signal(tmp_path, signum, code,
                                                                      said):
    out = tmp_path / "run"
    child = _start(["run", "plate-press", "--out", str(out), "--set", "duration_s=120"], tmp_path)
    _wait_for_rows(out, 500)
    child.send_signal(signum)
    stdout, stderr = child.communicate(timeout=120)
    assert child.returncode == code, stderr
    assert "Traceback" not in stderr
    lines = stdout.strip().splitlines()
    assert lines[0].startswith("running plate-press") and len(lines) == 2
    assert lines[1].startswith(f"interrupted by {said} after ")
    saved = load_run(out)
    assert saved.stop == {"kind": "interrupted", "reason": f"interrupted by {said}",
                          "signal": int(signum)}
    assert not saved.truncated and 500 <= saved.history.rows < 120_000
    assert saved.events[-1]["detail"] == f"interrupted by {said}"
    assert saved.figures, "the figures of what ran"


def test_a_broken_pipe_ends_quietly(tmp_path):
    shell = subprocess.run(f"{sys.executable} -m forcer list | head -1", shell=True,
                           capture_output=True, text=True, timeout=60)
    assert shell.stdout.startswith("experiments")
    assert shell.stderr == ""


def test_a_toy_experiment_is_listed_run_and_reported_from_its_registry_entry(tmp_path, capsys):
    scenario = tmp_path / "toy.toml"
    scenario.write_text(
        'name = "toy"\nduration_s = 0.5\n[plant]\nparameter_set = "thesis"\nfriction = "none"\n'
        '[plant.scene]\nname = "aluminium-platform"\nheight_m = -0.83857\ncentre_x_m = 0.45212\n'
        '[sensor]\ncycle_us = 1000\n[controller]\nparameter_set = "thesis"\nM_kg = 20.0\n'
        'B_N_s_per_m = 154.919\ninterrupt_us = 1000\nservo_period_us = 1000\n'
        'wrist_wn_rad_s = 40.0\n[trajectory]\nstart_q_deg = [0, 0, 180, 0, 0, 0]\n'
        'target_xz_m = [0.45212, -0.88857]\ninterpolations = 200\nelbow = "down"\n')

    def verdict(run, others):
        press = run.summary["contact"]["normal_force_mean_N"]
        return Verdict("partly reproduced", f"toy press {press:.2f} N")

    registry = Registry([Experiment("toy", "a toy press for the registry test",
                                    "the toy finding (section 0.0)", scenario=scenario,
                                    verdict=verdict)])
    assert main(["list"], registry=registry) == 0
    assert "toy" in capsys.readouterr().out
    assert main(["run", "toy", "--out", str(tmp_path / "toy-run")], registry=registry) == 0
    assert "check steady press: " in capsys.readouterr().out
    assert main(["report", str(tmp_path / "toy-run"), "--out", str(tmp_path / "report")],
                registry=registry) == 0
    page = (tmp_path / "report" / "report.html").read_text()
    markdown = (tmp_path / "report" / "report.md").read_text()
    for text in (page, markdown):
        assert "the toy finding (section 0.0)" in text and "toy press" in text
    assert main(["run", "toy", "--out", str(tmp_path / "other")]) == 2     # not shipped
    assert "toy" in capsys.readouterr().err


def test_run_prints_the_steady_force_and_its_prediction(tmp_path, capsys):
    out = tmp_path / "press"
    assert main(["run", "plate-press", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    contact = json.loads((out / "summary.json").read_text())["contact"]
    assert (f"check steady press: {contact['normal_force_mean_N']:.2f} N on the surface (sd "
            f"{contact['normal_force_sd_N']:.2f} N) over the last 1 s against "
            f"{contact['predicted_normal_force_N']:.2f} N from the closed form hogan: K (x0 - x) "
            f"({100 * contact['relative_difference']:+.1f} %); criterion: |difference| below "
            "5 %: pass" in printed)
    assert contact["prediction"] == "hogan: K (x0 - x)"
    np.testing.assert_allclose(contact["predicted_normal_force_N"], 15.0, rtol=0.01)
    assert abs(contact["relative_difference"]) < 0.05


@pytest.mark.parametrize("experiment, item, said", [
    ("timing", "duration_s=1", "timing takes no --set overrides"),
    ("sample-time", "controller.K_N_per_m=-1", "controller.K_N_per_m: -1 is out of range")])
def test_experiments_refuse_bad_overrides_and_leave_no_folder(tmp_path, capsys, experiment, item,
                                                              said):
    out = tmp_path / "refused"
    assert main(["run", experiment, "--out", str(out), "--set", item]) == 2
    assert said in _one_line_error(capsys)
    assert not out.exists()


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_an_unknown_name_lists_every_experiment_and_the_closest(tmp_path, capsys, command):
    from forcer.organizer.registry import DEFAULT_REGISTRY

    assert main([command, "stationry", "--out", str(tmp_path / "out")]) == 2
    line = _one_line_error(capsys)
    assert line.startswith("forcer: error: no experiment or scenario file 'stationry'; "
                           "experiments: ")
    for name in DEFAULT_REGISTRY.names():                 # refuel, timing, ... included
        assert name in line
    assert line.endswith("did you mean 'stationary'?")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("path", ["missing.toml", "some/where"])
def test_a_path_that_is_not_there_is_said_to_be_missing(tmp_path, capsys, path):
    assert main(["run", str(tmp_path / path)]) == 2
    assert _one_line_error(capsys).endswith(f"{tmp_path / path}: no such file")


def test_a_refuel_that_fails_says_where_it_ended(tmp_path, capsys):
    assert main(["run", "refuel", "--out", str(tmp_path / "r"), "--set",
                 "task.timeouts_s.SLIDE=0.1"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("verdict: not reproduced: not seated under the 2-DOF law: ended in "
                           "SLIDE: SLIDE timed out after 0.1 s; ")
    assert "mm outside the port's mouth against the 86.8 mm the latch needs" in last


def test_a_stopped_run_gives_its_numbers_and_no_steady_press(tmp_path, capsys, monkeypatch):
    from forcer.organizer.progress import Progress
    from forcer.organizer.results import comparison_applies

    monkeypatch.setattr(Progress, "QUIET_S", 0.0)
    out = tmp_path / "jump"
    fault = 'faults=[{kind="encoder-jump", start_s=0.5, size=20, channel=2}]'
    assert main(["run", "plate-press", "--out", str(out), "--set", fault]) == 0
    captured = capsys.readouterr()
    printed = captured.out
    assert "stopped: SafetyStop: joint 2's encoder moved 20.00 deg" in printed
    assert "interface force Fz, largest |Fz| = " in printed     # the numbers up to the stop
    assert "check steady press" not in printed and "closed form hogan" not in printed
    assert "no steady press to compare with its closed form: the run stopped" in printed
    assert printed.strip().splitlines()[-1].startswith(
        "verdict: not reproduced: ended on a safety stop (SafetyStop: joint 2's encoder")
    assert "no steady state to compare" in printed.strip().splitlines()[-1]
    saved = load_run(out)
    assert saved.summary["contact"] and comparison_applies("steady press", saved.config())
    assert not comparison_applies("steady press", saved.config(), saved.summary)
    assert captured.err.splitlines()[-1].endswith("; stopped: SafetyStop: joint 2's encoder "
                                                  "moved 20.00 deg in one servo period (349 "
                                                  "rad/s; no motion of the arm is faster than "
                                                  "10 rad/s): encoder fault")


@pytest.mark.parametrize("item, said", [
    ("controller.K_N_per_m=-1", "--set controller.K_N_per_m=-1: controller.K_N_per_m: -1 is out "
                                "of range; allowed (0, 1e+06]"),
    ("nosuch.key=1", "--set nosuch.key=1: nosuch: unknown key; allowed keys here: "),
    ("=5", "--set =5: the key is empty"),
    ("controller.M_kg=abc", "--set controller.M_kg=abc: controller.M_kg: must be a number, got "
                            "'abc'"),
])
@pytest.mark.parametrize("experiment", ["plate-press", "refuel"])
def test_a_set_error_names_the_set_not_the_shipped_file(tmp_path, capsys, experiment, item, said):
    assert main(["run", experiment, "--out", str(tmp_path / "r"), "--set", item]) == 2
    line = _one_line_error(capsys)
    assert line == f"forcer: error: {said}" or line.startswith(f"forcer: error: {said}")
    assert ".toml" not in line and "np.float64" not in line
    assert not (tmp_path / "r").exists()


def test_a_refuel_task_item_is_named_when_it_is_refused(tmp_path, capsys):
    assert main(["run", "refuel", "--out", str(tmp_path / "r"), "--set",
                 "task.chunk_cycles=abc"]) == 2
    assert _one_line_error(capsys) == ("forcer: error: --set task.chunk_cycles=abc: "
                                       "task.chunk_cycles: must be an integer, got 'abc'")
