"""The ``forcer`` command as a user runs it."""

import json
import subprocess
import sys

import pytest

import forcer
from forcer.cli import main
from forcer.organizer.results import load_run


def _run(*args):
    return subprocess.run([sys.executable, "-m", "forcer", *args], capture_output=True,
                          text=True, timeout=120)


def test_bare_command_prints_version_and_subcommands():
    out = _run()
    assert out.returncode == 0
    assert f"forcer {forcer.__version__}" in out.stdout
    assert "demo" in out.stdout and "model" in out.stdout


def test_model_command_lists_and_rejects_with_exit_code_2(capsys):
    assert main(["model", "--list"]) == 0
    assert "corke-1994, thesis" in capsys.readouterr().out
    assert main(["model", "--preset", "nope"]) == 2
    assert "available: corke-1994, thesis" in capsys.readouterr().err
    assert main(["model", "--file", "/nonexistent.toml"]) == 2
    assert "no such file" in capsys.readouterr().err


def test_model_command_on_the_bare_corke_arm(capsys):
    assert main(["model", "--preset", "corke-1994", "--payload", "none"]) == 0
    out = capsys.readouterr().out
    assert "parameter set: corke-1994" in out and "payload: none" in out


def test_model_face_loop_prints_the_constrained_force_loop(capsys):
    assert main(["model", "--face-loop"]) == 0
    out = capsys.readouterr().out
    assert "M_rot 1 kg m^2: elevation 90: 0.208, 0.368, 0.824 (radius 0.824)" in out
    assert "elevation 86: -1.009, 0.298, 0.642 (radius 1.009)" in out


def test_accuracy_command_prints_table_5_2_and_the_study(capsys):
    assert main(["accuracy", "--calibration", "multi-pose", "--offsets-deg", "1", "0", "-1",
                 "--study"]) == 0
    out = capsys.readouterr().out
    assert "F_int error, multi-pose calibration" in out
    assert "encoder corrections found" in out and "[-1." in out
    assert "wrist load" in out and "thesis Table 5.2" in out
    assert main(["accuracy", "--samples", "0"]) == 2
    assert "--samples must be at least 1" in capsys.readouterr().err


def test_run_command_writes_summary_and_history(tmp_path, capsys):
    out = tmp_path / "press"
    assert main(["run", "plate-press", "--out", str(out), "--set", "duration_s=0.5"]) == 0
    text = capsys.readouterr().out
    assert "ran to the end" in text and "check sampled design: " in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["name"] == "plate-press" and summary["stopped"] is None
    assert not (out / "history.csv").exists()             # the stream is the history
    assert main(["export", str(out), "--csv"]) == 0
    assert f"wrote {out / 'history.csv'}: 500 servo cycles" in capsys.readouterr().out
    header, units = (out / "history.csv").read_text().splitlines()[:2]
    assert header.startswith("t,phase,q_1,") and units.startswith("s,-,rad,")
    assert len(header.split(",")) == len(units.split(",")) == 48   # pose_error_W: 6 of them
    for figure in ("xz_path.png", "xz_time.png", "force_time.png"):
        assert (out / figure).stat().st_size > 10_000
    assert main(["run", "plate-press", "--set", "controller.law='fancy'"]) == 2
    assert "controller.law: 'fancy' is not allowed; allowed: simplified, full" in \
        capsys.readouterr().err
    assert main(["run", "no-such-scenario"]) == 2


