"""The figures the README quotes are the ones `forcer run plate-press` prints."""

import re
from pathlib import Path

from forcer.backend import backend
from forcer.cli import main

README = (Path(__file__).parents[2] / "README.md").read_text()


def _printed(tmp_path, capsys, *overrides) -> str:
    args = ["run", "plate-press", "--out", str(tmp_path / "run"), "--overwrite"]
    for item in overrides:
        args += ["--set", item]
    assert main(args) == 0
    return capsys.readouterr().out


def test_the_quoted_plate_press_lines_are_printed(tmp_path, capsys):
    """The quoted lines are the default (compiled) backend's; the Python reference's figures
    are quoted beside them."""
    block = re.search(r"## A first run.*?```text\n(.*?)```", README, re.S).group(1)
    printed = _printed(tmp_path, capsys, "plant.scene.friction=0.0")
    if backend() == "python":
        assert "(`FORCER_BACKEND=python`) prints 14.95 N (sd 0.06 N, +0.0 %)" in README
        assert "steady press: 14.95 N on the surface (sd 0.06 N)" in printed
        assert "hogan: K (x0 - x) (+0.0 %)" in printed
        return
    for line in filter(None, block.splitlines()):
        assert line in printed.splitlines(), line


def test_the_quoted_printed_sign_and_rough_plate_figures_are_printed(tmp_path, capsys):
    thesis = _printed(tmp_path, capsys, "controller.force_term=thesis")
    assert "steady press: 6.37 N on the surface" in thesis
    assert "against 6.37 N from the closed form thesis: K (x0 - x) / (1 + 2 M / Lambda)" in thesis
    assert "`6.37 N` against `the closed form thesis:\nK (x0 - x) / (1 + 2 M / Lambda)`, 6.37 N" \
        in README
    rough = re.search(r"steady press: ([\d.]+) N on the surface \(sd ([\d.]+) N\).*?"
                      r"\((-?[\d.]+) %\)", _printed(tmp_path, capsys))
    press, sd, difference = map(float, rough.groups())
    assert "about 14.7 N, 2 % under its prediction" in README and "about 0.9 N sd" in README
    assert round(press, 1) == 14.7 and round(-difference) == 2 and 0.7 < sd < 1.1


def test_the_quoted_fault_stop_is_printed(tmp_path, capsys):
    section = re.search(r"## Faults, injected(.*?)## Benchmarks", README, re.S).group(1)
    command = re.search(r"```bash\n(.*?)\n```", section, re.S).group(1)
    quoted = re.search(r"```text\n(.*?)\n```", section, re.S).group(1)
    fault = re.search(r"--set '(.*)'", command).group(1)
    printed = _printed(tmp_path, capsys, fault)
    stop_line = next(line for line in printed.splitlines() if line.startswith("stopped:"))
    assert stop_line.startswith(quoted)                  # then the wall time, which varies
    assert (tmp_path / "run" / "fault_report.json").exists()
