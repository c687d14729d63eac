"""Every fault of docs/reliability.md, injected from a scenario's [[faults]] table: detected
within the table's bound, answered as the table says (ride through, degrade or stop), a fault
report beside the history on a stop, and every current sent finite and within the amplifier
limits."""

import json
import math

import numpy as np
import pytest

from forcer.errors import ConfigError
from forcer.model.friction import MotorModel
from forcer.model.parameters import load_parameters, preset_path
from forcer.organizer.results import load_run
from forcer.organizer.runner import run
from forcer.organizer.scenario import load_run_config

LIMITS_A = MotorModel.from_parameters(load_parameters(preset_path("thesis"))).current_limit_A


def _entry(**fault) -> str:
    items = ", ".join(f"{k} = {json.dumps(v)}" for k, v in fault.items())
    return f"faults=[{{{items}}}]"


def _run(tmp_path, fault, scenario="plate-press", overrides=("duration_s=1.0",)):
    """Run with one fault; return (result, saved run, detection latency in servo periods or
    None when the run went to the end)."""
    config = load_run_config(scenario, [*overrides, _entry(**fault)])
    result = run(config, tmp_path)
    saved = load_run(tmp_path)
    current = saved.history.array("current")
    assert np.all(np.isfinite(current))
    assert np.all(np.abs(current) <= LIMITS_A), "a command beyond the amplifier limits was sent"
    if result.stop is None:
        assert not (tmp_path / "fault_report.json").exists()
        return result, saved, None
    assert result.stop.kind == "safety"
    report = saved.fault_report
    assert report["reason"] == result.stop_reason
    assert report["faults"][0]["kind"] == fault["kind"]
    assert report["phase"] in ("move", "calibration", "impedance")
    cycles = report["cycles"]
    assert set(cycles) == set(saved.history.channels)
    assert 0 < len(cycles["current"]) <= 50 and len(cycles["tau"][0]) == 6
    assert cycles["t"][-1] == saved.history.array("t")[-1]
    stop_s = saved.events[-1]["time_s"]
    latency = round((stop_s - fault["start_s"]) / config.clock().servo_period_s, 6)
    return result, saved, latency


# -- the force sensor ---------------------------------------------------------------------------
def test_consecutive_packet_loss_stops_on_the_third_read(tmp_path):
    result, _, latency = _run(tmp_path, dict(kind="packet-drop", start_s=0.5))
    assert "3 reads in a row brought no new sample" in result.stop_reason
    assert "packet-drop" in result.stop_reason
    assert latency <= 3


def test_half_the_packets_lost_stops_on_the_loss_rate_within_the_window(tmp_path):
    result, _, latency = _run(tmp_path, dict(kind="packet-drop", start_s=0.5, size=0.5))
    assert "of the last 20 reads brought no new sample (allowed 5)" in result.stop_reason
    assert latency <= 20


def test_one_read_in_five_lost_is_ridden_through_and_flagged(tmp_path):
    result, saved, latency = _run(tmp_path, dict(kind="packet-drop", start_s=0.5, size=0.2))
    assert latency is None
    missed = saved.history.array("sensor_missed")
    t = saved.history.array("t")
    assert missed[(t > 0.01) & (t < 0.5)].max() == 0        # (the first read comes before any sample)
    assert np.count_nonzero(missed[t >= 0.5]) == pytest.approx(0.2 * np.sum(t >= 0.5), abs=2)
    assert missed.max() == 1               # never two in a row: F_int held one read


@pytest.mark.parametrize("kind", ["corrupt-header", "corrupt-trailer", "corrupt-checksum"])
def test_a_corrupted_packet_is_ridden_through_and_a_corrupt_stream_stops(tmp_path, kind):
    result, saved, latency = _run(tmp_path / "one", dict(kind=kind, start_s=0.5,
                                                         duration_s=0.001))
    assert latency is None and saved.history.array("sensor_missed").max() == 1
    word = {"corrupt-header": "header", "corrupt-trailer": "trailer",
            "corrupt-checksum": "checksum"}[kind]
    result, _, latency = _run(tmp_path / "all", dict(kind=kind, start_s=0.5))
    assert "3 reads in a row" in result.stop_reason and word in result.stop_reason
    assert latency <= 3


def test_swapped_count_words_are_caught_by_the_checksum(tmp_path):
    # Fz and Mx (words 5 and 6) differ here; swapping two equal words would be no fault
    result, _, latency = _run(tmp_path, dict(kind="swap-words", start_s=0.5, channel=3))
    assert "checksum" in result.stop_reason and latency <= 3


def test_a_stuck_sensor_stops_within_three_sensor_cycles(tmp_path):
    result, _, latency = _run(tmp_path, dict(kind="sensor-stuck", start_s=0.5))
    assert "sequence number" in result.stop_reason
    config = result.config
    assert latency * config.controller.servo_period_us / config.sensor.cycle_us <= 3


