// The 2-DOF servo cycle; see servo_core.hpp. Each function names its Python counterpart.
#include "coordinator/servo_core.hpp"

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
Servo2::Servo2() : rigid_(std::make_unique<RigidBody>()) {}
Servo2::~Servo2() = default;

void Servo2::add_joint(const Mat4& X_parent_joint, double mass_kg, const Vec3& com_m,
                       const Mat3& inertia_kg_m2) {
  rigid_->add_joint(X_parent_joint, mass_kg, com_m, inertia_kg_m2);
}

void Servo2::set_tool(const Mat4& X_joint6_tip, const Vec3& gravity_m_s2,
                      const Vec6& armature_kg_m2) {
  rigid_->set_tool(X_joint6_tip, gravity_m_s2, armature_kg_m2);
}

void Servo2::set_table(
    const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>>& p,
    const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>>& v,
    int interpolations) {
  if (p.rows() == 0 || p.rows() != v.rows())
    throw std::invalid_argument("set points and velocities must be (n, 2) with n >= 1");
  if (interpolations < 0) throw std::invalid_argument("interpolations must be >= 0");
  positions_.resize(p.rows());
  velocities_.resize(p.rows());
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    positions_[i] = p.row(i).transpose();
    velocities_[i] = v.row(i).transpose();
  }
  interpolations_ = interpolations;
}

void Servo2::set_loss_window(int window) {
  if (window < 1) throw std::invalid_argument("loss_window must be >= 1");
  lost_.assign(window, false);
}

void Servo2::set_lost(const std::vector<bool>& lost) {
  if (lost.size() != lost_.size()) throw std::invalid_argument("lost ring of the wrong size");
  lost_ = lost;
}

Vec6 Servo2::gravity(const Vec6& q) { return rigid_->gravity(q); }

Mat3 Servo2::sensor_rotation(const Vec6& q) { return rigid_->tool_pose(q).R_WT; }

// -- the cycle's pieces ---------------------------------------------------------------------
// ServoProcessor._measure with check_joint_range
int Servo2::measure(const Vec6& q) {
  const Constants& c = constants;
  const double step = c.max_joint_rate_rad_s * c.servo_period_s;
  for (int j = 0; j < 6; ++j) {
    const double x = q[j], p = state.q_prev[j];
    if (!(c.joint_limits_rad(j, 0) <= x && x <= c.joint_limits_rad(j, 1))) return JOINT_RANGE;
    if (!(-step <= x - p && x - p <= step)) return JOINT_RANGE;
  }
  const Vec6 qd_raw = (q - state.q_prev) / c.servo_period_s;
  state.q_prev = q;
  if (c.velocity_alpha < 0)
    state.qd = qd_raw;
  else
    state.qd = state.qd + c.velocity_alpha * (qd_raw - state.qd);
  return OK;
}

// ServoProcessor._count_loss (the check_loss_rate part returned as a Status)
void Servo2::count_loss(bool lost) {
  const std::size_t slot = static_cast<std::size_t>(state.readings_tried % lost_.size());
  state.lost_count += static_cast<int>(lost) - static_cast<int>(lost_[slot]);
  lost_[slot] = lost;
  state.readings_tried += 1;
}

// ForcePipeline.interface_force, the fused form (eq. 3.36-3.60); MAXFOR for anything the
// staged form stops on
int Servo2::interface_force(const Vec6& n, int saturation_bits, const Vec6& q, Vec6& F_int) {
  const Constants& c = constants;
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
  const double w = c.sensed_weight_N;
  F_int << -Fw[0], -Fw[1], -w - Fw[2], -ry * w - Fw[3], rx * w - Fw[4], -Fw[5];
  if (c.deadband) {  // apply_deadband
    for (int i = 0; i < 3; ++i)
      if (std::abs(F_int[i]) <= c.deadband_N) F_int[i] = 0.0;
    for (int i = 3; i < 6; ++i)
      if (std::abs(F_int[i]) <= c.deadband_Nm) F_int[i] = 0.0;
  }
  return OK;
}

