"""The seam between the Python Servo processor and the compiled 2-DOF servo cycle
(``forcer._core.Servo2``, cpp/servo_core.hpp).

The compiled cycle takes what the Python cycle takes, the encoder reading, this tick's force
packet (or that the hardware had none), the Parallel processor's 14 coefficients and their age
and the pose the PD joints hold, and returns the torques and currents to send with the same
state updates (velocity filter, held F_int, sensor loss counts, interpolator, saturation
counts). :func:`build_core` fills it from the servo's own objects (no second copy of a
number: the rigid-body model is read from the Pinocchio model the Python path uses);
:func:`load_state` and :func:`store_state` carry the servo's state across (with the six-DOF
law's admittance realisation, the admittance's state too: the Python
:class:`~forcer.control.admittance6.AdmittanceLaw` holds it between calls, the core while a
call runs), so a run can mix chunks of either backend. A stop found in C++ is named by the Python check of the same
condition (:func:`raise_stop`), so both backends stop with the same words.
"""

from __future__ import annotations

import math

import numpy as np

from forcer.control.impedance import FORCE_TERMS
from forcer.control.impedance6 import FORCE_TERMS as FORCE_TERMS_6, TASK_FRAMES, LawOutput
from forcer.coordinator.safety import (check_coefficient_age, check_finite, check_force_step,
                                       check_joint_range, check_loss_rate,
                                       check_missed_packets, check_saturated_current,
                                       check_singularity)
from forcer.errors import ConfigError, SafetyStop

__all__ = ["STATUS", "AdmittanceCore", "SixDofCore", "build_core", "chunk_inputs",
           "load_admittance", "load_state", "raise_stop", "set_pipeline", "set_table",
           "store_admittance", "store_state"]

# cpp/servo_core.hpp's Status, by value
STATUS = ("ok", "joint range", "singularity", "loss rate", "missed packets", "MAXFOR",
          "force step", "coefficient age", "non-finite torque", "non-finite current",
          "saturated current", "orientation error", "manipulability")
LAW_CODES = {"simplified": 0, "full": 1, "six-dof": 2}
REALISATION_CODES = {"torque": 0, "admittance": 1}      # of the six-DOF law
FRICTION_CODES = {"none": 0, "coulomb-viscous": 1, "stiction": 2}


