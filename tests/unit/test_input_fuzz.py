"""The readers of user input on any input: the scenario loader (a TOML file), the ``--set``
overrides and the CSV set-point loader give a validated value whose numbers are all finite, or
a ConfigError, never another exception.

Example counts come from the Hypothesis profile (tests/conftest.py; HYPOTHESIS_PROFILE=fuzz
for a long run, docs/fuzzing.md). Hypothesis runs many examples in one test call, so the files
go to a tempfile folder of each example's own, not to tmp_path.
"""

import dataclasses
import math
import re
import tempfile
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from forcer.control.trajectory import SetPointTable, load_set_points_csv
from forcer.errors import ConfigError
from forcer.hardware.sim.scenes import PARAMETER_RANGES, SCENES
from forcer.organizer.scenario import RunConfig, builtin_scenarios, load_run_config

# -- values and keys ---------------------------------------------------------------------------
SPECIAL = st.sampled_from([math.nan, math.inf, -math.inf, 10**400, -10**400, 2**63, 1e308,
                           -1e308, 5e-324, 0, -0.0, -1])
NUMBERS = st.one_of(SPECIAL, st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(-2**70, 2**70), st.floats(-2.0, 2.0), st.integers(0, 20_000))
SCALARS = st.one_of(NUMBERS, st.booleans(), st.text(max_size=12),
                    st.sampled_from(["hogan", "thesis", "csv", "up", "down", "none", "stiction",
                                     *SCENES, *builtin_scenarios()]))
ANY = st.recursive(SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=7), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=12)
VALUES = st.one_of(NUMBERS, st.lists(NUMBERS, min_size=1, max_size=7), ANY)   # mostly numbers

TABLES = {"": ["name", "duration_s", "seed", "sequence", "payload"],
          "plant": ["parameter_set", "friction", "timestep_us", "encoder_offsets_deg"],
          "plant.scene": ["name", *PARAMETER_RANGES],
          "sensor": ["cycle_us", "noise_counts", "bias"],
          "controller": ["parameter_set", "law", "force_term", "model", "K_N_per_m", "M_kg",
                         "B_N_s_per_m", "wn_rad_s", "zeta", "interrupt_us", "servo_period_us",
                         "parallel_servo_periods", "parallel_mode", "wrist_wn_rad_s",
                         "wrist_zeta", "friction_compensation", "deadband_N", "deadband_Nm",
                         "velocity_filter_Hz", "allow_unstable_design"],
          "trajectory": ["kind", "csv", "elbow", "start_q_deg", "target_xz_m",
                         "interpolations", "set_points"]}
KEYS = st.one_of(*[st.tuples(st.just(table), st.sampled_from(keys)) for table, keys in
                   TABLES.items()],
                 st.tuples(st.sampled_from(list(TABLES)), st.text(max_size=8)))


def shipped(name: str) -> dict:
    text = (resources.files("forcer.data") / "scenarios" / f"{name}.toml").read_text()
    return tomllib.loads(text)


# -- a small TOML writer (the standard library only reads TOML) ---------------------------------
def _string(s: str) -> str:
    return '"' + "".join(c if c not in '"\\' and 0x20 <= ord(c) != 0x7F else f"\\u{ord(c):04x}"
                         for c in s) + '"'


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)                          # nan, inf, -inf and 1e+300 are TOML too
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{_string(k)} = {_value(x)}" for k, x in v.items()) + "}"


