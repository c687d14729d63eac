"""Layering rules of ARCHITECTURE.md: model/, sensing/ and control/ stay free of the simulator
and of the hardware level."""

import ast
from pathlib import Path

import forcer

PACKAGE = Path(forcer.__file__).parent
PURE_LAYERS = ["model", "sensing", "control"]
FORBIDDEN = ("mujoco", "forcer.hardware")


def _imports(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:   # relative import: resolve against the package path
                parts = path.relative_to(PACKAGE.parent).with_suffix("").parts[:-node.level]
                yield ".".join(parts + ((node.module,) if node.module else ()))
            elif node.module:
                yield node.module


def _offences(folder: Path):
    return [(str(p.relative_to(PACKAGE)), name) for p in sorted(folder.rglob("*.py"))
            for name in _imports(p)
            if any(name == f or name.startswith(f + ".") for f in FORBIDDEN)]


def test_pure_layers_do_not_import_the_simulator_or_hardware():
    present = [layer for layer in PURE_LAYERS if (PACKAGE / layer).exists()]
    assert "model" in present   # the rule must always have something to check
    assert {layer: _offences(PACKAGE / layer) for layer in present} == {l: [] for l in present}


def test_the_checker_catches_an_offending_import(tmp_path, monkeypatch):
    bad = PACKAGE / "model" / "_probe_offender.py"
    bad.write_text("import mujoco\nfrom ..hardware import interface\n")
    try:
        found = {name for _, name in _offences(PACKAGE / "model")}
    finally:
        bad.unlink()
    assert found == {"mujoco", "forcer.hardware"}


def test_deliberate_errors_derive_from_forcer_error():
    """errors.py promises one tree: Forcer raises no bare built-in exception on purpose (the one
    exception: a TypeError that planar.py raises and catches itself to share a message)."""
    builtin = {"ValueError", "RuntimeError", "KeyError", "TypeError", "Exception", "IndexError"}
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Raise) and node.exc is not None:
                call = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
                if isinstance(call, ast.Name) and call.id in builtin:
                    found.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {call.id}")
    assert found == ["model/planar.py:40 TypeError"]


def test_the_python_state_types_mirror_the_compiled_ones_field_for_field(core):
    """coordinator/state.py's dataclasses and the C++ structs of cpp/coordinator/state.hpp
    (bound from their field lists, FIELDS) have the same fields in the same order; a value
    converts to its twin and back unchanged, field by field."""
    from dataclasses import fields

    import numpy as np

    from forcer.coordinator import state

    for name in ("Constants", "State", "Inputs", "Outputs", "ParallelState"):
        python = [f.name for f in fields(getattr(state, name))]
        assert python == list(getattr(core, name).FIELDS), name
        compiled = getattr(core, name)()
        assert all(hasattr(compiled, field) for field in python), name
    value = state.State(tick=7, q_prev=np.arange(6.0), missed=2, last_sequence=200,
                        lost=np.arange(state.MAX_LOSS_WINDOW, dtype=np.uint8) % 2,
                        saturated=np.arange(6, dtype=np.int32), admittance_live=True,
                        R_c_W=np.arange(9.0).reshape(3, 3))
    back = state.from_core(state.to_core(value, core), state.State)
    for f in fields(state.State):
        np.testing.assert_array_equal(getattr(back, f.name), getattr(value, f.name), f.name)
