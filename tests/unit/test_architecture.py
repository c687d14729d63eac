"""Layering rules of ARCHITECTURE.md, enforced: each package's allowed imports (model/,
sensing/ and control/ free of the simulator, the hardware level and every level above them;
the coordinator free of MuJoCo, the simulated hardware and the levels above it (task,
experiments, organizer); the task level free of MuJoCo, the simulated hardware, the
experiments and the organizer; the hardware level free of every level above it), no import
circle among Forcer's modules, and no
object reading or writing another object's private attributes. Every import counts, at
module level or inside a function."""

import ast
from pathlib import Path

import forcer

PACKAGE = Path(forcer.__file__).parent
# each package (of forcer) and what it must not import (a module, or any of its submodules)
ABOVE = ("forcer.coordinator", "forcer.task", "forcer.experiments", "forcer.organizer")
RULES = {
    "model": ("mujoco", "forcer.hardware", *ABOVE),
    "sensing": ("mujoco", "forcer.hardware", *ABOVE),
    "control": ("mujoco", "forcer.hardware", *ABOVE),
    "coordinator": ("mujoco", "forcer.hardware.sim", "forcer.task", "forcer.experiments",
                    "forcer.organizer"),
    "task": ("mujoco", "forcer.hardware.sim", "forcer.experiments", "forcer.organizer"),
    "hardware": ("forcer.coordinator", "forcer.task", "forcer.experiments", "forcer.organizer"),
}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path):
    """Every module ``path`` imports (``from a import b``: a.b when that is a module)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:   # relative import: resolve against the package path
                parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
                parts = parts[:len(parts) - node.level]
                module = ".".join(parts + ((node.module,) if node.module else ()))
            else:
                module = node.module
            for alias in node.names:
                submodule = f"{module}.{alias.name}"
                yield submodule if _is_module(submodule) else module


def _is_module(name: str) -> bool:
    if not name.startswith("forcer."):
        return False
    path = PACKAGE.parent.joinpath(*name.split("."))
    return path.with_suffix(".py").exists() or (path / "__init__.py").exists()


def _offences(folder: Path, forbidden):
    return [(str(p.relative_to(PACKAGE)), name) for p in sorted(folder.rglob("*.py"))
            for name in _imports(p)
            if any(name == f or name.startswith(f + ".") for f in forbidden)]


def test_each_package_imports_only_what_it_may():
    assert all((PACKAGE / package).is_dir() for package in RULES)   # each rule checks something
    offences = {package: _offences(PACKAGE / package, forbidden)
                for package, forbidden in RULES.items()}
    assert offences == {package: [] for package in RULES}


def test_the_checker_catches_an_offending_import(tmp_path, monkeypatch):
    bad = PACKAGE / "model" / "_probe_offender.py"
    bad.write_text("import mujoco\nfrom ..hardware import interface\n")
    try:
        found = {name for _, name in _offences(PACKAGE / "model", RULES["model"])}
    finally:
        bad.unlink()
    assert found == {"mujoco", "forcer.hardware.interface"}


def _import_graph() -> dict:
    """Each Forcer module and the Forcer modules it imports."""
    paths = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
    return {name: sorted({i for i in _imports(path) if i in paths and i != name})
            for name, path in paths.items()}


def _circles(graph: dict) -> list:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_there_is_no_import_circle():
    graph = _import_graph()
    assert "forcer.coordinator.servo" in graph and graph["forcer.coordinator.servo"]
    assert _circles(graph) == []


def test_the_circle_finder_finds_a_circle():
    assert _circles({"a": ["b"], "b": ["c"], "c": ["a"], "d": ["a"]}) == [["a", "b", "c"]]
    assert _circles({"a": ["b"], "b": []}) == []


def _private_names() -> set:
    """The private attribute and method names Forcer's classes define (``self._x = ...``,
    ``def _x`` or ``_x = ...`` in a class body)."""
    names = set()
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                for item in node.body:
                    if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)):
                        names.add(item.name)
                    elif isinstance(item, ast.Assign):
                        names.update(t.id for t in item.targets if isinstance(t, ast.Name))
                    elif isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
                        names.add(item.target.id)
            elif (isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store)
                  and isinstance(node.value, ast.Name) and node.value.id == "self"):
                names.add(node.attr)
    return {n for n in names if n.startswith("_") and not n.endswith("__")}


def _private_accesses(source: str, private: set) -> list:
    """``x._name`` where ``_name`` is one of ``private`` and ``x`` is not the object itself
    (self, cls, super())."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute) and node.attr in private:
            owner = node.value
            if isinstance(owner, ast.Name) and owner.id in ("self", "cls"):
                continue
            if isinstance(owner, ast.Call) and getattr(owner.func, "id", None) == "super":
                continue
            found.append(f"{node.lineno}: {ast.unparse(node)}")
    return found


def test_no_object_reads_or_writes_another_objects_private_attributes():
    private = _private_names()
    assert {"_cycle", "_loss_reason", "_refresh_constants"} <= private
    offences = {str(p.relative_to(PACKAGE)): _private_accesses(p.read_text(), private)
                for p in sorted(PACKAGE.rglob("*.py"))}
    assert {path: found for path, found in offences.items() if found} == {}
    assert _private_accesses("servo._loss_reason = 1\nself._cycle()\n", private) == [
        "1: servo._loss_reason"]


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
