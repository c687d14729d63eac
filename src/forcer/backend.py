"""Which servo backend runs: the compiled core (``forcer._core``, built from cpp/ by
``pip install -e .``) or the Python reference. This is the one place that decides it.

``FORCER_BACKEND`` unset or empty: the compiled core when it is built, else the Python path;
``FORCER_BACKEND=python``: the Python reference; ``FORCER_BACKEND=compiled``: the compiled
core, and a ConfigError if it is not built. The compiled core runs the impedance servo cycle
of every law, and on the plain simulated arm the whole closed loop (plant, devices, Parallel
processor, history rows) in chunks of cycles; the moves between poses run in Python under
either backend.
"""

from __future__ import annotations

import importlib
import importlib.util
import os

from forcer.errors import ConfigError

__all__ = ["BACKENDS", "ENV_VAR", "backend", "compiled_core", "python_forced"]

BACKENDS = ("compiled", "python")
ENV_VAR = "FORCER_BACKEND"


def compiled_core():
    """The compiled module ``forcer._core``, or None if it is not built. A module that is
    there but fails to load raises (a broken build is not a missing one)."""
    if importlib.util.find_spec("forcer._core") is None:
        return None
    return importlib.import_module("forcer._core")


def python_forced() -> bool:
    """Whether ``FORCER_BACKEND=python`` asks for the Python reference (then the compiled
    core is not under test: its own tests skip, and only then)."""
    return os.environ.get(ENV_VAR) == "python"


def backend(asked: str | None = None) -> str:
    """The backend to run: ``asked`` ("compiled" or "python"), or else ``FORCER_BACKEND``,
    or else the compiled core when built. ConfigError for another name, or for "compiled"
    when the module is not built."""
    source = "backend"
    if asked is None:
        asked, source = os.environ.get(ENV_VAR, ""), ENV_VAR
        if asked == "":
            return "compiled" if compiled_core() is not None else "python"
    if asked not in BACKENDS:
        raise ConfigError(f"{source} {asked!r} is not allowed; allowed: {', '.join(BACKENDS)}")
    if asked == "compiled" and compiled_core() is None:
        raise ConfigError(
            f"{source} 'compiled' asks for the compiled servo core, but "
            "forcer._core is not built: install the package with "
            "`python3 -m pip install -e .` (it compiles cpp/), or set "
            f"{ENV_VAR}=python for the Python reference"
        )
    return asked
