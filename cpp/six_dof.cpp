// The six-DOF law of forcer.control.impedance6 (SixDofLaw.torque), eq. 3.20 for six joints in
// the operational-space form; its own file so it compiles beside servo_core.cpp.
#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include "rigid_body.hpp"

namespace forcer {

namespace {

// rotation_vector: log(R) through the unit quaternion with w >= 0 (Shepperd's branches)
Vec3 rotation_vector(const Mat3& R) {
  const double trace = R(0, 0) + R(1, 1) + R(2, 2);
  double w;
  Vec3 v;
  if (trace >= std::max({R(0, 0), R(1, 1), R(2, 2)})) {
    w = 0.5 * std::sqrt(std::max(0.0, 1.0 + trace));
    v = Vec3(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1)) / (4.0 * w);
  } else {
    int i = 0;  // the first largest diagonal entry (numpy's argmax)
    if (R(1, 1) > R(i, i)) i = 1;
    if (R(2, 2) > R(i, i)) i = 2;
    const int j = (i + 1) % 3, k = (i + 2) % 3;
    const double s = 0.5 * std::sqrt(std::max(0.0, 1.0 + R(i, i) - R(j, j) - R(k, k)));
    v[i] = s;
    v[j] = (R(j, i) + R(i, j)) / (4.0 * s);
    v[k] = (R(k, i) + R(i, k)) / (4.0 * s);
    w = (R(k, j) - R(j, k)) / (4.0 * s);
  }
  if (w < 0.0) {
    w = -w;
    v = -v;
  }
  const double s = v.norm();
  if (s < 1e-12) return 2.0 * v;
  return 2.0 * std::atan2(s, w) / s * v;
}

}  // namespace

