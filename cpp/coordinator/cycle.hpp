// The servo cycle (IMPSER2) in C++17, the compiled implementation of the cycle contract
// cycle(constants, state, inputs) -> outputs (state.hpp; its Python reference is
// forcer.coordinator.reference.ReferenceCycle): the encoder checks and velocity estimate, the
// JR3 packet decode and the force pipeline (eq. 3.36-3.60), then by mode and law joint PD to
// a pose with gravity (the moves between poses), the simplified (eq. 3.21) or full (eq. 3.20)
// impedance law on joints 2-3 with joint PD on the others (eq. 3.73-3.79), or the six-DOF law
// (eq. 3.20 for six joints) in its torque form or as an admittance; friction compensation,
// torque to current, the frozen-encoder check and every stop on the way.
//
// The Python reference is written in the same order, so the numbers agree to rounding. A
// check that fails sets a Status; forcer.coordinator.servo names the stop with the Python
// check of the same condition (one wording of every message). Fixed-size Eigen types only:
// the cycle allocates nothing (heap_allocations() counts every allocation made by this
// module's code, to prove it). run_chunk() (chunk.cpp) closes the loop for a chunk of cycles
// on the simulated arm's compiled devices (hardware/sim/arm.hpp).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <memory>

#include "coordinator/state.hpp"

namespace forcer {

// forcer.model.planar.PlanarArm: links 2-3 in closed form (thesis 3.1.6), part of the model
struct Planar {
  double a2 = 0, a3 = 0, d64 = 0, g = 0, psi = 0;
  double m2 = 0, x2c = 0, y2c = 0, I2_axis = 0, armature2 = 0;
  double m3 = 0, x3c = 0, z3c = 0, I3_axis = 0, armature3 = 0;

  Vec2 position(const Vec2& q23) const;                        // eq. 3.23
  Mat2 jacobian(const Vec2& q23) const;                        // eq. 3.30
  Mat2 inverse_jacobian(const Vec2& q23) const;                // eq. 3.31 (adjugate / det)
  double singularity_distance_rad(const Vec2& q23) const;
  Mat2 inertia(const Vec2& q23) const;                         // I(q), exact
  Vec2 gravity(const Vec2& q23) const;                         // S(q), exact
  Vec2 coriolis(const Vec2& q23, const Vec2& qd23) const;      // C(q, q_d), exact
  Mat2 jacobian_dot(const Vec2& q23, const Vec2& qd23) const;  // dJ/dt along q_d
};

// SixDofLaw.torque's and AdmittanceLaw.torque's LawOutput
struct LawOutput {
  Vec6 tau = Vec6::Zero(), error_W = Vec6::Zero(), gravity_Nm = Vec6::Zero();
  double effective_mass_kg = 0.0, damping = 0.0;
};

struct RigidBody;  // the Pinocchio model and data (rigid_body.hpp; the bindings never see it)
class SimArm;      // the simulated arm's devices (hardware/sim/arm.hpp)

// -- the closed loop on the simulated arm (chunk.cpp) ----------------------------------------
// forcer.coordinator.parallel.InProcessParallel with the exact model: its constants
struct ParallelConstants {
  Vec2 M_kg = Vec2::Ones(), B_N_s_per_m = Vec2::Zero();
  int force_term = HOGAN;
  double singularity_margin_rad = 0.0;
};

// where each logged channel starts in a history row (forcer.coordinator.history.History)
// (tip < 0: the derived tool tip is left to the history's flush)
struct Columns {
  int t = 0, phase = 0, q = 0, qd = 0, x_2dof = 0, x0 = 0, F_int = 0, tau = 0, current = 0,
      age = 0, set_point = 0, missed = 0, pose_error = 0, tip = -1, width = 0;
};

// the plain DH chain of Puma560.tool_tip_positions (the history's derived tool tip)
struct DhChain {
  Vec6 a_m = Vec6::Zero(), d_m = Vec6::Zero(), alpha_rad = Vec6::Zero();
  double tool_length_m = 0.0;
  // the tip at q, given cos and sin of alpha_rad (constant: a loop computes them once)
  Vec3 tip(const Vec6& q, const Vec6& cos_alpha, const Vec6& sin_alpha) const;
};

// the driver's settings of a chunk (the clock's rates, the history's columns)
struct Chunk {
  ParallelConstants parallel;
  Columns columns;
  DhChain dh;
  long servo_us = 1000;
  int interrupts_per_servo = 1, parallel_every = 1, force_every = 1, progress_every = 100;
};

// Why run_chunk returned. DONE, ROWS_FULL and PROGRESS end a chunk at a cycle boundary;
// YIELD: the next cycle needs the Python path (a stop, a sensor timeout, ...) and nothing of
// it has happened; INTERRUPTED: an interrupt of the arm ended in a stop (interrupt_end, the
// arm's InterruptEnd; the Python arm raises it in its words).
enum ChunkEnd : int { DONE = 0, ROWS_FULL = 1, PROGRESS = 2, YIELD = 3, INTERRUPTED = 4 };

// the chunk's buffers, owned by the caller
struct ChunkBuffers {
  double* rows = nullptr;            // the history's chunk, rows x columns.width
  long rows_free = 0;                // rows left in it from `rows`
  const double* x0_xz = nullptr;     // the set points of the next cycles (n x 2), their
  const double* v0_xz = nullptr;     // velocities (n x 2) and indices (n)
  const std::int64_t* set_point = nullptr;
  long* ring_ticks = nullptr;        // the last force reads: tick and packet, a ring
  std::uint16_t* ring_words = nullptr;
  int ring_size = 0;
};

struct ChunkResult {
  long cycles = 0, rows = 0, reads = 0;
  int end = DONE, interrupt_end = 0;
};

class Cycle {
 public:
  Cycle();
  ~Cycle();