def build_core(core_module, servo):
    """A ``Servo2`` for ``servo`` (a :class:`~forcer.coordinator.servo.ServoProcessor`): its
    model, planar closed forms, gains, PD, friction, motors and safety limits, or under the
    six-DOF law that law's settings in place of the 2-DOF gains and PD (with the admittance
    realisation, its integral and joint-loop gains). The force pipeline's constants and the
    set-point table are set separately
    (:func:`set_pipeline`, :func:`set_table`): they change between runs."""
    model, config, planar = servo.model, servo.config, servo.planar
    core = core_module.Servo2()
    dynamics = model.dynamics
    pin_model = dynamics.model
    frame = pin_model.frames[dynamics.tool_frame_id]
    if pin_model.njoints != 7 or frame.parentJoint != 6:
        raise ConfigError("the compiled servo core needs the six-joint arm with the tool on "
                          "joint 6")
    for i in range(1, 7):
        inertia = pin_model.inertias[i]
        core.add_joint(pin_model.jointPlacements[i].homogeneous, inertia.mass, inertia.lever,
                       inertia.inertia)
    core.set_tool(frame.placement.homogeneous, pin_model.gravity.linear,
                  np.asarray(pin_model.armature, dtype=float))
    p = core_module.Planar()
    for name in ("a2", "a3", "d64", "g", "m2", "x2c", "y2c", "I2_axis", "armature2", "m3",
                 "x3c", "z3c", "I3_axis", "armature3"):
        setattr(p, name, getattr(planar, name))
    p.psi = planar._psi
    c = core.constants
    c.planar = p
    c.law = LAW_CODES[config.law]
    if config.six_dof is not None:
        _set_six_dof(core.six_dof, config)
        if servo._admittance is not None:
            _set_admittance(core, servo._admittance, servo._dt)
    else:
        c.force_term = FORCE_TERMS.index(config.force_term)
        c.velocity_term = config.velocity_term
        gains = config.gains
        c.K_N_per_m, c.B_N_s_per_m, c.M_kg = gains.K, gains.B, gains.M
        c.kp_Nm_per_rad, c.kv_Nm_s_per_rad = config.joint_pd.kp, config.joint_pd.kv
    c.servo_period_s = servo._dt
    c.velocity_alpha = -1.0 if servo._alpha is None else servo._alpha
    # the friction observer is Python only: with it the 2-DOF cycle runs on the Python path,
    # and the six-DOF law's torques from here get the observer's compensation in Python
    mode = config.friction_compensation
    c.friction = FRICTION_CODES["none" if mode == "observer" else mode]
    friction = model.friction_model
    c.viscous_Nm_s_per_rad = friction.viscous_Nm_s_per_rad
    c.coulomb_positive_Nm = friction.coulomb_positive_Nm
    c.coulomb_negative_Nm = friction.coulomb_negative_Nm
    c.static_positive_Nm = friction.static_positive_Nm
    c.static_negative_Nm = friction.static_negative_Nm
    c.gravity_error_Nm = np.broadcast_to(np.asarray(model.gravity_error_Nm, float), (6,))
    motors = model.motors
    c.gear_times_Km_Nm_per_A = motors.gear_ratio * motors.torque_constant_Nm_per_A
    c.current_limit_A = np.asarray(servo._current_limits, dtype=float)
    safety = config.safety
    c.joint_limits_rad = np.asarray(servo._limits, dtype=float)
    c.max_joint_rate_rad_s = servo._max_rate
    c.singularity_margin_rad = math.radians(safety.singularity_margin_deg)
    c.max_missed_packets = safety.max_missed_packets
    c.loss_allowed = int(safety.max_loss_fraction * safety.loss_window)
    c.force_step_counts = np.asarray(servo._step_counts, dtype=float)
    c.max_coefficient_age = servo.max_age
    c.max_saturated_cycles = servo._max_saturated
    core.set_loss_window(safety.loss_window)
    return core


def _set_six_dof(six, config) -> None:
    """SixDofLaw's gains, task frame, force term and DLS schedule."""
    gains, robustness = config.six_dof.gains, config.six_dof.robustness
    six.K, six.B, six.M = gains.K, gains.B, gains.M
    six.task_frame = TASK_FRAMES.index(gains.task_frame)
    if gains.R_WF is not None:
        six.R_WF = gains.R_WF
    six.length_scale_m = robustness.length_scale_m
    six.damping_mass_kg = robustness.damping_mass_kg
    six.force_term = FORCE_TERMS_6.index(config.force_term)
    six.max_orientation_error_rad = math.radians(config.six_dof.max_orientation_error_deg)
    if robustness.stop_mass_kg is not None:
        six.stop_mass_kg = robustness.stop_mass_kg


def _set_admittance(core, law, servo_period_s: float) -> None:
    """The admittance realisation (AdmittanceLaw): its integral, and its joint loop's PD
    gains as the core's joint gains; it integrates by the core's servo period, which must be
    the law's."""
    if law.dt_s != servo_period_s:
        raise ConfigError(f"the admittance integrates by {law.dt_s!r} s, the servo runs every "
                          f"{servo_period_s!r} s: the compiled core needs them equal")
    six = core.six_dof
    six.realisation = REALISATION_CODES["admittance"]
    six.integral_time_s = law.integral_time_s
    six.integral_bound_Nm = np.asarray(law.integral_bound_Nm, dtype=float)
    c = core.constants
    c.kp_Nm_per_rad, c.kv_Nm_s_per_rad = law.joint_pd.kp, law.joint_pd.kv


def load_admittance(core, law) -> None:
    """The admittance's state (commanded pose, twist, joints, joint rates, integral) into
    the core; nothing before the law's first reset."""
    if law.q_c is None:
        return
    s = core.state
    s.p_c_W, s.R_c_W, s.v_c_W = law.p_c, law.R_c, law.v_c
    s.q_c_rad, s.qd_c_rad_s, s.integral_Nm = law.q_c, law.qd_c, law.integral


