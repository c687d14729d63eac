"""A kinematic stand-in for the arm: no plant, no dynamics. Its joints stay where they are put,
its force sensor reports a given wrench at once on every read, and the currents it is sent are
recorded, not applied. For tests of the coordinator without MuJoCo and for the timing
experiment, where the servo's own cost must be measured without a plant behind it."""

from __future__ import annotations

import numpy as np

from forcer.errors import SafetyStop
from forcer.hardware.interface import ArmInterface
from forcer.sensing.jr3 import JR3Sensor, JR3Spec, encode_packet

__all__ = ["KinematicArm"]


class KinematicArm(ArmInterface):
    """Joints at ``q`` (rad, settable), a sensor that always has a fresh sample.

    Args:
        q: joint angles (rad, 6).
        interrupt_period_us: the interrupt it reports.
        wrench_So_S: the load the sensor reports (sensor frame, about its centre, N and N m).
        sensor_spec: the sensor's full scales (default the JR3 of Table 4.1).
    """

    def __init__(
        self,
        q,
        interrupt_period_us: int = 7000,
        wrench_So_S=None,
        sensor_spec: JR3Spec | None = None,
    ) -> None:
        self.q = np.array(q, dtype=float)
        self._interrupt_us = int(interrupt_period_us)
        self._interrupts = 0
        self._stopped: str | None = None
        self.current_A = np.zeros(6)
        sensor = JR3Sensor(sensor_spec or JR3Spec())
        counts, saturated = sensor.convert(np.zeros(6) if wrench_So_S is None else wrench_So_S)
        # a new sample on every read: the sequence number advances (mod 256) as a live
        # sensor's does, so the servo does not take it for a stuck one
        self._packets = [encode_packet(counts, saturated, k) for k in range(256)]
        self._reads = 0

    @property
    def interrupt_period_us(self) -> int:
        return self._interrupt_us

    @property
    def time_us(self) -> int:
        return self._interrupts * self._interrupt_us

    @property
    def stopped(self) -> str | None:
        return self._stopped

    def wait_for_interrupt(self) -> int:
        """Time moves on at once; nothing else does."""
        self._interrupts += 1
        return self._interrupts

    def read_encoders(self) -> np.ndarray:
        return self.q.copy()

    def write_currents(self, current_A) -> None:
        current = np.asarray(current_A, dtype=float)
        if current.shape != (6,) or not np.isfinite(current).all():
            self.stop_arm(f"non-finite or malformed current command {current}")
            raise SafetyStop(self._stopped)
        if self._stopped is None:
            self.current_A = current.copy()

    def read_force_packet(self) -> np.ndarray:
        self._reads += 1
        return self._packets[self._reads % 256]

    def stop_arm(self, reason: str) -> None:
        if self._stopped is None:
            self._stopped = reason
        self.current_A = np.zeros(6)

    def power_off(self) -> None:
        self.stop_arm("arm power off")
