"""The Parallel processor (CIMPG2VAX): impedance coefficients from the joint angles, with the
thesis's one-period lag: coefficients computed from q(k) are used from servo tick k + 1 on.

This is the in-process mode (deterministic; the default for simulation).
"""

from __future__ import annotations

import numpy as np

from forcer.control.impedance import ImpedanceCoefficients, ImpedanceGains, impedance_coefficients

__all__ = ["InProcessParallel"]


class InProcessParallel:
    """Computes coefficients when posted q(k) and serves them from tick k + 1.

    Args:
        planar: the controller model's links 2-3 closed forms.
        gains: the target impedance.
        force_term: "hogan", "thesis", "positive" or "passive".
        model: "exact" or "thesis" inertia and gravity.
    """

    def __init__(self, planar, gains: ImpedanceGains, force_term: str = "hogan",
                 model: str = "exact") -> None:
        self.planar, self.gains, self.force_term, self.model = planar, gains, force_term, model
        self._ready: tuple[int, ImpedanceCoefficients] | None = None
        self._pending: tuple[int, ImpedanceCoefficients] | None = None

    def compute(self, q23) -> ImpedanceCoefficients:
        return impedance_coefficients(self.planar, q23, self.gains, self.force_term, self.model)

    def prime(self, servo_index: int, q23) -> None:
        """Coefficients before GO (from the start pose), usable from ``servo_index`` on."""
        self._ready, self._pending = (servo_index - 1, self.compute(q23)), None

    def post(self, servo_index: int, q23) -> None:
        """The servo hands over q(k); the result is usable from k + 1."""
        self._pending = (servo_index, self.compute(q23))

    def coefficients(self, servo_index: int) -> tuple[ImpedanceCoefficients, int]:
        """The newest coefficients usable at this tick, and their age in servo periods."""
        if self._pending is not None and self._pending[0] < servo_index:
            self._ready, self._pending = self._pending, None
        if self._ready is None:
            raise RuntimeError("the Parallel processor has no coefficients: call prime() first")
        computed_at, coefficients = self._ready
        return coefficients, servo_index - computed_at

    def close(self) -> None:
        """Nothing to release in-process."""
