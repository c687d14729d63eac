"""Scene parameters: typed like their defaults, finite and in range, or a ConfigError naming
the scene, the parameter and what is allowed; never another exception."""

import math
from dataclasses import fields

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forcer.errors import ConfigError
from forcer.hardware.sim.scenes import PARAMETER_RANGES, SCENES, Scene

PARAMETERS = sorted({(name, f.name) for name, kind in SCENES.items() for f in fields(kind)})


def test_every_parameter_has_a_range_and_its_default_is_in_it():
    for scene, parameter in PARAMETERS:
        low, high = PARAMETER_RANGES[parameter]
        default = getattr(SCENES[scene](), parameter)
        assert all(low <= v <= high for v in (default if isinstance(default, tuple) else [default]))


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, -1.0, 1e9, "high", True, None,
                                   [1.0]])
def test_a_bad_friction_is_refused_naming_it(value):
    with pytest.raises(ConfigError, match=r"scene 'aluminium-platform': friction = .* is not "
                                          r"allowed; allowed: a number in \[0, 5\]"):
        Scene.make("aluminium-platform", friction=value)


VALUES = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**20, 10**20),
                   st.booleans(), st.none(), st.text(max_size=5),
                   st.lists(st.floats(allow_nan=True), max_size=12))


@settings(max_examples=300, derandomize=True, deadline=None)
@given(st.sampled_from(PARAMETERS), VALUES)
def test_any_value_gives_a_checked_scene_or_a_config_error(parameter, value):
    scene, name = parameter
    try:
        made = Scene.make(scene, **{name: value})
    except ConfigError as exc:
        assert scene in str(exc) and name in str(exc)
        return
    low, high = PARAMETER_RANGES[name]
    got = getattr(made.params, name)
    for v in (got if isinstance(got, tuple) else [got]):
        assert math.isfinite(v) and low <= v <= high
