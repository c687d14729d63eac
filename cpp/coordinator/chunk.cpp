// The closed loop in C++: Servo2::run_chunk drives the simulated arm's devices
// (hardware/sim/arm.hpp, the same code the Python arm calls) with the servo cycle and the
// Parallel processor between. Each piece names its Python counterpart and keeps its order of
// operations, so a chunk gives the numbers the per-cycle compiled path gives.
#include <cmath>
#include <stdexcept>

#include "coordinator/rigid_body.hpp"
#include "hardware/sim/arm.hpp"

namespace forcer {

// Puma560.tool_tip_positions for one row: A_1 ... A_6, then the tool length along a
Vec3 DhChain::tip(const Vec6& q) const {
  Mat4 X = Mat4::Identity();
  for (int i = 0; i < 6; ++i) {
    const double ct = std::cos(q[i]), st = std::sin(q[i]);
    const double ca = std::cos(alpha_rad[i]), sa = std::sin(alpha_rad[i]);
    Mat4 A;
    A << ct, -st * ca, st * sa, a_m[i] * ct, st, ct * ca, -ct * sa, a_m[i] * st, 0.0, sa, ca,
        d_m[i], 0.0, 0.0, 0.0, 1.0;
    X = X * A;
  }
  return X.block<3, 1>(0, 3) + tool_length_m * X.block<3, 1>(0, 2);
}

// impedance_coefficients(planar, q23, gains, force_term, "exact")
Vec14 Servo2::coefficients(const Coefficients& p, const Vec2& q23) const {
  const Planar& pl = constants.planar;
  const Mat2 I = pl.inertia(q23);
  const Vec2 S = pl.gravity(q23);
  const Mat2 J = pl.jacobian(q23);
  Mat2 IJM = I * pl.inverse_jacobian(q23);
  for (int j = 0; j < 2; ++j) IJM.col(j) /= p.M_kg[j];
  Mat2 IJMB = IJM;
  for (int j = 0; j < 2; ++j) IJMB.col(j) *= p.B_N_s_per_m[j];
  const Mat2 IJMBJ = IJMB * J;
  Mat2 FT;
  switch (p.force_term) {
    case HOGAN: FT = J.transpose() - IJM; break;
    case THESIS: FT = -(J.transpose() + IJM); break;
    case POSITIVE: FT = J.transpose() + IJM; break;
    default: FT.setZero();
  }
  Vec14 c;
  c << IJM(0, 0), IJM(0, 1), IJM(1, 0), IJM(1, 1), IJMBJ(0, 0), IJMBJ(0, 1), IJMBJ(1, 0),
      IJMBJ(1, 1), FT(0, 0), FT(0, 1), FT(1, 0), FT(1, 1), S[0], S[1];
  return c;
}

// ServoProcessor._check_frozen: false if it would stop (then nothing is changed)
bool Servo2::frozen_ok(Frozen& f, const Vec6& q, const Vec6& tau, Frozen& next) {
  next = f;
  next.q = q;
  bool any = false;
  bool still[6];
  for (int j = 0; j < 6; ++j) {
    still[j] = q[j] == f.q[j];
    any = any || still[j];
  }
  if (!any) {
    next.count.setZero();
    return true;
  }
  const Mat6 J = rigid_->tool_jacobian(q);
  const Vec6 g = rigid_->gravity(q);
  const Vec6 net = (tau - g) - J.transpose() * state.F_int;
  for (int j = 0; j < 6; ++j) {
    next.count[j] = still[j] && std::abs(net[j]) > f.torque_limit_Nm[j] ? f.count[j] + 1 : 0;
    if (static_cast<double>(next.count[j] * f.every) * constants.servo_period_s >= f.window_s)
      return false;
  }
  return true;
}

ChunkResult Servo2::run_chunk(Chunk& ch, SimArm& arm, long n, ChunkBuffers& b) {
  if (lost_.empty()) throw std::runtime_error("run_chunk: no loss window");
  Coefficients& par = ch.parallel;
  const Columns& col = ch.columns;
  const bool simplified = constants.law == SIMPLIFIED, six = constants.law == SIX_DOF;
  ChunkResult result;
  while (result.cycles < n) {
    if (result.rows >= b.rows_free) {
      result.end = ROWS_FULL;
      break;
    }
    const long tick = ch.tick;
    const Vec6 q = arm.read_encoders();
    // SimulatedArm.read_force_packet on a force tick: a timeout goes to the Python path
    int packet_in = NOT_FORCE_TICK;
    if (tick % ch.force_every == 0) {
      if (!arm.force_sample_ready()) {
        result.end = YIELD;
        break;
      }
      packet_in = PACKET;
    }
    // InProcessParallel.coefficients
    Vec14 c = Vec14::Zero();
    int age = 0;
    if (simplified) {
      if (par.pending && par.pending_tick < tick) {
        par.ready = true;
        par.ready_tick = par.pending_tick;
        par.ready_c = par.pending_c;
        par.ready_q23 = par.pending_q23;
        par.pending = false;
      }
      if (!par.ready) {
        result.end = YIELD;
        break;
      }
      c = par.ready_c;
      age = static_cast<int>(tick - par.ready_tick);
    }
    const State before = state;
    const std::size_t slot = static_cast<std::size_t>(state.readings_tried % lost_.size());
    const bool lost_before = lost_[slot];
    auto undo = [&]() {
      state = before;
      lost_[slot] = lost_before;
      result.end = YIELD;
    };
    const Packet& words = arm.jr3 != nullptr ? arm.jr3->state.finished_words : Packet();
    const int status = six ? cycle6(q, packet_in, words)
                           : cycle(q, packet_in, words, c, age, ch.q_hold_rad);
    if (status != OK) {
      undo();
      break;
    }
    // InProcessParallel.post (its inverse Jacobian refuses a pose near the singularity)
    const bool post = simplified && tick % ch.parallel_every == 0;
    const Vec2 q23 = q.segment<2>(1);
    if (post && constants.planar.singularity_distance_rad(q23) < par.singularity_margin_rad) {
      undo();
      break;
    }
    Frozen frozen_next;
    if (tick % ch.frozen.every == 0 && !frozen_ok(ch.frozen, q, out.tau_Nm, frozen_next)) {
      undo();
      break;
    }
    // the cycle is committed from here on
    if (tick % ch.frozen.every == 0) ch.frozen = frozen_next;
    if (packet_in == PACKET) {
      const Packet& read = arm.take_force_packet();
      const int k = static_cast<int>(result.reads % b.ring_size);
      b.ring_ticks[k] = tick;
      for (int i = 0; i < 11; ++i) b.ring_words[11 * k + i] = read[i];
      result.reads += 1;
    }
    if (post) {
      par.pending = true;
      par.pending_tick = tick;
      par.pending_c = coefficients(par, q23);
      par.pending_q23 = q23;
    }
    arm.write_currents(out.current_A);
    // History.append of ServoProcessor._write
    double* row = b.rows + result.rows * col.width;
    row[col.t] = static_cast<double>(tick * ch.servo_us) * 1e-6;
    row[col.phase] = 1.0;
    for (int j = 0; j < 6; ++j) {
      row[col.q + j] = q[j];
      row[col.qd + j] = state.qd[j];
      row[col.F_int + j] = state.F_int[j];
      row[col.tau + j] = out.tau_Nm[j];
      row[col.current + j] = out.current_A[j];
      row[col.pose_error + j] = six ? six_dof_out.error_W[j] : 0.0;
    }
    for (int i = 0; i < 2; ++i) {
      row[col.x_2dof + i] = out.x_xz[i];
      row[col.x0 + i] = out.x0_xz[i];
    }
    row[col.age] = age;
    row[col.set_point] = out.set_point;
    row[col.missed] = state.missed;
    if (col.tip >= 0) {
      const Vec3 tip = ch.dh.tip(q);
      for (int i = 0; i < 3; ++i) row[col.tip + i] = tip[i];
    }
    result.rows += 1;
    // the interrupts up to the next servo tick
    for (int k = 0; k < ch.interrupts_per_servo; ++k) {
      const int end = arm.wait_for_interrupt();
      if (end != INTERRUPT_DONE) {
        result.end = INTERRUPTED;
        result.interrupt_end = end;
        return result;
      }
    }
    ch.tick += 1;
    result.cycles += 1;
    if (ch.tick % ch.progress_every == 0 && result.cycles < n) {
      result.end = PROGRESS;
      break;
    }
  }
  return result;
}

}  // namespace forcer
