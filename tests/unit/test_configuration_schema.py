"""The configuration schema: docs/configuration.md is what `forcer keys` prints; every key
carries a description and a default within its range; a scenario's values reach the
sections; one override parser for run files and task settings."""

from pathlib import Path

import pytest

import forcer
from forcer.config import REQUIRED, describe
from forcer.errors import ConfigError, SetError
from forcer.organizer.scenario import RunConfig, load_run_config
from forcer.task.settings import RefuelSettings


def test_docs_configuration_md_is_what_forcer_keys_prints():
    from forcer.cli import configuration_reference

    docs = Path(forcer.__file__).parents[2] / "docs" / "configuration.md"
    assert docs.read_text() == configuration_reference() + "\n", \
        "docs/configuration.md is out of date: python3 -m forcer keys > docs/configuration.md"


@pytest.mark.parametrize("section", [RunConfig, RefuelSettings])
def test_every_key_has_a_description_and_its_default_is_allowed(section):
    for key, spec, default in describe(section):
        assert spec.doc, key
        if default is REQUIRED or default is None or spec.rest or spec.read is not None:
            continue
        if spec.choices is not None:
            assert default in (spec.choices if isinstance(spec.choices, tuple)
                               else spec.choices()), key
            continue
        values = default if isinstance(default, tuple) else (default,)
        assert all((v > spec.low if spec.low_open else v >= spec.low) and v <= spec.high
                   for v in values), key


def test_nested_sections_hold_the_file_s_values_and_the_defaults():
    config = load_run_config("plate-press", ["controller.K_N_per_m=500",
                                             "plant.scene.friction=0.0"])
    assert config.controller.K_N_per_m == 500.0
    assert config.controller.gains.K.tolist() == [500.0, 500.0]
    assert config.plant.scene.params["friction"] == 0.0
    assert config.sensor.lowpass_Hz == 0.0                    # the schema's default
    record = config.record()
    assert record["resolved"]["controller"]["K_N_per_m"] == 500.0
    assert record["document"]["controller"]["K_N_per_m"] == 500


def test_values_given_to_the_loader_are_checked_and_recorded():
    config = load_run_config("plate-press", values={"trajectory": {"start_q_deg": [
        0.0, -100.0, 10.0, 0.0, 0.0, 0.0]}})
    assert config.trajectory.start_q_deg == (0.0, -100.0, 10.0, 0.0, 0.0, 0.0)
    assert config.record()["document"]["trajectory"]["start_q_deg"][1] == -100.0
    with pytest.raises(ConfigError, match=r"trajectory.start_q_deg\[1\]: 400 is out of range"):
        load_run_config("plate-press", values={"trajectory": {"start_q_deg": [
            0.0, 400.0, 10.0, 0.0, 0.0, 0.0]}})


@pytest.mark.parametrize("item, words", [
    ("task.push_force_N=900", ["--set task.push_force_N=900", "task.push_force_N: 900 is out "
                               "of range; allowed [1, 200]"]),
    ("task.timeouts_s.WAIT=3", ["task.timeouts_s.WAIT: unknown key", "APPROACH"]),
    ("task.law=rigid", ["task.law: 'rigid' is not allowed; allowed: two-dof, six-dof"]),
    ("task.push_force_N", ["expected key.path=value"]),
])
def test_task_items_go_through_the_one_override_parser_and_schema(item, words):
    from forcer.experiments.refuel import refuel_setup

    with pytest.raises(SetError) as info:
        refuel_setup([item])
    for word in words:
        assert word in str(info.value)
