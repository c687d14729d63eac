"""The run sequence the coordinator carries out (the thesis's PFMAGE/TESTST set-up, then GO):
ready pose, calibration there, the move to the start pose, the lead-in, impedance control,
and the stop. The organizer's runner builds the parts and calls :func:`run_sequence`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forcer.control.trajectory import Interpolator
from forcer.coordinator.history import write_json_atomic
from forcer.coordinator.servo import ServoProcessor
from forcer.errors import ForcerError, Interrupted

__all__ = ["READY_Q_DEG", "RunSequence", "Stop", "run_sequence", "run_stopping_safely"]

READY_Q_DEG = (0.0, -90.0, 90.0, 0.0, 0.0, 0.0)  # the sensor calibration pose (eq. 3.61)


@dataclass(frozen=True)
class RunSequence:
    """What the coordinator does, in order.

    Attributes:
        start_q_rad: the test's start pose (rad, 6).
        impedance_s: how long impedance control runs (GO to the end).
        calibrate: True: the thesis's sequence (power on at the ready pose, calibrate the
            sensor there from ``calibration_samples`` readings, move to the start pose);
            False: start at the start pose with the sensor's constants as they are.
        calibration_samples: sensor readings averaged for the ready-pose constants.
        ready_move_s, start_move_s: durations of the joint-PD moves.
        lead_in_s: x0 ramps from where the tool is to the first set point over this time
            (thesis sequence only: after a PD move the tool is not exactly on the path).
    """

    start_q_rad: np.ndarray
    impedance_s: float
    calibrate: bool = False
    calibration_samples: int = 50
    ready_move_s: float = 0.5
    start_move_s: float = 4.0
    lead_in_s: float = 1.0

    @property
    def ready_q_rad(self) -> np.ndarray:
        return np.deg2rad(READY_Q_DEG)

    def simulated_s(self, clock, settle_s: float = 0.5) -> float:
        """The length of the whole sequence in simulated seconds (for progress), in the whole
        servo cycles the run counts (the calibration's: one reading per force period)."""
        cycles = clock.servo_cycles(self.impedance_s)
        if self.calibrate:
            cycles += (
                clock.move_cycles(self.ready_move_s, settle_s)
                + self.calibration_samples * clock.force_servo_periods
                + clock.move_cycles(self.start_move_s, settle_s)
            )
        return cycles * clock.servo_period_s

    def parts_s(self, clock, impedance_start_s: float, end_s: float, settle_s: float = 0.5) -> dict:
        """How a run of this sequence spent its simulated time, from where impedance control
        began and where the run ended (s): under the thesis's sequence the calibration (the
        move to the ready pose and the readings there), the move to the start pose and the
        test (impedance control); a direct run is all test."""
        if not self.calibrate:
            return {"test": end_s}
        move = clock.move_cycles(self.start_move_s, settle_s) * clock.servo_period_s
        return {
            "calibration": impedance_start_s - move,
            "move_to_start": move,
            "test": end_s - impedance_start_s,
        }


@dataclass(frozen=True)
class Stop:
    """Why a run ended early: ``kind`` is "safety" (a stop condition or a fault),
    "interrupted" (Ctrl-C or SIGTERM) or "error" (an unexpected exception, re-raised)."""

    kind: str
    reason: str
    signal: int | None = None

    def as_dict(self) -> dict:
        """As summary.json holds it."""
        return {"kind": self.kind, "reason": self.reason, "signal": self.signal}


def run_sequence(
    servo: ServoProcessor, sequence: RunSequence, interpolator: Interpolator
) -> Stop | None:
    """Run the sequence; return None if it ran to the end, else the :class:`Stop`
    (:func:`run_stopping_safely`)."""
    clock = servo.config.clock

    def body() -> None:
        if sequence.calibrate:
            servo.move_to(sequence.ready_q_rad, sequence.ready_move_s)
            servo.pipeline.calibrate_ready_pose(servo.collect_counts(sequence.calibration_samples))
            servo.move_to(sequence.start_q_rad, sequence.start_move_s)
            interpolator.lead_in(servo.tool_xz(), clock.servo_cycles(sequence.lead_in_s))
        servo.run_impedance(interpolator, clock.servo_cycles(sequence.impedance_s))

    return run_stopping_safely(servo, body)


def run_stopping_safely(servo: ServoProcessor, body) -> Stop | None:
    """The one stop path of everything the coordinator runs (a run sequence, a task above
    it): call ``body()``; return None if it ended, else the :class:`Stop`.

    Every stop stops the arm and records the event in the history; a safety stop writes
    ``fault_report.json`` beside the history. Forcer's own errors (safety stops, sensor
    faults, interruptions) end the run and are returned; anything else stops the arm, is
    recorded and re-raised. The history and the Parallel processor are closed in every case.
    """
    stop = None
    try:
        body()
    except Interrupted as exc:
        stop = Stop("interrupted", f"interrupted by {exc}", exc.signal)
    except ForcerError as exc:
        stop = Stop("safety", f"{type(exc).__name__}: {exc}")
    except BaseException as exc:  # a crash: stop, save, re-raise
        servo.stop(f"aborted: {type(exc).__name__}: {exc}")
        _close(servo)
        raise
    if stop is not None:
        servo.stop(stop.reason)
        if stop.kind == "safety" and servo.history.folder is not None:
            write_json_atomic(
                servo.history.folder / "fault_report.json", servo.fault_report(stop.reason)
            )
    _close(servo)
    return stop


def _close(servo: ServoProcessor) -> None:
    try:
        servo.history.close()
    finally:
        servo.parallel.close()
