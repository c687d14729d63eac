// The servo cycle; see cycle.hpp. Each function names its Python counterpart (the reference,
// forcer.coordinator.reference, and the control and sensing functions it calls).
#include "coordinator/cycle.hpp"

#include <cmath>
#include <stdexcept>

#include "coordinator/rigid_body.hpp"

namespace forcer {

namespace {

// Python's float modulo: the result takes the sign of the divisor.
double py_mod(double x, double m) {
  double r = std::fmod(x, m);
  if (r != 0.0) {
    if ((m < 0) != (r < 0)) r += m;
  } else {
    r = std::copysign(0.0, m);
  }
  return r;
}

// check_finite: the sum of the values, left to right, is finite.
bool finite_sum(const Vec6& v) {
  double s = 0.0;
  for (int i = 0; i < 6; ++i) s += v[i];
  return std::isfinite(s);
}

}  // namespace

// -- Planar (forcer.model.planar.PlanarArm) -------------------------------------------------
Vec2 Planar::position(const Vec2& q) const {
  const double s2 = std::sin(q[0]), c2 = std::cos(q[0]);
  const double s23 = std::sin(q[0] + q[1]), c23 = std::cos(q[0] + q[1]);
  return Vec2(d64 * s23 + a3 * c23 + a2 * c2, d64 * c23 - a3 * s23 - a2 * s2);
}

Mat2 Planar::jacobian(const Vec2& q) const {
  const double s2 = std::sin(q[0]), c2 = std::cos(q[0]);
  const double s23 = std::sin(q[0] + q[1]), c23 = std::cos(q[0] + q[1]);
  const double j12 = d64 * c23 - a3 * s23;
  const double j22 = -d64 * s23 - a3 * c23;
  Mat2 J;
  J << j12 - a2 * s2, j12, j22 - a2 * c2, j22;
  return J;
}

Mat2 Planar::inverse_jacobian(const Vec2& q) const {
  const Mat2 J = jacobian(q);
  const double det = J(0, 0) * J(1, 1) - J(0, 1) * J(1, 0);
  Mat2 inv;
  inv << J(1, 1) / det, -J(0, 1) / det, -J(1, 0) / det, J(0, 0) / det;
  return inv;
}

double Planar::singularity_distance_rad(const Vec2& q) const {
  const double d = py_mod(q[1] + psi - M_PI / 2.0, M_PI);
  return std::min(d, M_PI - d);
}

Mat2 Planar::inertia(const Vec2& q) const {
  const double q3 = q[1];
  const double ux = a3 + x3c, uz = z3c;
  const double r3_sq = ux * ux + uz * uz;
  const double u = ux * std::cos(q3) + uz * std::sin(q3);
  const double c2_sq = (a2 + x2c) * (a2 + x2c) + y2c * y2c;
  const double i22 = I3_axis + m3 * r3_sq;
  const double i12 = i22 + m3 * a2 * u;
  const double i11 = I2_axis + m2 * c2_sq + armature2 + i22 + m3 * (a2 * a2 + 2.0 * a2 * u);
  Mat2 I;
  I << i11, i12, i12, i22 + armature3;
  return I;
}

Vec2 Planar::gravity(const Vec2& q) const {
  const double s2 = std::sin(q[0]), c2 = std::cos(q[0]);
  const double s23 = std::sin(q[0] + q[1]), c23 = std::cos(q[0] + q[1]);
  const double s_3 = -g * m3 * ((a3 + x3c) * c23 + z3c * s23);
  const double s_2 = s_3 - g * m3 * a2 * c2 + g * m2 * (y2c * s2 - (a2 + x2c) * c2);
  return Vec2(s_2, s_3);
}

Vec2 Planar::coriolis(const Vec2& q, const Vec2& qd) const {
  const double q3 = q[1];
  const double du = -(a3 + x3c) * std::sin(q3) + z3c * std::cos(q3);
  const double s = m3 * a2 * du;
  const double D00 = s * 2.0, D01 = s * 1.0, D10 = s * 1.0, D11 = s * 0.0;
  const double Dq0 = D00 * qd[0] + D01 * qd[1], Dq1 = D10 * qd[0] + D11 * qd[1];
  const double r0 = qd[0] * D00 + qd[1] * D10, r1 = qd[0] * D01 + qd[1] * D11;
  const double qDq = r0 * qd[0] + r1 * qd[1];
  return Vec2(Dq0 * qd[1] - 0.5 * 0.0, Dq1 * qd[1] - 0.5 * qDq);
}

Mat2 Planar::jacobian_dot(const Vec2& q, const Vec2& qd) const {
  const double qd2 = qd[0], qd3 = qd[1];
  const double w23 = qd2 + qd3;
  const double s2 = std::sin(q[0]), c2 = std::cos(q[0]);
  const double s23 = std::sin(q[0] + q[1]), c23 = std::cos(q[0] + q[1]);
  const double dj12 = (-d64 * s23 - a3 * c23) * w23;
  const double dj22 = (-d64 * c23 + a3 * s23) * w23;
  Mat2 Jd;
  Jd << dj12 - a2 * c2 * qd2, dj12, dj22 + a2 * s2 * qd2, dj22;
  return Jd;
}

// -- set-up (allocates; never called inside the cycle) --------------------------------------
Cycle::Cycle() : rigid_(std::make_unique<RigidBody>()) {}
Cycle::~Cycle() = default;

void Cycle::add_joint(const Mat4& X_parent_joint, double mass_kg, const Vec3& com_m,
                      const Mat3& inertia_kg_m2) {
  rigid_->add_joint(X_parent_joint, mass_kg, com_m, inertia_kg_m2);
}

void Cycle::set_tool(const Mat4& X_joint6_tip, const Vec3& gravity_m_s2,
                     const Vec6& armature_kg_m2) {
  rigid_->set_tool(X_joint6_tip, gravity_m_s2, armature_kg_m2);
}

Vec6 Cycle::gravity(const Vec6& q) { return rigid_->gravity(q); }

Mat3 Cycle::sensor_rotation(const Vec6& q) { return rigid_->tool_pose(q).R_WT; }

Mat6 Cycle::tool_jacobian(const Vec6& q) { return rigid_->tool_jacobian(q); }

// -- the cycle's pieces ---------------------------------------------------------------------
// ReferenceCycle._measure with check_joint_range
int Cycle::measure(const Constants& c, State& s, const Vec6& q) {
  const double step = c.max_joint_rate_rad_s * c.servo_period_s;
  for (int j = 0; j < 6; ++j) {
    const double x = q[j], p = s.q_prev[j];
    if (!(c.joint_limits_rad(j, 0) <= x && x <= c.joint_limits_rad(j, 1))) return JOINT_RANGE;
    if (!(-step <= x - p && x - p <= step)) return JOINT_RANGE;
  }
  const Vec6 qd_raw = (q - s.q_prev) / c.servo_period_s;
  s.q_prev = q;
  if (c.velocity_alpha < 0)
    s.qd = qd_raw;
  else
    s.qd = s.qd + c.velocity_alpha * (qd_raw - s.qd);
  return OK;
}

// ForcePipeline.interface_force, the fused form (eq. 3.36-3.60); MAXFOR for anything the
// staged form stops on
int Cycle::interface_force(const Constants& c, const Vec6& n, int saturation_bits,
                           const Vec6& q, Vec6& F_int) {
  Vec6 F;
  bool stop = saturation_bits != 0;
  for (int i = 0; i < 6; ++i) {
    F[i] = n[i] * c.count_size[i] - c.calibration_So_S[i];  // eq. 3.36-3.38
    if (std::abs(F[i]) > c.force_limits[i] || n[i] >= COUNT_MAX || n[i] <= -COUNT_MAX)
      stop = true;  // eq. 3.39
  }
  if (stop) return MAXFOR;
  // eq. 3.42-3.46: moments about the tool tip
  const double fx = F[0], fy = F[1], fz = F[2];
  double mx = F[3], my = F[4];
  const double mz = F[5];
  mx += c.sensor_to_tip_m * fy;
  my -= c.sensor_to_tip_m * fx;
  // eq. 3.51: world axes, R_WS = 0R6
  const Mat3 R = sensor_rotation(q + c.joint_offsets_rad);
  double Fw[6];
  for (int r = 0; r < 3; ++r) {
    Fw[r] = R(r, 0) * fx + R(r, 1) * fy + R(r, 2) * fz;
    Fw[r + 3] = R(r, 0) * mx + R(r, 1) * my + R(r, 2) * mz;
  }
  // eq. 3.54-3.60: F_int = F_g - F_totext, the sensed weight at r = R_WS cg from the tip
  const Vec3& cg = c.sensed_cg_Tt_S;
  const double rx = R(0, 0) * cg[0] + R(0, 1) * cg[1] + R(0, 2) * cg[2];
  const double ry = R(1, 0) * cg[0] + R(1, 1) * cg[1] + R(1, 2) * cg[2];
  const double w = c.sensed_mass_kg * c.gravity_m_s2;
  F_int << -Fw[0], -Fw[1], -w - Fw[2], -ry * w - Fw[3], rx * w - Fw[4], -Fw[5];
  if (c.deadband) {  // apply_deadband
    for (int i = 0; i < 3; ++i)
      if (std::abs(F_int[i]) <= c.deadband_N) F_int[i] = 0.0;
    for (int i = 3; i < 6; ++i)
      if (std::abs(F_int[i]) <= c.deadband_Nm) F_int[i] = 0.0;
  }
  return OK;
}

// ReferenceCycle._read_force: decode_packet, the sequence number, the loss ring (the
// check_loss_rate part), the missed reads, the pipeline and the force step
int Cycle::read_force(const Constants& c, State& s, const Inputs& in, Outputs& out) {
  out.read = NO_READ;
  if (in.packet_in == NOT_FORCE_TICK) return OK;
  bool fresh = false;
  if (in.packet_in == HARDWARE_FAULT) {
    out.read = FAULT;
  } else {
    const Packet& w = in.packet;
    std::uint32_t checksum = 0;
    for (int k = 0; k < 8; ++k) checksum += static_cast<std::uint32_t>(2 * k + 1) * w[k];
    bool ok = w[0] == HEADER_WORD && w[9] == TRAILER_WORD && w[10] == TRAILER_WORD &&
              w[8] == (checksum & 0xFFFF) && (w[1] & 0x00C0) == 0;
    for (int i = 0; i < 6 && ok; ++i) {
      const int v = w[2 + i] >= 0x8000 ? static_cast<int>(w[2 + i]) - 0x10000 : w[2 + i];
      ok = COUNT_MIN <= v && v <= COUNT_MAX;
      out.counts[i] = v;
    }
    if (!ok) {
      out.read = DECODE_FAULT;
    } else {
      out.saturation_bits = w[1] & 0x3F;
      out.sequence = w[1] >> 8;
      const int last = s.last_sequence;
      const int ahead = ((out.sequence - last) % 256 + 256) % 256;
      fresh = last < 0 || (0 < ahead && ahead < 128);
      out.read = fresh ? FRESH : STALE;
    }
  }
  // the loss ring of the last loss_window reads
  const long slot = s.readings_tried % c.loss_window;
  const bool lost = !fresh;
  s.lost_count += static_cast<int>(lost) - static_cast<int>(s.lost[slot]);
  s.lost[slot] = lost;
  s.readings_tried += 1;
  if (s.readings_tried >= c.loss_window && s.lost_count > c.loss_allowed) return LOSS_RATE;
  if (!fresh) {  // no new sample: F_int is held from the last one
    s.missed += 1;
    return s.missed > c.max_missed_packets ? MISSED_PACKETS : OK;
  }
  s.last_sequence = out.sequence;
  s.missed = 0;
  s.readings += 1;
  Vec6 F_int;
  if (const int status = interface_force(c, out.counts, out.saturation_bits, in.q_rad, F_int))
    return status;
  s.F_int = F_int;
  if (s.has_last_counts) {
    for (int i = 0; i < 6; ++i)
      if (std::abs(out.counts[i] - s.last_counts[i]) > c.force_step_counts[i]) return FORCE_STEP;
  }
  s.last_counts = out.counts;
  s.has_last_counts = true;
  return OK;
}

namespace {
// forcer.control.impedance._force_term
Mat2 force_term_matrix(int term, const Mat2& J, const Mat2& IJM) {
  switch (term) {
    case HOGAN: return J.transpose() - IJM;
    case THESIS: return -(J.transpose() + IJM);
    case POSITIVE: return J.transpose() + IJM;
    default: return Mat2::Zero();
  }
}
}  // namespace

// simplified_law_torque, eq. 3.21 (+ IJM B v0 with the velocity term, section 6.2)
Vec2 Cycle::law_simplified(const Constants& c, const Vec14& k, const Vec2& x0, const Vec2& v0,
                           const Vec2& x, const Vec2& qd23, const Vec2& F_xz) const {
  Mat2 IJM, IJMBJ, FT;
  IJM << k[0], k[1], k[2], k[3];
  IJMBJ << k[4], k[5], k[6], k[7];
  FT << k[8], k[9], k[10], k[11];
  const Vec2 S(k[12], k[13]);
  Vec2 target = c.K_N_per_m.cwiseProduct(x0 - x);
  if (c.velocity_term) target = target + c.B_N_s_per_m.cwiseProduct(v0);
  return ((IJM * target + S) - IJMBJ * qd23) + FT * F_xz;
}

// full_law_torque, eq. 3.20 (A.20) without V, from the present state
Vec2 Cycle::law_full(const Constants& c, const Vec2& q23, const Vec2& qd23, const Vec2& x0,
                     const Vec2& v0, const Vec2& F_xz) const {
  const Planar& p = planar_;
  const Mat2 I = p.inertia(q23);
  const Mat2 J = p.jacobian(q23);
  const Mat2 IJ = I * p.inverse_jacobian(q23);
  Mat2 IJM;
  for (int j = 0; j < 2; ++j) IJM.col(j) = IJ.col(j) / c.M_kg[j];
  const Vec2 x = p.position(q23);
  const Vec2 target = c.K_N_per_m.cwiseProduct(x0 - x) +
                      c.B_N_s_per_m.cwiseProduct(v0 - J * qd23);
  return (((IJM * target + p.gravity(q23)) + force_term_matrix(c.force_term, J, IJM) * F_xz) -
          IJ * (p.jacobian_dot(q23, qd23) * qd23)) + p.coriolis(q23, qd23);
}

// MomentumObserver.compensation: the generalized-momentum residual r of the model's
// dynamics, from the torque sent last cycle and the measured contact (-J^T F_int), which the
// command cancels, each joint's bounded
Vec6 Cycle::observer_compensation(const Constants& c, State& s, const Vec6& q, const Vec6& qd,
                                  const Vec6& gravity_Nm) {
  Mat6 I, C;
  rigid_->momentum_terms(q, qd, I, C);
  const Vec6 p = I * qd;
  if (!s.observer_started) {  // its momentum becomes p(0)
    s.observer_started = true;
    s.observer_p0 = p;
    s.observer_integral.setZero();
    s.observer_residual_Nm.setZero();
    return Vec6::Zero();
  }
  const Vec6 beta = gravity_Nm - C.transpose() * qd;
  const Vec6 contact = rigid_->tool_jacobian(q).transpose() * s.F_int;
  s.observer_integral = s.observer_integral +
                        (((s.tau_sent_Nm - contact) + s.observer_residual_Nm) - beta) *
                            c.servo_period_s;
  s.observer_residual_Nm = c.observer_gain_per_s * ((p - s.observer_p0) - s.observer_integral);
  return (-s.observer_residual_Nm).cwiseMax(-c.observer_limit_Nm).cwiseMin(c.observer_limit_Nm);
}

// ReferenceCycle._add_friction with friction_compensation, or the friction observer
void Cycle::add_friction(const Constants& c, State& s, const Vec6& q, const Vec6& qd,
                         const Vec6& gravity_Nm, Vec6& tau) {
  if (c.friction == OBSERVER) {
    tau += observer_compensation(c, s, q, qd, gravity_Nm);
    return;
  }
  if (c.friction != COULOMB_VISCOUS && c.friction != STICTION) return;
  Vec6 comp;
  for (int j = 0; j < 6; ++j) {
    const bool moving = std::abs(qd[j]) > c.velocity_deadband_rad_s;
    if (moving) {
      const double coulomb = qd[j] > 0.0 ? c.coulomb_positive_Nm[j]
                             : qd[j] < 0.0 ? c.coulomb_negative_Nm[j] : 0.0;
      comp[j] = c.viscous_Nm_s_per_rad[j] * qd[j] + coulomb;
    } else if (c.friction == STICTION) {
      const double demand = tau[j] - gravity_Nm[j], band = c.gravity_error_Nm[j];
      comp[j] = demand > band ? c.static_positive_Nm[j]
                : demand < -band ? c.static_negative_Nm[j] : 0.0;
    } else {
      comp[j] = 0.0;
    }
  }
  tau += comp;
}

// ReferenceCycle._to_current: check_finite, torque to current, the amplifier limits and the
// saturation count
int Cycle::to_current(const Constants& c, State& s, const Vec6& tau, Vec6& current) {
  if (!finite_sum(tau)) return NONFINITE_TORQUE;
  current = tau.cwiseQuotient(c.gear_times_Km_Nm_per_A);
  bool inside = true;
  for (int j = 0; j < 6; ++j)
    inside = inside && -c.current_limit_A[j] < current[j] && current[j] < c.current_limit_A[j];
  if (inside) {
    s.saturated.setZero();
    return OK;
  }
  if (!finite_sum(current)) return NONFINITE_CURRENT;
  bool over = false;
  for (int j = 0; j < 6; ++j) {
    const double limit = c.current_limit_A[j];
    const bool at_limit = std::abs(current[j]) >= limit;
    current[j] = std::min(std::max(current[j], -limit), limit);
    s.saturated[j] = at_limit ? s.saturated[j] + 1 : 0;
    over = over || s.saturated[j] > c.max_saturated_cycles;
  }
  return over ? SATURATED_CURRENT : OK;
}

// ReferenceCycle._frozen_encoder (check_frozen_encoder): every frozen_every ticks, a joint
// whose reading has not moved one count while the torque on it net of gravity and of the
// measured contact (tau - g(q) - J^T F_int, eq. 3.19 at rest) is more than its friction can
// hold; nothing is changed when it stops
int Cycle::frozen_encoder(const Constants& c, State& s, const Vec6& q, const Vec6& tau) {
  if (s.tick % c.frozen_every != 0) return OK;
  bool still[6], any = false;
  for (int j = 0; j < 6; ++j) {
    still[j] = q[j] == s.frozen_q[j];
    any = any || still[j];
  }
  if (!any) {
    s.frozen_q = q;
    s.frozen_count.setZero();
    return OK;
  }
  const Mat6 J = rigid_->tool_jacobian(q);
  const Vec6 g = rigid_->gravity(q);
  const Vec6 net = (tau - g) - J.transpose() * s.F_int;
  Vec6i count;
  for (int j = 0; j < 6; ++j) {
    count[j] = still[j] && std::abs(net[j]) > c.frozen_torque_limit_Nm[j] ? s.frozen_count[j] + 1
                                                                          : 0;
    if (static_cast<double>(count[j] * c.frozen_every) * c.servo_period_s >= c.frozen_window_s)
      return FROZEN_ENCODER;
  }
  s.frozen_q = q;
  s.frozen_count = count;
  return OK;
}

// -- the cycle ------------------------------------------------------------------------------
// ReferenceCycle.__call__
void Cycle::operator()(const Constants& c, State& s, const Inputs& in, Outputs& out) {
  out.status = OK;
  const Vec6& q = in.q_rad;
  if ((out.status = measure(c, s, q))) return;
  const Vec6 qd = s.qd;
  const Vec2 q23 = q.segment<2>(1), qd23 = qd.segment<2>(1);
  const bool six = c.law == SIX_DOF;
  if (in.mode == IMPEDANCE && !six &&
      planar_.singularity_distance_rad(q23) < c.singularity_margin_rad) {
    out.status = SINGULARITY;
    return;
  }
  if ((out.status = read_force(c, s, in, out))) return;
  out.x_xz = planar_.position(q23);
  Vec6 tau;
  if (in.mode == MOVE) {  // joint PD with gravity towards q_ref (the moves between poses)
    s.admittance_live = false;
    out.x0_xz = planar_.position(in.q_ref_rad.segment<2>(1));
    out.gravity_Nm = gravity(q);
    tau = out.gravity_Nm + (c.move_kp_Nm_per_rad.cwiseProduct(in.q_ref_rad - q) -
                            c.move_kv_Nm_s_per_rad.cwiseProduct(qd));
    out.error_W.setZero();
  } else if (six) {  // the six-DOF law on all joints: x0 (x, z) from the table, y and R held
    out.x0_xz = in.x0_xz;
    const Vec3 p0(in.x0_xz[0], in.y0_m, in.x0_xz[1]);
    Vec6 v0_W = Vec6::Zero();
    v0_W[0] = in.v0_xz[0];
    v0_W[2] = in.v0_xz[1];
    LawOutput law;
    if (c.realisation == ADMITTANCE) {
      if (!s.admittance_live) {  // the commanded pose starts at the arm's
        admittance_reset(s, q);
        s.admittance_live = true;
      }
      law = admittance_torque(c, s, q, qd, p0, in.R0_W, v0_W, s.F_int);
    } else {
      law = six_dof_torque(c, q, qd, p0, in.R0_W, v0_W, s.F_int);
    }
    out.error_W = law.error_W;
    out.effective_mass_kg = law.effective_mass_kg;
    out.damping = law.damping;
    out.gravity_Nm = law.gravity_Nm;
    if (!(law.error_W.tail<3>().norm() <= c.max_orientation_error_rad)) {
      out.status = ORIENTATION;
      return;
    }
    if (!(law.effective_mass_kg <= c.stop_mass_kg)) {
      out.status = MANIPULABILITY;
      return;
    }
    tau = law.tau;
  } else {  // the 2-DOF law on joints 2-3, PD on the others
    out.x0_xz = in.x0_xz;
    const Vec2 F_xz(s.F_int[0], s.F_int[2]);
    Vec2 tau23;
    if (c.law == SIMPLIFIED) {
      if (in.coefficient_age > c.max_coefficient_age) {
        out.status = COEFFICIENT_AGE;
        return;
      }
      tau23 = law_simplified(c, in.coefficients, in.x0_xz, in.v0_xz, out.x_xz, qd23, F_xz);
    } else {
      tau23 = law_full(c, q23, qd23, in.x0_xz, in.v0_xz, F_xz);
    }
    out.gravity_Nm = gravity(q);
    tau = (c.kp_Nm_per_rad.cwiseProduct(in.q_ref_rad - q) - c.kv_Nm_s_per_rad.cwiseProduct(qd)) +
          out.gravity_Nm;
    tau.segment<2>(1) = tau23;
    out.error_W.setZero();
  }
  add_friction(c, s, q, qd, out.gravity_Nm, tau);
  out.tau_Nm = tau;
  if ((out.status = to_current(c, s, tau, out.current_A))) return;
  if ((out.status = frozen_encoder(c, s, q, tau))) return;
  // the torque sent (with the observer: what the amplifiers give, G Km times the current)
  s.tau_sent_Nm = c.friction == OBSERVER ? Vec6(out.current_A.cwiseProduct(c.gear_times_Km_Nm_per_A))
                                         : tau;
}

}  // namespace forcer
