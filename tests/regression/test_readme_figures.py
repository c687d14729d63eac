"""The figures the README quotes are the ones `forcer run plate-press` prints."""

import re
from pathlib import Path

from forcer.cli import main

README = (Path(__file__).parents[2] / "README.md").read_text()


def _printed(tmp_path, capsys, *overrides) -> str:
    args = ["run", "plate-press", "--out", str(tmp_path / "run"), "--overwrite"]
    for item in overrides:
        args += ["--set", item]
    assert main(args) == 0
    return capsys.readouterr().out


def test_the_quoted_plate_press_lines_are_printed(tmp_path, capsys):
    block = re.search(r"## A first run.*?```text\n(.*?)```", README, re.S).group(1)
    printed = _printed(tmp_path, capsys)
    for line in filter(None, block.splitlines()):
        assert line in printed.splitlines(), line


def test_the_quoted_printed_sign_and_frictionless_figures_are_printed(tmp_path, capsys):
    thesis = _printed(tmp_path, capsys, "controller.force_term=thesis")
    assert "last 1 s: 6.37 N" in thesis and "(1 + 2 M / Lambda): 6.37 N" in thesis
    assert "`6.37 N` beside `K (x0 - x) / (1 + 2 M / Lambda):\n6.37 N`" in README
    smooth = _printed(tmp_path, capsys, "plant.scene.friction=0.0")
    assert "last 1 s: 14.95 N" in smooth and "K (x0 - x): 14.95 N" in smooth
    assert "gives `14.95 N`\nbeside `14.95 N`" in README