// ServoProcessor._read_force with decode_packet and the checks of a read
int Servo2::read_force(const Vec6& q, int packet_in, const Packet& w) {
  out.read = NO_READ;
  if (packet_in == NOT_FORCE_TICK) return OK;
  bool fresh = false;
  if (packet_in == HARDWARE_FAULT) {
    out.read = FAULT;
  } else {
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
      const int last = state.last_sequence;
      const int ahead = ((out.sequence - last) % 256 + 256) % 256;
      fresh = last < 0 || (0 < ahead && ahead < 128);
      out.read = fresh ? FRESH : STALE;
    }
  }
  count_loss(!fresh);
  if (state.readings_tried >= static_cast<long>(lost_.size()) &&
      state.lost_count > constants.loss_allowed)
    return LOSS_RATE;
  if (!fresh) {  // no new sample: F_int is held from the last one
    state.missed += 1;
    return state.missed > constants.max_missed_packets ? MISSED_PACKETS : OK;
  }
  state.last_sequence = out.sequence;
  state.missed = 0;
  state.readings += 1;
  Vec6 F_int;
  if (const int status = interface_force(out.counts, out.saturation_bits, q, F_int)) return status;
  state.F_int = F_int;
  if (state.has_last_counts) {
    for (int i = 0; i < 6; ++i)
      if (std::abs(out.counts[i] - state.last_counts[i]) > constants.force_step_counts[i])
        return FORCE_STEP;
  }
  state.last_counts = out.counts;
  state.has_last_counts = true;
  return OK;
}

// Interpolator.next
void Servo2::next_set_point() {
  const std::size_t n = positions_.size();
  if (state.lead_done < state.lead_cycles) {
    state.lead_done += 1;
    const double s = static_cast<double>(state.lead_done) / static_cast<double>(state.lead_cycles);
    const double blend = s * s * (3 - 2 * s);
    out.x0_xz = state.lead_from + blend * (positions_[0] - state.lead_from);
    out.v0_xz.setZero();
  } else {
    const long per = interpolations_ + 1;
    const long i = state.cycle / per, j = state.cycle % per;
    state.cycle += 1;
    if (i >= static_cast<long>(n) - 1) {
      out.x0_xz = positions_[n - 1];
      out.v0_xz = velocities_[n - 1];
    } else {
      const double s = static_cast<double>(j) / static_cast<double>(per);
      out.x0_xz = positions_[i] + s * (positions_[i + 1] - positions_[i]);
      out.v0_xz = velocities_[i] + s * (velocities_[i + 1] - velocities_[i]);
    }
  }
  // Interpolator.set_point_index
  const long k = state.cycle - 1;
  long index = k < 0 ? -1 : k / (interpolations_ + 1);
  if (index > static_cast<long>(n) - 1) index = static_cast<long>(n) - 1;
  out.set_point = static_cast<int>(index);
}

// forcer.control.impedance._force_term
Mat2 Servo2::force_term(const Mat2& J, const Mat2& IJM) const {
  switch (constants.force_term) {
    case HOGAN: return J.transpose() - IJM;
    case THESIS: return -(J.transpose() + IJM);
    case POSITIVE: return J.transpose() + IJM;
    default: return Mat2::Zero();
  }
}

// simplified_law_torque, eq. 3.21 (+ IJM B v0 with the velocity term, section 6.2)
Vec2 Servo2::law_simplified(const Vec14& c, const Vec2& x0, const Vec2& v0, const Vec2& x,
                            const Vec2& qd23, const Vec2& F_xz) const {
  Mat2 IJM, IJMBJ, FT;
  IJM << c[0], c[1], c[2], c[3];
  IJMBJ << c[4], c[5], c[6], c[7];
  FT << c[8], c[9], c[10], c[11];
  const Vec2 S(c[12], c[13]);
  Vec2 target = constants.K_N_per_m.cwiseProduct(x0 - x);
  if (constants.velocity_term) target = target + constants.B_N_s_per_m.cwiseProduct(v0);
  return ((IJM * target + S) - IJMBJ * qd23) + FT * F_xz;
}