const SixDofOutput& Servo2::six_dof_torque(const Vec6& q, const Vec6& qd, const Vec3& p0_W,
                                           const Mat3& R0_W, const Vec6& v0_W,
                                           const Vec6& F_int_W) {
  RigidBody& r = *rigid_;
  const SixDof& c = six_dof;
  SixDofOutput& o = six_dof_out;
  // the pose error e = (p0 - p, log(R0 R^T)), world axes
  pinocchio::forwardKinematics(r.model, r.data, q);
  const pinocchio::SE3 X_WT = r.data.oMi[6] * r.X_joint6_tip;
  const Mat3 R_WT = X_WT.rotation();
  o.error_W.head<3>() = p0_W - X_WT.translation();
  o.error_W.tail<3>() = rotation_vector(R0_W * R_WT.transpose());
  Mat6 J = Mat6::Zero();
  pinocchio::computeFrameJacobian(r.model, r.data, q, r.tool_frame,
                                  pinocchio::LOCAL_WORLD_ALIGNED, J);
  const Vec6 v = J * qd;
  // Gains6.in_world: R6 diag(.) R6^T with R6 = diag(R_WF, R_WF)
  const Mat3 R_WF = c.task_frame == WORLD ? Mat3::Identity() : c.task_frame == TOOL ? R_WT : c.R_WF;
  Mat6 R6 = Mat6::Zero();
  R6.topLeftCorner<3, 3>() = R_WF;
  R6.bottomRightCorner<3, 3>() = R_WF;
  Mat6 RK, RB, RM;
  for (int j = 0; j < 6; ++j) {
    RK.col(j) = R6.col(j) * c.K[j];
    RB.col(j) = R6.col(j) * c.B[j];
    RM.col(j) = R6.col(j) / c.M[j];
  }
  const Mat6 K_W = RK * R6.transpose(), B_W = RB * R6.transpose(), Minv_W = RM * R6.transpose();
  const Vec6 spring = K_W * o.error_W + B_W * (v0_W - v);
  o.gravity_Nm = pinocchio::computeGeneralizedGravity(r.model, r.data, q);
  pinocchio::crba(r.model, r.data, q);
  const Mat6 upper = r.data.M;
  const Mat6 I = Mat6(upper.triangularView<Eigen::Upper>()) +
                 Mat6(upper.triangularView<Eigen::StrictlyUpper>()).transpose();
  // SixDofLaw.cartesian_inertia: the damped least-squares Lambda
  const double L = c.length_scale_m;
  Vec6 S;
  S << 1.0, 1.0, 1.0, L, L, L;
  const Mat6 Js = S.asDiagonal() * J;
  Mat6 inverse = Js * I.partialPivLu().solve(Mat6(Js.transpose()));
  inverse = 0.5 * (inverse + Mat6(inverse.transpose()));
  const Eigen::SelfAdjointEigenSolver<Mat6> eigen(inverse);
  Vec6 mu = eigen.eigenvalues();
  const Mat6& U = eigen.eigenvectors();
  const double mu_min = std::max(mu[0], 0.0);
  const double mu_0 = 1.0 / c.damping_mass_kg;
  const double damping2 = std::max(0.0, mu_0 * mu_0 - mu_min * mu_min);
  mu = mu.cwiseMax(0.0);
  Vec6 f;
  for (int i = 0; i < 6; ++i) f[i] = damping2 > 0 ? mu[i] / (mu[i] * mu[i] + damping2) : 1.0 / mu[i];
  const Mat6 Lam = ((U * f.asDiagonal()) * U.transpose()).cwiseProduct(S * S.transpose());
  o.effective_mass_kg =
      mu_min <= 0.0 ? std::numeric_limits<double>::infinity() : 1.0 / mu_min;
  o.damping = std::sqrt(damping2);
  if (c.force_term == STIFFNESS) {
    o.tau = J.transpose() * spring + o.gravity_Nm;
    return o;
  }
  const Mat6 LMinv = Lam * Minv_W;
  // J_dot q_d: the tip's classical acceleration at q_dd = 0
  const Vec6 no_acceleration = Vec6::Zero();
  pinocchio::forwardKinematics(r.model, r.data, q, qd, no_acceleration);
  const Vec6 Jdot_qd = pinocchio::getFrameClassicalAcceleration(
                           r.model, r.data, 6, r.X_joint6_tip, pinocchio::LOCAL_WORLD_ALIGNED)
                           .toVector();
  Vec6 wrench = LMinv * spring - Lam * Jdot_qd;
  const Vec6& F = F_int_W;
  if (c.force_term == HOGAN) wrench += F - LMinv * F;
  else if (c.force_term == THESIS) wrench -= F + LMinv * F;
  else if (c.force_term == POSITIVE) wrench += F + LMinv * F;
  const Vec6 coriolis = pinocchio::computeCoriolisMatrix(r.model, r.data, q, qd) * qd;
  o.tau = (J.transpose() * wrench + coriolis) + o.gravity_Nm;
  return o;
}

// ServoProcessor._run_six_dof's loop body with check_six_dof, _add_friction and the command
int Servo2::cycle6(const Vec6& q, int packet_in, const Packet& packet) {
  if (const int status = measure(q)) return status;
  const Vec6 qd = state.qd;
  if (const int status = read_force(q, packet_in, packet)) return status;
  next_set_point();
  const SixDof& six = six_dof;
  const Vec3 p0(out.x0_xz[0], six.y0_m, out.x0_xz[1]);
  Vec6 v0_W = Vec6::Zero();
  v0_W[0] = out.v0_xz[0];
  v0_W[2] = out.v0_xz[1];
  const SixDofOutput& o = six_dof_torque(q, qd, p0, six.R0_W, v0_W, state.F_int);
  if (!(o.error_W.tail<3>().norm() <= six.max_orientation_error_rad)) return ORIENTATION;
  if (!(o.effective_mass_kg <= six.stop_mass_kg)) return MANIPULABILITY;
  Vec6 tau = o.tau;
  add_friction(qd, o.gravity_Nm, tau);
  out.tau_Nm = tau;
  out.x_xz = constants.planar.position(q.segment<2>(1));
  return to_current(tau, out.current_A);
}

}  // namespace forcer
