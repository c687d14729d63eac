"""Stop conditions of the Servo processor, each raising SafetyStop with its reason.

Over-force is the force pipeline's MAXFOR check; the rest live here: joint range, workspace
(the links 2-3 reach), sensor timeouts (too many missed packets in a row), stale
coefficients (the Parallel processor late or dead), proximity to the 2-DOF singularity and
any non-finite value. The servo stops the arm on any of them and saves the history.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forcer.errors import Interrupted, SafetyStop

__all__ = ["SafetyLimits", "StopRequest", "check_coefficient_age", "check_finite",
           "check_joint_range", "check_loss_rate",
           "check_missed_packets", "check_singularity"]


@dataclass(frozen=True)
class SafetyLimits:
    """Limits of the stop conditions.

    Attributes:
        max_missed_packets: force-sensor reads in a row that may bring no new sample (a
            timeout, or the same sample again: a stuck sensor repeats its sequence number).
        loss_window: the force-sensor reads over which the loss rate is counted.
        max_loss_fraction: the share of them that may bring no new sample (intermittent
            losses that never make a long run).
        max_joint_rate_rad_s: the largest joint rate an encoder step may show; the PUMA's
            joints top out near 4 rad/s, so a larger step is an encoder fault (a jump).
        max_coefficient_age: servo periods a coefficient set may be old (default: the
            Parallel period, the age lock-step coefficients always have; a free-running
            Parallel processor needs more).
        singularity_margin_deg: minimum distance of q3 from the links 2-3 singularity.
    """

    max_missed_packets: int = 3
    loss_window: int = 20
    max_loss_fraction: float = 0.5
    max_joint_rate_rad_s: float = 10.0
    max_coefficient_age: int | None = None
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


def check_joint_range(q, limits_rad, q_prev=None, period_s: float = 0.0,
                      max_rate_rad_s: float = math.inf) -> None:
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
            raise SafetyStop(f"joint {j + 1} at {math.degrees(x):.2f} deg is outside "
                             f"{math.degrees(lower):.0f}..{math.degrees(upper):.0f} deg")
        if not -step <= x - p <= step:
            raise SafetyStop(f"joint {j + 1}'s encoder moved {math.degrees(x - p):.2f} deg in "
                             f"one servo period ({(x - p) / period_s:.0f} rad/s; no motion of "
                             f"the arm is faster than {max_rate_rad_s:g} rad/s): encoder fault")


def check_missed_packets(missed: int, limits: SafetyLimits) -> None:
    """Stop after too many force-sensor reads in a row without a new sample."""
    if missed > limits.max_missed_packets:
        raise SafetyStop(f"force sensor: {missed} reads in a row brought no new sample (timed "
                         f"out or repeated; allowed {limits.max_missed_packets})")


def check_loss_rate(lost: int, window: int, limits: SafetyLimits) -> None:
    """Stop when more than the allowed share of the last ``window`` reads were lost."""
    allowed = int(limits.max_loss_fraction * window)
    if lost > allowed:
        raise SafetyStop(f"force sensor: {lost} of the last {window} reads brought no new "
                         f"sample (allowed {allowed})")


def check_coefficient_age(age: int, allowed: int) -> None:
    """Stop when the Parallel processor's newest coefficients are too old."""
    if age > allowed:
        raise SafetyStop(f"stale coefficients: {age} servo periods old (allowed {allowed}); "
                         "the Parallel processor is late or dead")


def check_singularity(planar, q23, margin_deg: float) -> None:
    """Stop within ``margin_deg`` of the links 2-3 singularity."""
    distance_rad = planar.singularity_distance_rad(q23)
    if distance_rad < math.radians(margin_deg):
        distance = math.degrees(distance_rad)
        raise SafetyStop(f"q3 = {math.degrees(q23[1]):.2f} deg is {distance:.2f} deg from the "
                         f"links 2-3 singularity (margin {margin_deg} deg)")