// full_law_torque, eq. 3.20 (A.20) without V, from the present state
Vec2 Servo2::law_full(const Vec2& q23, const Vec2& qd23, const Vec2& x0, const Vec2& v0,
                      const Vec2& F_xz) const {
  const Planar& p = constants.planar;
  const Mat2 I = p.inertia(q23);
  const Mat2 J = p.jacobian(q23);
  const Mat2 IJ = I * p.inverse_jacobian(q23);
  Mat2 IJM;
  for (int j = 0; j < 2; ++j) IJM.col(j) = IJ.col(j) / constants.M_kg[j];
  const Vec2 x = p.position(q23);
  const Vec2 target = constants.K_N_per_m.cwiseProduct(x0 - x) +
                      constants.B_N_s_per_m.cwiseProduct(v0 - J * qd23);
  return (((IJM * target + p.gravity(q23)) + force_term(J, IJM) * F_xz) -
          IJ * (p.jacobian_dot(q23, qd23) * qd23)) + p.coriolis(q23, qd23);
}

// ServoProcessor._add_friction with friction_compensation
void Servo2::add_friction(const Vec6& qd, const Vec6& gravity_Nm, Vec6& tau) const {
  const Constants& c = constants;
  if (c.friction == FRICTION_NONE) return;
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

// the command part of ServoProcessor._send and _saturate
int Servo2::to_current(const Vec6& tau, Vec6& current) {
  const Constants& c = constants;
  if (!finite_sum(tau)) return NONFINITE_TORQUE;
  current = tau.cwiseQuotient(c.gear_times_Km_Nm_per_A);
  bool inside = true;
  for (int j = 0; j < 6; ++j)
    inside = inside && -c.current_limit_A[j] < current[j] && current[j] < c.current_limit_A[j];
  if (inside) {
    state.saturated.setZero();
    return OK;
  }
  if (!finite_sum(current)) return NONFINITE_CURRENT;
  bool over = false;
  for (int j = 0; j < 6; ++j) {
    const double limit = c.current_limit_A[j];
    const bool at_limit = std::abs(current[j]) >= limit;
    current[j] = std::min(std::max(current[j], -limit), limit);
    state.saturated[j] = at_limit ? state.saturated[j] + 1 : 0;
    over = over || state.saturated[j] > c.max_saturated_cycles;
  }
  return over ? SATURATED_CURRENT : OK;
}

// ServoProcessor.run_impedance's loop body, 2-DOF laws
int Servo2::cycle(const Vec6& q, int packet_in, const Packet& packet, const Vec14& coefficients,
                  int coefficient_age, const Vec6& q_hold_rad) {
  const Constants& c = constants;
  if (const int status = measure(q)) return status;
  const Vec6 qd = state.qd;
  const Vec2 q23 = q.segment<2>(1), qd23 = qd.segment<2>(1);
  if (c.planar.singularity_distance_rad(q23) < c.singularity_margin_rad) return SINGULARITY;
  if (const int status = read_force(q, packet_in, packet)) return status;
  next_set_point();
  const Vec2 F_xz(state.F_int[0], state.F_int[2]);
  out.x_xz = c.planar.position(q23);
  Vec2 tau23;
  if (c.law == SIMPLIFIED) {
    if (coefficient_age > c.max_coefficient_age) return COEFFICIENT_AGE;
    tau23 = law_simplified(coefficients, out.x0_xz, out.v0_xz, out.x_xz, qd23, F_xz);
  } else {
    tau23 = law_full(q23, qd23, out.x0_xz, out.v0_xz, F_xz);
  }
  const Vec6 g = gravity(q);
  Vec6 tau = (c.kp_Nm_per_rad.cwiseProduct(q_hold_rad - q) - c.kv_Nm_s_per_rad.cwiseProduct(qd)) + g;
  tau.segment<2>(1) = tau23;
  add_friction(qd, g, tau);
  out.tau_Nm = tau;
  return to_current(tau, out.current_A);
}

}  // namespace forcer
