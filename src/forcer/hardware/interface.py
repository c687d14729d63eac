"""What a coordinator may call: the thesis's hardware level (section 4.4) as one interface, so a
real PUMA could stand behind it later.

Sample and hold: currents written now act from now until the next write. Time is integer
microseconds. The interface reports its interrupt period; all rate arithmetic belongs to the
coordinator's clock.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["ArmInterface", "ArmWrapper", "CompiledArm"]


@dataclass(frozen=True)
class CompiledArm:
    """An arm's devices as compiled code a compiled servo loop drives directly, without a
    Python call a cycle: ``device`` (``forcer._core.SimArm``), and ``raise_end``, which raises
    what an interrupt that ended in a stop means, in the arm's own words (given the
    device's InterruptEnd)."""

    device: object
    raise_end: Callable[[int], None]


class ArmInterface(ABC):
    """The arm, its motors, encoders and force sensor, and the interrupt clock.

    After :meth:`stop_arm` (or a stop the hardware makes itself: joint range, a non-finite
    command) the arm stays stopped: brakes hold joints 1-3, the wrist joints are held only by
    their friction, currents are zero and further writes are ignored.
    """

    @property
    @abstractmethod
    def interrupt_period_us(self) -> int:
        """The arm interface's interrupt period (7 ms on the thesis's PUMA)."""

    @property
    @abstractmethod
    def time_us(self) -> int:
        """Time since start, in microseconds."""

    @abstractmethod
    def wait_for_interrupt(self) -> int:
        """Block until the next interrupt and return how many interrupts have occurred.

        Raises SafetyStop if the hardware stopped the arm during the wait (joint range)."""

    @abstractmethod
    def read_encoders(self) -> np.ndarray:
        """Joint angles as the encoders report them (rad, 6): quantised, with their
        calibration offsets."""

    @abstractmethod
    def write_currents(self, current_A: np.ndarray) -> None:
        """Command motor currents (A, 6), saturated at the current limits and held until the
        next write. A non-finite current stops the arm and raises SafetyStop."""

    @abstractmethod
    def read_force_packet(self) -> np.ndarray:
        """The force sensor's newest 11-word packet; SensorTimeout if no new sample."""

    @abstractmethod
    def stop_arm(self, reason: str) -> None:
        """Stop: currents to zero, brakes on joints 1-3 (the wrist keeps only friction)."""

    @abstractmethod
    def power_off(self) -> None:
        """Arm power off: as stop_arm."""

    @property
    @abstractmethod
    def stopped(self) -> str | None:
        """Why the arm stopped, or None while it runs."""

    def compiled_arm(self) -> CompiledArm | None:
        """The arm's devices as compiled code a compiled servo loop may drive itself (whole
        chunks of cycles without a call through this interface), or None: every call goes
        through this interface."""
        return None


class ArmWrapper(ArmInterface):
    """An arm in front of another (``self.arm``): every call passes through; a subclass
    overrides the ones it records or alters (the fault injector, the recorder). It offers no
    compiled arm (:meth:`ArmInterface.compiled_arm` is None), so it sees every call."""

    def __init__(self, arm: ArmInterface) -> None:
        self.arm = arm

    @property
    def interrupt_period_us(self) -> int:
        return self.arm.interrupt_period_us

    @property
    def time_us(self) -> int:
        return self.arm.time_us

    def wait_for_interrupt(self) -> int:
        return self.arm.wait_for_interrupt()

    def read_encoders(self) -> np.ndarray:
        return self.arm.read_encoders()

    def write_currents(self, current_A: np.ndarray) -> None:
        self.arm.write_currents(current_A)

    def read_force_packet(self) -> np.ndarray:
        return self.arm.read_force_packet()

    def stop_arm(self, reason: str) -> None:
        self.arm.stop_arm(reason)

    def power_off(self) -> None:
        self.arm.power_off()

    @property
    def stopped(self) -> str | None:
        return self.arm.stopped
