"""Stop conditions of the Servo processor, each raising SafetyStop with its reason.

Over-force is the force pipeline's MAXFOR check (at ``over_force_fraction`` of full scale);
the rest live here: joint range and encoder jumps, a frozen encoder, sensor timeouts (too many
reads in a row without a new sample, or too many in a window), a force step no contact can
make, stale coefficients (the Parallel processor late or dead), commands held at the
amplifier limit, proximity to the 2-DOF singularity and any non-finite value. The servo stops
the arm on any of them and saves the history; docs/reliability.md has the table of faults,
their detection and the reaction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forcer.errors import Interrupted, SafetyStop
from forcer.sensing.jr3 import AXES

__all__ = [
    "SafetyLimits",
    "StopRequest",
    "check_coefficient_age",
    "check_finite",
    "check_force_step",
    "check_frozen_encoder",
    "check_joint_range",
    "check_loss_rate",
    "check_missed_packets",
    "check_saturated_current",
    "check_singularity",
    "frozen_encoder_thresholds",
]


@dataclass(frozen=True)
class SafetyLimits:
    """Limits of the stop conditions.

    Attributes:
        max_missed_packets: force-sensor reads in a row that may bring no new sample (a
            timeout, a corrupted packet, or the same sample again: a stuck sensor repeats its
            sequence number); the next one stops.
        loss_window: the force-sensor reads over which the loss rate is counted.
        max_loss_fraction: the share of them that may bring no new sample (intermittent
            losses that never make a long run); more stops.
        over_force_fraction: MAXFOR's LIMIT (eq. 3.39) for every axis: the share of the
            JR3's full scale a load may reach (the thesis used 1; below 1 a reading at the
            rail without its saturation flag stops too).
        max_force_step: the largest change of the sensor load between two consecutive new
            samples, as a share of full scale, on the force axes and on the moment axes; a
            bigger step is no contact the arm should make (a spike, a corrupted word). The
            shipped scenarios step at most 0.25 (forces) and 0.63 (moments: the stiff plate's
            impacts under the thesis's law, 10 ms apart) of full scale.
        max_joint_rate_rad_s: the largest joint rate an encoder step may show; the PUMA's
            joints top out near 4 rad/s, so a larger step is an encoder fault (a jump).
        frozen_encoder_s: how long a joint may show not one encoder count of motion while
            the torque on it, net of gravity and the measured contact load, exceeds what its
            friction can hold (see :func:`frozen_encoder_thresholds`).
        max_coefficient_age: servo periods a coefficient set may be old (default: three
            Parallel periods; lock-step coefficients are always one period old, so two late
            answers are ridden through on older coefficients and the third stops).
        max_saturated_s: how long a current command may stay at the amplifier limit (the
            arm cannot give what the law asks; the servo clips every command to the limits).
        singularity_margin_deg: minimum distance of q3 from the links 2-3 singularity.
    """

    max_missed_packets: int = 2
    loss_window: int = 20
    max_loss_fraction: float = 0.25
    over_force_fraction: float = 0.95
    max_force_step: tuple = (0.5, 1.0)
    max_joint_rate_rad_s: float = 10.0
    frozen_encoder_s: float = 0.3
    max_coefficient_age: int | None = None
    max_saturated_s: float = 0.5
    singularity_margin_deg: float = 2.0


class StopRequest:
    """A stop asked for from outside the servo loop (a signal handler, a user interface).

    Setting it is all a signal handler does; the servo checks it at every cycle boundary and
    raises :class:`~forcer.errors.Interrupted` there, so the arm stops between two whole
    cycles and the history stays consistent.
    """

    def __init__(self) -> None:
        self.reason: str | None = None
        self.signal: int | None = None

    def request(self, reason: str, signal: int | None = None) -> None:
        if self.reason is None:
            self.reason, self.signal = reason, signal

    def check(self) -> None:
        """Raise Interrupted if a stop was asked for."""
        if self.reason is not None:
            raise Interrupted(self.reason, self.signal)


def check_finite(name: str, values) -> None:
    """Stop on NaN or infinity (tested through the sum of the values, which is not finite
    when any of them is not; a sum past 1e308 stops too: no such number is a command)."""
    values = np.asarray(values, dtype=float)
    if not math.isfinite(sum(values.ravel().tolist())):
        raise SafetyStop(f"non-finite {name}: {values}")


def check_joint_range(
    q, limits_rad, q_prev=None, period_s: float = 0.0, max_rate_rad_s: float = math.inf
) -> None:
    """Stop when a measured joint angle is not finite or leaves its range, or (given the
    previous reading) moved further in one servo period than any motion of the arm can: an
    encoder jump or miscount. One pass: a NaN fails every comparison, so it is caught here and
    then named."""
    values = np.asarray(q, dtype=float).tolist()
    previous = values if q_prev is None else q_prev.tolist()
    step = max_rate_rad_s * period_s
    for j, (x, p) in enumerate(zip(values, previous)):
        lower, upper = limits_rad[j]
        if not lower <= x <= upper:
            check_finite("joint angles", values)
            raise SafetyStop(
                f"joint {j + 1} at {math.degrees(x):.2f} deg is outside "
                f"{math.degrees(lower):.0f}..{math.degrees(upper):.0f} deg"
            )
        if not -step <= x - p <= step:
            raise SafetyStop(
                f"joint {j + 1}'s encoder moved {math.degrees(x - p):.2f} deg in "
                f"one servo period ({(x - p) / period_s:.0f} rad/s; no motion of "
                f"the arm is faster than {max_rate_rad_s:g} rad/s): encoder fault"
            )


def check_missed_packets(missed: int, limits: SafetyLimits, last_reason: str = "") -> None:
    """Stop after too many force-sensor reads in a row without a new sample."""
    if missed > limits.max_missed_packets:
        raise SafetyStop(
            f"force sensor: {missed} reads in a row brought no new sample (timed "
            f"out, corrupted or repeated; allowed {limits.max_missed_packets})"
            + (f"; last: {last_reason}" if last_reason else "")
        )


def check_loss_rate(lost: int, window: int, limits: SafetyLimits, last_reason: str = "") -> None:
    """Stop when more than the allowed share of the last ``window`` reads were lost."""
    allowed = int(limits.max_loss_fraction * window)
    if lost > allowed:
        raise SafetyStop(
            f"force sensor: {lost} of the last {window} reads brought no new "
            f"sample (allowed {allowed})" + (f"; last: {last_reason}" if last_reason else "")
        )


def check_force_step(counts_new: list, counts_old: list, allowed_counts: list, count_size) -> None:
    """Stop when a sensor axis changed by more than its ``allowed_counts`` between two
    consecutive new samples."""
    for i, (a, b, allowed) in enumerate(zip(counts_new, counts_old, allowed_counts)):
        if abs(a - b) > allowed:
            unit = "N" if i < 3 else "N m"
            raise SafetyStop(
                f"force sensor: {AXES[i]} changed by {a - b:+d} counts "
                f"({(a - b) * count_size[i]:+.1f} {unit}) between two samples "
                f"(allowed {allowed:.0f} counts): faster than any contact "
                "the arm should make (a spike, a corrupted sample or violent "
                "vibration)"
            )


def frozen_encoder_thresholds(friction_model, motors) -> list:
    """Per joint, the net torque (N m) above which a joint must move: 1.5 times its larger
    breakaway torque, plus 3 % of its torque limit for the controller model's gravity error
    (the thesis set's gravity is up to 5 N m off the corke-1994 plant's on joint 2)."""
    return (1.5 * friction_model.breakaway_Nm + 0.03 * motors.torque_limit_Nm).tolist()


def check_frozen_encoder(
    still, net_torque_Nm, checks_still, every: int, period_s: float, window_s: float, limits_Nm
) -> None:
    """Stop when a joint's encoder has shown not one count of motion (``still``, per joint,
    since the last check; ``checks_still`` checks in a row before this one, one every
    ``every`` servo periods) for ``window_s`` while the net torque on it, net of gravity and of
    the measured contact load, is more than its friction can hold (``limits_Nm``,
    :func:`frozen_encoder_thresholds`): its encoder is frozen."""
    for j in range(6):
        count = checks_still[j] + 1 if still[j] and abs(net_torque_Nm[j]) > limits_Nm[j] else 0
        still_s = count * every * period_s
        if still_s >= window_s:
            raise SafetyStop(
                f"joint {j + 1}'s encoder shows no motion for {still_s:.2f} s under a net "
                f"torque of {net_torque_Nm[j]:+.1f} N m (its friction holds at most "
                f"{limits_Nm[j]:.1f} N m): encoder frozen"
            )


def check_saturated_current(cycles_saturated, allowed_cycles: int) -> None:
    """Stop when a joint's current command has been at the amplifier limit too long."""
    for j, n in enumerate(cycles_saturated):
        if n > allowed_cycles:
            raise SafetyStop(
                f"joint {j + 1}'s current command has been at the amplifier limit "
                f"for {n} servo periods (allowed {allowed_cycles}): the arm "
                "cannot give what the law asks"
            )


def check_coefficient_age(age: int, allowed: int) -> None:
    """Stop when the Parallel processor's newest coefficients are too old."""
    if age > allowed:
        raise SafetyStop(
            f"stale coefficients: {age} servo periods old (allowed {allowed}); "
            "the Parallel processor is late or dead"
        )


def check_singularity(planar, q23, margin_deg: float) -> None:
    """Stop within ``margin_deg`` of the links 2-3 singularity."""
    distance_rad = planar.singularity_distance_rad(q23)
    if distance_rad < math.radians(margin_deg):
        distance = math.degrees(distance_rad)
        raise SafetyStop(
            f"q3 = {math.degrees(q23[1]):.2f} deg is {distance:.2f} deg from the "
            f"links 2-3 singularity (margin {margin_deg} deg)"
        )
