"""The JR3's thermal drift (``[sensor] drift_per_min``, JR3Defects.drift_per_min): a bias
ramp from time 0, added in one place, the device's conversion (cpp/sensing/jr3.cpp), which
both servo backends run. The arm held still under joint PD (the calibration's hold cycles,
whose arithmetic is the same on both backends) gives the same history and the same readings
on either backend, bit for bit, and the readings drift as set."""

import numpy as np
import pytest

from forcer.backend import python_forced
from forcer.errors import ConfigError
from forcer.organizer.runner import build
from forcer.organizer.scenario import load_run_config

DRIFT = [0.0, 0.0, 60.0, 0.0, 0.6, 0.0]      # Fz 1 N/s, My 0.01 N m/s
# the 1 ms JR3 read every 1 ms servo cycle
FAST = ["sensor.cycle_us=1000", "controller.interrupt_us=1000",
        "controller.servo_period_us=1000"]
SAMPLES = 2000


def _held(backend, drift):
    """The stationary scenario's arm held at its ready pose for SAMPLES readings: the
    history, the readings (counts) and the sensor's device state."""
    config = load_run_config("stationary", [*FAST, f"sensor.drift_per_min={drift}"])
    built = build(config, backend=backend)
    counts = built.servo.collect_counts(SAMPLES)
    built.servo.history.close()
    sensor = built.servo.hw.sensor
    return built.servo.history, counts, sensor


@pytest.mark.skipif(python_forced(), reason="FORCER_BACKEND=python: one backend only")
def test_the_drift_is_the_same_on_both_backends_bit_for_bit_and_grows_as_set():
    (history_p, counts_p, sensor_p), (history_c, counts_c, sensor_c) = (
        _held(backend, DRIFT) for backend in ("python", "compiled"))
    # the first read, at time 0, finds no sample yet (a conversion takes a cycle)
    assert history_p.rows == history_c.rows == SAMPLES + 1
    for channel in history_p.channels:
        np.testing.assert_array_equal(history_c.array(channel), history_p.array(channel),
                                      err_msg=channel)
    np.testing.assert_array_equal(counts_c, counts_p)
    for name in ("converting_index", "finished_index", "read_index", "draws"):
        assert getattr(sensor_c.state, name) == getattr(sensor_p.state, name), name
    # against the same hold without the drift (the plant moves the same: a hold does not
    # use the force): the readings differ by the ramp, drift t / count size, to the count
    _, counts_0, _ = _held("compiled", [0.0] * 6)
    count_size = sensor_c.spec.count_size
    t_min = np.arange(SAMPLES) * 1e-3 / 60.0     # sample k latched at k ms, read 1 ms later
    ramp = np.outer(t_min, DRIFT) / count_size
    assert np.abs((counts_c - counts_0) - ramp).max() <= 1.0
    for axis in (2, 4):                                    # Fz, My: the slope as set
        slope = np.polyfit(t_min, (counts_c - counts_0)[:, axis] * count_size[axis], 1)[0]
        assert slope == pytest.approx(DRIFT[axis], rel=0.01)
    assert (counts_c - counts_0)[:, [0, 1, 3, 5]].tolist() == [[0] * 4] * SAMPLES


@pytest.mark.parametrize("value, message", [
    ("[0, 0, 200.0, 0, 0, 0]", "drift_per_min"), ("[1.0, 2.0]", "drift_per_min"),
    ("'fast'", "drift_per_min")])
def test_a_bad_drift_is_refused_naming_the_key(value, message):
    with pytest.raises(ConfigError, match=message):
        load_run_config("stationary", [f"sensor.drift_per_min={value}"])
