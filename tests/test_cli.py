"""The ``forcer`` command as a user runs it."""

import json
import subprocess
import sys

import forcer
from forcer.cli import main


def _run(*args):
    return subprocess.run([sys.executable, "-m", "forcer", *args], capture_output=True,
                          text=True, timeout=120)


def test_bare_command_prints_version_and_subcommands():
    out = _run()
    assert out.returncode == 0
    assert f"forcer {forcer.__version__}" in out.stdout
    assert "demo" in out.stdout and "model" in out.stdout


def test_demo_runs_the_press_and_writes_its_figure(tmp_path):
    out = subprocess.run([sys.executable, "-m", "forcer", "demo"], capture_output=True,
                         text=True, timeout=600, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "(-0.32565, +0.14909, +1.14390)" in out.stdout   # the stationary pose's tool tip
    assert "steady press" in out.stdout and "expected 15.00 N" in out.stdout
    assert (tmp_path / "out" / "demo" / "plate-press.png").stat().st_size > 10_000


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
    assert "ran to the end" in text and "F_int_Fz_mean_N" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["name"] == "plate-press" and summary["stopped"] is None
    assert (out / "history.csv").read_text().startswith("t (s),")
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
    assert "Table 5.4" in out
