"""The code checks CI holds src/forcer to, run as tests so the one test command runs them:
ruff's lint (the rules in pyproject.toml's [tool.ruff]) and its format check, and mypy
(pyproject.toml's [tool.mypy]). Each failure prints the checker's own findings."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _check(*command: str) -> None:
    done = subprocess.run([sys.executable, "-m", *command], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, f"{' '.join(command)}:\n{done.stdout}{done.stderr}"


def test_ruff_lint_passes():
    _check("ruff", "check", "src/forcer")


def test_ruff_format_check_passes():
    _check("ruff", "format", "--check", "src/forcer")


@pytest.mark.slow
def test_mypy_passes():
    _check("mypy")
