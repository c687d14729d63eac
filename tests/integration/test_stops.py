"""Every stop condition, injected: the arm stops, the reason is said, the history is on disk,
and no non-finite current is ever sent."""

import json
from dataclasses import replace

import numpy as np
import pytest

from forcer.backend import python_forced
from forcer.coordinator.parallel import ParallelProcessor
from forcer.hardware.interface import ArmWrapper
from forcer.organizer.results import load_run
from forcer.organizer.runner import build, execute
from forcer.organizer.scenario import load_run_config
from forcer.sensing.jr3 import JR3Spec


def _run_with(tmp_path, overrides, inject=None):
    config = load_run_config("plate-press", ["duration_s=1.0", *overrides])
    built = build(config, tmp_path)
    servo = built.servo
    if inject is not None:
        inject(servo)
    result = execute(config, built, tmp_path)
    assert result.stop_reason is not None, "the fault did not stop the run"
    assert result.stop.kind == "safety"
    assert servo.hw.stopped is not None                       # the arm itself is stopped
    arm = servo.hw.arm if isinstance(servo.hw, ArmWrapper) else servo.hw
    np.testing.assert_array_equal(arm.current_A, 0.0)
    saved = load_run(tmp_path)
    assert saved.events[-1]["kind"] == "stop" and saved.events[-1]["detail"] == result.stop_reason
    assert saved.stop["reason"] == result.stop_reason and not saved.truncated
    assert saved.history.rows >= 1
    assert np.all(np.isfinite(saved.history.array("current")))
    assert json.loads((tmp_path / "history.json").read_text())["rows"] == saved.history.rows
    return result


class _Encoders(ArmWrapper):
    """The arm with its encoder readings passed through ``change(reading, n)`` (n: the
    reads so far, this one included)."""

    def __init__(self, arm, change) -> None:
        super().__init__(arm)
        self.change, self.reads = change, 0

    def read_encoders(self) -> np.ndarray:
        self.reads += 1
        return self.change(self.arm.read_encoders(), self.reads)


def test_over_force_stops_with_maxfor(tmp_path):
    # a 10 N m moment bias appears after 0.1 s (JR3: 8.473 N m full scale)
    result = _run_with(tmp_path, ['faults=[{kind = "bias-step", start_s = 0.1, size = 10.0, '
                                  'channel = 4}]'])
    assert "MAXFOR" in result.stop_reason and "Mx" in result.stop_reason


def _encoders_jump(after_reads: int, jump_deg):
    """A fault: after ``after_reads`` reads the encoders read ``jump_deg`` more."""
    def inject(servo):
        jump = np.deg2rad(jump_deg)
        servo.hw = _Encoders(servo.hw, lambda q, n: q + jump if n > after_reads else q)
    return inject


def test_joint_range_stops(tmp_path):
    # joint 6's encoder slips by 300 deg, past the joint's range (the range is checked first)
    result = _run_with(tmp_path, [], _encoders_jump(50, [0, 0, 0, 0, 0, 300]))
    assert "joint 6" in result.stop_reason and "outside" in result.stop_reason


def test_sensor_timeouts_stop(tmp_path):
    def slow_sensor(servo):
        servo.hw.sensor.spec = JR3Spec(cycle_us=50_000)      # the sensor falls behind
    result = _run_with(tmp_path, [], slow_sensor)
    assert "reads in a row brought no new sample" in result.stop_reason


class _DyingParallel(ParallelProcessor):
    """The Parallel processor that stops answering after servo tick 100 (silently)."""

    def __init__(self, parallel) -> None:
        self.parallel = parallel

    def prime(self, servo_index, q23):
        self.parallel.prime(servo_index, q23)

    def post(self, servo_index, q23):
        if servo_index < 100:
            self.parallel.post(servo_index, q23)

    def coefficients(self, servo_index):
        return self.parallel.coefficients(servo_index)

    def close(self):
        self.parallel.close()


def test_stale_coefficients_stop(tmp_path):
    def kill_parallel(servo):
        servo.parallel = _DyingParallel(servo.parallel)
    result = _run_with(tmp_path, [], kill_parallel)
    assert "stale coefficients" in result.stop_reason
    age = load_run(tmp_path).history.array("coefficient_age")
    # two late answers are ridden through on older coefficients, the third stops
    assert age.max() == 3 * result.config.controller.parallel_servo_periods and len(age) == 100 + 3


def test_singularity_proximity_stops(tmp_path):
    # arm nearly stretched upward (q3 = 85 deg; singular at 91.39 deg), the virtual trajectory
    # to a reachable point 1 deg (in q3) from the singularity: the law stretches the arm into
    # the 2 deg margin
    result = _run_with(tmp_path, ["trajectory.start_q_deg=[0, -90, 85, 0, 0, 0]",
                                  "trajectory.elbow='up'", "duration_s=4.0",
                                  "trajectory.target_xz_m=[-0.01464, 1.27049]",
                                  "trajectory.interpolations=50",
                                  "plant.scene.height_m=-2.0"])
    assert "singularity" in result.stop_reason


def test_non_finite_joint_angles_stop(tmp_path):
    def corrupt_encoders(servo):
        servo.hw = _Encoders(servo.hw, lambda q, n: q * np.nan if n > 50 else q)
    result = _run_with(tmp_path, [], corrupt_encoders)
    assert "non-finite joint angles" in result.stop_reason


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_non_finite_current_is_never_sent(tmp_path, backend):
    """An infinite gravity term from the 31st coefficient set on (the Parallel processor
    feeds both backends)."""
    class CorruptParallel(_DyingParallel):
        calls = 0

        def post(self, servo_index, q23):
            self.parallel.post(servo_index, q23)

        def coefficients(self, servo_index):
            self.calls += 1
            c, age = self.parallel.coefficients(servo_index)
            return (replace(c, S=c.S + np.inf) if self.calls > 30 else c), age

    def corrupt_coefficients(servo):
        servo.backend = backend
        servo.parallel = CorruptParallel(servo.parallel)
    if backend == "compiled" and python_forced():
        pytest.skip("FORCER_BACKEND=python: the compiled core is not under test")
    result = _run_with(tmp_path, [], corrupt_coefficients)
    assert "non-finite joint torques" in result.stop_reason
    assert load_run(tmp_path).history.rows == 30