  // the model: joints 1..6 about z (in order), their placements in the parent joint's frame
  // and the inertia each carries; the tool tip's placement in joint 6's frame; links 2-3 in
  // closed form (allocates; never called inside the cycle)
  void add_joint(const Mat4& X_parent_joint, double mass_kg, const Vec3& com_m,
                 const Mat3& inertia_kg_m2);
  void set_tool(const Mat4& X_joint6_tip, const Vec3& gravity_m_s2, const Vec6& armature_kg_m2);
  void set_planar(const Planar& planar) { planar_ = planar; }
  const Planar& planar() const { return planar_; }

  // the cycle contract: one servo cycle, state advanced in place; out.status OK or the stop
  void operator()(const Constants& c, State& s, const Inputs& in, Outputs& out);

  // SixDofLaw.torque (eq. 3.20 for six joints, operational-space form): the torques for the
  // state (q, q_d), the target pose (p0_W, R0_W), the target twist v0_W and F_int_W
  LawOutput six_dof_torque(const Constants& c, const Vec6& q, const Vec6& qd, const Vec3& p0_W,
                           const Mat3& R0_W, const Vec6& v0_W, const Vec6& F_int_W);
  // AdmittanceLaw.torque (the same target impedance, eq. 3.9 in six dimensions, integrated
  // into the commanded pose of `s`; one Newton step of s.q_c_rad onto it; the joint loop
  // with its bounded integral): the same arguments and output, the admittance state in `s`
  // advanced by one servo period
  LawOutput admittance_torque(const Constants& c, State& s, const Vec6& q, const Vec6& qd,
                              const Vec3& p0_W, const Mat3& R0_W, const Vec6& v0_W,
                              const Vec6& F_int_W);
  // AdmittanceLaw.reset: the commanded pose at the arm's pose q, at rest, the integral zero
  void admittance_reset(State& s, const Vec6& q);

  // The closed loop for up to n servo cycles on the simulated arm (see Chunk, ChunkEnd):
  // each cycle reads the encoders and the JR3, takes the Parallel processor's coefficients
  // (simplified law), runs the cycle with `in` (its mode, hold pose and six-DOF target) and
  // the set points of `b`, posts q, sends the currents, logs the row and steps the arm
  // through its interrupts, then advances the tick
  ChunkResult run_chunk(const Constants& c, State& s, Inputs& in, ParallelState& parallel,
                        const Chunk& chunk, SimArm& arm, long n, ChunkBuffers& b);
  // InProcessParallel.compute with the exact model: the 14 numbers at q23
  Vec14 coefficients(const ParallelConstants& p, const Vec2& q23) const;

  Vec6 gravity(const Vec6& q);          // S(q), Pinocchio's generalized gravity
  Mat3 sensor_rotation(const Vec6& q);  // R_WS = 0R6 (joint offsets not added)
  Mat6 tool_jacobian(const Vec6& q);    // the tool tip's, world axes

 private:
  int measure(const Constants& c, State& s, const Vec6& q);
  int read_force(const Constants& c, State& s, const Inputs& in, Outputs& out);
  int interface_force(const Constants& c, const Vec6& counts, int saturation_bits,
                      const Vec6& q, Vec6& F_int);
  Vec2 law_simplified(const Constants& c, const Vec14& coefficients, const Vec2& x0,
                      const Vec2& v0, const Vec2& x, const Vec2& qd23, const Vec2& F_xz) const;
  Vec2 law_full(const Constants& c, const Vec2& q23, const Vec2& qd23, const Vec2& x0,
                const Vec2& v0, const Vec2& F_xz) const;
  void add_friction(const Constants& c, State& s, const Vec6& q, const Vec6& qd,
                    const Vec6& gravity_Nm, Vec6& tau);
  Vec6 observer_compensation(const Constants& c, State& s, const Vec6& q, const Vec6& qd,
                             const Vec6& gravity_Nm);
  int to_current(const Constants& c, State& s, const Vec6& tau, Vec6& current);
  int frozen_encoder(const Constants& c, State& s, const Vec6& q, const Vec6& tau);

  std::unique_ptr<RigidBody> rigid_;
  Planar planar_;
};

// operator new calls made by the code of this module so far (allocation_count.cpp)
long heap_allocations();

}  // namespace forcer
