"""The Python reference of the cycle contract (:mod:`forcer.coordinator.state`):
``ReferenceCycle(model, planar)(constants, state, inputs) -> outputs``, one servo cycle
(IMPSER2) with the state advanced in place. The compiled core (``forcer._core.Cycle``,
cpp/coordinator/cycle.cpp) is the same cycle in the same order of operations.

One cycle:

1. the encoders: range and jump check (``check_joint_range``), q_d by differences, filtered;
2. under the 2-DOF laws, the links 2-3 singularity margin;
3. on a force tick the packet: decoded (``decode_packet``), the sequence number checked (a
   stuck sensor repeats it, a replayed packet steps back), the loss ring and the reads in a
   row with no new sample; a new sample through the force pipeline (eq. 3.36-3.60, MAXFOR
   eq. 3.39) and the force-step check; F_int is held between samples;
4. by mode and law: joint PD with gravity to ``q_ref`` (the moves between poses, eq. 3.73-3.79);
   the simplified law (eq. 3.21, the Parallel processor's coefficients of ``inputs``, with
   their age checked) or the full law (eq. 3.20) on joints 2-3 with joint PD on the others;
   or the six-DOF law (eq. 3.20 for six joints: :mod:`forcer.control.impedance6`, or its
   admittance realisation, :mod:`forcer.control.admittance6`), x and z from the set point, y
   and the orientation held, with its orientation and manipulability stops;
5. friction compensation (Coulomb + viscous, stiction, or the friction observer);
6. torque to current (``check_finite``), the amplifier limits and the saturation count;
7. every ``frozen_every`` ticks the frozen-encoder check.

A check that stops sets ``outputs.status`` (:data:`~forcer.coordinator.state.STATUS`) where
it stands and the cycle ends there, sending nothing; the driver words the stop with the same
check (:func:`forcer.coordinator.servo.raise_stop`). The cycle's model, the controller's
rigid-body model and its links 2-3 closed forms, is given once; everything else the cycle
uses is a field of the constants, from which the laws are made (once per constants value).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forcer.control.admittance6 import AdmittanceLaw
from forcer.control.impedance import (
    FORCE_TERMS,
    ImpedanceCoefficients,
    ImpedanceGains,
    full_law_torque,
    simplified_law_torque,
)
from forcer.control.impedance6 import Gains6, SingularityRobustness, SixDofLaw
from forcer.control.joint_pd import JointPD, friction_compensation
from forcer.control.observer import MomentumObserver
from forcer.coordinator.safety import check_force_step, check_joint_range
from forcer.coordinator.state import FORCE_TERMS as ALL_FORCE_TERMS
from forcer.coordinator.state import STATUS, TASK_FRAMES, Constants, Inputs, Outputs, State
from forcer.errors import SafetyStop, SensorFault
from forcer.model.friction import FrictionModel
from forcer.sensing.calibration import Calibration
from forcer.sensing.jr3 import JR3Spec, decode_packet
from forcer.sensing.pipeline import ForcePipeline

__all__ = ["ReferenceCycle"]

(
    OK,
    JOINT_RANGE,
    SINGULARITY,
    LOSS_RATE,
    MISSED_PACKETS,
    MAXFOR,
    FORCE_STEP,
    COEFFICIENT_AGE,
    NONFINITE_TORQUE,
    NONFINITE_CURRENT,
    SATURATED_CURRENT,
    ORIENTATION,
    MANIPULABILITY,
    FROZEN_ENCODER,
) = range(len(STATUS))
SIMPLIFIED, FULL, SIX_DOF = range(3)
NONE, COULOMB_VISCOUS, STICTION, OBSERVER = range(4)
MOVE, IMPEDANCE = range(2)
NOT_FORCE_TICK, PACKET, HARDWARE_FAULT = range(3)
NO_READ, FRESH, FAULT, DECODE_FAULT, STALE = range(5)
ADMITTANCE = 1


@dataclass(frozen=True)
class _Laws:
    """The laws and limits one constants value makes (the reference's working forms)."""

    pipeline: ForcePipeline
    gains: ImpedanceGains | None
    six_dof: SixDofLaw | None
    admittance: AdmittanceLaw | None
    pd: JointPD
    move_pd: JointPD
    friction: FrictionModel
    observer: MomentumObserver | None
    joint_limits: list
    current_limits: list
    force_step_counts: list


class ReferenceCycle:
    """The cycle contract in Python (see the module).

    Args:
        model: the controller's arm model (:class:`~forcer.model.puma560.Puma560`).
        planar: its links 2-3 closed forms (``model.planar(...)``).
    """

    def __init__(self, model, planar) -> None:
        self.model, self.planar = model, planar
        self._laws_of: tuple[Constants, _Laws] | None = None
        self._coefficients_of: tuple[np.ndarray, ImpedanceCoefficients] | None = None

    def __call__(self, constants: Constants, state: State, inputs: Inputs) -> Outputs:
        out = Outputs()
        out.status = self._cycle(constants, self._laws(constants), state, inputs, out)
        return out

    # -- the laws of a constants value ------------------------------------------------------
    def _laws(self, c: Constants) -> _Laws:
        if self._laws_of is None or self._laws_of[0] is not c:
            self._laws_of = (c, self._make_laws(c))
        return self._laws_of[1]

    def _make_laws(self, c: Constants) -> _Laws:
        model = self.model
        pipeline = ForcePipeline(
            model,
            JR3Spec(full_scale=c.count_size * 2048.0),
            c.sensor_to_tip_m,
            Calibration(
                c.calibration_So_S,
                c.sensed_mass_kg,
                c.sensed_cg_Tt_S,
                c.joint_offsets_rad,
                method="the cycle's constants",
            ),
            deadband=(c.deadband_N, c.deadband_Nm) if c.deadband else None,
        )
        pipeline.limits, pipeline.gravity_m_s2 = c.force_limits, c.gravity_m_s2
        six_dof = admittance = gains = None
        if c.law == SIX_DOF:
            frame = TASK_FRAMES[c.task_frame]
            six_dof = SixDofLaw(
                model,
                Gains6(
                    c.six_dof_K,
                    c.six_dof_B,
                    c.six_dof_M,
                    frame,
                    c.R_WF if frame == "fixed" else None,
                ),
                ALL_FORCE_TERMS[c.force_term],
                SingularityRobustness(
                    c.length_scale_m,
                    c.damping_mass_kg,
                    None if math.isinf(c.stop_mass_kg) else c.stop_mass_kg,
                ),
            )
            if c.realisation == ADMITTANCE:
                admittance = AdmittanceLaw(
                    six_dof,
                    JointPD(c.kp_Nm_per_rad, c.kv_Nm_s_per_rad),
                    c.integral_time_s,
                    c.integral_bound_Nm,
                    c.servo_period_s,
                )
        else:
            gains = ImpedanceGains(c.K_N_per_m, c.B_N_s_per_m, c.M_kg)
        return _Laws(
            pipeline,
            gains,
            six_dof,
            admittance,
            JointPD(c.kp_Nm_per_rad, c.kv_Nm_s_per_rad),
            JointPD(c.move_kp_Nm_per_rad, c.move_kv_Nm_s_per_rad),
            FrictionModel(
                c.viscous_Nm_s_per_rad,
                c.coulomb_positive_Nm,
                c.coulomb_negative_Nm,
                c.static_positive_Nm,
                c.static_negative_Nm,
                np.zeros(6),
            ),
            (
                MomentumObserver(
                    model, c.observer_gain_per_s, c.servo_period_s, c.observer_limit_Nm
                )
                if c.friction == OBSERVER
                else None
            ),
            c.joint_limits_rad.tolist(),
            c.current_limit_A.tolist(),
            c.force_step_counts.tolist(),
        )

    def _coefficients(self, vector) -> ImpedanceCoefficients:
        """The Parallel processor's 14 numbers as the simplified law takes them (the same
        vector: the same object, made once)."""
        if self._coefficients_of is None or self._coefficients_of[0] is not vector:
            v = np.asarray(vector, dtype=float)
            self._coefficients_of = (
                vector,
                ImpedanceCoefficients(
                    np.zeros(2),
                    v[0:4].reshape(2, 2),
                    v[4:8].reshape(2, 2),
                    v[8:12].reshape(2, 2),
                    v[12:14],
                ),
            )
        return self._coefficients_of[1]

    # -- the cycle ------------------------------------------------------------------------
    def _cycle(self, c: Constants, laws: _Laws, s: State, i: Inputs, out: Outputs) -> int:
        q = np.array(i.q_rad, dtype=float)
        try:  # range, jumps and non-finite angles, in one pass
            check_joint_range(
                q, laws.joint_limits, s.q_prev, c.servo_period_s, c.max_joint_rate_rad_s
            )
        except SafetyStop:
            return JOINT_RANGE
        qd_raw = (q - s.q_prev) / c.servo_period_s
        s.q_prev = q
        s.qd = qd_raw if c.velocity_alpha < 0 else s.qd + c.velocity_alpha * (qd_raw - s.qd)
        qd = s.qd
        q23, qd23 = q[1:3], qd[1:3]
        six = c.law == SIX_DOF
        planar = self.planar
        if (
            i.mode == IMPEDANCE
            and not six
            and (planar.singularity_distance_rad(q23) < c.singularity_margin_rad)
        ):
            return SINGULARITY
        status = self._read_force(c, laws, s, i, q, out)
        if status:
            return status
        out.x_xz = planar.position(q23)
        if i.mode == MOVE:  # joint PD with gravity towards q_ref
            s.admittance_live = False
            out.x0_xz = planar.position(i.q_ref_rad[1:3])
            g = self.model.gravity(q)
            tau = g + laws.move_pd.torque(i.q_ref_rad, q, qd)
        elif six:  # the six-DOF law on all joints
            x0, v0 = np.array(i.x0_xz, dtype=float), np.asarray(i.v0_xz, dtype=float)
            out.x0_xz = x0
            p0, v0_W = np.array([0.0, i.y0_m, 0.0]), np.zeros(6)
            p0[0], p0[2] = x0
            v0_W[0], v0_W[2] = v0
            if laws.admittance is not None:
                if not s.admittance_live:  # its commanded pose starts at the arm's
                    laws.admittance.reset(s, q)
                    s.admittance_live = True
                law = laws.admittance.torque(s, q, qd, p0, i.R0_W, v0_W, s.F_int)
            else:
                assert laws.six_dof is not None  # the six-DOF law's constants made it
                law = laws.six_dof.torque(q, qd, p0, i.R0_W, v0_W, s.F_int)
            out.error_W, out.gravity_Nm = law.error_W, law.gravity_Nm
            out.effective_mass_kg, out.damping = law.effective_mass_kg, law.damping
            if not float(np.linalg.norm(law.error_W[3:])) <= c.max_orientation_error_rad:
                return ORIENTATION
            if not law.effective_mass_kg <= c.stop_mass_kg:
                return MANIPULABILITY
            tau, g = law.tau, law.gravity_Nm
        else:  # the 2-DOF law on joints 2-3, PD elsewhere
            x0, v0 = np.array(i.x0_xz, dtype=float), np.asarray(i.v0_xz, dtype=float)
            out.x0_xz = x0
            F_xz = s.F_int[0:3:2]  # (Fx, Fz)
            assert laws.gains is not None  # the 2-DOF laws' constants made them
            if c.law == SIMPLIFIED:
                if i.coefficient_age > c.max_coefficient_age:
                    return COEFFICIENT_AGE
                tau23 = simplified_law_torque(
                    self._coefficients(i.coefficients),
                    laws.gains,
                    x0,
                    out.x_xz,
                    qd23,
                    F_xz,
                    v0 if c.velocity_term else None,
                )
            else:
                tau23 = full_law_torque(
                    planar, q23, qd23, laws.gains, x0, v0, F_xz, FORCE_TERMS[c.force_term]
                )
            g = self.model.dynamics.gravity(q)
            tau = laws.pd.torque(i.q_ref_rad, q, qd) + g
            tau[1:3] = tau23
        if not six or i.mode == MOVE:
            out.gravity_Nm = g
        self._add_friction(c, laws, s, q, qd, tau, g)
        out.tau_Nm = tau
        status = self._to_current(c, laws, s, tau, out)
        if status:
            return status
        if s.tick % c.frozen_every == 0:
            status = self._frozen_encoder(c, s, q, tau)
            if status:
                return status
        s.tau_sent_Nm = (
            tau if c.friction != OBSERVER else self.model.motors.current_to_torque(out.current_A)
        )
        return OK

    def _read_force(self, c: Constants, laws: _Laws, s: State, i: Inputs, q, out: Outputs) -> int:
        out.read = NO_READ
        if i.packet_in == NOT_FORCE_TICK:
            return OK
        fresh, reading = False, None
        if i.packet_in == HARDWARE_FAULT:  # a timeout, or a packet not 11 words
            out.read = FAULT
        else:
            try:
                reading = decode_packet(i.packet)
            except SensorFault:  # corrupted: no usable sample
                out.read = DECODE_FAULT
            else:
                out.counts = reading.counts.astype(float)
                out.saturation_bits = int(i.packet[1]) & 0x3F
                out.sequence = reading.sequence
                # a new sample's sequence number is ahead of the last one (mod 256): a
                # stuck sensor repeats it, a delayed or replayed packet steps back
                last = s.last_sequence
                fresh = last < 0 or 0 < (reading.sequence - last) % 256 < 128
                out.read = FRESH if fresh else STALE
        # the windowed loss rate of the force reads (a ring of the last reads)
        slot = s.readings_tried % c.loss_window
        s.lost_count += (not fresh) - int(s.lost[slot])
        s.lost[slot] = not fresh
        s.readings_tried += 1
        if s.readings_tried >= c.loss_window and s.lost_count > c.loss_allowed:
            return LOSS_RATE
        if not fresh:  # no new sample: F_int is held
            s.missed += 1
            return MISSED_PACKETS if s.missed > c.max_missed_packets else OK
        assert reading is not None  # fresh: a packet was decoded
        s.last_sequence = reading.sequence
        s.missed = 0
        s.readings += 1
        try:
            s.F_int = laws.pipeline.interface_force(reading.counts, q, reading.saturated)
        except SafetyStop:  # MAXFOR (eq. 3.39)
            return MAXFOR
        counts = reading.counts.tolist()
        if s.has_last_counts:  # after MAXFOR, so an overload is named so
            try:
                check_force_step(
                    counts, [int(v) for v in s.last_counts], laws.force_step_counts, c.count_size
                )
            except SafetyStop:
                return FORCE_STEP
        s.last_counts = np.array(counts, dtype=float)
        s.has_last_counts = True
        return OK

    def _add_friction(self, c: Constants, laws: _Laws, s: State, q, qd, tau, gravity_Nm) -> None:
        """The friction compensation added to ``tau`` (in place). With stiction, the direction
        a joint at rest is pushed is that of the torque beyond the model's gravity, tau - S(q)
        (gravity alone does not ask a joint to move), and only beyond the model's measured
        gravity error; with the observer, minus its estimate of what the model leaves out,
        from the torque sent last cycle and the contact measured."""
        if c.friction == OBSERVER:
            assert laws.observer is not None  # the observer's constants made it
            tau += laws.observer.compensation(s, q, qd, s.tau_sent_Nm, s.F_int, gravity_Nm)
        elif c.friction == COULOMB_VISCOUS:
            tau += friction_compensation(laws.friction, qd, c.velocity_deadband_rad_s)
        elif c.friction == STICTION:
            tau += friction_compensation(
                laws.friction,
                qd,
                c.velocity_deadband_rad_s,
                stiction=True,
                torque_demand=tau - gravity_Nm,
                demand_band_Nm=c.gravity_error_Nm,
            )

    def _to_current(self, c: Constants, laws: _Laws, s: State, tau, out: Outputs) -> int:
        """The command within the amplifier limits (a NaN fails the comparison too); the
        cycles each joint is held at its limit, too many in a row stop."""
        if not math.isfinite(sum(tau.tolist())):
            return NONFINITE_TORQUE
        current = tau / c.gear_times_Km_Nm_per_A
        out.current_A = current
        limits = laws.current_limits
        if all(-limit < x < limit for x, limit in zip(current.tolist(), limits)):
            if s.saturated.any():
                s.saturated = np.zeros(6, dtype=np.int32)
            return OK
        if not math.isfinite(sum(current.tolist())):
            return NONFINITE_CURRENT
        bounds = c.current_limit_A
        at_limit = np.abs(current) >= bounds
        s.saturated = np.where(at_limit, s.saturated + 1, 0).astype(np.int32)
        out.current_A = np.clip(current, -bounds, bounds)
        return SATURATED_CURRENT if (s.saturated > c.max_saturated_cycles).any() else OK

    def _frozen_encoder(self, c: Constants, s: State, q, tau) -> int:
        """A joint whose reading has not moved one count since the last check while the
        torque on it, net of gravity and of the measured contact load, is more than its
        friction can hold (tau - g(q) - J(q)^T F_int, eq. 3.19 at rest); nothing is changed
        when it stops."""
        still = q == s.frozen_q
        if not still.any():
            s.frozen_q, s.frozen_count = q, np.zeros(6, dtype=np.int32)
            return OK
        m = self.model
        net = tau - m.dynamics.gravity(q) - m.jacobian(q).T @ s.F_int
        count = np.where(
            still & (np.abs(net) > c.frozen_torque_limit_Nm), s.frozen_count + 1, 0
        ).astype(np.int32)
        if (count * c.frozen_every * c.servo_period_s >= c.frozen_window_s).any():
            return FROZEN_ENCODER
        s.frozen_q, s.frozen_count = q, count
        return OK
