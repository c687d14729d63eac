"""The Servo processor (IMPSER2): one cycle reads the encoders and the force sensor, runs the
force pipeline, advances the interpolation, computes the impedance torques for joints 2-3
with the newest coefficients and PD for the others, adds friction compensation, sends the
currents and logs. It also moves the arm between poses under joint PD (PFMAGE/TESTST).

Sample and hold: currents computed at tick k act until tick k + 1; coefficients computed from
q(k) are used from k + 1 on; F_int is held between force samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from forcer.control.impedance import ImpedanceGains, full_law_torque, simplified_law_torque
from forcer.control.joint_pd import JointPD, friction_compensation
from forcer.control.trajectory import Interpolator
from forcer.coordinator.clock import Clock
from forcer.coordinator.history import History
from forcer.coordinator.safety import (SafetyLimits, check_coefficient_age, check_finite,
                                       check_joint_range, check_missed_packets,
                                       check_singularity)
from forcer.errors import ForcerError, SensorTimeout
from forcer.hardware.interface import ArmInterface
from forcer.model.puma560 import Puma560
from forcer.sensing.jr3 import decode_packet
from forcer.sensing.pipeline import ForcePipeline, apply_deadband

__all__ = ["HISTORY_CHANNELS", "ServoConfig", "ServoProcessor"]

HISTORY_CHANNELS = {
    "t": (1, "s"), "phase": (1, "0 move, 1 impedance"), "q": (6, "rad"), "qd": (6, "rad/s"),
    "x_2dof": (2, "m (x, z) from the thesis's 2-DOF kinematics"),
    "tip": (3, "m (x, y, z) from all six joints"), "x0": (2, "m"), "F_int": (6, "N, N m"),
    "tau": (6, "N m"), "current": (6, "A"), "coefficient_age": (1, "servo periods"),
    "set_point": (1, "index, -1 while moving between poses"),
}


@dataclass(frozen=True)
class ServoConfig:
    """How the Servo processor runs.

    Attributes:
        clock: the rates.
        gains: target impedance (x, z).
        law: "simplified" (eq. 3.21, coefficients from the Parallel processor) or "full"
            (eq. 3.20 with v0, Coriolis and J_dot, computed in the servo).
        force_term: see forcer.control.impedance.FORCE_TERMS.
        joint_pd: PD gains for joints 1, 4, 5, 6 (and for pose moves).
        friction_compensation: "none", "coulomb-viscous" or "stiction".
        deadband: (N, N m) or None.
        velocity_filter_Hz: first-order low-pass on the joint velocities estimated from encoder
            differences (None: raw differences, as the thesis). At 1 ms one encoder count of
            a wrist joint is 0.08 rad/s, which the derivative gains turn into torque chatter.
        safety: stop limits.
    """

    clock: Clock
    gains: ImpedanceGains
    law: str = "simplified"
    force_term: str = "hogan"
    joint_pd: JointPD = field(default_factory=lambda: JointPD.from_design(15.0, 1.0))
    move_pd: JointPD = field(default_factory=lambda: JointPD.from_design(8.0, 1.0))
    friction_compensation: str = "none"
    deadband: tuple | None = None
    velocity_filter_Hz: float | None = 50.0
    safety: SafetyLimits = field(default_factory=SafetyLimits)


class ServoProcessor:
    """Runs the coordinator's real-time part on an :class:`ArmInterface`.

    Args:
        hardware: the arm (simulated or real).
        model: the controller's model (its own parameter set).
        pipeline: the force pipeline (calibrated or not).
        parallel: the coefficient processor.
        config: rates, gains and options.
        history: where every cycle is logged.
    """

    def __init__(self, hardware: ArmInterface, model: Puma560, pipeline: ForcePipeline,
                 parallel, config: ServoConfig, history: History) -> None:
        if hardware.interrupt_period_us != config.clock.interrupt_us:
            raise ForcerError(f"the hardware interrupts every {hardware.interrupt_period_us} us, "
                              f"the clock expects {config.clock.interrupt_us} us")
        self.hw, self.model, self.pipeline, self.parallel = hardware, model, pipeline, parallel
        self.config, self.history = config, history
        self.planar = model.planar(config.safety.singularity_margin_deg)
        self.tick = 0
        self.q_prev = hardware.read_encoders()
        self.F_int = np.zeros(6)
        self.qd = np.zeros(6)
        f = config.velocity_filter_Hz
        self._alpha = (None if f is None
                       else 1.0 - float(np.exp(-2 * np.pi * f * config.clock.servo_period_s)))
        self.missed = 0
        self.readings = 0
        self.last_counts = None
        period = config.clock.parallel_servo_periods
        # lock-step coefficients are always exactly one Parallel period old
        self.max_age = (config.safety.max_coefficient_age
                        if config.safety.max_coefficient_age is not None else period)

    # -- the pieces of a cycle --------------------------------------------------------------
    def _measure(self):
        q = self.hw.read_encoders()
        check_finite("joint angles", q)
        check_joint_range(q, self.model.joint_limits_rad)
        qd_raw = (q - self.q_prev) / self.config.clock.servo_period_s
        self.q_prev = q
        self.qd = qd_raw if self._alpha is None else self.qd + self._alpha * (qd_raw - self.qd)
        return q, self.qd

    def _read_force(self, q) -> None:
        if not self.config.clock.is_force_tick(self.tick):
            return
        try:
            reading = decode_packet(self.hw.read_force_packet())
        except SensorTimeout:
            self.missed += 1
            check_missed_packets(self.missed, self.config.safety)
            return
        self.missed = 0
        self.readings += 1
        self.last_counts = reading.counts
        F_int = self.pipeline.interface_force(reading.counts, q, reading.saturated)
        if self.config.deadband is not None:
            F_int = apply_deadband(F_int, *self.config.deadband)
        self.F_int = F_int

    def _send(self, tau: np.ndarray, q, qd, x_2dof, x0, phase: int, age: int,
              set_point: int = -1) -> None:
        check_finite("joint torques", tau)
        current = self.model.motors.torque_to_current(tau)
        check_finite("motor currents", current)
        self.hw.write_currents(current)
        self.history.append(t=self.config.clock.time_s(self.tick), phase=phase, q=q, qd=qd,
                            x_2dof=x_2dof, tip=self.model.fkine(q)[:3, 3], x0=x0, F_int=self.F_int, tau=tau,
                            current=current, coefficient_age=age, set_point=set_point)
        for _ in range(self.config.clock.interrupts_per_servo):
            self.hw.wait_for_interrupt()
        self.tick += 1

    def _friction(self, qd, tau) -> np.ndarray:
        mode = self.config.friction_compensation
        if mode == "none":
            return np.zeros(6)
        return friction_compensation(self.model.friction_model, qd,
                                     stiction=(mode == "stiction"), torque_demand=tau)

    # -- modes ----------------------------------------------------------------------------
    def _hold_cycle(self, q_ref) -> None:
        """One cycle of joint PD with gravity compensation towards q_ref (pose moves)."""
        q, qd = self._measure()
        self._read_force(q)
        tau = self.model.gravity(q) + self.config.move_pd.torque(q_ref, q, qd)
        tau += self._friction(qd, tau)
        self._send(tau, q, qd, self.planar.position(q[1:3]), self.planar.position(q_ref[1:3]),
                   0, 0)

    def move_to(self, q_target, duration_s: float, settle_s: float = 0.5) -> None:
        """Joint PD with gravity compensation along a smooth joint-space ramp to q_target
        (the PFMAGE/TESTST moves), then hold for ``settle_s``."""
        q_start = self.hw.read_encoders()
        q_target = np.asarray(q_target, dtype=float)
        n_move = max(1, round(duration_s / self.config.clock.servo_period_s))
        n_total = n_move + round(settle_s / self.config.clock.servo_period_s)
        for i in range(n_total):
            s = min(1.0, (i + 1) / n_move)
            self._hold_cycle(q_start + s * s * (3 - 2 * s) * (q_target - q_start))

    def collect_counts(self, n_samples: int) -> np.ndarray:
        """Hold still under joint PD and return the next ``n_samples`` sensor readings (counts)
        (for calibration)."""
        q_hold = self.hw.read_encoders()
        samples = []
        while len(samples) < n_samples:
            before = self.readings
            self._hold_cycle(q_hold)
            if self.readings > before:
                samples.append(self.last_counts)
        return np.array(samples)

    def run_impedance(self, interpolator: Interpolator, n_cycles: int, q_hold=None) -> None:
        """The impedance law on joints 2-3 and PD on 1, 4, 5, 6 for ``n_cycles`` servo cycles,
        with the set points from ``interpolator``."""
        q_now = self.hw.read_encoders()
        q_hold = q_now.copy() if q_hold is None else np.asarray(q_hold, dtype=float)
        gains = self.config.gains
        if self.config.law == "simplified":
            self.parallel.prime(self.tick, q_now[1:3])
        for _ in range(n_cycles):
            q, qd = self._measure()
            q23, qd23 = q[1:3], qd[1:3]
            check_singularity(self.planar, q23, self.config.safety.singularity_margin_deg)
            self._read_force(q)
            x0, v0 = interpolator.next()
            F_xz = self.F_int[[0, 2]]
            x = self.planar.position(q23)
            age = 0
            if self.config.law == "simplified":
                coefficients, age = self.parallel.coefficients(self.tick)
                check_coefficient_age(age, self.max_age)
                tau23 = simplified_law_torque(coefficients, gains, x0, x, qd23, F_xz)
            else:
                tau23 = full_law_torque(self.planar, q23, qd23, gains, x0, v0, F_xz,
                                        self.config.force_term)
            tau = self.config.joint_pd.torque(q_hold, q, qd) + self.model.gravity(q)
            tau[1:3] = tau23
            tau += self._friction(qd, tau)
            if self.config.law == "simplified" and self.config.clock.is_parallel_tick(self.tick):
                self.parallel.post(self.tick, q23)
            self._send(tau, q, qd, x, x0, 1, age, interpolator.set_point_index)

    def stop(self, reason: str) -> None:
        """Stop the arm and record why (the history is flushed)."""
        self.hw.stop_arm(reason)
        self.history.event("stop", self.config.clock.time_s(self.tick), reason)
