"""The coordinator's clock: every rate as an integer number of base ticks, checked here and
only here (ARCHITECTURE: time is an integer tick; a time in seconds is derived, never summed).

Base tick: the plant step (simulation) or the smallest unit the hardware offers. The arm
interrupts every ``interrupt_us`` (7 ms on the thesis's PUMA). The Servo processor runs every
``servo_us``, a multiple of the interrupt; the Parallel processor every ``parallel_servo_periods``
servo periods (1 as the thesis's tests ran); the force sensor is read every
``force_servo_periods`` servo periods, the smallest k with k Ts >= the sensor's cycle (14 ms at
a 7 ms servo with the JR3's 10 ms, as IMPSER2 version 3.0 did).
"""

from __future__ import annotations

from dataclasses import dataclass

from forcer.errors import ConfigError

__all__ = ["Clock", "THESIS_INTERRUPT_US"]

THESIS_INTERRUPT_US = 7000  # the PUMA arm interface's interrupt on the thesis's hardware


@dataclass(frozen=True)
class Clock:
    """Validated rates (all integers)."""

    base_tick_us: int
    interrupt_us: int
    servo_us: int
    parallel_servo_periods: int
    sensor_cycle_us: int

    def __post_init__(self) -> None:
        for name in (
            "base_tick_us",
            "interrupt_us",
            "servo_us",
            "parallel_servo_periods",
            "sensor_cycle_us",
        ):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
                raise ConfigError(f"clock: {name} must be a positive integer, got {value!r}")
        if self.interrupt_us % self.base_tick_us:
            raise ConfigError(
                f"clock: the interrupt period {self.interrupt_us} us is not a "
                f"multiple of the base tick {self.base_tick_us} us"
            )
        if self.servo_us % self.interrupt_us:
            raise ConfigError(
                f"clock: the servo period {self.servo_us} us is not a multiple of "
                f"the arm interrupt {self.interrupt_us} us; allowed: "
                f"{self.interrupt_us}, {2 * self.interrupt_us}, ... us"
            )

    @classmethod
    def thesis(
        cls,
        servo_ms: int = 14,
        parallel_servo_periods: int = 1,
        base_tick_us: int = 1000,
        sensor_cycle_us: int = 10_000,
    ) -> Clock:
        """The thesis's hardware: 7 ms interrupts, the servo a multiple of them."""
        return cls(
            base_tick_us,
            THESIS_INTERRUPT_US,
            servo_ms * 1000,
            parallel_servo_periods,
            sensor_cycle_us,
        )

    @classmethod
    def modern(
        cls,
        servo_us: int = 1000,
        parallel_servo_periods: int = 1,
        base_tick_us: int = 1000,
        sensor_cycle_us: int = 1000,
    ) -> Clock:
        """Interrupts every base tick: any multiple of the base tick as servo period."""
        return cls(base_tick_us, base_tick_us, servo_us, parallel_servo_periods, sensor_cycle_us)

    @property
    def interrupts_per_servo(self) -> int:
        return self.servo_us // self.interrupt_us

    @property
    def force_servo_periods(self) -> int:
        """k, the smallest with k * servo period >= the sensor cycle."""
        return -(-self.sensor_cycle_us // self.servo_us)

    @property
    def servo_period_s(self) -> float:
        return self.servo_us * 1e-6

    @property
    def is_thesis_hardware(self) -> bool:
        """The thesis's arm interface (7 ms interrupts), whose Servo processor held at most
        1000 set points."""
        return self.interrupt_us == THESIS_INTERRUPT_US

    def servo_cycles(self, duration_s: float) -> int:
        """The number of servo cycles in ``duration_s`` seconds (rounded to the nearest; the
        one place a duration becomes ticks)."""
        if not duration_s >= 0:
            raise ConfigError(f"clock: a duration must be >= 0 s, got {duration_s!r}")
        return round(duration_s * 1e6 / self.servo_us)

    def move_cycles(self, move_s: float, settle_s: float) -> int:
        """The servo cycles of a joint move over ``move_s`` (at least one cycle) and the hold
        of ``settle_s`` after it."""
        return max(1, self.servo_cycles(move_s)) + self.servo_cycles(settle_s)

    def is_parallel_tick(self, servo_index: int) -> bool:
        return servo_index % self.parallel_servo_periods == 0

    def is_force_tick(self, servo_index: int) -> bool:
        return servo_index % self.force_servo_periods == 0

    def time_s(self, servo_index: int) -> float:
        """Time of a servo tick, derived from its integer index."""
        return servo_index * self.servo_us * 1e-6