def store_admittance(core, law) -> None:
    """The core's admittance state back into the law (new arrays)."""
    if law.q_c is None:
        return
    s = core.state
    law.p_c, law.R_c, law.v_c = s.p_c_W.copy(), s.R_c_W.copy(), s.v_c_W.copy()
    law.q_c, law.qd_c, law.integral = s.q_c_rad.copy(), s.qd_c_rad_s.copy(), s.integral_Nm.copy()


class SixDofCore:
    """The six-DOF law evaluated by the compiled core, as :class:`~forcer.control.impedance6.
    SixDofLaw` is called: ``torque(q, qd, p0_W, R0_W, v0_W, F_int_W)`` gives its
    LawOutput (the arrays copied out of the core)."""

    def __init__(self, core) -> None:
        self.core = core

    def torque(self, q, qd, p0_W, R0_W, v0_W, F_int_W) -> LawOutput:
        out = self.core.six_dof_torque(q, qd, p0_W, R0_W, v0_W, F_int_W)
        return LawOutput(out.tau.copy(), out.error_W.copy(), out.effective_mass_kg,
                         out.damping, out.gravity_Nm.copy())


class AdmittanceCore:
    """The admittance realisation evaluated by the compiled core, as :class:`~forcer.control.
    admittance6.AdmittanceLaw` is called (``torque(...)`` gives its LawOutput): ``law``'s
    state is loaded into the core here and stored back into ``law`` after every call, so
    the law holds it between calls as on the Python path."""

    def __init__(self, core, law) -> None:
        self.core, self.law = core, law
        load_admittance(core, law)

    def torque(self, q, qd, p0_W, R0_W, v0_W, F_int_W) -> LawOutput:
        out = self.core.admittance_torque(q, qd, p0_W, R0_W, v0_W, F_int_W)
        store_admittance(self.core, self.law)
        return LawOutput(out.tau.copy(), out.error_W.copy(), out.effective_mass_kg,
                         out.damping, out.gravity_Nm.copy())


def set_pipeline(core, pipeline) -> None:
    """The force pipeline's constants (eq. 3.36-3.60) with its present calibration."""
    c = core.constants
    cal = pipeline.calibration
    c.count_size = pipeline.spec.count_size
    c.calibration_So_S = cal.constants_So_S
    c.force_limits = pipeline.limits
    c.joint_offsets_rad = cal.joint_offsets_rad
    c.sensor_to_tip_m = pipeline.sensor_to_tip_m
    c.sensed_weight_N = cal.sensed_mass_kg * pipeline.gravity_m_s2
    c.sensed_cg_Tt_S = cal.sensed_cg_Tt_S
    c.deadband = pipeline.deadband is not None
    if pipeline.deadband is not None:
        c.deadband_N, c.deadband_Nm = pipeline.deadband


def set_table(core, interpolator) -> None:
    """The interpolator's set-point table and interpolation count."""
    table = interpolator.table
    core.set_table(np.ascontiguousarray(table.positions_xz, dtype=float),
                   np.ascontiguousarray(table.velocities_xz, dtype=float), interpolator.n)


def load_state(core, servo, interpolator) -> None:
    """The servo's and the interpolator's state into the core."""
    s = core.state
    s.q_prev, s.qd, s.F_int = servo.q_prev, servo.qd, servo.F_int
    s.missed, s.readings, s.readings_tried = servo.missed, servo.readings, servo.readings_tried
    s.has_last_counts = servo.last_counts is not None
    if servo.last_counts is not None:
        s.last_counts = np.asarray(servo.last_counts, dtype=float)
    s.last_sequence = -1 if servo._last_sequence is None else servo._last_sequence
    s.lost_count = servo._lost_count
    core.lost = servo._lost
    s.saturated = np.asarray(servo._saturated, dtype=np.int32)
    s.cycle = interpolator.cycle
    s.lead_cycles, s.lead_done = interpolator._lead_cycles, interpolator._lead_done
    if interpolator._lead_from is not None:
        s.lead_from = interpolator._lead_from
    if servo._admittance is not None:
        load_admittance(core, servo._admittance)


