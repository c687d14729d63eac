"""The Servo processor (IMPSER2): one cycle reads the encoders and the force sensor, runs the
force pipeline, advances the interpolation, computes the impedance torques for joints 2-3
with the newest coefficients and PD for the others, adds friction compensation, sends the
currents and logs. It also moves the arm between poses under joint PD (PFMAGE/TESTST).

With ``law = "six-dof"`` the cycle runs the six-DOF law of :mod:`forcer.control.impedance6`
on all six joints instead (every term from the present state, no Parallel processor): the
set point is a full pose, x and z from the set-point table, y and the orientation held from
where impedance control starts. Its stops: the orientation error above
``SixDofConfig.max_orientation_error_deg`` and the manipulability limit
(``SingularityRobustness.stop_mass_kg``).

Sample and hold: currents computed at tick k act until tick k + 1; coefficients computed from
q(k) are used from k + 1 on; F_int is held between force samples.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from forcer.backend import backend as choose_backend, compiled_core
from forcer.control.admittance6 import AdmittanceLaw
from forcer.control.impedance import ImpedanceGains, full_law_torque, simplified_law_torque
from forcer.control.impedance6 import (Gains6, SingularityRobustness, SixDofLaw,
                                       rotation_matrix)
from forcer.control.joint_pd import JointPD, friction_compensation
from forcer.control.observer import MomentumObserver
from forcer.control.trajectory import Interpolator
from forcer.coordinator import chunk, compiled
from forcer.coordinator.clock import Clock
from forcer.coordinator.history import Channel, History
from forcer.coordinator.parallel import ParallelProcessor
from forcer.coordinator.safety import (SafetyLimits, StopRequest, check_coefficient_age,
                                       check_finite, check_force_step, check_joint_range,
                                       check_loss_rate, check_missed_packets,
                                       check_saturated_current, check_singularity,
                                       frozen_encoder_thresholds)
from forcer.errors import ConfigError, SafetyStop, SensorFault
from forcer.hardware.interface import ArmInterface
from forcer.model.puma560 import Puma560
from forcer.sensing.jr3 import COUNT_MAX, decode_packet
from forcer.sensing.pipeline import ForcePipeline

__all__ = ["HISTORY_CHANNELS", "LAWS", "FRICTION_COMPENSATION", "PHASES", "ServoConfig",
           "ServoProcessor", "SixDofConfig", "check_six_dof", "servo_history"]

LAWS = ("simplified", "full", "six-dof")
REALISATIONS = ("torque", "admittance")     # of the six-DOF law (SixDofConfig.realisation)
FRICTION_COMPENSATION = ("none", "coulomb-viscous", "stiction", "observer")
PHASES = {"move": 0, "impedance": 1}
_JOINTS = tuple(str(j) for j in range(1, 7))
_WRENCH = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")

HISTORY_CHANNELS = [
    Channel("t", ("s",), "time of the servo tick"),
    Channel("phase", ("-",), "0 moving between poses (joint PD), 1 impedance control"),
    Channel("q", ("rad",) * 6, "joint angles as the encoders read them", _JOINTS),
    Channel("qd", ("rad/s",) * 6, "joint velocities from encoder differences (filtered)",
            _JOINTS),
    Channel("x_2dof", ("m", "m"), "tool (x, z) from the thesis's links 2-3 kinematics",
            ("x", "z")),
    Channel("tip", ("m",) * 3, "tool tip (x, y, z) in world from all six joints",
            ("x", "y", "z"), derived_from="q"),
    Channel("x0", ("m", "m"), "the virtual trajectory (set point) x0, (x, z) in world",
            ("x", "z")),
    Channel("F_int", ("N", "N", "N", "N m", "N m", "N m"),
            "interface force: the wrench the tool applies to the environment, world axes, "
            "about the tool tip (held between sensor samples)", _WRENCH),
    Channel("tau", ("N m",) * 6, "joint torque commands", _JOINTS),
    Channel("current", ("A",) * 6, "motor current commands", _JOINTS),
    Channel("coefficient_age", ("servo periods",), "age of the impedance coefficients used"),
    Channel("set_point", ("-",), "set-point index, -1 while moving between poses"),
    Channel("sensor_missed", ("reads",), "force reads in a row without a new sample (0: "
            "F_int is fresh; more: held from the last good sample)"),
    Channel("pose_error_W", ("m", "m", "m", "rad", "rad", "rad"),
            "six-dof law: pose error, x0 - x of the tool tip and the rotation vector "
            "log(R0 R^T), world axes; zero under the 2-DOF laws and between poses",
            ("x", "y", "z", "rx", "ry", "rz")),
]
_NO_POSE_ERROR = np.zeros(6)
_NO_PACKET = np.zeros(11, dtype=np.uint16)
_NO_COEFFICIENTS = np.zeros(14)
# cpp/servo_core.hpp's PacketIn and Read codes
_NOT_FORCE_TICK, _PACKET, _HARDWARE_FAULT = 0, 1, 2
_READ_FRESH, _READ_DECODE_FAULT, _READ_STALE = 1, 3, 4


def _packet_words(packet) -> np.ndarray:
    """A packet as the compiled cycle takes it, 11 uint16 words; anything else is decoded
    here first, so a malformed one raises the SensorFault the Python path raises."""
    if type(packet) is np.ndarray and packet.dtype == np.uint16 and packet.shape == (11,):
        return packet
    decode_packet(packet)
    return np.asarray(packet).astype(np.uint16)

FAULT_REPORT_CYCLES = 50       # servo cycles of every stage in a fault report


def servo_history(model: Puma560, clock: Clock, folder, flush_s: float = 0.1,
                  meta: dict | None = None) -> History:
    """The Servo processor's history: HISTORY_CHANNELS, flushed every ``flush_s`` of servo
    time, the tool tip derived from q at flush time."""
    return History(HISTORY_CHANNELS, folder, clock.servo_cycles(flush_s),
                   derive={"tip": model.tool_tip_positions},
                   meta={"servo_period_s": clock.servo_period_s, **(meta or {})})


@dataclass(frozen=True)
class SixDofConfig:
    """The six-DOF law's settings (``law = "six-dof"``).

    Attributes:
        gains: target impedance per axis in the task frame.
        robustness: the damped-least-squares schedule and the manipulability limit.
        max_orientation_error_deg: stop when |log(R0 R^T)| exceeds it.
        y_step_m: the held y set point is the start's plus this (m; a step in y).
        rotation_step_W_rad: the held orientation set point is exp([r]x) R_start with this
            rotation vector r (rad, world axes; a step in orientation).
        realisation: "torque" (Hogan's law, eq. 3.20 in the operational-space form,
            :mod:`forcer.control.impedance6`) or "admittance" (the same target impedance
            integrated into a commanded pose held by a stiff joint loop with an integral,
            :mod:`forcer.control.admittance6`; the joint loop's gains are ``joint_pd``).
        integral_time_s: the admittance's joint integral time constant (admittance only).
    """

    gains: Gains6
    robustness: SingularityRobustness = field(default_factory=SingularityRobustness)
    max_orientation_error_deg: float = 30.0
    y_step_m: float = 0.0
    rotation_step_W_rad: tuple = (0.0, 0.0, 0.0)
    realisation: str = "torque"
    integral_time_s: float = 0.1

    def __post_init__(self) -> None:
        if self.realisation not in REALISATIONS:
            raise ConfigError(f"six-dof realisation {self.realisation!r} is not allowed; "
                              f"allowed: {', '.join(REALISATIONS)}")
        if not (math.isfinite(self.integral_time_s) and self.integral_time_s > 0):
            raise ConfigError(f"six-dof integral_time_s must be > 0 and finite, got "
                              f"{self.integral_time_s!r}")
        if not 0 < self.max_orientation_error_deg <= 180:
            raise ConfigError(f"six-dof max_orientation_error_deg must be in (0, 180], got "
                              f"{self.max_orientation_error_deg!r}")
        step = np.asarray(self.rotation_step_W_rad, dtype=float)
        if step.shape != (3,) or not np.all(np.isfinite(step)) \
                or not np.linalg.norm(step) < np.radians(self.max_orientation_error_deg):
            raise ConfigError(f"six-dof rotation_step_W_rad must be 3 finite values with a norm "
                              f"below max_orientation_error_deg "
                              f"({self.max_orientation_error_deg:g} deg), got "
                              f"{self.rotation_step_W_rad!r}")
        if not (math.isfinite(self.y_step_m) and abs(self.y_step_m) <= 0.5):
            raise ConfigError(f"six-dof y_step_m must be in [-0.5, 0.5] m, got "
                              f"{self.y_step_m!r}")


def check_six_dof(output, max_orientation_error_rad: float, stop_mass_kg: float | None) -> None:
    """Stop on an orientation error over the limit, or past the manipulability limit (the
    largest effective Cartesian mass over ``stop_mass_kg``: a singularity)."""
    angle = float(np.linalg.norm(output.error_W[3:]))
    if not angle <= max_orientation_error_rad:
        raise SafetyStop(f"orientation error {np.degrees(angle):.2f} deg is over the limit "
                         f"{np.degrees(max_orientation_error_rad):.2f} deg")
    if stop_mass_kg is not None and not output.effective_mass_kg <= stop_mass_kg:
        raise SafetyStop(f"manipulability limit: the largest effective Cartesian mass "
                         f"{output.effective_mass_kg:.4g} kg is over {stop_mass_kg:g} kg (a "
                         "singularity: the wrist at q5 = 0, the arm stretched, or the wrist "
                         "centre on the waist axis)")


@dataclass(frozen=True)
class ServoConfig:
    """How the Servo processor runs.

    Attributes:
        clock: the rates.
        gains: target impedance (x, z).
        law: "simplified" (eq. 3.21, coefficients from the Parallel processor), "full"
            (eq. 3.20 with v0, Coriolis and J_dot, computed in the servo) or "six-dof" (eq.
            3.20 for all six joints, :mod:`forcer.control.impedance6`; needs ``six_dof``).
        force_term: see forcer.control.impedance.FORCE_TERMS (six-dof:
            forcer.control.impedance6.FORCE_TERMS, which adds "stiffness").
        joint_pd: PD gains for joints 1, 4, 5, 6.
        move_pd: PD gains for the moves between poses.
        friction_compensation: "none", "coulomb-viscous", "stiction" (the friction model's
            torque) or "observer" (the torque the arm model does not explain, estimated by
            :class:`~forcer.control.observer.MomentumObserver`, cancelled).
        observer_gain_per_s: the observer's bandwidth (friction_compensation "observer").
        velocity_filter_Hz: first-order low-pass on the joint velocities estimated from encoder
            differences (None: raw differences, as the thesis). At 1 ms one encoder count of
            a wrist joint is 0.08 rad/s, which the derivative gains turn into torque chatter.
        safety: stop limits.
        six_dof: the six-DOF law's gains and limits (law "six-dof" only).
        velocity_term: the simplified law with the commanded-velocity term IJM B v0 (the
            recommendation of section 6.2; the full and six-DOF laws always have it).
    """

    clock: Clock
    gains: ImpedanceGains
    law: str = "simplified"
    force_term: str = "hogan"
    joint_pd: JointPD = field(default_factory=lambda: JointPD.from_design(15.0, 1.0))
    move_pd: JointPD = field(default_factory=lambda: JointPD.from_design(8.0, 1.0))
    friction_compensation: str = "none"
    observer_gain_per_s: float = 50.0
    velocity_filter_Hz: float | None = 50.0
    safety: SafetyLimits = field(default_factory=SafetyLimits)
    six_dof: SixDofConfig | None = None
    velocity_term: bool = False

    def __post_init__(self) -> None:
        from forcer.control import impedance, impedance6

        six = self.law == "six-dof"
        if six != (self.six_dof is not None):
            raise ConfigError("servo six_dof settings are needed with law 'six-dof' and allowed "
                              f"only with it (law {self.law!r})")
        terms = impedance6.FORCE_TERMS if six else impedance.FORCE_TERMS
        for name, allowed in (("law", LAWS), ("force_term", terms),
                              ("friction_compensation", FRICTION_COMPENSATION)):
            if getattr(self, name) not in allowed:
                raise ConfigError(f"servo {name} {getattr(self, name)!r} is not allowed; "
                                  f"allowed: {', '.join(allowed)}")
        if self.velocity_term and self.law != "simplified":
            raise ConfigError(f"servo velocity_term is for the simplified law; the {self.law} "
                              "law has the commanded-velocity term always")
        if self.velocity_filter_Hz is not None and not self.velocity_filter_Hz > 0:
            raise ConfigError(f"servo velocity_filter_Hz must be > 0 or None, got "
                              f"{self.velocity_filter_Hz!r}")


class ServoProcessor:
    """Runs the coordinator's real-time part on an :class:`ArmInterface`.

    Args:
        hardware: the arm (simulated or real).
        model: the controller's model (its own parameter set).
        pipeline: the force pipeline (calibrated or not; its deadband, if any, is the one).
        parallel: the coefficient processor.
        config: rates, gains and options.
        history: where every cycle is logged (the logged channels of HISTORY_CHANNELS).
        stop_request: checked every cycle; a stop asked for from outside (a signal) stops the
            arm at the next cycle boundary with an :class:`~forcer.errors.Interrupted`.
        progress: called with the simulated time (s) about every 0.1 s of it.
        backend: "compiled" or "python" (default: as :func:`forcer.backend.backend` decides,
            from ``FORCER_BACKEND``): compiled, the impedance cycles of every law run in
            forcer._core, and on the plain simulated arm the whole closed loop, chunks of
            cycles at a time (:mod:`forcer.coordinator.chunk`); with the friction observer
            the 2-DOF cycles run on the Python path and the six-DOF law's torques alone
            come from the core.
    """

    def __init__(self, hardware: ArmInterface, model: Puma560, pipeline: ForcePipeline,
                 parallel: ParallelProcessor, config: ServoConfig, history: History,
                 stop_request: StopRequest | None = None, progress=None,
                 backend: str | None = None) -> None:
        if hardware.interrupt_period_us != config.clock.interrupt_us:
            raise ConfigError(f"the hardware interrupts every {hardware.interrupt_period_us} us, "
                              f"the clock expects {config.clock.interrupt_us} us")
        self.hw, self.model, self.pipeline, self.parallel = hardware, model, pipeline, parallel
        self.config, self.history = config, history
        self.stop_request = stop_request if stop_request is not None else StopRequest()
        self.progress = progress
        clock = config.clock
        self.planar = model.planar(config.safety.singularity_margin_deg)
        self.tick = 0
        self.q_prev = hardware.read_encoders()
        self.F_int = np.zeros(6)
        self.qd = np.zeros(6)
        f = config.velocity_filter_Hz
        self._alpha = (None if f is None
                       else 1.0 - float(np.exp(-2 * np.pi * f * clock.servo_period_s)))
        self.missed = 0
        self.readings = 0
        self.readings_tried = 0
        self.last_counts = None          # the newest sample's counts (a list of 6 ints)
        # lock-step coefficients are always exactly one Parallel period old; two late answers
        # are ridden through on older ones
        self.max_age = (config.safety.max_coefficient_age
                        if config.safety.max_coefficient_age is not None
                        else 3 * clock.parallel_servo_periods)
        # the hot path's constants, computed once
        self._clock = clock
        self._dt = clock.servo_period_s
        self._interrupts = clock.interrupts_per_servo
        self._progress_every = clock.servo_cycles(0.1)
        self._limits = model.joint_limits_rad.tolist()
        self._max_rate = config.safety.max_joint_rate_rad_s
        self._last_sequence = None
        self._lost = [False] * config.safety.loss_window     # the last reads: lost or not
        self._lost_count = 0
        self._loss_reason = ""
        force_step, moment_step = config.safety.max_force_step
        self._step_counts = ([force_step * (COUNT_MAX + 1)] * 3
                             + [moment_step * (COUNT_MAX + 1)] * 3)
        self._to_current = model.motors.torque_to_current
        self._to_torque = model.motors.current_to_torque
        self._observer = None
        if config.friction_compensation == "observer":
            limit = 2.0 * model.friction_model.breakaway_Nm
            self._observer = MomentumObserver(model, config.observer_gain_per_s,
                                              clock.servo_period_s,
                                              limit + model.gravity_error_Nm)
        self._tau_sent = np.zeros(6)
        self._current_limits = model.motors.current_limit_A.tolist()
        self._saturated = [0] * 6                # cycles in a row at the amplifier limit
        self._max_saturated = clock.servo_cycles(config.safety.max_saturated_s)
        # frozen encoders: checked every 50 ms against the readings at the last check
        self._frozen_every = max(1, clock.servo_cycles(0.05))
        self._frozen_window_s = config.safety.frozen_encoder_s
        self._frozen_torque = frozen_encoder_thresholds(model.friction_model, model.motors)
        self._frozen_q = self.q_prev.tolist()
        self._frozen_count = [0] * 6
        # the last force reads: (servo tick, packet words or None, why it was not used or None)
        self.packets = deque(maxlen=FAULT_REPORT_CYCLES)
        self.phase = "move"
        self._six_dof = (None if config.six_dof is None else
                         SixDofLaw(model, config.six_dof.gains, config.force_term,
                                   config.six_dof.robustness))
        self._admittance = None          # the six-DOF law's admittance realisation, if chosen
        if config.six_dof is not None and config.six_dof.realisation == "admittance":
            self._admittance = AdmittanceLaw(
                self._six_dof, config.joint_pd, config.six_dof.integral_time_s,
                model.friction_model.breakaway_Nm, clock.servo_period_s)
        self._admittance_live = False    # its commanded pose carries on from the last cycle
        self.backend = choose_backend(backend)
        self._core = None                # the compiled 2-DOF cycle, built on first use
        self._core_calibration = None    # the calibration and table it holds
        self._core_table = None

    # -- the pieces of a cycle --------------------------------------------------------------
    def _measure(self):
        q = self.hw.read_encoders()
        # range, jumps and non-finite angles, in one pass
        check_joint_range(q, self._limits, self.q_prev, self._dt, self._max_rate)
        qd_raw = (q - self.q_prev) / self._dt
        self.q_prev = q
        self.qd = qd_raw if self._alpha is None else self.qd + self._alpha * (qd_raw - self.qd)
        return q, self.qd

    def _read_force(self, q) -> None:
        if not self._clock.is_force_tick(self.tick):
            return
        packet = None
        try:
            packet = self.hw.read_force_packet()
            reading = decode_packet(packet)
            # a new sample's sequence number is ahead of the last one (mod 256): a stuck sensor
            # repeats it, a delayed or replayed packet steps back
            last = self._last_sequence
            fresh = last is None or 0 < (reading.sequence - last) % 256 < 128
            if not fresh:
                self._loss_reason = f"sequence number {reading.sequence} after {last}"
        except SensorFault as exc:       # a timeout, or a corrupted packet: no usable sample
            fresh, self._loss_reason = False, str(exc)
        self.packets.append((self.tick, packet, None if fresh else self._loss_reason))
        self._count_loss(not fresh)
        if not fresh:                   # no new sample: F_int is held from the last one
            self.missed += 1
            check_missed_packets(self.missed, self.config.safety, self._loss_reason)
            return
        self._last_sequence = reading.sequence
        self.missed = 0
        self.readings += 1
        self.F_int = self.pipeline.interface_force(reading.counts, q, reading.saturated)
        counts = reading.counts.tolist()
        if self.last_counts is not None:        # after MAXFOR, so an overload is named so
            check_force_step(counts, self.last_counts, self._step_counts,
                             self.pipeline.spec.count_size)
        self.last_counts = counts

    def _count_loss(self, lost: bool) -> None:
        """The windowed loss rate of the force reads (a ring of the last reads)."""
        ring = self._lost
        slot = self.readings_tried % len(ring)
        self._lost_count += lost - ring[slot]
        ring[slot] = lost
        self.readings_tried += 1
        if self.readings_tried >= len(ring):
            check_loss_rate(self._lost_count, len(ring), self.config.safety, self._loss_reason)

    def _send(self, tau: np.ndarray, q, qd, x_2dof, x0, phase: int, age: int,
              set_point: int = -1, pose_error_W=_NO_POSE_ERROR) -> None:
        check_finite("joint torques", tau)
        current = self._to_current(tau)
        # within the amplifier limits (a NaN fails the comparison too): nothing else is sent
        if not all(-limit < c < limit for c, limit in zip(current.tolist(),
                                                           self._current_limits)):
            current = self._saturate(current)
        elif any(self._saturated):
            self._saturated = [0] * 6
        self._write(current, tau, q, qd, x_2dof, x0, phase, age, set_point, pose_error_W)

    def _write(self, current, tau, q, qd, x_2dof, x0, phase: int, age: int, set_point: int,
               pose_error_W=_NO_POSE_ERROR) -> None:
        """Send a checked command, log the cycle, check for a frozen encoder, wait for the
        next servo tick."""
        self.hw.write_currents(current)
        self._tau_sent = tau if self._observer is None else self._to_torque(current)
        self.history.append(self._clock.time_s(self.tick), phase, q, qd, x_2dof, x0,
                            self.F_int, tau, current, age, set_point, self.missed,
                            pose_error_W)
        if self.tick % self._frozen_every == 0:
            self._check_frozen(q, tau)
        for _ in range(self._interrupts):
            self.hw.wait_for_interrupt()
        self.tick += 1
        self.stop_request.check()
        if self.progress is not None and self.tick % self._progress_every == 0:
            self.progress(self._clock.time_s(self.tick))

    def _saturate(self, current: np.ndarray) -> np.ndarray:
        """Clip a command to the amplifier limits and count the cycles each joint is held at
        its limit; too many in a row stops."""
        check_finite("motor currents", current)
        limits = np.array(self._current_limits)
        clipped = np.clip(current, -limits, limits)
        at_limit = (np.abs(current) >= limits).tolist()
        self._saturated = [n + 1 if hit else 0 for n, hit in zip(self._saturated, at_limit)]
        check_saturated_current(self._saturated, self._max_saturated)
        return clipped

    def _check_frozen(self, q, tau) -> None:
        """A joint whose reading has not moved one count over the window while the torque on
        it, net of gravity and of the measured contact load, is more than its friction can
        hold: its encoder is frozen. The environment pushes on the tool with -F_int, so the
        net torque is tau - g(q) - J(q)^T F_int (eq. 3.19 at rest)."""
        values = q.tolist()
        if values == self._frozen_q:
            still = [True] * 6
        else:
            still = [a == b for a, b in zip(values, self._frozen_q)]
            self._frozen_q = values
        if not any(still):
            self._frozen_count = [0] * 6
            return
        net = tau - self.model.dynamics.gravity(q) - self.model.jacobian(q).T @ self.F_int
        for j, (is_still, torque, limit) in enumerate(zip(still, net.tolist(),
                                                          self._frozen_torque)):
            self._frozen_count[j] = self._frozen_count[j] + 1 if (
                is_still and abs(torque) > limit) else 0
            still_s = self._frozen_count[j] * self._frozen_every * self._dt
            if still_s >= self._frozen_window_s:
                raise SafetyStop(
                    f"joint {j + 1}'s encoder shows no motion for {still_s:.2f} s under a "
                    f"net torque of {torque:+.1f} N m (its friction holds at most "
                    f"{limit:.1f} N m): encoder frozen")

    def fault_report(self, reason: str) -> dict:
        """What a stop leaves beside the history (as libfranka's error report): the reason,
        the phase, and the last FAULT_REPORT_CYCLES servo cycles of every pipeline stage
        (the raw sensor packets, the wrench, set point, torques and currents)."""
        rows = slice(-FAULT_REPORT_CYCLES, None)
        cycles = {name: self.history.array(name, rows).tolist()
                  for name in self.history.channels}
        return {
            "reason": reason, "phase": self.phase, "time_s": self._clock.time_s(self.tick),
            "servo_tick": self.tick,
            "faults": [f.as_dict() for f in getattr(self.hw, "faults", ())],
            "cycles": cycles,
            "packets": [{"servo_tick": tick,
                         "words": None if packet is None else np.asarray(packet).tolist(),
                         "not_used_because": why} for tick, packet, why in self.packets],
        }

    def _add_friction(self, q, qd, tau, gravity_Nm) -> None:
        """Add the friction compensation to ``tau`` (in place), if it is on. With stiction,
        the direction a joint at rest is pushed is that of the torque beyond the model's
        gravity ``gravity_Nm`` = S(q) (which every caller has computed for ``tau``), tau - S(q)
        (gravity alone does not ask a joint to move), and only beyond the model's measured
        gravity error (``friction_compensation``). With the observer, minus its estimate of
        what the model leaves out, from the torque sent last cycle and the contact measured
        (:class:`~forcer.control.observer.MomentumObserver`)."""
        mode = self.config.friction_compensation
        if mode == "observer":
            tau += self._observer.compensation(q, qd, self._tau_sent, self.F_int, gravity_Nm)
        elif mode == "coulomb-viscous":
            tau += friction_compensation(self.model.friction_model, qd)
        elif mode == "stiction":
            tau += friction_compensation(self.model.friction_model, qd, stiction=True,
                                         torque_demand=tau - gravity_Nm,
                                         demand_band_Nm=self.model.gravity_error_Nm)

    # -- modes ----------------------------------------------------------------------------
    def _hold_cycle(self, q_ref) -> None:
        """One cycle of joint PD with gravity compensation towards q_ref (pose moves)."""
        self._admittance_live = False
        q, qd = self._measure()
        self._read_force(q)
        g = self.model.gravity(q)
        tau = g + self.config.move_pd.torque(q_ref, q, qd)
        self._add_friction(q, qd, tau, g)
        self._send(tau, q, qd, self.planar.position(q[1:3]), self.planar.position(q_ref[1:3]),
                   PHASES["move"], 0)

    def move_to(self, q_target, duration_s: float, settle_s: float = 0.5) -> None:
        """Joint PD with gravity compensation along a smooth joint-space ramp to q_target
        (the PFMAGE/TESTST moves), then hold for ``settle_s``."""
        self.phase = "move"
        q_start = self.hw.read_encoders()
        q_target = np.asarray(q_target, dtype=float)
        clock = self.config.clock
        n_move = max(1, clock.servo_cycles(duration_s))
        n_total = clock.move_cycles(duration_s, settle_s)
        for i in range(n_total):
            s = min(1.0, (i + 1) / n_move)
            self._hold_cycle(q_start + s * s * (3 - 2 * s) * (q_target - q_start))

    def collect_counts(self, n_samples: int) -> np.ndarray:
        """Hold still under joint PD and return the next ``n_samples`` sensor readings (counts)
        (for calibration)."""
        self.phase = "calibration"
        q_hold = self.hw.read_encoders()
        samples = []
        while len(samples) < n_samples:
            before = self.readings
            self._hold_cycle(q_hold)
            if self.readings > before:
                samples.append(self.last_counts)
        return np.array(samples)

    def run_impedance(self, interpolator: Interpolator, n_cycles: int, q_hold=None,
                      hold_pose_W=None) -> None:
        """The impedance law on joints 2-3 and PD on 1, 4, 5, 6 for ``n_cycles`` servo cycles,
        with the set points from ``interpolator``. ``q_hold``: the pose the joints outside the
        law hold (default: where they are now); under the six-DOF law, the pose whose y and
        orientation are held, so a task that runs the law in chunks keeps one target.
        ``hold_pose_W`` (six-DOF law only): that target given directly, a 4 x 4 tool pose
        in world whose y and orientation are held (it overrides ``q_hold``)."""
        if self._six_dof is not None:
            self._run_six_dof(interpolator, n_cycles, q_hold, hold_pose_W)
            return
        if hold_pose_W is not None:
            raise ConfigError("hold_pose_W is for the six-dof law only")
        if self.backend == "compiled" and self._observer is None:   # the observer: Python only
            self._run_compiled(interpolator, n_cycles, q_hold)
            return
        q_now = self.hw.read_encoders()
        q_hold = q_now.copy() if q_hold is None else np.asarray(q_hold, dtype=float)
        gains = self.config.gains
        simplified = self.config.law == "simplified"
        velocity_term = self.config.velocity_term
        if simplified:
            self.parallel.prime(self.tick, q_now[1:3])
        planar, margin = self.planar, self.config.safety.singularity_margin_deg
        # q is checked (finite, in range) in _measure, so the model's own argument checks are
        # skipped on the hot path: gravity straight from the rigid-body dynamics
        pd, gravity = self.config.joint_pd, self.model.dynamics.gravity
        impedance = PHASES["impedance"]
        self.phase = "impedance"
        for _ in range(n_cycles):
            q, qd = self._measure()
            q23, qd23 = q[1:3], qd[1:3]
            check_singularity(planar, q23, margin)
            self._read_force(q)
            x0, v0 = interpolator.next()
            F_xz = self.F_int[0:3:2]                 # (Fx, Fz)
            x = planar.position(q23)
            age = 0
            if simplified:
                coefficients, age = self.parallel.coefficients(self.tick)
                check_coefficient_age(age, self.max_age)
                tau23 = simplified_law_torque(coefficients, gains, x0, x, qd23, F_xz,
                                              v0 if velocity_term else None)
            else:
                tau23 = full_law_torque(planar, q23, qd23, gains, x0, v0, F_xz,
                                        self.config.force_term)
            g = gravity(q)
            tau = pd.torque(q_hold, q, qd) + g
            tau[1:3] = tau23
            self._add_friction(q, qd, tau, g)
            if simplified and self._clock.is_parallel_tick(self.tick):
                self.parallel.post(self.tick, q23)
            self._send(tau, q, qd, x, x0, impedance, age, interpolator.set_point_index)

    def _compiled(self, interpolator: Interpolator):
        """The compiled cycle, with this pipeline's calibration and this interpolator's
        table (rebuilt only when they were replaced)."""
        if self._core is None:
            self._core = compiled.build_core(compiled_core(), self)
        if self._core_calibration is not self.pipeline.calibration:
            compiled.set_pipeline(self._core, self.pipeline)
            self._core_calibration = self.pipeline.calibration
        held = self._core_table
        if held is None or held[0] is not interpolator.table or held[1] != interpolator.n:
            compiled.set_table(self._core, interpolator)
            self._core_table = (interpolator.table, interpolator.n)
        return self._core

    def _run_compiled(self, interpolator: Interpolator, n_cycles: int, q_hold=None) -> None:
        """:meth:`run_impedance` with the 2-DOF or six-DOF cycle in C++ (forcer._core,
        ``Servo2.cycle`` or ``cycle6``, the six-DOF target set by :meth:`_run_six_dof`): the same reads,
        the same Parallel processor and the same logging; the cycle's arithmetic and checks
        compiled. On the plain simulated arm the loop itself runs in C++ too, chunks of cycles
        at a time (:mod:`forcer.coordinator.chunk`); a cycle it cannot close (a stop, a sensor
        timeout) runs here. The state goes back to this object when the call ends, however it
        ends."""
        core = self._compiled(interpolator)
        if self._six_dof is None:           # (the six-DOF target is set already)
            q_now = self.hw.read_encoders()
            q_hold = q_now.copy() if q_hold is None else np.asarray(q_hold, dtype=float)
            if self.config.law == "simplified":
                self.parallel.prime(self.tick, q_now[1:3])
        else:
            q_hold = np.zeros(6)                 # no PD joints under the six-DOF law
        self.phase = "impedance"
        loop = chunk.ChunkLoop.for_servo(self, core) if self._observer is None else None
        self._given = None, _NO_COEFFICIENTS
        compiled.load_state(core, self, interpolator)
        try:
            done = 0
            while done < n_cycles:
                if loop is not None:
                    done += loop.run(self, n_cycles - done, q_hold)
                    if done == n_cycles:
                        break
                self._compiled_cycle(core, q_hold)
                done += 1
        finally:
            compiled.store_state(core, self, interpolator)

    def _compiled_cycle(self, core, q_hold) -> None:
        """One cycle of :meth:`_run_compiled` from Python."""
        clock, out = self._clock, core.out
        simplified = self.config.law == "simplified"
        q = self.hw.read_encoders()
        packet, words, packet_in = None, _NO_PACKET, _NOT_FORCE_TICK
        if clock.is_force_tick(self.tick):
            try:
                packet = self.hw.read_force_packet()
                words, packet_in = _packet_words(packet), _PACKET
            except SensorFault as exc:       # a timeout or a malformed packet
                packet_in, self._loss_reason = _HARDWARE_FAULT, str(exc)
        age = 0
        if simplified:
            given, age = self.parallel.coefficients(self.tick)
            if given is not self._given[0]:
                self._given = given, given.as_vector()
        six = self._six_dof is not None
        status = (core.cycle6(q, packet_in, words) if six
                  else core.cycle(q, packet_in, words, self._given[1], age, q_hold))
        if packet_in != _NOT_FORCE_TICK:
            self._note_read(core, packet)
        if status:
            compiled.raise_stop(status, core, self, q, age)
        state = core.state
        self.F_int, self.missed = state.F_int.copy(), state.missed
        if simplified and clock.is_parallel_tick(self.tick):
            self.parallel.post(self.tick, q[1:3])
        self._write(out.current_A.copy(), out.tau_Nm.copy(), q, state.qd.copy(),
                    out.x_xz.copy(), out.x0_xz.copy(), PHASES["impedance"], age, out.set_point,
                    core.six_dof_out.error_W.copy() if six else _NO_POSE_ERROR)

    def _note_read(self, core, packet) -> None:
        """Keep a compiled cycle's force read for the fault report, with why it was not
        used (the Python path's words)."""
        read, why = core.out.read, None
        if read == _READ_DECODE_FAULT:
            try:
                decode_packet(packet)
            except SensorFault as exc:
                self._loss_reason = str(exc)
        elif read == _READ_STALE:
            self._loss_reason = (f"sequence number {core.out.sequence} after "
                                 f"{core.state.last_sequence}")
        if read != _READ_FRESH:
            why = self._loss_reason
        self.packets.append((self.tick, packet, why))

    def _run_six_dof(self, interpolator: Interpolator, n_cycles: int, q_hold=None,
                     hold_pose_W=None) -> None:
        """The six-DOF law on all joints for ``n_cycles`` servo cycles: x0 (x, z) and v0 from
        ``interpolator``, y and the orientation held from ``hold_pose_W``, or else the tool
        pose at ``q_hold`` (default: the pose at the start of this call), plus the configured
        steps."""
        law, six = self._six_dof, self.config.six_dof
        y0, R0 = self.six_dof_target(q_hold, hold_pose_W)
        if self._admittance is not None:
            law = self._admittance
            if not self._admittance_live:   # its commanded pose starts at the arm's
                law.reset(self.hw.read_encoders())
                self._admittance_live = True
        if self.backend == "compiled":
            core = self._compiled(interpolator)
            if self._observer is None:          # the whole cycle compiled (Servo2.cycle6)
                core.six_dof.y0_m, core.six_dof.R0_W = y0, R0
                self._run_compiled(interpolator, n_cycles)
                return
            # the law compiled, the observer's part here
            law = (compiled.SixDofCore(core) if self._admittance is None
                   else compiled.AdmittanceCore(core, self._admittance))
        p0, v0_W = np.array([0.0, y0, 0.0]), np.zeros(6)
        limit = np.radians(six.max_orientation_error_deg)
        stop_mass = six.robustness.stop_mass_kg
        planar, impedance = self.planar, PHASES["impedance"]
        self.phase = "impedance"
        for _ in range(n_cycles):
            q, qd = self._measure()
            self._read_force(q)
            x0, v0 = interpolator.next()
            p0[0], p0[2] = x0
            v0_W[0], v0_W[2] = v0
            out = law.torque(q, qd, p0, R0, v0_W, self.F_int)
            check_six_dof(out, limit, stop_mass)
            tau = out.tau
            self._add_friction(q, qd, tau, out.gravity_Nm)
            self._send(tau, q, qd, planar.position(q[1:3]), x0, impedance, 0,
                       interpolator.set_point_index, out.error_W)

    def six_dof_target(self, q_hold=None, hold_pose_W=None) -> tuple[float, np.ndarray]:
        """The six-DOF law's held y (m) and orientation R0 (3 x 3, world) for
        :meth:`run_impedance`'s ``q_hold`` and ``hold_pose_W``, the configured steps added."""
        six = self.config.six_dof
        if hold_pose_W is not None:
            X_start = np.asarray(hold_pose_W, dtype=float)
            if X_start.shape != (4, 4) or not np.all(np.isfinite(X_start)):
                raise ConfigError(f"hold_pose_W must be a finite 4 x 4 pose, got shape "
                                  f"{X_start.shape}")
        else:
            X_start = self.model.fkine(self.hw.read_encoders() if q_hold is None
                                       else np.asarray(q_hold, dtype=float))
        y0 = float(X_start[1, 3]) + six.y_step_m
        return y0, rotation_matrix(six.rotation_step_W_rad) @ X_start[:3, :3]

    def tool_xz(self) -> np.ndarray:
        """Where the tool is now, (x, z): from the encoders through the 2-DOF kinematics, or,
        under the six-dof law, the six-joint kinematics."""
        q = self.hw.read_encoders()
        if self._six_dof is not None:
            return self.model.fkine(q)[[0, 2], 3]
        return self.planar.position(q[1:3])

    def stop(self, reason: str) -> None:
        """Stop the arm and record why (the history is flushed)."""
        self.hw.stop_arm(reason)
        self.history.event("stop", self._clock.time_s(self.tick), reason)
