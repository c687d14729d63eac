"""The servo as a system with explicit state, and its cycle contract.

:class:`Constants` (frozen: what a run, or a call of the servo, fixes), :class:`State` (what a
cycle changes), :class:`Inputs` (what one cycle reads) and :class:`Outputs` (what it gives:
the command to send, what is logged, the stop it found) mirror the C++ structs of
cpp/coordinator/state.hpp field for field, in the same order (tests/unit/test_architecture.py
compares the lists through the binding), so a value of either language converts to the other
by its field names (:func:`to_core`, :func:`from_core`) and nothing copies another object's
private attributes.

The contract: ``cycle(constants, state, inputs) -> outputs``, one servo cycle, advancing
``state`` in place. Two implementations, each made once with the controller's model (the
rigid-body model and the links 2-3 closed forms of its parameter set): the Python reference
:class:`forcer.coordinator.reference.ReferenceCycle` and the compiled
``forcer._core.Cycle``. ``outputs.status`` is OK or the stop the cycle found (:data:`STATUS`),
at the point of the cycle where the check stands; a stopped cycle sends nothing.

Codes: the law, force term, friction compensation, task frame, realisation and mode are held
as small integers (their names: :data:`LAWS`, ...). Units are in the names where they are not
SI base units; frames as in the rest of Forcer (W world, S sensor, So its centre, Tt the tool
tip).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

__all__ = [
    "Constants",
    "FORCE_TERMS",
    "FRICTION_MODES",
    "Inputs",
    "LAWS",
    "MAX_LOSS_WINDOW",
    "MODES",
    "Outputs",
    "PACKET_IN",
    "ParallelState",
    "READS",
    "REALISATIONS",
    "STATUS",
    "State",
    "TASK_FRAMES",
    "from_core",
    "to_core",
]

LAWS = ("simplified", "full", "six-dof")
FORCE_TERMS = ("hogan", "thesis", "positive", "passive", "stiffness")
FRICTION_MODES = ("none", "coulomb-viscous", "stiction", "observer")
TASK_FRAMES = ("world", "tool", "fixed")
REALISATIONS = ("torque", "admittance")
MODES = ("move", "impedance")
PACKET_IN = ("not a force tick", "packet", "hardware fault")
READS = ("no read", "fresh", "fault", "decode fault", "stale")
STATUS = (
    "ok",
    "joint range",
    "singularity",
    "loss rate",
    "missed packets",
    "MAXFOR",
    "force step",
    "coefficient age",
    "non-finite torque",
    "non-finite current",
    "saturated current",
    "orientation error",
    "manipulability",
    "frozen encoder",
)
MAX_LOSS_WINDOW = 256


def _zeros(*shape, dtype=float):
    return field(default_factory=lambda: np.zeros(shape, dtype=dtype))


def _ones(*shape):
    return field(default_factory=lambda: np.ones(shape))


def _eye():
    return field(default_factory=lambda: np.eye(3))


@dataclass(frozen=True)
class Constants:
    """What the servo cycle does not change (see cpp/coordinator/state.hpp for each field)."""

    # the law (ServoConfig)
    law: int = 0
    force_term: int = 0
    velocity_term: bool = False
    K_N_per_m: np.ndarray = _zeros(2)
    B_N_s_per_m: np.ndarray = _zeros(2)
    M_kg: np.ndarray = _ones(2)
    # joint PD of the joints outside the 2-DOF law and of the admittance's joint loop
    kp_Nm_per_rad: np.ndarray = _zeros(6)
    kv_Nm_s_per_rad: np.ndarray = _zeros(6)
    # joint PD of the moves between poses
    move_kp_Nm_per_rad: np.ndarray = _zeros(6)
    move_kv_Nm_s_per_rad: np.ndarray = _zeros(6)
    # the six-DOF law: K, B, M per task-frame axis (x, y, z in N/m, N s/m, kg; rx, ry, rz in
    # N m/rad, N m s/rad, kg m^2), the frame, the DLS schedule and the realisation
    six_dof_K: np.ndarray = _zeros(6)
    six_dof_B: np.ndarray = _zeros(6)
    six_dof_M: np.ndarray = _ones(6)
    task_frame: int = 0
    R_WF: np.ndarray = _eye()
    length_scale_m: float = 0.35
    damping_mass_kg: float = 500.0
    stop_mass_kg: float = math.inf
    max_orientation_error_rad: float = math.pi
    realisation: int = 0
    integral_time_s: float = 0.1
    integral_bound_Nm: np.ndarray = _zeros(6)
    # the joint velocity estimate: first-order filter gain, or raw differences (< 0)
    servo_period_s: float = 0.001
    velocity_alpha: float = -1.0
    # friction compensation (forcer.control.joint_pd, forcer.control.observer)
    friction: int = 0
    velocity_deadband_rad_s: float = 0.002
    viscous_Nm_s_per_rad: np.ndarray = _zeros(6)
    coulomb_positive_Nm: np.ndarray = _zeros(6)
    coulomb_negative_Nm: np.ndarray = _zeros(6)
    static_positive_Nm: np.ndarray = _zeros(6)
    static_negative_Nm: np.ndarray = _zeros(6)
    gravity_error_Nm: np.ndarray = _zeros(6)
    observer_gain_per_s: float = 50.0
    observer_limit_Nm: np.ndarray = _zeros(6)
    # the motors: joint torque = G Km current
    gear_times_Km_Nm_per_A: np.ndarray = _ones(6)
    current_limit_A: np.ndarray = _zeros(6)
    # safety (SafetyLimits, in the cycle's units)
    joint_limits_rad: np.ndarray = _zeros(6, 2)
    max_joint_rate_rad_s: float = 10.0
    singularity_margin_rad: float = 0.0
    max_missed_packets: int = 2
    loss_window: int = 20
    loss_allowed: int = 5
    force_step_counts: np.ndarray = _zeros(6)
    max_coefficient_age: int = 3
    max_saturated_cycles: int = 500
    frozen_every: int = 50
    frozen_window_s: float = 0.3
    frozen_torque_limit_Nm: np.ndarray = _zeros(6)
    # the force pipeline (ForcePipeline with its calibration, eq. 3.36-3.60)
    count_size: np.ndarray = _ones(6)
    calibration_So_S: np.ndarray = _zeros(6)
    force_limits: np.ndarray = _zeros(6)
    joint_offsets_rad: np.ndarray = _zeros(6)
    sensor_to_tip_m: float = 0.0
    sensed_mass_kg: float = 0.0
    gravity_m_s2: float = 9.81
    sensed_cg_Tt_S: np.ndarray = _zeros(3)
    deadband: bool = False
    deadband_N: float = 0.0
    deadband_Nm: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):  # frozen: no array is changed in place either
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                value = np.array(value, dtype=float)
                value.setflags(write=False)
                object.__setattr__(self, f.name, value)


@dataclass
class State:
    """What the servo cycle changes (see cpp/coordinator/state.hpp for each field)."""

    tick: int = 0  # the servo tick (the driver advances it)
    q_prev: np.ndarray = _zeros(6)  # the last encoder reading
    qd: np.ndarray = _zeros(6)  # the filtered joint velocities
    F_int: np.ndarray = _zeros(6)  # the interface wrench, held between samples
    missed: int = 0  # force reads in a row without a new sample
    readings: int = 0  # new samples so far
    readings_tried: int = 0  # force reads so far
    has_last_counts: bool = False
    last_counts: np.ndarray = _zeros(6)  # the newest sample's counts
    last_sequence: int = -1  # its sequence number (-1: none yet)
    lost: np.ndarray = _zeros(MAX_LOSS_WINDOW, dtype=np.uint8)  # the last reads, a ring
    lost_count: int = 0
    saturated: np.ndarray = _zeros(6, dtype=np.int32)  # cycles in a row at the current limit
    frozen_q: np.ndarray = _zeros(6)  # the readings at the last frozen-encoder check
    frozen_count: np.ndarray = _zeros(6, dtype=np.int32)  # checks in a row with no motion
    # the admittance (AdmittanceLaw): live, or to start at the arm's pose; the commanded
    # tool pose and twist (world), joints and their rates, each joint's bounded integral
    admittance_live: bool = False
    p_c_W: np.ndarray = _zeros(3)
    R_c_W: np.ndarray = _eye()
    v_c_W: np.ndarray = _zeros(6)
    q_c_rad: np.ndarray = _zeros(6)
    qd_c_rad_s: np.ndarray = _zeros(6)
    integral_Nm: np.ndarray = _zeros(6)
    # the torque sent last cycle and the friction observer (MomentumObserver)
    tau_sent_Nm: np.ndarray = _zeros(6)
    observer_started: bool = False
    observer_p0: np.ndarray = _zeros(6)
    observer_integral: np.ndarray = _zeros(6)
    observer_residual_Nm: np.ndarray = _zeros(6)


@dataclass
class Inputs:
    """What one cycle reads (see cpp/coordinator/state.hpp)."""

    mode: int = 1  # 0 move (joint PD to q_ref), 1 impedance
    q_rad: np.ndarray = _zeros(6)  # the encoder reading
    packet_in: int = 0  # this tick's force read (PACKET_IN)
    packet: np.ndarray = _zeros(11, dtype=np.uint16)
    coefficients: np.ndarray = _zeros(14)  # the Parallel processor's 14 (simplified law)
    coefficient_age: int = 0
    x0_xz: np.ndarray = _zeros(2)  # the set point (x, z) and its velocity
    v0_xz: np.ndarray = _zeros(2)
    q_ref_rad: np.ndarray = _zeros(6)  # move: the pose; impedance: the PD joints' pose
    y0_m: float = 0.0  # the six-DOF law's held y and orientation
    R0_W: np.ndarray = _eye()


@dataclass
class Outputs:
    """What one cycle gives (see cpp/coordinator/state.hpp)."""

    status: int = 0
    tau_Nm: np.ndarray = _zeros(6)  # the torques and currents to send
    current_A: np.ndarray = _zeros(6)
    x_xz: np.ndarray = _zeros(2)  # the tool (x, z), links 2-3 kinematics
    x0_xz: np.ndarray = _zeros(2)  # the set point logged
    read: int = 0  # how the force read went (READS)
    sequence: int = -1  # a decoded packet's sequence number
    counts: np.ndarray = _zeros(6)  # and its counts
    saturation_bits: int = 0
    error_W: np.ndarray = _zeros(6)  # six-DOF: the pose error, world axes
    effective_mass_kg: float = 0.0  # six-DOF: 1 / mu_min
    damping: float = 0.0  # six-DOF: the DLS lambda
    gravity_Nm: np.ndarray = _zeros(6)  # S(q)


@dataclass
class ParallelState:
    """The in-process Parallel processor's state (forcer.coordinator.parallel.
    InProcessParallel): the coefficients usable now and those posted, usable from the tick
    after, with their ticks and q23 (cpp/coordinator/state.hpp)."""

    has_ready: bool = False
    ready_tick: int = 0
    ready_coefficients: np.ndarray = _zeros(14)
    ready_q23: np.ndarray = _zeros(2)
    has_pending: bool = False
    pending_tick: int = 0
    pending_coefficients: np.ndarray = _zeros(14)
    pending_q23: np.ndarray = _zeros(2)


def to_core(value, core_module):
    """``value`` (one of this module's dataclasses) as its compiled twin in ``core_module``
    (forcer._core), field by field."""
    twin = getattr(core_module, type(value).__name__)()
    for f in fields(value):
        setattr(twin, f.name, getattr(value, f.name))
    return twin


def from_core(core_value, cls):
    """A compiled value (forcer._core's Constants, State, ...) as the dataclass ``cls``, field
    by field (its arrays copied)."""
    values = {}
    for f in fields(cls):
        value = getattr(core_value, f.name)
        values[f.name] = value.copy() if isinstance(value, np.ndarray) else value
    return cls(**values)
