// The six-DOF law of forcer.control.impedance6 (SixDofLaw.torque), eq. 3.20 for six joints in
// the operational-space form; its own file so it compiles beside servo_core.cpp.
#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>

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


// A = L L^T for the symmetric positive definite A (Cholesky), in plain loops: Eigen's LLT and
// triangular solves work on dynamic-size blocks, several times slower at 6x6
Mat6 cholesky(const Mat6& A) {
  Mat6 L = Mat6::Zero();
  for (int j = 0; j < 6; ++j) {
    double s = A(j, j);
    for (int k = 0; k < j; ++k) s -= L(j, k) * L(j, k);
    L(j, j) = std::sqrt(s);
    const double inverse = 1.0 / L(j, j);
    for (int i = j + 1; i < 6; ++i) {
      double t = A(i, j);
      for (int k = 0; k < j; ++k) t -= L(i, k) * L(j, k);
      L(i, j) = t * inverse;
    }
  }
  return L;
}

// L^-1 B for the lower-triangular L (forward substitution, row by row: the six columns'
// sums are independent of each other)
Mat6 lower_solve(const Mat6& L, const Mat6& B) {
  Mat6 X;
  for (int i = 0; i < 6; ++i) {
    const double inverse = 1.0 / L(i, i);
    for (int c = 0; c < 6; ++c) {
      double t = B(i, c);
      for (int k = 0; k < i; ++k) t -= L(i, k) * X(k, c);
      X(i, c) = t * inverse;
    }
  }
  return X;
}

// A^-1 b for A = L L^T (forward, then backward substitution)
Vec6 cholesky_solve(const Mat6& L, const Vec6& b) {
  const Vec6 inverse = L.diagonal().cwiseInverse();
  Vec6 y;
  for (int i = 0; i < 6; ++i) {
    double t = b[i];
    for (int k = 0; k < i; ++k) t -= L(i, k) * y[k];
    y[i] = t * inverse[i];
  }
  for (int i = 5; i >= 0; --i) {
    double t = y[i];
    for (int k = i + 1; k < 6; ++k) t -= L(k, i) * y[k];
    y[i] = t * inverse[i];
  }
  return y;
}

// The smallest eigenvalue of the symmetric positive semi-definite A (numpy's eigh()[0][0];
// 0 if A is not positive definite), no eigenvectors: Householder reduction to a tridiagonal T
// (Golub & Van Loan 8.3.1), then Laguerre's iteration on det(T - x) from x = 0, below every
// eigenvalue, from where it rises monotonically to the smallest (all the roots are real),
// cubically for a simple one. Its sums s1 = sum 1/(mu_i - x) and s2 = sum 1/(mu_i - x)^2 come
// from the pivots d_k of T - x = L D L^T (a Sturm sequence) and their derivatives.
double smallest_eigenvalue(const Mat6& A) {
  Mat6 T = A;
  for (int k = 0; k < 4; ++k) {
    // the reflection H = 1 - beta v v^T taking T(k+1:, k) onto alpha e_(k+1)
    double tail2 = 0.0;
    for (int i = k + 2; i < 6; ++i) tail2 += T(i, k) * T(i, k);
    if (tail2 == 0.0) continue;
    const double x0 = T(k + 1, k);
    const double alpha = x0 > 0.0 ? -std::sqrt(x0 * x0 + tail2) : std::sqrt(x0 * x0 + tail2);
    double v[6] = {0, 0, 0, 0, 0, 0}, p[6] = {0, 0, 0, 0, 0, 0};
    for (int i = k + 2; i < 6; ++i) v[i] = T(i, k);
    v[k + 1] = x0 - alpha;
    const double beta = 2.0 / (tail2 + v[k + 1] * v[k + 1]);
    // T <- H T H on the trailing block: p = beta T v, w = p - (beta/2)(p.v) v, T -= v w^T + w v^T
    double pv = 0.0;
    for (int i = k + 1; i < 6; ++i) {
      double t = 0.0;
      for (int j = k + 1; j < 6; ++j) t += T(i, j) * v[j];
      p[i] = beta * t;
      pv += p[i] * v[i];
    }
    for (int i = k + 1; i < 6; ++i) p[i] -= 0.5 * beta * pv * v[i];
    for (int i = k + 1; i < 6; ++i)
      for (int j = k + 1; j < 6; ++j) T(i, j) -= v[i] * p[j] + p[i] * v[j];
    T(k + 1, k) = alpha;
  }
  // T: a on the diagonal, b below it; the iteration stops where its step is within rounding
  // of T's norm (the accuracy of any backward-stable method)
  double a[6], b2[5], norm = 0.0;
  for (int i = 0; i < 6; ++i) a[i] = T(i, i);
  for (int i = 0; i < 5; ++i) b2[i] = T(i + 1, i) * T(i + 1, i);
  for (int i = 0; i < 6; ++i)
    norm = std::max(norm, std::abs(a[i]) + (i > 0 ? std::abs(T(i, i - 1)) : 0.0) +
                              (i < 5 ? std::abs(T(i + 1, i)) : 0.0));
  const double tolerance = 4.0 * std::numeric_limits<double>::epsilon() * norm;
  double x = 0.0;
  for (int iteration = 0; iteration < 60; ++iteration) {
    // d_0 = a_0 - x, d_k = a_k - x - b_(k-1)^2 / d_(k-1); g_k = -d_k', h_k = g_k';
    // s1 = sum g_k / d_k, s2 = sum h_k / d_k + (g_k / d_k)^2. A pivot <= 0: x is at the
    // smallest eigenvalue (to rounding), or A is not positive definite (x = 0)
    double d = a[0] - x, g = 1.0, h = 0.0;
    if (!(d > 0.0)) return x;
    double r = 1.0 / d, s1 = r, s2 = r * r;
    for (int k = 1; k < 6; ++k) {
      const double t = b2[k - 1] * r * r;
      h = t * (h + 2.0 * g * g * r);
      g = 1.0 + t * g;
      d = a[k] - x - b2[k - 1] * r;
      if (!(d > 0.0)) return x;
      r = 1.0 / d;
      s1 += g * r;
      s2 += h * r + g * g * r * r;
    }
    // Laguerre's step for degree n = 6 (at most 60: a cluster of equal eigenvalues converges
    // linearly, by a factor of 0.42 or less a step)
    const double step = 6.0 / (s1 + std::sqrt(std::max(0.0, 5.0 * (6.0 * s2 - s1 * s1))));
    x += step;
    if (!(step > tolerance)) return x;
  }
  return x;
}

