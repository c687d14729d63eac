"""The refuelling task's settings and layering: bad input names the key and the allowed
range; the state machine imports neither MuJoCo nor the hardware level; the six-DOF search
across the port axis against a model of where the face touches the rim."""

import ast
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import forcer
from forcer import ConfigError
from forcer.task.port import PortEstimate
from forcer.task.laws import AcrossSearch
from forcer.task.phases import PHASES
from forcer.task.settings import load_settings


@pytest.mark.parametrize("key, value, words", [
    ("push_force_N", -5.0, ["task.push_force_N", "[1, 200]"]),
    ("chunk_cycles", 2.5, ["task.chunk_cycles", "whole number"]),
    ("tension_limit_N", float("nan"), ["task.tension_limit_N"]),
    ("search_offsets_m", (0.5,), ["task.search_offsets_m", "[-0.01, 0.01]"]),
    ("chatter_steps", 0, ["task.chatter_steps", "[1, 50]"]),
    ("timeouts_s.PUSH", 0.0, ["task.timeouts_s.PUSH", "[0.1, 600]"]),
    ("timeouts_s.WAIT", 1.0, ["task.timeouts_s.WAIT", "APPROACH"]),
])
def test_bad_settings_name_the_key_and_the_range(key, value, words):
    with pytest.raises(ConfigError) as info:
        load_settings({key: value})
    for word in words:
        assert word in str(info.value)


def test_partial_timeouts_keep_the_other_phases_defaults():
    config = load_settings({"timeouts_s.PUSH": 3.0})
    assert config.timeouts_s["PUSH"] == 3.0 and set(config.timeouts_s) == {*PHASES, "ABORT"}
    assert config.timeouts_s["SLIDE"] == load_settings().timeouts_s["SLIDE"]


def test_overrides_are_checked_before_anything_runs():
    from forcer.experiments.refuel import refuel_setup

    with pytest.raises(ConfigError, match="task.elevation_error_deg"):
        refuel_setup(["task.elevation_error_deg=20"])
    with pytest.raises(ConfigError, match="unknown task key 'task.pushforce'"):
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
    from forcer.hardware.sim.scenes import Scene, port_geometry
    from forcer.experiments.refuel import refuel_setup

    config, _, port, nominal, *_ = refuel_setup(
        ["task.law=six-dof", "task.azimuth_error_deg=3", "task.port_dy_m=0.01",
         "task.elevation_error_deg=-2"])
    true = port_geometry(Scene.make(config.scene, **config.scene_params).params)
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
    with pytest.raises(ConfigError, match=r"task.port_dy_m = 0.5 is not allowed; allowed: "
                                          r"a number in \[-0.02, 0.02\]"):
        from forcer.experiments.refuel import refuel_setup

        refuel_setup(["task.port_dy_m=0.5"])


SIDE, DOWN = np.array([0.0, 1.0, 0.0]), np.array([0.5, 0.0, -0.866])
FACE_RADIUS_M, CLEARANCE_M = 0.0324, 0.00127


def _search_until_in(offset_m, first_touches=(), height_range_m=0.002, tries=16):
    """Search from a nozzle ``offset_m`` (side, down; m) off the bore's axis, the face
    touching the rim where it overhangs it (at its edge, in the direction of the offset),
    after ``first_touches`` misleading ones (a tilted face's low edge); the number of moves
    until the nozzle is within the clearance, and the moves along down in all."""
    search = AcrossSearch(load_settings({"search_height_m": height_range_m}))
    at = np.asarray(offset_m, dtype=float)
    down_m = 0.0
    for n in range(tries):
        if np.hypot(*at) < CLEARANCE_M:
            return n, down_m
        if n < len(first_touches):
            touch = np.asarray(first_touches[n], dtype=float)
        else:
            touch = FACE_RADIUS_M * at / np.hypot(*at)
        point = touch[0] * SIDE + touch[1] * DOWN
        search.touched(SimpleNamespace(contact_point=lambda: point), True)
        move = search.next_move(SIDE, DOWN)
        at = at + np.array([move @ SIDE, move @ DOWN])
        down_m += float(move @ DOWN)
    return None, down_m


@pytest.mark.parametrize("offset_m, most", [((0.0097, 0.0008), 5), ((-0.006, 0.0), 3),
                                            ((0.003, -0.0015), 4), ((0.0, 0.002), 1)])
def test_the_search_moves_away_from_the_touch_onto_the_bore(offset_m, most):
    moves, _ = _search_until_in(offset_m)
    assert moves is not None and moves <= most


def test_after_a_misleading_first_touch_the_step_grows_back():
    """The sweep's trial 28 (seed 1): a tilted face touched first at its low edge, a little
    to the wrong side, and the search stepped 2 mm away from the bore; halved on turning
    back, the step doubles again while the touch stays on one side, so the 11.7 mm back
    take 6 moves after the first (at a halved 1 mm step: 11)."""
    moves, _ = _search_until_in((0.0097, 0.0008), first_touches=[(-0.0031, 0.032)])
    assert moves is not None and moves <= 8


def test_the_search_along_down_keeps_to_its_height_range():
    """Touches at the face's low edge again and again (a tilt, not an offset) move the
    estimate along down at most the height range, then across by the touch's side."""
    low_edge = [(0.0005, 0.032)] * 6
    moves, down_m = _search_until_in((0.0097, 0.0008), first_touches=low_edge)
    assert abs(down_m) <= 0.002 + 1e-12
    assert moves is not None
