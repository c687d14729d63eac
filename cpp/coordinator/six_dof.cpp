// The six-DOF law of forcer.control.impedance6 (SixDofLaw.torque), eq. 3.20 for six joints in
// the operational-space form, and its admittance realisation (forcer.control.admittance6,
// AdmittanceLaw.torque); its own file so it compiles beside cycle.cpp.
#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "coordinator/cycle.hpp"
#include "coordinator/rigid_body.hpp"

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

// rotation_matrix: exp([w]x), the rotation by |w| rad about w / |w| (Rodrigues; the series to
// second order below 1e-8 rad, as forcer.spatial.rotation_matrix)
Mat3 rotation_matrix(const Vec3& w) {
  const double angle = w.norm();
  Mat3 W;
  W << 0.0, -w[2], w[1], w[2], 0.0, -w[0], -w[1], w[0], 0.0;
  if (angle < 1e-8) return (Mat3::Identity() + W) + 0.5 * W * W;
  return (Mat3::Identity() + std::sin(angle) / angle * W) +
         (1.0 - std::cos(angle)) / (angle * angle) * W * W;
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

// Gains6.R_WF_now: the task frame's orientation in world at the tool orientation R_WT
Mat3 task_frame(const Constants& c, const Mat3& R_WT) {
  return c.task_frame == WORLD ? Mat3::Identity() : c.task_frame == TOOL ? R_WT : c.R_WF;
}

// the pose error (p0 - p, log(R0 R^T)), world axes
Vec6 pose_error(const Vec3& p0_W, const Mat3& R0_W, const Vec3& p_W, const Mat3& R_WT) {
  Vec6 e;
  e.head<3>() = p0_W - p_W;
  e.tail<3>() = rotation_vector(R0_W * R_WT.transpose());
  return e;
}

// SixDofLaw.cartesian_inertia's measure and schedule: Lambda_s^-1 = S J I^-1 J^T S = X^T X
// with X = L^-1 (S J)^T, I = L L^T (S = diag(1, 1, 1, L, L, L)); its smallest eigenvalue
// mu_min, the damping lambda^2 = max(0, mu_0^2 - mu_min^2), and the largest effective mass
// 1 / mu_min (infinity at mu_min = 0) and lambda set in `o`
struct Manipulability {
  Vec6 S;
  Mat6 inverse;
  double damping2 = 0.0;
};

Manipulability manipulability(const Constants& c, const Mat6& J, const Mat6& I, LawOutput& o) {
  Manipulability m;
  const double L = c.length_scale_m;
  m.S << 1.0, 1.0, 1.0, L, L, L;
  const Mat6 X = lower_solve(cholesky(I), (m.S.asDiagonal() * J).transpose());
  m.inverse = X.transpose() * X;
  m.inverse = 0.5 * (m.inverse + Mat6(m.inverse.transpose()));
  const double mu_min = std::max(smallest_eigenvalue(m.inverse), 0.0);
  const double mu_0 = 1.0 / c.damping_mass_kg;
  m.damping2 = std::max(0.0, mu_0 * mu_0 - mu_min * mu_min);
  o.effective_mass_kg =
      mu_min <= 0.0 ? std::numeric_limits<double>::infinity() : 1.0 / mu_min;
  o.damping = std::sqrt(m.damping2);
  return m;
}

}  // namespace

