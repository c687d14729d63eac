"""The soak run's drift checks catch each kind of drift, on a made-up history of the soak
scenario (tests/integration/test_soak.py runs the real one)."""

import numpy as np
import pytest

from forcer.control.trajectory import load_set_points_csv
from forcer.experiments.soak import PRESS_M, drift_checks, soak_config
from forcer.errors import ConfigError


class MadeUpHistory:
    """What the checks read: ``rows`` and ``array(name, rows)``."""

    def __init__(self, channels):
        self.channels = channels
        self.rows = len(channels["t"])

    def array(self, name, rows=slice(None)):
        return self.channels[name][rows]


def ideal(config):
    """The history the soak scenario should give: time from the tick, the index stepping every
    interpolations + 1 cycles, x0 starting each set point on it, K d in the plate, 0 above."""
    table = load_set_points_csv(config.trajectory.csv).positions_xz
    per = config.trajectory.interpolations + 1
    ticks = np.arange(len(table) * per)
    F = np.zeros((len(ticks), 6))
    pressing = table[ticks // per, 1] < table[0, 1]
    F[pressing, 2] = -config.controller.gains.K[1] * PRESS_M
    return {"t": ticks * config.controller.servo_period_us * 1e-6,
            "set_point": (ticks // per).astype(float),
            "x0": np.repeat(table, per, axis=0), "F_int": F}


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    return soak_config(0.4, tmp_path_factory.mktemp("soak"))       # 12 set points, 3 presses


def failed(config, channels):
    return [c.name for c in drift_checks(config, MadeUpHistory(channels)) if not c.ok]


def test_the_ideal_history_passes(config):
    assert failed(config, ideal(config)) == []


def test_an_accumulated_time_base_fails(config):
    channels = ideal(config)
    channels["t"] = np.concatenate([[0.0], np.cumsum(np.full(len(channels["t"]) - 1, 1e-3))])
    assert not np.array_equal(channels["t"], ideal(config)["t"])    # summing 1 ms drifts
    assert failed(config, channels) == ["time base"]


def test_a_missing_cycle_fails(config):
    channels = {k: v[:-1] for k, v in ideal(config).items()}
    assert "history length" in failed(config, channels)


def test_a_slipped_interpolation_index_fails(config):
    channels = ideal(config)
    channels["set_point"][5000] += 1
    assert failed(config, channels) == ["interpolation index"]
    channels = ideal(config)
    channels["x0"][2000] += 1e-9
    assert failed(config, channels) == ["interpolation index"]


def test_a_drifting_press_force_or_no_lift_off_fails(config):
    channels = ideal(config)
    channels["F_int"][-6000:, 2] -= 0.1                 # the last press 0.1 N harder
    assert failed(config, channels) == ["press force"]
    channels = ideal(config)
    channels["F_int"][:2000, 2] = -1.0                  # still touching above the plate
    assert failed(config, channels) == ["lift-off"]


def test_a_length_that_is_not_whole_set_points_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="whole number of 2 s set points"):
        soak_config(0.01, tmp_path)