def test_a_delayed_packet_stream_is_ridden_through_on_older_samples(tmp_path):
    _, base, _ = _run(tmp_path / "base", dict(kind="packet-delay", start_s=5.0))
    result, saved, latency = _run(tmp_path / "late", dict(kind="packet-delay", start_s=0.5,
                                                          size=2))
    assert latency is None
    # the step back at the onset shows as two reads without a new sample, then data flows
    assert saved.history.array("sensor_missed").max() == 2
    assert result.summary["contact"]["normal_force_mean_N"] == pytest.approx(
        base.summary["contact"]["normal_force_mean_N"], rel=0.02)


def test_a_large_spike_stops_on_the_force_step_and_a_small_one_is_ridden_through(tmp_path):
    result, _, latency = _run(tmp_path / "large", dict(kind="sensor-spike", start_s=0.5,
                                                       duration_s=0.001, channel=3, size=150.0))
    assert "Fz changed by" in result.stop_reason and latency <= 1
    result, saved, latency = _run(tmp_path / "small", dict(kind="sensor-spike", start_s=0.5,
                                                           duration_s=0.001, channel=3,
                                                           size=20.0))
    assert latency is None
    t, tip = saved.history.array("t"), saved.history.array("tip")
    before = tip[np.searchsorted(t, 0.499)]
    assert np.abs(tip[t > 0.5] - before).max() < 0.001        # a 20 N, 1 ms kick: < 1 mm


@pytest.mark.parametrize("kind, message", [
    ("sensor-saturate", "exceeds the limit"),
    ("sensor-rail", "at the 12-bit rail, without its saturation flag"),
])
def test_a_saturated_axis_stops_in_that_cycle(tmp_path, kind, message):
    result, _, latency = _run(tmp_path, dict(kind=kind, start_s=0.5, channel=1))
    assert "MAXFOR" in result.stop_reason and message in result.stop_reason
    assert latency <= 1


def test_a_bias_step_moves_the_free_arm_as_the_statics_of_a_phantom_force_say(tmp_path):
    """Undetected: Hogan's law takes the bias b for a contact force. With nothing to push on,
    at rest the law's torque is S alone: A (K e - b) + b = 0 with A = Lambda M^-1, so
    K e = (I - M Lambda^-1) b (K e = b only where the arm's inertia dwarfs the target's)."""
    from forcer.model.puma560 import Puma560

    overrides = ("duration_s=4.0", 'plant.friction="none"', "sequence='direct'",
                 'controller.parameter_set="corke-1994"')       # the plant's own model
    result, saved, latency = _run(tmp_path, dict(kind="bias-step", start_s=1.0, channel=3,
                                                 size=3.0), "stationary", overrides)
    assert latency is None
    t, x, x0, F, q = (saved.history.array(n) for n in ("t", "x_2dof", "x0", "F_int", "q"))
    after = t > 3.0
    b = F[after][:, [0, 2]].mean(0)
    assert np.linalg.norm(b) == pytest.approx(3.0, rel=0.02)        # the bias, in world axes
    config = result.config
    Lam = Puma560.from_preset("corke-1994", payload=config.payload).planar().cartesian_inertia(
        q[after][:, 1:3].mean(0))
    predicted = (np.eye(2) - np.diag(config.controller.gains.M) @ np.linalg.inv(Lam)) @ b
    Ke = config.controller.gains.K * (x0[after] - x[after]).mean(0)
    np.testing.assert_allclose(Ke, predicted, atol=0.03 * 3.0)


# -- the encoders -----------------------------------------------------------------------------
def test_a_20_deg_encoder_jump_on_joint_2_stops_within_2_servo_periods(tmp_path):
    result, saved, latency = _run(tmp_path, dict(kind="encoder-jump", start_s=0.5, channel=2,
                                                 size=20.0))
    assert "joint 2's encoder moved 20.00 deg" in result.stop_reason
    assert latency <= 2


def test_an_encoder_jump_smaller_than_one_period_of_motion_is_ridden_through(tmp_path):
    # 0.5 deg in 1 ms is 8.7 rad/s, under the 10 rad/s any motion may show: an offset
    _, _, latency = _run(tmp_path, dict(kind="encoder-jump", start_s=0.5, channel=2, size=0.5))
    assert latency is None


def test_a_frozen_encoder_stops_once_its_joint_must_have_moved(tmp_path):
    # joint 2 freezes at 2.0 s, during the move to the start pose (1.5 s to 5.5 s)
    result, saved, latency = _run(tmp_path, dict(kind="encoder-stuck", start_s=2.0, channel=2),
                                  "stationary", ("duration_s=1.0",))
    assert "joint 2's encoder shows no motion" in result.stop_reason
    assert "encoder frozen" in result.stop_reason
    assert latency * result.config.clock().servo_period_s < 1.5