def to_toml(data: dict, path: tuple = ()) -> str:
    lines = [f"[{'.'.join(_string(p) for p in path)}]"] if path else []
    lines += [f"{_string(k)} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(to_toml(v, path + (k,)))
    return "\n".join(lines)


@st.composite
def documents(draw) -> dict:
    """A shipped scenario with keys set to any value, unknown keys added and keys removed."""
    data = shipped(draw(st.sampled_from(builtin_scenarios())))
    for (table, key), value in draw(st.lists(st.tuples(KEYS, VALUES), max_size=3)):
        node = data
        for part in filter(None, table.split(".")):
            node = node.setdefault(part, {}) if isinstance(node.get(part, {}), dict) else {}
        if draw(st.booleans()) or key not in node:
            node[key] = value
        else:
            del node[key]
    return data


# -- the properties --------------------------------------------------------------------------
def _numbers(value):
    """Every number in a value of a RunConfig field."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return []
    if isinstance(value, (int, float)):
        return [value]
    if isinstance(value, np.ndarray):
        return value.ravel().tolist()
    if isinstance(value, dict):
        return [n for v in value.values() for n in _numbers(v)]
    if isinstance(value, (list, tuple)):
        return [n for v in value for n in _numbers(v)]
    if dataclasses.is_dataclass(value):
        return [n for f in dataclasses.fields(value) for n in _numbers(getattr(value, f.name))]
    return []


def assert_valid(config: RunConfig) -> None:
    assert isinstance(config, RunConfig)
    numbers = [n for f in dataclasses.fields(config) if f.name != "document"
               for n in _numbers(getattr(config, f.name))]
    assert numbers and all(math.isfinite(n) for n in numbers), numbers


def load_or_refuse(path, overrides=()):
    try:
        config = load_run_config(path, list(overrides))
    except ConfigError as exc:
        assert str(exc)                         # says something
        event("refused")
        return None
    assert_valid(config)
    event("a config")
    return config


@given(documents())
def test_any_scenario_document_gives_a_valid_config_or_a_config_error(data):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "run.toml"
        path.write_text(to_toml(data), encoding="utf-8")
        load_or_refuse(path)


@given(st.one_of(st.binary(max_size=200), st.text(max_size=200).map(str.encode)))
def test_any_bytes_as_a_scenario_file_give_a_valid_config_or_a_config_error(content):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "run.toml"
        path.write_bytes(content)
        load_or_refuse(path)


KEY_VALUE = st.builds(lambda key, value: f"{'.'.join(filter(None, key))}={value}", KEYS,
                      st.one_of(VALUES.map(_value), st.text(max_size=12)))
OVERRIDE = st.one_of(KEY_VALUE, KEY_VALUE, st.text(max_size=30))        # mostly key=value


@given(st.sampled_from(builtin_scenarios()), st.lists(OVERRIDE, max_size=4))
def test_any_set_overrides_give_a_valid_config_or_a_config_error(scenario, overrides):
    load_or_refuse(scenario, overrides)


# -- the CSV set-point loader ----------------------------------------------------------------
CELLS = st.one_of(st.floats(-1.5, 1.5).map(repr), NUMBERS.map(str), st.text(max_size=6),
                  st.sampled_from(["nan", "inf", "-inf", "1e999", " 1 ", "1_0", "", "0x10"]))
HEADERS = ["x_m,z_m", "x_m,z_m,vx_m_s,vz_m_s"]


@st.composite
def csv_texts(draw) -> str:
    header = draw(st.one_of(st.sampled_from(HEADERS),
                            st.sampled_from(["x_m, z_m", "z_m,x_m", "x_m", "\ufeffx_m,z_m", ""])))
    width = draw(st.one_of(st.just(len(header.split(","))), st.integers(1, 5)))
    plausible = st.lists(st.floats(-1.5, 1.5).map(repr), min_size=width, max_size=width)
    anything = st.lists(CELLS, min_size=width, max_size=width)
    rows = draw(st.lists(st.one_of(plausible, anything), max_size=6))
    return "\n".join([header, *(",".join(r) for r in rows)])


@given(st.one_of(csv_texts().map(str.encode), st.binary(max_size=200)))
def test_any_csv_file_gives_finite_set_points_or_a_config_error(content):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "set_points.csv"
        path.write_bytes(content)
        try:
            table = load_set_points_csv(path)
        except ConfigError as exc:
            assert str(path) in str(exc)            # names the file
            event("refused")
            return
    event("a table")
    assert isinstance(table, SetPointTable)
    assert table.positions_xz.ndim == 2 and table.positions_xz.shape[1] == 2
    assert table.velocities_xz.shape == table.positions_xz.shape
    assert np.all(np.isfinite(table.positions_xz)) and np.all(np.isfinite(table.velocities_xz))


# -- what the properties found (plain regression tests) --------------------------------------
HUGE = "1" + "0" * 400           # TOML integers have no size limit in tomllib


def test_an_integer_too_large_for_a_float_is_out_of_range_not_an_overflow():
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "run.toml"
        path.write_text(f'name = "x"\nduration_s = {HUGE}\n')
        with pytest.raises(ConfigError, match=re.escape(
                "duration_s: an integer of 401 digits is out of range; allowed (0, 3600]")):
            load_run_config(path)


@pytest.mark.parametrize("override, message", [
    (f"trajectory.start_q_deg=[{HUGE},0,0,0,0,0]",
     r"start_q_deg\[0\]: an integer of 401 digits is out of range; allowed \[-360, 360\]"),
    (f"plant.scene.height_m={HUGE}", r"height_m = 1000+ is not allowed; allowed: a number in"),
    (f"plant.scene.height_m=-{HUGE}", r"height_m = -1000+ is not allowed")])
def test_a_huge_integer_in_a_vector_or_a_scene_parameter_is_refused(override, message):
    with pytest.raises(ConfigError, match=message):
        load_run_config("plate-press", [override])


def test_values_nested_too_deeply_are_a_config_error():
    deep = "[" * 5000 + "]" * 5000
    with pytest.raises(ConfigError, match="--set duration_s: the value is nested too deeply"):
        load_run_config("plate-press", [f"duration_s={deep}"])
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "run.toml"
        path.write_text(f'name = "x"\nduration_s = {deep}\n')
        with pytest.raises(ConfigError, match="run.toml: arrays or tables nested too deeply"):
            load_run_config(path)


def test_a_nul_in_a_path_is_a_config_error():
    with pytest.raises(ConfigError, match="a\x00b.csv: cannot be read: embedded null byte"):
        load_set_points_csv("a\x00b.csv")
    with pytest.raises(ConfigError, match="a\x00b.toml: cannot be read: embedded null byte"):
        load_run_config("a\x00b.toml")
