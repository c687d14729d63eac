"""The refuelling task's settings and layering: the settings' schema (each with its default
within its range); bad input names the key and the allowed range; the task layer imports neither MuJoCo nor the
hardware level. Its phases and strategies: tests/unit/test_task_phases.py."""

import ast
import dataclasses
from pathlib import Path

import numpy as np
import pytest

import forcer
from forcer import ConfigError
from forcer.config import describe
from forcer.task.phases import PHASES
from forcer.task.port import PortEstimate
from forcer.task.settings import RefuelSettings, load_settings


@pytest.mark.parametrize("key, value, words", [
    ("push_force_N", -5.0, ["task.push_force_N", "[1, 200]"]),
    ("chunk_cycles", 2.5, ["task.chunk_cycles", "must be an integer"]),
    ("tension_limit_N", float("nan"), ["task.tension_limit_N"]),
    ("search_offsets_m", (0.5,), ["task.search_offsets_m", "[-0.01, 0.01]"]),
    ("chatter_steps", 0, ["task.chatter_steps", "allowed 1 to 50"]),
    ("timeouts_s.PUSH", 0.0, ["task.timeouts_s.PUSH", "[0.1, 600]"]),
    ("timeouts_s.WAIT", 1.0, ["task.timeouts_s.WAIT", "APPROACH"]),
])
def test_bad_settings_name_the_key_and_the_range(key, value, words):
    with pytest.raises(ConfigError) as info:
        load_settings({key: value})
    for word in words:
        assert word in str(info.value)


def test_every_setting_has_its_default_within_its_range():
    settings = load_settings()
    keys = list(describe(RefuelSettings))
    assert len(keys) == len(dataclasses.fields(RefuelSettings)) - 1 + len(PHASES) + 1
    for key, spec, default in keys:
        value = (settings.timeouts_s.limit_s(key.split(".")[1]) if key.startswith("timeouts_s.")
                 else getattr(settings, key))
        assert value == default and spec.doc, key
        values = value if isinstance(value, tuple) else (value,)
        assert all(spec.low <= v <= spec.high for v in values), key


def test_docs_refuel_md_lists_every_setting_with_the_file_s_default_and_range():
    """docs/refuel.md's settings tables are a copy of the schema's: every setting, its default
    and its range."""
    import re

    text = (Path(forcer.__file__).parents[2] / "docs" / "refuel.md").read_text()
    rows = {key: (default, allowed) for key, default, allowed in re.findall(
        r"^\| `([\w.]+)` \| ([^|]+) \| ([^|]+) \|", text, re.MULTILINE)
        if not key.startswith("task.")}           # the port errors' table
    ranges = {key: (spec, default) for key, spec, default in describe(RefuelSettings)}
    assert set(rows) == set(ranges)

    def shown(v):
        return "[" + ", ".join(f"{x:g}" for x in v) + "]" if isinstance(v, tuple) else f"{v:g}"

    for key, (spec, value) in ranges.items():
        default, allowed = (cell.strip() for cell in rows[key])
        assert default == shown(value), key
        assert allowed.startswith(f"{spec.low:g} to {spec.high:g}"), key


def test_partial_timeouts_keep_the_other_phases_defaults():
    config = load_settings({"timeouts_s.PUSH": 3.0})
    assert config.timeouts_s.limit_s("PUSH") == 3.0
    assert config.timeouts_s.limit_s("SLIDE") == load_settings().timeouts_s.limit_s("SLIDE")


def test_overrides_are_checked_before_anything_runs():
    from forcer.experiments.refuel import refuel_setup

    with pytest.raises(ConfigError, match="task.elevation_error_deg"):
        refuel_setup(["task.elevation_error_deg=20"])
    with pytest.raises(ConfigError, match="task.pushforce: unknown key; allowed keys here: "
                                          ".*push_force_N"):
        refuel_setup(["task.pushforce=3"])


def test_port_estimate_directions():
    port = PortEstimate(mouth_W_m=(0.0, 0.15, 0.0), lip_W_m=(0.0168, 0.15, -0.0292))
    assert port.u == pytest.approx([-3 ** 0.5 / 2, 0.0, -0.5])
    assert port.down @ port.u == pytest.approx(0.0)
    assert port.ramp_normal @ port.up_ramp == pytest.approx(0.0)
    assert port.ramp_normal[2] > 0 and port.down[2] < 0
    assert np.cross(port.down, port.u) == pytest.approx(port.side)
    # the azimuth turns every direction about the vertical, elevations unchanged
    turned = PortEstimate(mouth_W_m=(0.0, 0.15, 0.0), lip_W_m=(0.0168, 0.15, -0.0292),
                          azimuth_deg=90.0)
    assert turned.u == pytest.approx([0.0, -3 ** 0.5 / 2, -0.5], abs=1e-12)
    assert turned.side == pytest.approx([-1.0, 0.0, 0.0], abs=1e-12)
    assert turned.up_ramp[2] == pytest.approx(port.up_ramp[2])


def test_the_true_port_takes_the_pose_errors_and_the_estimate_stays_nominal():
    from forcer.experiments.refuel import refuel_setup
    from forcer.hardware.sim.scenes import Scene, port_geometry

    config, _, port, nominal, *_ = refuel_setup(
        ["task.law=six-dof", "task.azimuth_error_deg=3", "task.port_dy_m=0.01",
         "task.elevation_error_deg=-2"])
    true = port_geometry(Scene.make(config.plant.scene.name, **config.plant.scene.params).params)
    # the mock-up turned about the vertical through its mouth, and moved 10 mm across
    assert true["mouth"][1] == pytest.approx(port.mouth[1] + 0.01)
    assert np.degrees(np.arctan2(-true["u"][1], -true["u"][0])) == pytest.approx(3.0)
    assert np.degrees(np.arcsin(-true["u"][2])) == pytest.approx(28.0)
    assert port.azimuth_deg == 0.0 and port.axis_elevation_deg == nominal.port_axis_deg


def test_the_task_layer_imports_neither_mujoco_nor_the_hardware_level():
    folder = Path(forcer.__file__).parent / "task"
    names = set()
    for path in folder.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module:
                names.add(node.module)
    assert names and not [n for n in names if n.split(".")[0] == "mujoco"
                          or n.startswith("forcer.hardware")]


def test_elevation_table_draws_depend_on_the_seed_and_trial_only():
    from forcer.experiments.refuel import ELEVATION_ERRORS_DEG, elevation_trials

    a, b = elevation_trials(1, 3), elevation_trials(1, 3)
    assert a == b and len(a) == 3 * len(ELEVATION_ERRORS_DEG)
    # every angle of one trial sees the same estimate error and seed
    trial0 = [items[1:] for angle, k, items in a if k == 0]
    assert all(t == trial0[0] for t in trial0)
    assert elevation_trials(2, 3) != a
    with pytest.raises(ConfigError, match="trials"):
        from forcer.experiments.refuel import validate_elevation

        validate_elevation(["trials=0"])
    with pytest.raises(ConfigError, match=r"--set task.port_dy_m=0.5: task.port_dy_m: 0.5 is out "
                                          r"of range; allowed \[-0.02, 0.02\]"):
        from forcer.experiments.refuel import refuel_setup

        refuel_setup(["task.port_dy_m=0.5"])