// R6 diag(d) R6^T x with R6 = diag(R, R) (Gains6.in_world's K_W, B_W, M^-1_W applied to x)
Vec6 in_world(const Mat3& R, const Vec6& d, const Vec6& x) {
  Vec6 y;
  y.head<3>() = R * (d.head<3>().cwiseProduct(R.transpose() * x.head<3>()));
  y.tail<3>() = R * (d.tail<3>().cwiseProduct(R.transpose() * x.tail<3>()));
  return y;
}

}  // namespace

const SixDofOutput& Servo2::six_dof_torque(const Vec6& q, const Vec6& qd, const Vec3& p0_W,
                                           const Mat3& R0_W, const Vec6& v0_W,
                                           const Vec6& F_int_W) {
  const pinocchio::Model& model = rigid_->model;
  pinocchio::Data& data = rigid_->data;
  const SixDof& c = six_dof;
  SixDofOutput& o = six_dof_out;
  // the one kinematics pass: the CRBA in world axes also leaves the joint placements oMi, the
  // joint Jacobians J (world axes, about the world origin) and each subtree's composite
  // inertia oYcrb
  pinocchio::crba(model, data, q, pinocchio::Convention::WORLD);
  // the pose error e = (p0 - p, log(R0 R^T)), world axes
  const pinocchio::SE3 X_WT = data.oMi[6] * rigid_->X_joint6_tip;
  const Mat3 R_WT = X_WT.rotation();
  const Vec3 p = X_WT.translation();
  o.error_W.head<3>() = p0_W - p;
  o.error_W.tail<3>() = rotation_vector(R0_W * R_WT.transpose());
  Mat6 J = Mat6::Zero();
  pinocchio::getFrameJacobian(model, data, 6, rigid_->X_joint6_tip,
                              pinocchio::LOCAL_WORLD_ALIGNED, J);
  const Vec6 v = J * qd;
  // Gains6.in_world: R6 diag(.) R6^T with R6 = diag(R_WF, R_WF)
  const Mat3 R_WF = c.task_frame == WORLD ? Mat3::Identity() : c.task_frame == TOOL ? R_WT : c.R_WF;
  const Vec6 spring = in_world(R_WF, c.K, o.error_W) + in_world(R_WF, c.B, v0_W - v);
  // S(q): each joint holds up its subtree, J_j . (Y_subtree (-g))
  const pinocchio::Motion up = -model.gravity;
  for (int j = 0; j < 6; ++j)
    o.gravity_Nm[j] = pinocchio::Motion(data.J.col(j)).dot(data.oYcrb[j + 1] * up);
  const Mat6 upper = data.M;
  const Mat6 I = Mat6(upper.triangularView<Eigen::Upper>()) +
                 Mat6(upper.triangularView<Eigen::StrictlyUpper>()).transpose();
  // SixDofLaw.cartesian_inertia: the damped least-squares Lambda; here Lambda_s^-1 = S J I^-1
  // J^T S = X^T X with X = L^-1 (S J)^T, I = L L^T
  const double L = c.length_scale_m;
  Vec6 S;
  S << 1.0, 1.0, 1.0, L, L, L;
  const Mat6 X = lower_solve(cholesky(I), (S.asDiagonal() * J).transpose());
  Mat6 inverse = X.transpose() * X;
  inverse = 0.5 * (inverse + Mat6(inverse.transpose()));
  const double mu_min = std::max(smallest_eigenvalue(inverse), 0.0);
  const double mu_0 = 1.0 / c.damping_mass_kg;
  const double damping2 = std::max(0.0, mu_0 * mu_0 - mu_min * mu_min);
  o.effective_mass_kg =
      mu_min <= 0.0 ? std::numeric_limits<double>::infinity() : 1.0 / mu_min;
  o.damping = std::sqrt(damping2);
  if (c.force_term == STIFFNESS) {
    o.tau = J.transpose() * spring + o.gravity_Nm;
    return o;
  }
  // Newton-Euler in world axes at q_dd = 0 on the CRBA's joint Jacobians J_j (each joint axis
  // turns with its body, d/dt J_j = v_j x J_j): the body twists v_j and accelerations a_j
  pinocchio::Motion twist[6], acceleration[6];
  pinocchio::Motion vj = pinocchio::Motion::Zero(), aj = pinocchio::Motion::Zero();
  for (int j = 0; j < 6; ++j) {
    const pinocchio::Motion joint(Vec6(data.J.col(j) * qd[j]));
    vj += joint;
    aj += vj.cross(joint);
    twist[j] = vj;
    acceleration[j] = aj;
  }
  // J_dot q_d: the tool tip's classical acceleration at q_dd = 0
  const Vec3 w6 = twist[5].angular();
  Vec6 Jdot_qd;
  Jdot_qd << acceleration[5].linear() + acceleration[5].angular().cross(p) +
                 w6.cross(twist[5].linear() + w6.cross(p)),
      acceleration[5].angular();
  // C(q, q_d): the bodies' Newton-Euler forces summed from the tip inwards, on each joint axis
  Vec6 coriolis;
  pinocchio::Force f = pinocchio::Force::Zero();
  for (int j = 5; j >= 0; --j) {
    const pinocchio::Inertia Y = data.oMi[j + 1].act(model.inertias[j + 1]);
    f += Y * acceleration[j] + twist[j].cross(Y * twist[j]);
    coriolis[j] = pinocchio::Motion(data.J.col(j)).dot(f);
  }
  // the wrench LMinv spring - Lam J_dot q_d + the force term (hogan + F - LMinv F, thesis
  // - F - LMinv F, positive + F + LMinv F), gathered as Lam (M^-1_W (spring -+ F) - J_dot q_d) +- F
  const Vec6& F = F_int_W;
  Vec6 inner = spring, outer = Vec6::Zero();
  if (c.force_term == HOGAN) {
    inner -= F;
    outer = F;
  } else if (c.force_term == THESIS) {
    inner -= F;
    outer = -F;
  } else if (c.force_term == POSITIVE) {
    inner += F;
    outer = F;
  }
  const Vec6 Sw = S.cwiseProduct(in_world(R_WF, c.M.cwiseInverse(), inner) - Jdot_qd);
  // Lam w = S Lambda_s S w; Lambda_s = U diag(mu_i / (mu_i^2 + lambda^2)) U^T when damped, else
  // (Lambda_s^-1)^-1 (by its Cholesky factor; the same as U diag(1 / mu_i) U^T)
  Vec6 Lam_w;
  if (damping2 > 0) {
    const Eigen::SelfAdjointEigenSolver<Mat6> eigen(inverse);
    const Vec6 mu = eigen.eigenvalues().cwiseMax(0.0);
    const Mat6& U = eigen.eigenvectors();
    Vec6 scale;
    for (int i = 0; i < 6; ++i) scale[i] = mu[i] / (mu[i] * mu[i] + damping2);
    Lam_w = S.cwiseProduct(U * scale.cwiseProduct(U.transpose() * Sw));
  } else {
    Lam_w = S.cwiseProduct(cholesky_solve(cholesky(inverse), Sw));
  }
  const Vec6 wrench = Lam_w + outer;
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