def test_encoder_noise_is_ridden_through_or_stops_on_the_vibration_it_makes(tmp_path):
    _, _, latency = _run(tmp_path / "small", dict(kind="encoder-noise", start_s=0.5, channel=5,
                                                  size=0.05))
    assert latency is None
    result, _, latency = _run(tmp_path / "large", dict(kind="encoder-noise", start_s=0.5,
                                                       channel=5, size=0.1))
    assert "changed by" in result.stop_reason and latency < 250     # 0.17 s: the vibration grows


# -- amplifiers, Parallel processor, plant ----------------------------------------------------
def test_a_weak_amplifier_stops_when_the_command_stays_at_the_limit(tmp_path):
    result, saved, latency = _run(tmp_path, dict(kind="current-limit", start_s=0.5, channel=2,
                                                 size=0.5), "stationary", ("duration_s=1.0",))
    assert "joint 2's current command has been at the amplifier limit" in result.stop_reason
    t, current = saved.history.array("t"), saved.history.array("current")[:, 1]
    first_at_limit = t[np.argmax(np.abs(current) >= LIMITS_A[1] * (1 - 1e-12))]
    assert saved.events[-1]["time_s"] - first_at_limit <= 0.5 + 0.015


def test_late_coefficients_are_ridden_through_up_to_the_age_limit(tmp_path):
    _, saved, latency = _run(tmp_path / "two", dict(kind="parallel-late", start_s=0.5, size=2))
    assert latency is None and saved.history.array("coefficient_age").max() == 3
    result, _, latency = _run(tmp_path / "three", dict(kind="parallel-late", start_s=0.5,
                                                       size=3))
    assert "stale coefficients" in result.stop_reason and latency <= 1


@pytest.mark.parametrize("kind", ["parallel-stop", "parallel-kill"])
def test_a_stopped_or_killed_parallel_process_stops_the_arm_at_once(tmp_path, kind):
    import time

    wall = time.perf_counter()
    result, _, latency = _run(tmp_path, dict(kind=kind, start_s=0.5), "plate-press",
                              ("duration_s=1.0", "controller.parallel_mode='process'"))
    assert "stale coefficients" in result.stop_reason and latency <= 3
    assert time.perf_counter() - wall < 30          # no multi-second wait per tick


def test_parallel_process_faults_need_process_mode(tmp_path):
    with pytest.raises(ConfigError, match="parallel_mode = 'process'"):
        load_run_config("plate-press", [_entry(kind="parallel-kill", start_s=0.5)])


@pytest.mark.parametrize("kind, message", [
    ("plant-nan", "the simulated plant went unstable"),
    ("plant-reset", "encoder fault"),
])
def test_an_unstable_or_reset_plant_stops_within_one_period(tmp_path, kind, message,
                                                            monkeypatch):
    monkeypatch.chdir(tmp_path)
    fault = dict(kind=kind, start_s=0.5) | ({"channel": 3} if kind == "plant-nan" else {})
    result, _, latency = _run(tmp_path / "run", fault)
    assert message in result.stop_reason and latency <= 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]     # no MUJOCO_LOG.TXT


# -- the table ------------------------------------------------------------------------------
@pytest.mark.parametrize("entry, message", [
    ('{kind = "meteor", start_s = 1}', "not a fault kind; allowed: packet-drop"),
    ('{kind = "encoder-jump", start_s = 1}', "channel: missing"),
    ('{kind = "encoder-jump", start_s = 1, channel = 7}', "channel: 7 is out of range"),
    ('{kind = "sensor-stuck", start_s = 1, size = 2}', "sensor-stuck takes no size"),
    ('{kind = "packet-drop", start_s = 1, channel = 2}', "packet-drop takes no channel"),
    ('{kind = "packet-drop", start_s = nan}', "start_s"),
    ('{kind = "packet-delay", start_s = 1, size = 1.5}', "whole number"),
    ('{kind = "packet-drop", start_s = 1, size = 0}', "size"),
    ('{kind = "packet-drop", start_s = 1, colour = 2}', "unknown key"),
    ('{kind = "bias-step", start_s = 0, duration_s = 5e-324, channel = 1}',
     "shorter than a microsecond"),          # found by tests/unit/test_fault_table_fuzz.py
])
def test_a_bad_fault_entry_is_refused_naming_the_key(entry, message):
    with pytest.raises(ConfigError, match=message) as error:
        load_run_config("plate-press", [f"faults=[{entry}]"])
    assert "faults[0]" in str(error.value) or "faults" in str(error.value)


def test_the_faults_are_recorded_in_config_json(tmp_path):
    config = load_run_config("plate-press", ["duration_s=0.1", _entry(
        kind="encoder-noise", start_s=0.05, duration_s=0.02, channel=4, size=0.001)])
    run(config, tmp_path)
    record = json.loads((tmp_path / "config.json").read_text())
    assert record["resolved"]["faults"] == [{
        "kind": "encoder-noise", "start_s": 0.05, "duration_s": 0.02,
        "size": 0.001, "unit": "deg", "channel": 4}]
    assert math.isclose(load_run(tmp_path).config().faults[0].size, 0.001)
