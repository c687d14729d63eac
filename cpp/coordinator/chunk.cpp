// The closed loop in C++: Cycle::run_chunk is the per-cycle driver of
// forcer.coordinator.servo (ServoProcessor._cycle) on the simulated arm's compiled devices
// (hardware/sim/arm.hpp, the same code the Python arm calls), with the in-process Parallel
// processor's lag. Each piece names its Python counterpart and keeps its order of operations,
// so a chunk gives the numbers the per-cycle compiled path gives, bit for bit.
#include <cmath>
#include <stdexcept>

#include "coordinator/cycle.hpp"
#include "hardware/sim/arm.hpp"

namespace forcer {

// Puma560.tool_tip_positions for one row: A_1 ... A_6, then the tool length along a
Vec3 DhChain::tip(const Vec6& q, const Vec6& cos_alpha, const Vec6& sin_alpha) const {
  Mat4 X = Mat4::Identity();
  for (int i = 0; i < 6; ++i) {
    const double ct = std::cos(q[i]), st = std::sin(q[i]);
    const double ca = cos_alpha[i], sa = sin_alpha[i];
    Mat4 A;
    A << ct, -st * ca, st * sa, a_m[i] * ct, st, ct * ca, -ct * sa, a_m[i] * st, 0.0, sa, ca,
        d_m[i], 0.0, 0.0, 0.0, 1.0;
    X = X * A;
  }
  return X.block<3, 1>(0, 3) + tool_length_m * X.block<3, 1>(0, 2);
}

// impedance_coefficients(planar, q23, gains, force_term, "exact")
Vec14 Cycle::coefficients(const ParallelConstants& p, const Vec2& q23) const {
  const Planar& pl = planar_;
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

ChunkResult Cycle::run_chunk(const Constants& c, State& s, Inputs& in, ParallelState& par,
                             const Chunk& ch, SimArm& arm, long n, ChunkBuffers& b) {
  const Columns& col = ch.columns;
  const bool simplified = c.law == SIMPLIFIED, six = c.law == SIX_DOF;
  ChunkResult result;
  Outputs out;
  Vec6 cos_alpha, sin_alpha;  // std::cos and std::sin, as the tip took them every row
  for (int i = 0; i < 6; ++i) {
    cos_alpha[i] = std::cos(ch.dh.alpha_rad[i]);
    sin_alpha[i] = std::sin(ch.dh.alpha_rad[i]);
  }
  while (result.cycles < n) {
    if (result.rows >= b.rows_free) {
      result.end = ROWS_FULL;
      break;
    }
    const long tick = s.tick, k = result.cycles;
    in.q_rad = arm.read_encoders();
    // SimulatedArm.read_force_packet on a force tick: a timeout goes to the Python path
    in.packet_in = NOT_FORCE_TICK;
    if (tick % ch.force_every == 0) {
      if (!arm.force_sample_ready()) {
        result.end = YIELD;
        break;
      }
      in.packet_in = PACKET;
      in.packet = arm.jr3->state.finished_words;
    }
    // InProcessParallel.coefficients
    in.coefficient_age = 0;
    ParallelState par_next = par;
    if (simplified) {
      if (par_next.has_pending && par_next.pending_tick < tick) {
        par_next.has_ready = true;
        par_next.ready_tick = par_next.pending_tick;
        par_next.ready_coefficients = par_next.pending_coefficients;
        par_next.ready_q23 = par_next.pending_q23;
        par_next.has_pending = false;
      }
      if (!par_next.has_ready) {
        result.end = YIELD;
        break;
      }
      in.coefficients = par_next.ready_coefficients;
      in.coefficient_age = static_cast<int>(tick - par_next.ready_tick);
    }
    in.x0_xz << b.x0_xz[2 * k], b.x0_xz[2 * k + 1];
    in.v0_xz << b.v0_xz[2 * k], b.v0_xz[2 * k + 1];
    const State before = s;
    (*this)(c, s, in, out);
    if (out.status != OK) {
      s = before;
      result.end = YIELD;
      break;
    }
    // InProcessParallel.post (its inverse Jacobian refuses a pose near the singularity)
    const bool post = simplified && tick % ch.parallel_every == 0;
    const Vec2 q23 = in.q_rad.segment<2>(1);
    if (post && planar_.singularity_distance_rad(q23) < ch.parallel.singularity_margin_rad) {
      s = before;
      result.end = YIELD;
      break;
    }
    // the cycle is committed from here on
    if (in.packet_in == PACKET) {
      const Packet& read = arm.take_force_packet();
      const int r = static_cast<int>(result.reads % b.ring_size);
      b.ring_ticks[r] = tick;
      for (int i = 0; i < 11; ++i) b.ring_words[11 * r + i] = read[i];
      result.reads += 1;
    }
    if (post) {
      par_next.has_pending = true;
      par_next.pending_tick = tick;
      par_next.pending_coefficients = coefficients(ch.parallel, q23);
      par_next.pending_q23 = q23;
    }
    par = par_next;
    arm.write_currents(out.current_A);
    // History.append of ServoProcessor._log
    double* row = b.rows + result.rows * col.width;
    row[col.t] = static_cast<double>(tick * ch.servo_us) * 1e-6;
    row[col.phase] = in.mode;
    for (int j = 0; j < 6; ++j) {
      row[col.q + j] = in.q_rad[j];
      row[col.qd + j] = s.qd[j];
      row[col.F_int + j] = s.F_int[j];
      row[col.tau + j] = out.tau_Nm[j];
      row[col.current + j] = out.current_A[j];
      row[col.pose_error + j] = six ? out.error_W[j] : 0.0;
    }
    for (int i = 0; i < 2; ++i) {
      row[col.x_2dof + i] = out.x_xz[i];
      row[col.x0 + i] = out.x0_xz[i];
    }
    row[col.age] = in.coefficient_age;
    row[col.set_point] = static_cast<double>(b.set_point[k]);
    row[col.missed] = s.missed;
    if (col.tip >= 0) {
      const Vec3 tip = ch.dh.tip(in.q_rad, cos_alpha, sin_alpha);
      for (int i = 0; i < 3; ++i) row[col.tip + i] = tip[i];
    }
    result.rows += 1;
    // the interrupts up to the next servo tick
    for (int i = 0; i < ch.interrupts_per_servo; ++i) {
      const int end = arm.wait_for_interrupt();
      if (end != INTERRUPT_DONE) {
        result.end = INTERRUPTED;
        result.interrupt_end = end;
        return result;
      }
    }
    s.tick += 1;
    result.cycles += 1;
    if (s.tick % ch.progress_every == 0 && result.cycles < n) {
      result.end = PROGRESS;
      break;
    }
  }
  return result;
}

}  // namespace forcer
