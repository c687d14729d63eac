// The closed loop in C++: Servo2::run_chunk steps the same mjModel/mjData the Python plant
// owns, through MuJoCo's C API, with the simulated arm's per-interrupt devices, the servo cycle
// and the Parallel processor between. Each piece names its Python counterpart and keeps its
// order of operations, so a chunk gives the numbers the per-cycle compiled path gives.
#include <dlfcn.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include <mujoco/mujoco.h>

#include "rigid_body.hpp"

namespace forcer {

namespace {

using StepFn = void (*)(const mjModel*, mjData*);
StepFn mj_step_fn = nullptr;

constexpr int COUNT_MIN = -2048, COUNT_MAX = 2047;
constexpr std::uint16_t HEADER_WORD = 0x4A52, TRAILER_WORD = 0x5AA5;

// SimulatedArm._latch_after
long latch_after(const Devices& a, long step) {
  const long dt = a.timestep_us, cycle = a.cycle_us;
  const long boundary = ((step * dt) / cycle + 1) * cycle;
  return (boundary + dt - 1) / dt;
}

// JR3Sensor._promote
void promote(Devices& a, long index_now) {
  if (a.converting && a.converting_index < index_now) {
    a.finished_words = a.converting_words;
    a.finished_index = a.converting_index;
    a.finished = true;
    a.converting = false;
  }
}

// JR3Sensor.update with _convert and jr3._packet_words, of the load now (with the low-pass:
// its output); false: the wrench is not finite (JR3Sensor raises SensorFault)
bool sensor_update(Devices& a, const mjData* d, long time_us, ChunkBuffers& b, long& used) {
  const long index = time_us / a.cycle_us;
  promote(a, index);
  if (index <= a.converting_index) return true;
  double w[6];
  for (int i = 0; i < 6; ++i) {
    w[i] = a.lowpass_weight > 0 ? a.lowpassed[i]
                                : -d->sensordata[a.ft_address[i]];  // MujocoPlant.ft_wrench_So_S
    if (!std::isfinite(w[i])) return false;
  }
  double noise[6] = {0, 0, 0, 0, 0, 0};
  if (a.noisy) {
    if (b.normals_left <= used) throw std::runtime_error("run_chunk: no pre-drawn normals left");
    for (int i = 0; i < 6; ++i) noise[i] = b.normals[6 * used + i] * a.noise_std[i];
    ++used;
  }
  int flags = 0;
  Packet& p = a.converting_words;
  for (int i = 0; i < 6; ++i) {
    const double scaled = a.ideal ? w[i] * a.counts_per_unit[i]
                                  : (a.gain[i] * w[i] + a.bias[i] + noise[i]) * a.counts_per_unit[i];
    double raw = std::nearbyint(scaled);  // round half to even, as Python's round
    if (!(raw >= COUNT_MIN && raw <= COUNT_MAX)) {
      flags |= 1 << i;
      raw = raw > 0 ? COUNT_MAX : COUNT_MIN;
    }
    p[2 + i] = static_cast<std::uint16_t>(static_cast<int>(raw) & 0xFFFF);
  }
  p[0] = HEADER_WORD;
  p[1] = static_cast<std::uint16_t>((flags | ((index % 256) << 8)) & 0xFFFF);
  p[8] = 0;
  p[9] = p[10] = TRAILER_WORD;
  std::uint32_t checksum = 0;
  for (int k = 0; k < 8; ++k) checksum += static_cast<std::uint32_t>(2 * k + 1) * p[k];
  p[8] = static_cast<std::uint16_t>(checksum & 0xFFFF);
  a.converting = true;
  a.converting_index = index;
  return true;
}

// MujocoPlant.step(n): n mj_steps; true if MuJoCo warned meanwhile (it calls the Python
// warning hook the first time a kind of warning is counted)
bool plant_step(const mjModel* m, mjData* d, long n) {
  int before[mjNWARNING];
  for (int i = 0; i < mjNWARNING; ++i) before[i] = d->warning[i].number;
  for (long k = 0; k < n; ++k) mj_step_fn(m, d);
  for (int i = 0; i < mjNWARNING; ++i)
    if (before[i] == 0 && d->warning[i].number != 0) return true;
  return false;
}

// SimulatedArm.wait_for_interrupt: ChunkEnd DONE, or where it raised
int wait_for_interrupt(Devices& a, const mjModel* m, mjData* d, ChunkBuffers& b, long& used) {
  const long end = a.steps + a.interrupt_steps;
  if (!a.has_sensor) {
    if (plant_step(m, d, a.interrupt_steps)) return UNSTABLE;
    a.steps = end;
  } else if (a.lowpass_weight > 0) {  // the JR3's low-pass sees every step's load
    while (a.steps < end) {
      if (plant_step(m, d, 1)) return UNSTABLE;
      a.steps += 1;
      for (int i = 0; i < 6; ++i)  // JR3Sensor.low_pass
        a.lowpassed[i] += a.lowpass_weight * (-d->sensordata[a.ft_address[i]] - a.lowpassed[i]);
      if (a.steps == a.latch_step) {
        if (!sensor_update(a, d, a.steps * a.timestep_us, b, used)) return BAD_WRENCH;
        a.latch_step = latch_after(a, a.steps);
      }
    }
  } else {
    while (a.steps < end) {
      const long stop = end < a.latch_step ? end : a.latch_step;
      if (plant_step(m, d, stop - a.steps)) return UNSTABLE;
      a.steps = stop;
      if (stop == a.latch_step) {
        if (!sensor_update(a, d, stop * a.timestep_us, b, used)) return BAD_WRENCH;
        a.latch_step = latch_after(a, stop);
      }
    }
  }
  a.interrupts += 1;
  for (int j = 0; j < 6; ++j) {  // SimulatedArm._check_range
    const double x = d->qpos[j];
    if (x < a.plant_limits_rad(j, 0) || x > a.plant_limits_rad(j, 1)) return RANGE;
  }
  return DONE;
}

}  // namespace

void bind_mujoco(const char* library_path) {
  void* handle = dlopen(library_path, RTLD_NOW | RTLD_NOLOAD);
  if (handle == nullptr)
    throw std::runtime_error(std::string("MuJoCo library not loaded: ") + library_path);
  auto version = reinterpret_cast<int (*)()>(dlsym(handle, "mj_version"));
  auto step = reinterpret_cast<StepFn>(dlsym(handle, "mj_step"));
  if (version == nullptr || step == nullptr)
    throw std::runtime_error(std::string("no mj_step/mj_version in ") + library_path);
  if (version() != mjVERSION_HEADER)
    throw std::runtime_error("the loaded MuJoCo is version " + std::to_string(version()) +
                             ", the compiled core was built against " +
                             std::to_string(mjVERSION_HEADER) + ": rebuild (pip install -e .)");
  mj_step_fn = step;
}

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

ChunkResult Servo2::run_chunk(Chunk& ch, long n, ChunkBuffers& b) {
  if (mj_step_fn == nullptr) throw std::runtime_error("run_chunk: bind_mujoco was not called");
  if (ch.model == 0 || ch.data == 0) throw std::runtime_error("run_chunk: no plant");
  if (lost_.empty()) throw std::runtime_error("run_chunk: no loss window");
  const mjModel* m = reinterpret_cast<const mjModel*>(ch.model);
  mjData* d = reinterpret_cast<mjData*>(ch.data);
  Devices& a = ch.devices;
  Coefficients& par = ch.parallel;
  const Columns& col = ch.columns;
  const bool simplified = constants.law == SIMPLIFIED, six = constants.law == SIX_DOF;
  ChunkResult result;
  long used = 0;
  while (result.cycles < n) {
    if (result.rows >= b.rows_free) {
      result.end = ROWS_FULL;
      break;
    }
    const long tick = ch.tick;
    // SimulatedArm.read_encoders
    Vec6 q;
    for (int j = 0; j < 6; ++j)
      q[j] = std::nearbyint((d->qpos[j] + a.encoder_offsets_rad[j]) * a.counts_per_rad[j]) *
             a.encoder_resolution_rad[j];
    // SimulatedArm.read_force_packet on a force tick: a timeout goes to the Python path
    int packet_in = NOT_FORCE_TICK;
    if (tick % ch.force_every == 0) {
      promote(a, (a.steps * a.timestep_us) / a.cycle_us);
      if (!a.finished || a.finished_index <= a.read_index) {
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
    const int status = six ? cycle6(q, packet_in, a.finished_words)
                           : cycle(q, packet_in, a.finished_words, c, age, ch.q_hold_rad);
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
      a.read_index = a.finished_index;
      const int k = static_cast<int>(result.reads % b.ring_size);
      b.ring_ticks[k] = tick;
      for (int i = 0; i < 11; ++i) b.ring_words[11 * k + i] = a.finished_words[i];
      result.reads += 1;
    }
    if (post) {
      par.pending = true;
      par.pending_tick = tick;
      par.pending_c = coefficients(par, q23);
      par.pending_q23 = q23;
    }
    // SimulatedArm.write_currents
    for (int j = 0; j < 6; ++j) {
      const double limit = a.current_limit_A[j];
      a.current_A[j] = std::min(std::max(out.current_A[j], -limit), limit);
      d->ctrl[j] = a.current_A[j] * a.torque_per_A[j];
    }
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
      const int end = wait_for_interrupt(a, m, d, b, used);
      if (end != DONE) {
        result.end = end;
        result.normals_used = used;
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
  result.normals_used = used;
  return result;
}

}  // namespace forcer