def store_state(core, servo, interpolator) -> None:
    """The core's state back into the servo and the interpolator."""
    s = core.state
    servo.q_prev, servo.qd, servo.F_int = s.q_prev.copy(), s.qd.copy(), s.F_int.copy()
    servo.missed, servo.readings, servo.readings_tried = s.missed, s.readings, s.readings_tried
    servo.last_counts = [int(v) for v in s.last_counts] if s.has_last_counts else None
    servo._last_sequence = None if s.last_sequence < 0 else s.last_sequence
    servo._lost_count = s.lost_count
    servo._lost = list(core.lost)
    servo._saturated = [int(v) for v in s.saturated]
    interpolator.cycle = s.cycle
    interpolator._lead_done = s.lead_done
    if servo._admittance is not None:
        store_admittance(core, servo._admittance)


def raise_stop(status: int, core, servo, q, age: int) -> None:
    """Raise the SafetyStop the Python servo raises for the condition ``status`` the core
    found, through the same check function (with the core's values); RuntimeError if that
    check finds nothing (the backends disagree)."""
    s, out = core.state, core.out
    config, safety = servo.config, servo.config.safety
    name = STATUS[status] if 0 <= status < len(STATUS) else f"status {status}"
    if name == "joint range":
        check_joint_range(q, servo._limits, s.q_prev, servo._dt, servo._max_rate)
    elif name == "singularity":
        check_singularity(servo.planar, q[1:3], safety.singularity_margin_deg)
    elif name == "loss rate":
        check_loss_rate(s.lost_count, safety.loss_window, safety, servo._loss_reason)
    elif name == "missed packets":
        check_missed_packets(s.missed, safety, servo._loss_reason)
    elif name == "MAXFOR":
        saturated = np.array([(out.saturation_bits >> i) & 1 for i in range(6)], dtype=bool)
        servo.pipeline.interface_force_staged(out.counts, q, saturated)
    elif name == "force step":
        check_force_step([int(v) for v in out.counts], [int(v) for v in s.last_counts],
                         servo._step_counts, servo.pipeline.spec.count_size)
    elif name == "coefficient age":
        check_coefficient_age(age, servo.max_age)
    elif name == "non-finite torque":
        check_finite("joint torques", out.tau_Nm)
    elif name == "non-finite current":
        check_finite("motor currents", out.current_A)
    elif name == "saturated current":
        check_saturated_current([int(v) for v in s.saturated], servo._max_saturated)
    elif name in ("orientation error", "manipulability"):
        from forcer.coordinator.servo import check_six_dof

        six = servo.config.six_dof
        check_six_dof(core.six_dof_out, np.radians(six.max_orientation_error_deg),
                      six.robustness.stop_mass_kg)
    raise SafetyStop(f"the compiled servo core stopped on '{name}' where the Python check of "
                     f"it does not (law {config.law}, servo tick {servo.tick}): the backends "
                     "disagree")



def chunk_inputs(core_module, recording, answers, clock, n_cycles: int,
                 first_tick: int = 0) -> dict:
    """The per-cycle input arrays of ``core_module.run_recorded`` from a recording of one
    ``run_impedance`` call from its start (:class:`~forcer.hardware.replay.RecordingArm`:
    the call's first encoder reading, then one a cycle; a force read on each force tick)
    and the Parallel processor's answers (:class:`~forcer.hardware.replay.
    RecordingParallel`, one a cycle; none under the full law): q (n, 6), packet_in (n,),
    packets (n, 11), coefficients (n, 14), ages (n,), and q_hold_rad, the pose the PD joints
    hold (the first reading)."""
    reads = iter(recording.force_reads)
    packet_in = np.zeros(n_cycles, dtype=np.int32)
    packets = np.zeros((n_cycles, 11), dtype=np.uint16)
    for k in range(n_cycles):
        if clock.is_force_tick(first_tick + k):
            read = next(reads)
            if isinstance(read, np.ndarray):
                packet_in[k], packets[k] = core_module.PACKET, read
            else:
                packet_in[k] = core_module.HARDWARE_FAULT
    coefficients = np.zeros((n_cycles, 14))
    ages = np.zeros(n_cycles, dtype=np.int32)
    if answers:
        coefficients[:] = [vector for _, vector, _ in answers[:n_cycles]]
        ages[:] = [age for _, _, age in answers[:n_cycles]]
    return {"q": np.array(recording.encoders[1:n_cycles + 1]), "packet_in": packet_in,
            "packets": packets, "coefficients": coefficients, "ages": ages,
            "q_hold_rad": np.array(recording.encoders[0])}
