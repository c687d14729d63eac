"""The Servo processor (IMPSER2): the loop driver over the cycle contract.

One cycle (:mod:`forcer.coordinator.state`: ``cycle(constants, state, inputs) -> outputs``)
reads the encoders and the force sensor, runs the force pipeline, computes the law's torques
with the newest coefficients and PD for the other joints, adds friction compensation and
checks every stop; the driver here feeds it: it reads the hardware, takes the Parallel
processor's coefficients and the set point, runs the cycle, sends the currents, logs, waits
for the interrupts and checks the stop request. The same driver runs the moves between poses
under joint PD (PFMAGE/TESTST) and impedance control under every law, on either backend: the
cycle is the Python reference (:class:`~forcer.coordinator.reference.ReferenceCycle`) or the
compiled core's (``forcer._core.Cycle``), chosen once when the servo is made.

Chunking is an option of the driver: on an arm whose devices are compiled
(``ArmInterface.compiled_arm``, the simulated arm) with the compiled cycle and, under the
simplified law, an in-process Parallel processor whose state a compiled loop may carry on,
the same per-cycle steps run in C++ for whole chunks of cycles (``forcer._core.run_chunk``,
cpp/coordinator/chunk.cpp) between the history's flushes, the progress ticks and the stop
request's checks; a cycle the chunk cannot close (a stop, a sensor timeout) is handed back
untouched and runs here, which raises the stop in its own words.

With ``law = "six-dof"`` the cycle runs the six-DOF law of :mod:`forcer.control.impedance6`
(or its admittance realisation) on all six joints (every term from the present state, no
Parallel processor): the set point is a full pose, x and z from the set-point table, y and
the orientation held from where impedance control starts. Its stops: the orientation error
above ``SixDofConfig.max_orientation_error_deg`` and the manipulability limit
(``SingularityRobustness.stop_mass_kg``).

Sample and hold: currents computed at tick k act until tick k + 1; coefficients computed from
q(k) are used from k + 1 on; F_int is held between force samples.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from forcer.backend import backend as choose_backend
from forcer.backend import compiled_core
from forcer.control.impedance import ImpedanceCoefficients, ImpedanceGains
from forcer.control.impedance6 import FORCE_TERMS as FORCE_TERMS_6
from forcer.control.impedance6 import TASK_FRAMES, Gains6, SingularityRobustness, rotation_matrix
from forcer.control.joint_pd import JointPD
from forcer.control.trajectory import Interpolator
from forcer.coordinator import state as contract
from forcer.coordinator.clock import Clock
from forcer.coordinator.compiled import PLANAR_FIELDS, compiled_cycle
from forcer.coordinator.history import Channel, History
from forcer.coordinator.parallel import InProcessParallel, ParallelProcessor
from forcer.coordinator.reference import ReferenceCycle
from forcer.coordinator.safety import (
    SafetyLimits,
    StopRequest,
    check_coefficient_age,
    check_finite,
    check_force_step,
    check_frozen_encoder,
    check_joint_range,
    check_loss_rate,
    check_missed_packets,
    check_saturated_current,
    check_singularity,
    frozen_encoder_thresholds,
)
from forcer.coordinator.state import Constants, Inputs, ParallelState, State, from_core, to_core
from forcer.errors import ConfigError, SafetyStop, SensorFault
from forcer.hardware.interface import ArmInterface
from forcer.model.puma560 import Puma560
from forcer.sensing.jr3 import COUNT_MAX, decode_packet
from forcer.sensing.pipeline import ForcePipeline

__all__ = [
    "ChunkCounts",
    "FRICTION_COMPENSATION",
    "HISTORY_CHANNELS",
    "LAWS",
    "PHASES",
    "ServoConfig",
    "ServoProcessor",
    "SixDofConfig",
    "check_six_dof",
    "servo_constants",
    "servo_history",
]

LAWS = contract.LAWS
REALISATIONS = contract.REALISATIONS  # of the six-DOF law (SixDofConfig.realisation)
FRICTION_COMPENSATION = contract.FRICTION_MODES
PHASES = {"move": 0, "impedance": 1}  # the history's phase: the cycle's mode
_JOINTS = tuple(str(j) for j in range(1, 7))
_WRENCH = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
MOVE, IMPEDANCE = contract.MODES.index("move"), contract.MODES.index("impedance")
NOT_FORCE_TICK, PACKET, HARDWARE_FAULT = range(3)
FRESH, DECODE_FAULT, STALE = (
    contract.READS.index(name) for name in ("fresh", "decode fault", "stale")
)

HISTORY_CHANNELS = [
    Channel("t", ("s",), "time of the servo tick"),
    Channel("phase", ("-",), "0 moving between poses (joint PD), 1 impedance control"),
    Channel("q", ("rad",) * 6, "joint angles as the encoders read them", _JOINTS),
    Channel("qd", ("rad/s",) * 6, "joint velocities from encoder differences (filtered)", _JOINTS),
    Channel("x_2dof", ("m", "m"), "tool (x, z) from the thesis's links 2-3 kinematics", ("x", "z")),
    Channel(
        "tip",
        ("m",) * 3,
        "tool tip (x, y, z) in world from all six joints",
        ("x", "y", "z"),
        derived_from="q",
    ),
    Channel("x0", ("m", "m"), "the virtual trajectory (set point) x0, (x, z) in world", ("x", "z")),
    Channel(
        "F_int",
        ("N", "N", "N", "N m", "N m", "N m"),
        "interface force: the wrench the tool applies to the environment, world axes, "
        "about the tool tip (held between sensor samples)",
        _WRENCH,
    ),
    Channel("tau", ("N m",) * 6, "joint torque commands", _JOINTS),
    Channel("current", ("A",) * 6, "motor current commands", _JOINTS),
    Channel("coefficient_age", ("servo periods",), "age of the impedance coefficients used"),
    Channel("set_point", ("-",), "set-point index, -1 while moving between poses"),
    Channel(
        "sensor_missed",
        ("reads",),
        "force reads in a row without a new sample (0: "
        "F_int is fresh; more: held from the last good sample)",
    ),
    Channel(
        "pose_error_W",
        ("m", "m", "m", "rad", "rad", "rad"),
        "six-dof law: pose error, x0 - x of the tool tip and the rotation vector "
        "log(R0 R^T), world axes; zero under the 2-DOF laws and between poses",
        ("x", "y", "z", "rx", "ry", "rz"),
    ),
]


def _packet_words(packet) -> np.ndarray:
    """A packet as the cycle takes it, 11 uint16 words; anything else is decoded here first,
    so a malformed one raises the SensorFault of a hardware fault."""
    if type(packet) is np.ndarray and packet.dtype == np.uint16 and packet.shape == (11,):
        return packet
    decode_packet(packet)
    return np.asarray(packet).astype(np.uint16)


FAULT_REPORT_CYCLES = 50  # servo cycles of every stage in a fault report


def servo_history(
    model: Puma560, clock: Clock, folder, flush_s: float = 1.0, meta: dict | None = None
) -> History:
    """The Servo processor's history: HISTORY_CHANNELS, flushed every ``flush_s`` of servo
    time, the tool tip derived from q at flush time."""
    return History(
        HISTORY_CHANNELS,
        folder,
        clock.servo_cycles(flush_s),
        derive={"tip": model.tool_tip_positions},
        meta={"servo_period_s": clock.servo_period_s, **(meta or {})},
    )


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
    robustness: SingularityRobustness
    max_orientation_error_deg: float
    realisation: str
    integral_time_s: float
    y_step_m: float = 0.0
    rotation_step_W_rad: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.realisation not in REALISATIONS:
            raise ConfigError(
                f"six-dof realisation {self.realisation!r} is not allowed; "
                f"allowed: {', '.join(REALISATIONS)}"
            )
        if not (math.isfinite(self.integral_time_s) and self.integral_time_s > 0):
            raise ConfigError(
                f"six-dof integral_time_s must be > 0 and finite, got {self.integral_time_s!r}"
            )
        if not 0 < self.max_orientation_error_deg <= 180:
            raise ConfigError(
                f"six-dof max_orientation_error_deg must be in (0, 180], got "
                f"{self.max_orientation_error_deg!r}"
            )
        step = np.asarray(self.rotation_step_W_rad, dtype=float)
        if (
            step.shape != (3,)
            or not np.all(np.isfinite(step))
            or not np.linalg.norm(step) < np.radians(self.max_orientation_error_deg)
        ):
            raise ConfigError(
                f"six-dof rotation_step_W_rad must be 3 finite values with a norm "
                f"below max_orientation_error_deg "
                f"({self.max_orientation_error_deg:g} deg), got "
                f"{self.rotation_step_W_rad!r}"
            )
        if not (math.isfinite(self.y_step_m) and abs(self.y_step_m) <= 0.5):
            raise ConfigError(f"six-dof y_step_m must be in [-0.5, 0.5] m, got {self.y_step_m!r}")


def check_six_dof(output, max_orientation_error_rad: float, stop_mass_kg: float | None) -> None:
    """Stop on an orientation error over the limit, or past the manipulability limit (the
    largest effective Cartesian mass over ``stop_mass_kg``: a singularity)."""
    angle = float(np.linalg.norm(output.error_W[3:]))
    if not angle <= max_orientation_error_rad:
        raise SafetyStop(
            f"orientation error {np.degrees(angle):.2f} deg is over the limit "
            f"{np.degrees(max_orientation_error_rad):.2f} deg"
        )
    if stop_mass_kg is not None and not output.effective_mass_kg <= stop_mass_kg:
        raise SafetyStop(
            f"manipulability limit: the largest effective Cartesian mass "
            f"{output.effective_mass_kg:.4g} kg is over {stop_mass_kg:g} kg (a "
            "singularity: the wrist at q5 = 0, the arm stretched, or the wrist "
            "centre on the waist axis)"
        )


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
            raise ConfigError(
                "servo six_dof settings are needed with law 'six-dof' and allowed "
                f"only with it (law {self.law!r})"
            )
        terms = impedance6.FORCE_TERMS if six else impedance.FORCE_TERMS
        for name, allowed in (
            ("law", LAWS),
            ("force_term", terms),
            ("friction_compensation", FRICTION_COMPENSATION),
        ):
            if getattr(self, name) not in allowed:
                raise ConfigError(
                    f"servo {name} {getattr(self, name)!r} is not allowed; "
                    f"allowed: {', '.join(allowed)}"
                )
        if self.velocity_term and self.law != "simplified":
            raise ConfigError(
                f"servo velocity_term is for the simplified law; the {self.law} "
                "law has the commanded-velocity term always"
            )
        if self.velocity_filter_Hz is not None and not self.velocity_filter_Hz > 0:
            raise ConfigError(
                f"servo velocity_filter_Hz must be > 0 or None, got {self.velocity_filter_Hz!r}"
            )


def servo_constants(
    model: Puma560, planar, config: ServoConfig, pipeline: ForcePipeline
) -> Constants:
    """The cycle's constants for a servo on ``model`` (the controller's) with ``config`` and
    ``pipeline`` as calibrated now: every number the cycle uses, in its units."""
    clock, safety, six = config.clock, config.safety, config.six_dof
    if not 1 <= safety.loss_window <= contract.MAX_LOSS_WINDOW:
        raise ConfigError(
            f"safety loss_window must be in 1..{contract.MAX_LOSS_WINDOW}, got "
            f"{safety.loss_window!r}"
        )
    friction, motors = model.friction_model, model.motors
    f = config.velocity_filter_Hz
    force_step, moment_step = safety.max_force_step
    calibration = pipeline.calibration
    values = dict(
        law=LAWS.index(config.law),
        force_term=FORCE_TERMS_6.index(config.force_term),
        velocity_term=config.velocity_term,
        kp_Nm_per_rad=config.joint_pd.kp,
        kv_Nm_s_per_rad=config.joint_pd.kv,
        move_kp_Nm_per_rad=config.move_pd.kp,
        move_kv_Nm_s_per_rad=config.move_pd.kv,
        servo_period_s=clock.servo_period_s,
        velocity_alpha=(
            -1.0 if f is None else 1.0 - float(np.exp(-2 * np.pi * f * clock.servo_period_s))
        ),
        friction=FRICTION_COMPENSATION.index(config.friction_compensation),
        viscous_Nm_s_per_rad=friction.viscous_Nm_s_per_rad,
        coulomb_positive_Nm=friction.coulomb_positive_Nm,
        coulomb_negative_Nm=friction.coulomb_negative_Nm,
        static_positive_Nm=friction.static_positive_Nm,
        static_negative_Nm=friction.static_negative_Nm,
        gravity_error_Nm=np.broadcast_to(np.asarray(model.gravity_error_Nm, float), (6,)),
        observer_gain_per_s=config.observer_gain_per_s,
        observer_limit_Nm=2.0 * friction.breakaway_Nm + model.gravity_error_Nm,
        gear_times_Km_Nm_per_A=motors.gear_ratio * motors.torque_constant_Nm_per_A,
        current_limit_A=motors.current_limit_A,
        joint_limits_rad=model.joint_limits_rad,
        max_joint_rate_rad_s=safety.max_joint_rate_rad_s,
        singularity_margin_rad=math.radians(safety.singularity_margin_deg),
        max_missed_packets=safety.max_missed_packets,
        loss_window=safety.loss_window,
        loss_allowed=int(safety.max_loss_fraction * safety.loss_window),
        force_step_counts=np.array(
            [force_step * (COUNT_MAX + 1)] * 3 + [moment_step * (COUNT_MAX + 1)] * 3
        ),
        # lock-step coefficients are always exactly one Parallel period old; two late
        # answers are ridden through on older ones
        max_coefficient_age=(
            safety.max_coefficient_age
            if safety.max_coefficient_age is not None
            else 3 * clock.parallel_servo_periods
        ),
        max_saturated_cycles=clock.servo_cycles(safety.max_saturated_s),
        # frozen encoders: checked every 50 ms against the readings at the last check
        frozen_every=max(1, clock.servo_cycles(0.05)),
        frozen_window_s=safety.frozen_encoder_s,
        frozen_torque_limit_Nm=np.array(frozen_encoder_thresholds(friction, motors)),
        count_size=pipeline.spec.count_size,
        calibration_So_S=calibration.constants_So_S,
        force_limits=pipeline.limits,
        joint_offsets_rad=calibration.joint_offsets_rad,
        sensor_to_tip_m=pipeline.sensor_to_tip_m,
        sensed_mass_kg=calibration.sensed_mass_kg,
        gravity_m_s2=pipeline.gravity_m_s2,
        sensed_cg_Tt_S=calibration.sensed_cg_Tt_S,
        deadband=pipeline.deadband is not None,
    )
    if pipeline.deadband is not None:
        values["deadband_N"], values["deadband_Nm"] = pipeline.deadband
    if six is None:
        gains = config.gains
        values.update(K_N_per_m=gains.K, B_N_s_per_m=gains.B, M_kg=gains.M)
    else:
        gains6, robustness = six.gains, six.robustness
        values.update(
            six_dof_K=gains6.K,
            six_dof_B=gains6.B,
            six_dof_M=gains6.M,
            task_frame=TASK_FRAMES.index(gains6.task_frame),
            length_scale_m=robustness.length_scale_m,
            damping_mass_kg=robustness.damping_mass_kg,
            stop_mass_kg=(math.inf if robustness.stop_mass_kg is None else robustness.stop_mass_kg),
            max_orientation_error_rad=math.radians(six.max_orientation_error_deg),
            realisation=REALISATIONS.index(six.realisation),
            integral_time_s=six.integral_time_s,
            integral_bound_Nm=friction.breakaway_Nm,
        )
        if gains6.R_WF is not None:
            values["R_WF"] = gains6.R_WF
    return Constants(**values)


@dataclass
class ChunkCounts:
    """What the driver's chunked option did so far: servo cycles run in C++, cycles it
    handed back to the per-cycle path, heap allocations made inside the chunks."""

    cycles: int = 0
    yields: int = 0
    allocations: int = 0


_RING = 64  # force reads kept per chunk (the fault report keeps 50)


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
        progress: called with the simulated time (s) about every 1 s of it.
        backend: "compiled" or "python" (default: as :func:`forcer.backend.backend` decides,
            from ``FORCER_BACKEND``): the cycle of the compiled core or the Python reference,
            for every law, mode and friction compensation.

    Attributes:
        state: the cycle's state (:class:`~forcer.coordinator.state.State`, or its compiled
            twin on the compiled backend: the same fields; assign a whole field to change it).
        constants: the cycle's constants (:class:`~forcer.coordinator.state.Constants`), made
            again when the pipeline's calibration is replaced.
        chunked: whether the driver may run chunks of cycles in C++ (the default; False:
            every cycle from here).
        chunk_counts: what the chunked option did (:class:`ChunkCounts`).
    """

    def __init__(
        self,
        hardware: ArmInterface,
        model: Puma560,
        pipeline: ForcePipeline,
        parallel: ParallelProcessor,
        config: ServoConfig,
        history: History,
        stop_request: StopRequest | None = None,
        progress=None,
        backend: str | None = None,
    ) -> None:
        if hardware.interrupt_period_us != config.clock.interrupt_us:
            raise ConfigError(
                f"the hardware interrupts every {hardware.interrupt_period_us} us, "
                f"the clock expects {config.clock.interrupt_us} us"
            )
        self.hw, self.model, self.pipeline, self.parallel = hardware, model, pipeline, parallel
        self.config, self.history = config, history
        self.stop_request = stop_request if stop_request is not None else StopRequest()
        self.progress = progress
        self.planar = model.planar(config.safety.singularity_margin_deg)
        self._clock = clock = config.clock
        self._interrupts = clock.interrupts_per_servo
        self._progress_every = clock.servo_cycles(1.0)
        self._simplified = config.law == "simplified"
        self._loss_reason = ""
        # the last force reads: (servo tick, packet words or None, why it was not used or None)
        self.packets: deque[tuple[int, np.ndarray | None, str | None]] = deque(
            maxlen=FAULT_REPORT_CYCLES
        )
        self.phase = "move"
        self.chunked = True
        self.chunk_counts = ChunkCounts()
        self._chunk_settings = None  # made on the first chunk
        # the Parallel processor's last coefficients and their 14 numbers
        self._given: tuple[ImpedanceCoefficients, np.ndarray] | None = None
        self.constants = servo_constants(model, self.planar, config, pipeline)
        self._calibration = pipeline.calibration
        q0 = hardware.read_encoders()
        self._backend: str
        self.state = State(q_prev=q0.copy(), frozen_q=q0.copy())
        self.backend = backend

    # -- the backend and the state ----------------------------------------------------------
    @property
    def backend(self) -> str:
        return self._backend

    @backend.setter
    def backend(self, asked: str | None) -> None:
        """Choose the backend ("compiled", "python" or None: :func:`forcer.backend.backend`);
        the state carries over."""
        name = choose_backend(asked)
        state = self.state if isinstance(self.state, State) else from_core(self.state, State)
        self._backend = name
        if name == "compiled":
            core = compiled_core()
            self._core = core
            self.cycle = compiled_cycle(core, self.model, self.planar)
            self.state = to_core(state, core)
            self._inputs = core.Inputs()
            self._cycle_constants = to_core(self.constants, core)
        else:
            self._core = None
            self.cycle = ReferenceCycle(self.model, self.planar)
            self.state = state
            self._inputs = Inputs()
            self._cycle_constants = self.constants

    def _refresh_constants(self) -> None:
        """The constants made again when the pipeline's calibration was replaced."""
        if self.pipeline.calibration is not self._calibration:
            self.constants = servo_constants(self.model, self.planar, self.config, self.pipeline)
            self._calibration = self.pipeline.calibration
            self._cycle_constants = (
                self.constants if self._core is None else to_core(self.constants, self._core)
            )

    @property
    def tick(self) -> int:
        """The servo tick."""
        return self.state.tick

    @property
    def q_prev(self) -> np.ndarray:
        """The last encoder reading (rad)."""
        return np.array(self.state.q_prev)

    @property
    def F_int(self) -> np.ndarray:
        """The interface wrench now (held between samples; world axes about the tool tip)."""
        return np.array(self.state.F_int)

    @property
    def readings(self) -> int:
        """New force samples so far."""
        return self.state.readings

    @property
    def last_counts(self) -> list | None:
        """The newest sample's counts (6 ints), None before the first."""
        state = self.state
        return [int(v) for v in state.last_counts] if state.has_last_counts else None

    # -- the modes --------------------------------------------------------------------------
    def move_to(self, q_target, duration_s: float, settle_s: float = 0.5) -> None:
        """Joint PD with gravity compensation along a smooth joint-space ramp to q_target
        (the PFMAGE/TESTST moves), then hold for ``settle_s``."""
        self.phase = "move"
        self._refresh_constants()
        inputs = self._inputs
        inputs.mode = MOVE
        q_start = self.hw.read_encoders()
        q_target = np.asarray(q_target, dtype=float)
        clock = self.config.clock
        n_move = max(1, clock.servo_cycles(duration_s))
        n_total = clock.move_cycles(duration_s, settle_s)
        for i in range(n_total):
            s = min(1.0, (i + 1) / n_move)
            inputs.q_ref_rad = q_start + s * s * (3 - 2 * s) * (q_target - q_start)
            self._one_cycle(inputs)

    def collect_counts(self, n_samples: int) -> np.ndarray:
        """Hold still under joint PD and return the next ``n_samples`` sensor readings (counts)
        (for calibration)."""
        self.phase = "calibration"
        self._refresh_constants()
        inputs = self._inputs
        inputs.mode = MOVE
        inputs.q_ref_rad = self.hw.read_encoders()
        samples: list[list] = []
        while len(samples) < n_samples:
            before = self.state.readings
            self._one_cycle(inputs)
            if self.state.readings > before:
                counts = self.last_counts
                assert counts is not None  # a reading came this cycle
                samples.append(counts)
        return np.array(samples)

    def run_impedance(
        self, interpolator: Interpolator, n_cycles: int, q_hold=None, hold_pose_W=None
    ) -> None:
        """The impedance law for ``n_cycles`` servo cycles, with the set points from
        ``interpolator``: on joints 2-3 with PD on 1, 4, 5, 6 under the 2-DOF laws, on all six
        under the six-DOF law. ``q_hold``: the pose the joints outside the law hold (default:
        where they are now); under the six-DOF law, the pose whose y and orientation are held,
        so a task that runs the law in chunks keeps one target. ``hold_pose_W`` (six-DOF law
        only): that target given directly, a 4 x 4 tool pose in world whose y and
        orientation are held (it overrides ``q_hold``)."""
        self._refresh_constants()
        inputs = self._inputs
        inputs.mode = IMPEDANCE
        if self.config.six_dof is not None:
            inputs.y0_m, inputs.R0_W = self.six_dof_target(q_hold, hold_pose_W)
            inputs.q_ref_rad = np.zeros(6)  # no PD joints under the six-DOF law
        else:
            if hold_pose_W is not None:
                raise ConfigError("hold_pose_W is for the six-dof law only")
            q_now = self.hw.read_encoders()
            inputs.q_ref_rad = q_now.copy() if q_hold is None else np.asarray(q_hold, float)
            if self._simplified:
                self.parallel.prime(self.tick, q_now[1:3])
        self.phase = "impedance"
        done = 0
        while done < n_cycles:
            if self._chunkable():
                done += self._run_chunks(inputs, interpolator, n_cycles - done)
                if done == n_cycles:
                    break
            inputs.x0_xz, inputs.v0_xz = interpolator.next()
            self._one_cycle(inputs, interpolator.set_point_index)
            done += 1

    def six_dof_target(self, q_hold=None, hold_pose_W=None) -> tuple[float, np.ndarray]:
        """The six-DOF law's held y (m) and orientation R0 (3 x 3, world) for
        :meth:`run_impedance`'s ``q_hold`` and ``hold_pose_W``, the configured steps added."""
        six = self.config.six_dof
        if six is None:
            raise ConfigError(
                f"six_dof_target is for the six-dof law, not the {self.config.law} law"
            )
        if hold_pose_W is not None:
            X_start = np.asarray(hold_pose_W, dtype=float)
            if X_start.shape != (4, 4) or not np.all(np.isfinite(X_start)):
                raise ConfigError(
                    f"hold_pose_W must be a finite 4 x 4 pose, got shape {X_start.shape}"
                )
        else:
            X_start = self.model.fkine(
                self.hw.read_encoders() if q_hold is None else np.asarray(q_hold, dtype=float)
            )
        y0 = float(X_start[1, 3]) + six.y_step_m
        return y0, rotation_matrix(six.rotation_step_W_rad) @ X_start[:3, :3]

    def tool_xz(self) -> np.ndarray:
        """Where the tool is now, (x, z): from the encoders through the 2-DOF kinematics, or,
        under the six-dof law, the six-joint kinematics."""
        q = self.hw.read_encoders()
        if self.config.six_dof is not None:
            return self.model.fkine(q)[[0, 2], 3]
        return self.planar.position(q[1:3])

    def stop(self, reason: str) -> None:
        """Stop the arm and record why (the history is flushed)."""
        self.hw.stop_arm(reason)
        self.history.event("stop", self._clock.time_s(self.tick), reason)

    def fault_report(self, reason: str) -> dict:
        """What a stop leaves beside the history (as libfranka's error report): the reason,
        the phase, and the last FAULT_REPORT_CYCLES servo cycles of every pipeline stage
        (the raw sensor packets, the wrench, set point, torques and currents)."""
        rows = slice(-FAULT_REPORT_CYCLES, None)
        cycles = {name: self.history.array(name, rows).tolist() for name in self.history.channels}
        return {
            "reason": reason,
            "phase": self.phase,
            "time_s": self._clock.time_s(self.tick),
            "servo_tick": self.tick,
            "faults": [f.as_dict() for f in getattr(self.hw, "faults", ())],
            "cycles": cycles,
            "packets": [
                {
                    "servo_tick": tick,
                    "words": None if packet is None else np.asarray(packet).tolist(),
                    "not_used_because": why,
                }
                for tick, packet, why in self.packets
            ],
        }

    # -- one cycle --------------------------------------------------------------------------
    def _one_cycle(self, inputs, set_point: int = -1) -> None:
        """One servo cycle: the hardware's readings (and, under the simplified law, the
        Parallel processor's coefficients) into the cycle, its command sent, logged, the
        interrupts waited for; a stop the cycle found raised in its words."""
        state, clock, hw = self.state, self._clock, self.hw
        tick = state.tick
        inputs.q_rad = q = hw.read_encoders()
        packet, inputs.packet_in = None, NOT_FORCE_TICK
        if clock.is_force_tick(tick):
            try:
                packet = hw.read_force_packet()
                inputs.packet, inputs.packet_in = _packet_words(packet), PACKET
            except SensorFault as exc:  # a timeout or a malformed packet
                inputs.packet_in, self._loss_reason = HARDWARE_FAULT, str(exc)
        coefficients = self._simplified and inputs.mode == IMPEDANCE
        if coefficients:
            given, age = self.parallel.coefficients(tick)
            if self._given is None or given is not self._given[0]:
                self._given = given, given.as_vector()
            inputs.coefficients, inputs.coefficient_age = self._given[1], age
        else:
            inputs.coefficient_age = 0
        out = self.cycle(self._cycle_constants, state, inputs)
        if inputs.packet_in != NOT_FORCE_TICK:
            self._note_read(out, packet)
        if out.status:
            self._raise_stop(out, inputs)
        if coefficients and clock.is_parallel_tick(tick):
            self.parallel.post(tick, q[1:3])
        hw.write_currents(out.current_A)
        self.history.append(
            clock.time_s(tick),
            inputs.mode,
            q,
            state.qd,
            out.x_xz,
            out.x0_xz,
            state.F_int,
            out.tau_Nm,
            out.current_A,
            inputs.coefficient_age,
            set_point,
            state.missed,
            out.error_W,
        )
        for _ in range(self._interrupts):
            hw.wait_for_interrupt()
        state.tick = tick + 1
        if self.progress is not None and (tick + 1) % self._progress_every == 0:
            self.progress(clock.time_s(tick + 1))
        self.stop_request.check()

    def _note_read(self, out, packet) -> None:
        """Keep this tick's force read for the fault report, with why it was not used."""
        read, why = out.read, None
        if read == DECODE_FAULT:
            try:
                decode_packet(packet)
            except SensorFault as exc:
                self._loss_reason = str(exc)
        elif read == STALE:
            self._loss_reason = f"sequence number {out.sequence} after {self.state.last_sequence}"
        if read != FRESH:
            why = self._loss_reason
        self.packets.append((self.tick, packet, why))

    def _raise_stop(self, out, inputs) -> None:
        """Raise the SafetyStop of the condition the cycle stopped on (``out.status``),
        through the check of it (the values the cycle left); SafetyStop saying the backends
        disagree if that check finds nothing."""
        state, c = self.state, self.constants
        config, safety, q = self.config, self.config.safety, np.asarray(inputs.q_rad)
        name = contract.STATUS[out.status]
        if name == "joint range":
            check_joint_range(
                q,
                c.joint_limits_rad.tolist(),
                np.asarray(state.q_prev),
                c.servo_period_s,
                c.max_joint_rate_rad_s,
            )
        elif name == "singularity":
            check_singularity(self.planar, q[1:3], safety.singularity_margin_deg)
        elif name == "loss rate":
            check_loss_rate(state.lost_count, safety.loss_window, safety, self._loss_reason)
        elif name == "missed packets":
            check_missed_packets(state.missed, safety, self._loss_reason)
        elif name == "MAXFOR":
            saturated = np.array([(out.saturation_bits >> i) & 1 for i in range(6)], dtype=bool)
            self.pipeline.interface_force_staged(out.counts, q, saturated)
        elif name == "force step":
            last_counts = self.last_counts
            assert last_counts is not None  # the step is from the last sample's counts
            check_force_step(
                [int(v) for v in out.counts],
                last_counts,
                c.force_step_counts.tolist(),
                c.count_size,
            )
        elif name == "coefficient age":
            check_coefficient_age(inputs.coefficient_age, c.max_coefficient_age)
        elif name == "non-finite torque":
            check_finite("joint torques", out.tau_Nm)
        elif name == "non-finite current":
            check_finite("motor currents", out.current_A)
        elif name == "saturated current":
            check_saturated_current([int(v) for v in state.saturated], c.max_saturated_cycles)
        elif name in ("orientation error", "manipulability"):
            six = config.six_dof
            assert six is not None  # the six-DOF law's stops
            check_six_dof(
                out, np.radians(six.max_orientation_error_deg), six.robustness.stop_mass_kg
            )
        elif name == "frozen encoder":
            net = (
                np.asarray(out.tau_Nm)
                - self.model.dynamics.gravity(q)
                - self.model.jacobian(q).T @ np.asarray(state.F_int)
            )
            check_frozen_encoder(
                q == np.asarray(state.frozen_q),
                net,
                state.frozen_count,
                c.frozen_every,
                c.servo_period_s,
                c.frozen_window_s,
                c.frozen_torque_limit_Nm,
            )
        raise SafetyStop(
            f"the servo cycle stopped on '{name}' where the Python check of it "
            f"does not (law {config.law}, servo tick {self.tick}): the backends "
            "disagree"
        )

    # -- the chunked option -----------------------------------------------------------------
    def _chunkable(self) -> bool:
        """Whether the next cycles may run in C++: chunking on, the compiled cycle, an arm
        whose devices are compiled and running, and under the simplified law a Parallel
        processor whose state a compiled loop may carry on, on this servo's links 2-3."""
        if not self.chunked or self._core is None or self.hw.stopped is not None:
            return False
        if self.hw.compiled_arm() is None:
            return False
        if self._simplified:
            parallel = self.parallel
            # only the in-process processor has a state a compiled loop carries on
            if (
                not isinstance(parallel, InProcessParallel)
                or parallel.loop_state() is None
                or any(
                    getattr(parallel.planar, name) != getattr(self.planar, name)
                    for name in PLANAR_FIELDS
                )
            ):
                return False
        return True

    def _chunk_of(self, core):
        """The chunk's settings (the clock's rates, the history's columns, the Parallel
        processor's constants), made once."""
        if self._chunk_settings is not None:
            return self._chunk_settings
        clock, history = self._clock, self.history
        ch = core.Chunk()
        ch.servo_us = clock.servo_us
        ch.interrupts_per_servo = clock.interrupts_per_servo
        ch.parallel_every = clock.parallel_servo_periods
        ch.force_every = clock.force_servo_periods
        ch.progress_every = self._progress_every
        if self._simplified:
            p, parallel = ch.parallel, self.parallel
            p.M_kg, p.B_N_s_per_m = parallel.gains.M, parallel.gains.B
            p.force_term = FORCE_TERMS_6.index(parallel.force_term)
            p.singularity_margin_rad = parallel.planar.singularity_margin_rad
        columns = ch.columns
        for name, column in (
            ("t", "t"),
            ("phase", "phase"),
            ("q", "q"),
            ("qd", "qd"),
            ("x_2dof", "x_2dof"),
            ("x0", "x0"),
            ("F_int", "F_int"),
            ("tau", "tau"),
            ("current", "current"),
            ("coefficient_age", "age"),
            ("set_point", "set_point"),
            ("sensor_missed", "missed"),
            ("pose_error_W", "pose_error"),
        ):
            setattr(columns, column, history.column(name))
        columns.width = history.width
        # the tool tip, derived from q, filled in C++ as the history's flush would fill it
        derives = (
            history.derived_channels() == ["tip"]
            and history.derive_function("tip") == self.model.tool_tip_positions
        )
        if derives:
            columns.tip = history.column("tip")
            p = self.model.parameters
            ch.dh.a_m, ch.dh.d_m, ch.dh.alpha_rad = p.a_m, p.d_m, p.alpha_rad
            ch.dh.tool_length_m = self.model.tool_length_m
        self._chunk_settings = (
            ch,
            derives,
            np.zeros(_RING, dtype=np.int64),
            np.zeros((_RING, 11), dtype=np.uint16),
        )
        return self._chunk_settings

    def _run_chunks(self, inputs, interpolator: Interpolator, n_cycles: int) -> int:
        """Up to ``n_cycles`` impedance cycles in C++, a chunk at a time (to the next history
        flush or progress tick); returns how many ran (fewer: the next one is for the
        per-cycle path). The Parallel processor's state is carried into the loop and back."""
        core, history, counts = self._core, self.history, self.chunk_counts
        ch, derives, ring_ticks, ring_words = self._chunk_of(core)
        arm = self.hw.compiled_arm()
        assert arm is not None  # _chunkable saw it
        processor = self.parallel if self._simplified else None
        assert processor is None or isinstance(processor, InProcessParallel)  # _chunkable saw it
        parallel = (
            core.ParallelState() if processor is None else to_core(processor.loop_state(), core)
        )
        state, every = self.state, self._progress_every
        done, end, interrupt_end = 0, "done", 0
        try:
            while done < n_cycles:
                rows, fill = history.rows_buffer()
                k = min(n_cycles - done, len(rows) - fill, every - state.tick % every)
                x0, v0, set_point = interpolator.block(k)
                cycles, written, code, interrupt_end, reads, allocations = core.run_chunk(
                    self.cycle,
                    self._cycle_constants,
                    state,
                    inputs,
                    parallel,
                    ch,
                    arm.device,
                    k,
                    rows,
                    fill,
                    x0,
                    v0,
                    set_point,
                    ring_ticks,
                    ring_words,
                )
                interpolator.advance(cycles)
                counts.allocations += allocations
                counts.cycles += cycles
                done += cycles
                self._note_chunk_reads(reads, ring_ticks, ring_words)
                history.wrote(written, derives)
                end = core.CHUNK_ENDS[code]  # cpp/coordinator/cycle.hpp's ChunkEnd
                if end == "interrupted":
                    break
                if end == "yield":
                    counts.yields += 1
                    break
                if self.progress is not None and state.tick % every == 0:
                    self.progress(self._clock.time_s(state.tick))
                self.stop_request.check()
        finally:
            if processor is not None:
                processor.load_loop_state(from_core(parallel, ParallelState))
        if end == "interrupted":  # the arm raises it, in its words
            arm.raise_end(interrupt_end)
            raise SafetyStop(
                f"the compiled loop stopped inside an interrupt ({interrupt_end}) "
                "where the arm does not: the backends disagree"
            )
        return done

    def _note_chunk_reads(self, reads: int, ring_ticks, ring_words) -> None:
        """A chunk's last force reads into the fault report's ring (all fresh)."""
        first = max(0, reads - min(_RING, FAULT_REPORT_CYCLES))
        if first == reads:
            return
        ticks, words = ring_ticks.tolist(), ring_words.copy()
        for i in range(first, reads):
            k = i % _RING
            self.packets.append((ticks[k], words[k], None))
