"""Recorded hardware streams: what a coordinator read from an arm, recorded during a real
run and served again in the same order, so another coordinator (the compiled servo core, a
changed law) can be fed exactly the inputs the first one saw.

:class:`RecordingArm` wraps any :class:`~forcer.hardware.interface.ArmInterface` and keeps
every encoder reading and every force read (the packet, or the SensorFault the read raised);
:class:`ReplayArm` serves a :class:`Recording` open loop: the commands it is sent change
nothing it returns. (What a Parallel processor answered is recorded by the coordinator's
:class:`~forcer.coordinator.parallel.RecordingParallel`.)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from forcer.errors import SafetyStop, SensorFault
from forcer.hardware.interface import ArmInterface, ArmWrapper

__all__ = ["Recording", "RecordingArm", "ReplayArm"]


@dataclass
class Recording:
    """What a coordinator read, in order: ``encoders`` every encoder reading (rad, 6),
    ``force_reads`` every force read (an 11-word packet, or the SensorFault it raised),
    ``interrupt_period_us`` the arm's interrupt period. ``q_start`` is the reading a
    coordinator built on the replay takes first (ServoProcessor reads the encoders once when
    it is made)."""

    interrupt_period_us: int
    q_start: np.ndarray
    encoders: list = field(default_factory=list)
    force_reads: list = field(default_factory=list)


class RecordingArm(ArmWrapper):
    """``arm`` with every encoder reading and force read recorded into ``self.recording``."""

    def __init__(self, arm: ArmInterface, q_start) -> None:
        super().__init__(arm)
        self.recording = Recording(arm.interrupt_period_us, np.array(q_start, dtype=float))

    def read_encoders(self) -> np.ndarray:
        q = self.arm.read_encoders()
        self.recording.encoders.append(np.array(q, dtype=float))
        return q

    def read_force_packet(self) -> np.ndarray:
        try:
            packet = self.arm.read_force_packet()
        except SensorFault as exc:
            self.recording.force_reads.append(exc)
            raise
        self.recording.force_reads.append(np.array(packet))
        return packet


class ReplayArm(ArmInterface):
    """Serves a :class:`Recording` in order, open loop; the currents written are kept in
    ``self.currents``. Reading past the end of the recording raises SafetyStop."""

    def __init__(self, recording: Recording) -> None:
        self.recording = recording
        self._encoders = [recording.q_start] + list(recording.encoders)
        self._next_encoder = 0
        self._next_force = 0
        self._interrupts = 0
        self._stopped: str | None = None
        self.currents: list = []

    @property
    def interrupt_period_us(self) -> int:
        return self.recording.interrupt_period_us

    @property
    def time_us(self) -> int:
        return self._interrupts * self.recording.interrupt_period_us

    def wait_for_interrupt(self) -> int:
        self._interrupts += 1
        return self._interrupts

    def read_encoders(self) -> np.ndarray:
        if self._next_encoder >= len(self._encoders):
            raise SafetyStop("replay: the recording has no more encoder readings")
        q = self._encoders[self._next_encoder]
        self._next_encoder += 1
        return q.copy()

    def write_currents(self, current_A) -> None:
        if self._stopped is None:
            self.currents.append(np.array(current_A, dtype=float))

    def read_force_packet(self) -> np.ndarray:
        reads = self.recording.force_reads
        if self._next_force >= len(reads):
            raise SafetyStop("replay: the recording has no more force reads")
        read = reads[self._next_force]
        self._next_force += 1
        if isinstance(read, SensorFault):
            raise read
        return read.copy()

    def stop_arm(self, reason: str) -> None:
        if self._stopped is None:
            self._stopped = reason

    def power_off(self) -> None:
        self.stop_arm("arm power off")

    @property
    def stopped(self) -> str | None:
        return self._stopped