LawOutput Cycle::six_dof_torque(const Constants& c, const Vec6& q, const Vec6& qd,
                                const Vec3& p0_W, const Mat3& R0_W, const Vec6& v0_W,
                                const Vec6& F_int_W) {
  LawOutput o;
  const ToolKinematics k = rigid_->kinematics(q);
  const Mat3& R_WT = k.R_WT;
  const Vec3& p = k.p_W;
  const Mat6& J = k.J;
  o.error_W = pose_error(p0_W, R0_W, p, R_WT);
  const Vec6 v = J * qd;
  // Gains6.in_world: R6 diag(.) R6^T with R6 = diag(R_WF, R_WF)
  const Mat3 R_WF = task_frame(c, R_WT);
  const Vec6 spring =
      in_world(R_WF, c.six_dof_K, o.error_W) + in_world(R_WF, c.six_dof_B, v0_W - v);
  // S(q): each joint holds up its subtree
  o.gravity_Nm = rigid_->subtree_gravity();
  // SixDofLaw.cartesian_inertia: the damped least-squares Lambda
  const Manipulability m = manipulability(c, J, k.I, o);
  const Vec6& S = m.S;
  const Mat6& inverse = m.inverse;
  const double damping2 = m.damping2;
  if (c.force_term == STIFFNESS) {
    o.tau = J.transpose() * spring + o.gravity_Nm;
    return o;
  }
  // J_dot q_d and C(q, q_d) by Newton-Euler at q_dd = 0
  Vec6 Jdot_qd, coriolis;
  rigid_->velocity_terms(qd, p, Jdot_qd, coriolis);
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
  const Vec6 Sw = S.cwiseProduct(in_world(R_WF, c.six_dof_M.cwiseInverse(), inner) - Jdot_qd);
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

// AdmittanceLaw.torque, in its order of operations. The admittance (eq. 3.9 in six
// dimensions, the commanded pose's own error e_c = (p0 - p_c, log(R0 R_c^T)))
//     M (dv_c/dt) = K e_c + B (v0 - v_c) - F_int
// integrated semi-implicitly by the servo period dt: v_c first, then p_c and R_c <-
// exp([w_c dt]x) R_c with the new v_c. Then one Newton step of the commanded joints onto the
// commanded pose with J(q_c), q_c += J(q_c)^-1 (the pose error at q_c), q_c_dot =
// J(q_c)^-1 v_c, unless the manipulability stop (the largest effective mass at q_c over
// stop_mass_kg) holds, where the output is gravity alone with no pose error (cycle6 stops on
// it; q_c is not moved). The joint loop:
//     tau = S(q) + Kp (q_c - q) + Kv (q_c_dot - q_d) + i,   i <- clip(i + Kp (q_c - q) dt / T_i)
// error_W is the measured pose's error from the target, as six_dof_torque's.
LawOutput Cycle::admittance_torque(const Constants& c, State& s, const Vec6& q, const Vec6& qd,
                                   const Vec3& p0_W, const Mat3& R0_W, const Vec6& v0_W,
                                   const Vec6& F_int_W) {
  const double dt_s = c.servo_period_s;
  LawOutput o;
  // the admittance: the gains in world axes at the commanded orientation
  const Mat3 R_WF = task_frame(c, s.R_c_W);
  const Vec6 e_c = pose_error(p0_W, R0_W, s.p_c_W, s.R_c_W);
  const Vec6 accel =
      in_world(R_WF, c.six_dof_M.cwiseInverse(),
               (in_world(R_WF, c.six_dof_K, e_c) + in_world(R_WF, c.six_dof_B, v0_W - s.v_c_W)) -
                   F_int_W);
  s.v_c_W = s.v_c_W + accel * dt_s;
  s.p_c_W = s.p_c_W + s.v_c_W.head<3>() * dt_s;
  s.R_c_W = rotation_matrix(s.v_c_W.tail<3>() * dt_s) * s.R_c_W;
  // the commanded joints onto the commanded pose: one Newton step from the last
  const ToolKinematics k = rigid_->kinematics(s.q_c_rad);
  const Vec6 gap = pose_error(s.p_c_W, s.R_c_W, k.p_W, k.R_WT);
  manipulability(c, k.J, k.I, o);
  if (o.effective_mass_kg > c.stop_mass_kg) {
    o.gravity_Nm = gravity(q);
    o.tau = o.gravity_Nm;
    o.error_W.setZero();
    return o;
  }
  Eigen::Matrix<double, 6, 2> rhs;
  rhs.col(0) = gap;
  rhs.col(1) = s.v_c_W;
  const Eigen::Matrix<double, 6, 2> solved = Eigen::PartialPivLU<Mat6>(k.J).solve(rhs);
  s.q_c_rad = s.q_c_rad + solved.col(0);
  s.qd_c_rad_s = solved.col(1);
  // the stiff joint loop with its bounded integral (a NaN stays a NaN, as numpy's clip)
  const Vec6& kp = c.kp_Nm_per_rad;
  const Vec6 error_q = s.q_c_rad - q;
  for (int j = 0; j < 6; ++j) {
    const double bound = c.integral_bound_Nm[j];
    const double i = s.integral_Nm[j] + kp[j] * error_q[j] * dt_s / c.integral_time_s;
    s.integral_Nm[j] = std::min(std::max(i, -bound), bound);
  }
  o.gravity_Nm = gravity(q);
  o.tau = ((o.gravity_Nm + kp.cwiseProduct(error_q)) +
           c.kv_Nm_s_per_rad.cwiseProduct(s.qd_c_rad_s - qd)) +
          s.integral_Nm;
  const ToolPose X = rigid_->tool_pose(q);
  o.error_W = pose_error(p0_W, R0_W, X.p_W, X.R_WT);
  return o;
}

// AdmittanceLaw.reset: the commanded pose at the arm's pose q (Puma560.fkine), at rest, the
// integral zero
void Cycle::admittance_reset(State& s, const Vec6& q) {
  const ToolPose X = rigid_->tool_pose(q);
  s.p_c_W = X.p_W;
  s.R_c_W = X.R_WT;
  s.v_c_W.setZero();
  s.q_c_rad = q;
  s.qd_c_rad_s.setZero();
  s.integral_Nm.setZero();
}

}  // namespace forcer