def test_list_names_every_shipped_scenario(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("stationary", "linear", "circular", "velocity-effects", "plate-press",
                 "compliance-active", "compliance-passive"):
        assert name in out
    assert "Table 5.4" in out and "other scenario files" not in out   # every one registered
    for name in ("force-accuracy", "timing", "sample-time"):
        assert name in out


def test_experiments_write_their_tables(tmp_path, capsys):
    assert main(["run", "force-accuracy", "--out", str(tmp_path / "fa")]) == 0
    saved = load_run(tmp_path / "fa")
    assert saved.kind == "experiment"
    assert saved.summary["multi_pose_max_force_error_N"] < saved.summary["noise_level_N_Nm"][0]
    assert any("wrist load" in str(row[0]) for t in saved.tables for row in t["rows"])
    assert "| wrist load" in capsys.readouterr().out          # printed as a Markdown table
    assert main(["run", "timing", "--out", str(tmp_path / "t")]) == 0
    rows = {r[0]: r for r in load_run(tmp_path / "t").tables[0]["rows"]}
    assert rows["total"][1] == 9.85 and rows["total"][3].endswith("x")


@pytest.mark.slow
def test_sample_time_experiment_runs_three_servo_periods_and_the_six_dof_law(tmp_path):
    assert main(["run", "sample-time", "--out", str(tmp_path / "st"),
                 "--set", "duration_s=3", "--set", "sequence=direct"]) == 0
    summary = json.loads((tmp_path / "st" / "summary.json").read_text())
    assert set(summary["cases"]) == {"14ms", "7ms", "1ms", "1ms six-dof"}
    one_ms = load_run(tmp_path / "st" / "1ms")        # its folder keeps all but the history
    assert one_ms.history is None and one_ms.summary["history"]["rows"] == 3000
    assert one_ms.summary["simulated_s"] == pytest.approx(3.0)
    assert {p.name for p in one_ms.figures} == {"xz_path.png", "xz_time.png", "force_time.png"}
    assert "Fz_ripple_in_contact_N" in summary["cases"]["1ms"]
    # the six-DOF case runs its law at its documented pose, well off the wrist singularity
    six = load_run(tmp_path / "st" / "1ms six-dof")
    assert six.config().controller.law == "six-dof"
    assert summary["cases"]["1ms six-dof"]["q5_abs_min_deg"] > 15.0


@pytest.mark.parametrize("overrides, message", [
    (["colour=3"], "--set colour=3: colour: unknown key"),
    (["controller.M_kg='heavy'"], "--set controller.M_kg='heavy': controller.M_kg: must be a "
                                  "number"),
    (["controller.K_N_per_m=-5"], "--set controller.K_N_per_m=-5: controller.K_N_per_m: -5 is "
                                  "out of range"),
    (["controller.interrupt_us=7000", "controller.servo_period_us=10000"],
     "servo period 10000 us is not a multiple of the arm interrupt 7000 us"),
    (["trajectory.target_xz_m=[1.9, 0.0]"], "outside the workspace"),
    (["trajectory.start_q_deg=[0, 60, 0, 0, 0, 0]"], "with --set trajectory.start_q_deg=[0, 60, "
     "0, 0, 0, 0]: trajectory.start_q_deg: joint 2 at 60 deg is outside the joint ranges; "
     "allowed for it: -225 to 45 deg"),
    (["plant.scene.colour='red'"], "--set plant.scene.colour='red': plant.scene.colour: scene "
                                   "'aluminium-platform': unknown parameter 'colour'"),
    (["plant.scene.height_m=nan"], "height_m = nan is not allowed; allowed: a number in [-2, 2]"),
    (["plant.scene.friction=-1"], "friction = -1 is not allowed"),
    (["duration_s=1e-9"], "duration_s: 1e-09 s is shorter than one servo period (1000 us)"),
    (["plant.scene.height_m=-0.83257"], "at the start pose nozzle is 6.0 mm inside platform"),
    (["controller.interrupt_us=7000", "controller.servo_period_us=994000",
      "sensor.cycle_us=10000"], "left of -0.1/Ts = -0.10 1/s"),
    (["controller.allow_unstable_design=1"], "must be true or false"),
    (["=5"], "--set =5: the key is empty"),
    (["nosuch.key=1"], "--set nosuch.key=1: nosuch: unknown key; allowed keys here: controller, "),
    (["controller.wn_rad_s=5"], "--set controller.wn_rad_s=5: controller.wn_rad_s: give either "
                                "wn_rad_s and zeta, or M_kg and B_N_s_per_m, not both"),
])
def test_config_errors_exit_2_and_leave_no_output(tmp_path, capsys, overrides, message):
    out = tmp_path / "refused"
    args = ["run", "plate-press", "--out", str(out)]
    for item in overrides:
        args += ["--set", item]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err
    assert "np.float64" not in err
    if message.startswith("--set"):            # the item is to blame, not the shipped file
        assert "scenarios/plate-press.toml" not in err
    assert not out.exists()


@pytest.mark.slow
def test_quick_demo_writes_the_report_with_every_figure(tmp_path):
    from forcer.organizer.demo import demo_plan
    from forcer.organizer.registry import DEFAULT_REGISTRY

    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--quick"]) == 0
    page = (out / "report.html").read_text()
    plan = demo_plan(DEFAULT_REGISTRY, quick=True)
    scenario_runs = [item.folder for item in plan
                     if DEFAULT_REGISTRY.get(item.experiment).scenario is not None]
    # three figures per closed-loop run, and the plate press's comparison figure
    assert page.count("data:image/png;base64,") == 3 * len(scenario_runs) + 1
    md = (out / "report.md").read_text()
    for experiment in {item.experiment for item in plan}:
        assert f"## {experiment}" in md
    assert "### compliance-active: the thesis's printed force term, duration_s = 1.0" in md
    summary = load_run(out / "linear").summary
    for key in ("stopped", "simulated_s", "timing", "tracking_x_rms_m", "F_int_Fz_peak_N",
                "contact_fraction"):
        assert key in summary
    assert main(["demo", "--out", str(out), "--quick"]) == 2          # a second demo ...
    assert main(["demo", "--out", str(out), "--quick", "--overwrite"]) == 0   # ... replaces it


def _wall_times(text: str) -> set[str]:
    import re

    return set(re.findall(r"([\d.]+) s wall", text))


def test_a_sweep_prints_one_wall_time(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "plate-press", "--grid", "controller.K_N_per_m=200,400", "--set",
                 "duration_s=0.3", "--executor", "serial", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    wall = json.loads((out / "sweep.json").read_text())["wall_s"]
    assert _wall_times(printed) == {f"{wall:.1f}"}      # the table's note and the last line
    assert printed.splitlines()[-1].endswith(f"and a folder per trial ({wall:.1f} s wall)")


def test_the_refuel_sweep_runs_the_six_dof_law_and_says_so(tmp_path, capsys):
    from forcer.organizer.sweep import default_overrides

    assert default_overrides("refuel", {}) == (
        ["task.law=six-dof"], ["every trial: task.law=six-dof (refuel's sweep default): the "
                               "six-DOF law, realised by admittance; --set task.law=two-dof "
                               "for the 2-DOF law"])
    assert default_overrides("refuel", {"task.law": "--set task.law=two-dof"}) == (
        [], ["--set task.law=two-dof, in place of refuel's sweep default task.law=six-dof"])
    assert default_overrides("plate-press", {}) == ([], [])
    out = tmp_path / "sweep"
    assert main(["sweep", "refuel", "--trials", "1", "--seed", "3", "--executor", "serial",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out.splitlines()
    note = "every trial: task.law=six-dof (refuel's sweep default): the six-DOF law"
    assert printed[2].startswith(note)                  # at the start ...
    assert load_run(out).tables[0]["notes"][0].startswith(note)    # ... and in the table
    trial = load_run(out / "trial-0000")
    assert trial.summary["law"] == "six-dof" and trial.record["overrides"][0] == "task.law=six-dof"


def _quick_progress(monkeypatch):
    """Progress lines from the first update on (a test's runs are short)."""
    from forcer.organizer.progress import Progress

    monkeypatch.setattr(Progress, "QUIET_S", 0.0)


@pytest.mark.parametrize("law, name", [("two-dof", "2-DOF"), ("six-dof", "six-DOF")])
def test_run_refuel_ends_with_its_verdict_and_the_seat_figures(tmp_path, capsys, monkeypatch,
                                                                law, name):
    from forcer.organizer.registry import DEFAULT_REGISTRY, judge

    _quick_progress(monkeypatch)
    out = tmp_path / "refuel"
    assert main(["run", "refuel", "--out", str(out), "--set", f"task.law={law}"]) == 0
    captured = capsys.readouterr()
    saved = load_run(out)
    c = saved.summary["criteria"]
    last = captured.out.strip().splitlines()[-1]
    # the registry's verdict, the report's words, and no other judgement
    assert last == "verdict: " + judge(DEFAULT_REGISTRY.get("refuel"), saved, {}).line()
    assert last.startswith(f"verdict: reproduced: seated under the {name} law: "
                           f"{1000 * c['simulation']['depth_m']:.1f} mm deep against the "
                           f"{1000 * c['seated_depth_required_m']:.1f} mm the latch needs, the "
                           f"nozzle's axis {c['simulation']['axis_misalignment_deg']:.2f} deg "
                           "off the bore's")
    assert f"; peak |F_int| {c['peak_interface_force_N']:.1f} N, the JR3 at " in last
    # the progress ends where the task did, inside the phases' allowance
    ends = [line for line in captured.err.splitlines() if "simulated" in line]
    assert ends[-1].startswith("refuel: done at ") and " s simulated of 104.0 allowed, " in ends[-1]


def test_a_scenario_run_progress_ends_at_100_percent(tmp_path, capsys, monkeypatch):
    _quick_progress(monkeypatch)
    assert main(["run", "plate-press", "--out", str(tmp_path / "p"), "--set",
                 "duration_s=0.3"]) == 0
    captured = capsys.readouterr()
    assert captured.err.splitlines()[-1].startswith(
        "plate-press [duration_s=0.3]: 0.3 / 0.3 s simulated, 100 %, ")
    assert captured.out.splitlines()[-1].startswith("verdict: ")


def test_a_calibrated_run_says_how_its_simulated_time_splits(tmp_path, capsys):
    assert main(["run", "stationary", "--out", str(tmp_path / "s"), "--set",
                 "duration_s=0.5"]) == 0
    line = capsys.readouterr().out.splitlines()[1]
    summary = load_run(tmp_path / "s").summary
    parts = summary["sequence_s"]
    assert line.startswith(f"ran to the end after {summary['simulated_s']:.2f} s simulated: "
                           f"calibration {parts['calibration']:.2f} s, move to start 4.51 s, "
                           "test 0.50 s (")
    assert sum(parts.values()) == pytest.approx(summary["simulated_s"])


@pytest.mark.slow
def test_a_demo_piped_into_head_goes_on_and_writes_its_report(tmp_path):
    """The reader goes away after one line (forcer demo | head -1): the demo falls silent,
    finishes its runs and writes the report."""
    out = tmp_path / "demo"
    child = subprocess.Popen([sys.executable, "-m", "forcer", "demo", "--quick", "--out",
                              str(out)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    assert child.stdout.readline().startswith(b"forcer ")
    child.stdout.close()
    assert child.wait(timeout=300) == 0
    assert (out / "report.html").is_file() and (out / "stationary" / "summary.json").is_file()
