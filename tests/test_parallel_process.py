"""The Parallel processor as a separate OS process: the same torques as in-process, and a
killed process stops the arm."""

import json

import numpy as np
import pytest

from forcer.organizer.runner import build, execute, run
from forcer.organizer.scenario import load_run_config

# the stationary test's gains on the plate-press set-up, 14 ms servo, 10 s
OVERRIDES = ["duration_s=10.0", "controller.interrupt_us=7000", "controller.servo_period_us=14000",
             "sensor.cycle_us=10000", "controller.M_kg=20.0"]


@pytest.mark.slow
def test_process_and_in_process_give_identical_torques():
    a = run(load_run_config("plate-press", OVERRIDES))
    b = run(load_run_config("plate-press", OVERRIDES + ["controller.parallel_mode='process'"]))
    assert a.stop_reason is None and b.stop_reason is None
    tau_a, tau_b = a.history.array("tau"), b.history.array("tau")
    assert len(tau_a) == round(10.0 / 0.014)
    np.testing.assert_array_equal(tau_a, tau_b)


@pytest.mark.slow
def test_killing_the_coefficient_process_stops_the_arm_within_two_periods(tmp_path):
    config = load_run_config("plate-press", OVERRIDES + ["controller.parallel_mode='process'"])
    servo, interpolator, n_cycles, start_q = build(config, tmp_path)
    parallel = servo.parallel
    post, killed_at = parallel.post, {}

    def post_then_die(servo_index, q23):
        post(servo_index, q23)
        if servo_index == 200:
            parallel.process.kill()
            parallel.process.join()
            killed_at["tick"] = servo_index
    parallel.post = post_then_die
    result = execute(config, servo, interpolator, n_cycles, start_q, tmp_path)
    assert "stale coefficients" in result.stop_reason
    stopped_tick = len(result.history.array("t"))
    print(f"\nkilled after tick {killed_at['tick']}, stopped before tick {stopped_tick}")
    assert stopped_tick - killed_at["tick"] <= 2
    assert json.loads((tmp_path / "events.json").read_text())[-1]["kind"] == "stop"
    assert np.all(np.isfinite(np.load(tmp_path / "history.npz")["current"]))
