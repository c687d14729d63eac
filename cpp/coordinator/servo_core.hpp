// The 2-DOF servo cycle of forcer.coordinator.servo (IMPSER2) in C++17: encoder checks and
// velocity estimate, JR3 packet decode and the force pipeline, set-point interpolation, the
// simplified (eq. 3.21) and full (eq. 3.20) impedance laws on joints 2-3, joint PD on the
// others (eq. 3.73-3.79), friction compensation, torque to current and the safety checks.
//
// The Python servo is the reference: every expression here is written in the order of its
// Python counterpart, so the numbers agree to rounding. A check that fails returns a Status;
// the Python side names the stop with its own check function (one wording of every message).
// cycle6() is the six-DOF law's cycle, in either realisation (Hogan's torque form or the
// admittance); run_chunk() (chunk.cpp) closes the whole loop on the simulated arm for a chunk
// of cycles, stepping MuJoCo through its C API.
// Fixed-size Eigen types only; set_table and set_loss_window allocate, cycle(), cycle6() and
// run_chunk() do not (heap_allocations() counts every allocation made by this module's code,
// to prove it).
#pragma once

#include <Eigen/Core>
#include "sensing/jr3.hpp"
#include <cstdint>
#include <cstddef>
#include <limits>
#include <memory>
#include <vector>

namespace forcer {

using Vec2 = Eigen::Vector2d;
using Mat2 = Eigen::Matrix2d;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Mat4 = Eigen::Matrix4d;
using Vec14 = Eigen::Matrix<double, 14, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

// What cycle() found. OK: tau and current are ready to send. Any other value is a stop,
// found at the same point of the cycle as the Python servo finds it.
enum Status : int {
  OK = 0,
  JOINT_RANGE = 1,        // check_joint_range
  SINGULARITY = 2,        // check_singularity
  LOSS_RATE = 3,          // check_loss_rate
  MISSED_PACKETS = 4,     // check_missed_packets
  MAXFOR = 5,             // the force pipeline's eq. 3.39 (ForcePipeline.interface_force_staged)
  FORCE_STEP = 6,         // check_force_step
  COEFFICIENT_AGE = 7,    // check_coefficient_age
  NONFINITE_TORQUE = 8,   // check_finite("joint torques")
  NONFINITE_CURRENT = 9,  // check_finite("motor currents")
  SATURATED_CURRENT = 10, // check_saturated_current
  ORIENTATION = 11,       // check_six_dof: the orientation error over its limit
  MANIPULABILITY = 12     // check_six_dof: the largest effective mass over stop_mass_kg
};

// How a force read went (ServoProcessor._read_force).
enum Read : int {
  NO_READ = 0,        // not a force tick
  FRESH = 1,          // a new sample
  FAULT = 2,          // no usable packet: the hardware raised SensorFault (the caller says so)
  DECODE_FAULT = 3,   // the packet is malformed (decode_packet names what)
  STALE = 4           // the sequence number did not move on
};

// The caller's side of a force read.
enum PacketIn : int { NOT_FORCE_TICK = 0, PACKET = 1, HARDWARE_FAULT = 2 };

enum Law : int { SIMPLIFIED = 0, FULL = 1, SIX_DOF = 2 };
enum ForceTerm : int { HOGAN = 0, THESIS = 1, POSITIVE = 2, PASSIVE = 3 };
enum FrictionMode : int { FRICTION_NONE = 0, COULOMB_VISCOUS = 1, STICTION = 2 };

// forcer.model.planar.PlanarArm: links 2-3 in closed form (thesis 3.1.6).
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

// Everything the cycle needs that does not change while the servo runs.
struct Constants {
  Planar planar;
  // the law (ServoConfig)
  int law = SIMPLIFIED;
  int force_term = HOGAN;
  bool velocity_term = false;
  Vec2 K_N_per_m = Vec2::Zero(), B_N_s_per_m = Vec2::Zero(), M_kg = Vec2::Ones();
  Vec6 kp_Nm_per_rad = Vec6::Zero(), kv_Nm_s_per_rad = Vec6::Zero();
  // joint velocity estimate: first-order filter gain alpha, or raw differences (alpha < 0)
  double servo_period_s = 0.001;
  double velocity_alpha = -1.0;
  // friction compensation (forcer.control.joint_pd.friction_compensation)
  int friction = FRICTION_NONE;
  double velocity_deadband_rad_s = 0.002;
  Vec6 viscous_Nm_s_per_rad = Vec6::Zero(), coulomb_positive_Nm = Vec6::Zero(),
       coulomb_negative_Nm = Vec6::Zero(), static_positive_Nm = Vec6::Zero(),
       static_negative_Nm = Vec6::Zero(), gravity_error_Nm = Vec6::Zero();
  // motors: joint torque = G Km current
  Vec6 gear_times_Km_Nm_per_A = Vec6::Ones(), current_limit_A = Vec6::Zero();
  // safety (forcer.coordinator.safety.SafetyLimits, in the servo's units)
  Eigen::Matrix<double, 6, 2> joint_limits_rad = Eigen::Matrix<double, 6, 2>::Zero();
  double max_joint_rate_rad_s = 10.0;
  double singularity_margin_rad = 0.0;
  int max_missed_packets = 2;
  int loss_allowed = 5;                  // int(max_loss_fraction * loss_window)
  Vec6 force_step_counts = Vec6::Zero();
  int max_coefficient_age = 3;
  int max_saturated_cycles = 500;
  // the force pipeline (forcer.sensing.pipeline.ForcePipeline with its calibration)
  Vec6 count_size = Vec6::Ones(), calibration_So_S = Vec6::Zero(), force_limits = Vec6::Zero();
  Vec6 joint_offsets_rad = Vec6::Zero();
  double sensor_to_tip_m = 0.0, sensed_weight_N = 0.0;
  Vec3 sensed_cg_Tt_S = Vec3::Zero();
  bool deadband = false;
  double deadband_N = 0.0, deadband_Nm = 0.0;
};

// The servo's state between cycles (the ServoProcessor attributes of the same names).
struct State {
  Vec6 q_prev = Vec6::Zero(), qd = Vec6::Zero(), F_int = Vec6::Zero();
  int missed = 0;
  long readings = 0, readings_tried = 0;
  bool has_last_counts = false;
  Vec6 last_counts = Vec6::Zero();
  int last_sequence = -1;                 // -1: none yet
  int lost_count = 0;
  Eigen::Matrix<int, 6, 1> saturated = Eigen::Matrix<int, 6, 1>::Zero();
  // the interpolator (forcer.control.trajectory.Interpolator)
  long cycle = 0;
  long lead_cycles = 0, lead_done = 0;
  Vec2 lead_from = Vec2::Zero();
  // the six-DOF law's admittance realisation (forcer.control.admittance6.AdmittanceLaw: p_c,
  // R_c, v_c, q_c, qd_c, integral): the commanded tool pose and twist (world axes), the
  // commanded joints and their rates, each joint's bounded integral
  Vec3 p_c_W = Vec3::Zero();
  Mat3 R_c_W = Mat3::Identity();
  Vec6 v_c_W = Vec6::Zero(), q_c_rad = Vec6::Zero(), qd_c_rad_s = Vec6::Zero(),
       integral_Nm = Vec6::Zero();
};

// One cycle's results besides the state.
struct Output {
  Vec6 tau_Nm = Vec6::Zero(), current_A = Vec6::Zero();
  Vec2 x_xz = Vec2::Zero(), x0_xz = Vec2::Zero(), v0_xz = Vec2::Zero();
  int read = NO_READ;
  int sequence = -1;                      // the packet's sequence number (a decoded packet)
  Vec6 counts = Vec6::Zero();             // the packet's counts (a decoded packet)
  int saturation_bits = 0;
  int set_point = -1;
};

// The six-DOF law's settings (forcer.control.impedance6: Gains6, SingularityRobustness and
// the force term; STIFFNESS is the peers' Cartesian PD + gravity; the realisation of
// forcer.coordinator.servo.SixDofConfig with the admittance's integral).
enum TaskFrame : int { WORLD = 0, TOOL = 1, FIXED = 2 };
enum Realisation : int { TORQUE_FORM = 0, ADMITTANCE = 1 };
constexpr int STIFFNESS = 4;

struct SixDof {
  Vec6 K = Vec6::Zero(), B = Vec6::Zero(), M = Vec6::Ones();
  int task_frame = WORLD;
  Mat3 R_WF = Mat3::Identity();
  double length_scale_m = 0.35, damping_mass_kg = 500.0;
  int force_term = HOGAN;
  // the held target of ServoProcessor._run_six_dof (y and the orientation) and its stops
  double y0_m = 0.0;
  Mat3 R0_W = Mat3::Identity();
  double max_orientation_error_rad = 0.0;
  double stop_mass_kg = std::numeric_limits<double>::infinity();  // infinity: no limit
  // the admittance (AdmittanceLaw): T_i of the joints' integral and each joint's bound; its
  // joint loop's gains are Constants::kp_Nm_per_rad and kv_Nm_s_per_rad (the servo's
  // joint_pd), its integration step Constants::servo_period_s
  int realisation = TORQUE_FORM;
  double integral_time_s = 0.1;
  Vec6 integral_bound_Nm = Vec6::Zero();
};

// SixDofLaw.torque's LawOutput
struct SixDofOutput {
  Vec6 tau = Vec6::Zero(), error_W = Vec6::Zero(), gravity_Nm = Vec6::Zero();
  double effective_mass_kg = 0.0, damping = 0.0;
};

struct RigidBody;  // the Pinocchio model and data (rigid_body.hpp; the bindings never see it)

// -- the closed loop in C++ (chunk.cpp), on the simulated arm's devices (hardware/sim) -----
class SimArm;

// forcer.coordinator.parallel.InProcessParallel with the exact model
struct Coefficients {
  Vec2 M_kg = Vec2::Ones(), B_N_s_per_m = Vec2::Zero();
  int force_term = HOGAN;
  double singularity_margin_rad = 0.0;
  bool ready = false, pending = false;
  long ready_tick = 0, pending_tick = 0;
  Vec14 ready_c = Vec14::Zero(), pending_c = Vec14::Zero();
  Vec2 ready_q23 = Vec2::Zero(), pending_q23 = Vec2::Zero();
};

// ServoProcessor._check_frozen's settings and state
struct Frozen {
  int every = 50;
  double window_s = 1.0;
  Vec6 torque_limit_Nm = Vec6::Zero(), q = Vec6::Zero();
  Eigen::Matrix<int, 6, 1> count = Eigen::Matrix<int, 6, 1>::Zero();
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
  Vec3 tip(const Vec6& q) const;
};

// Why run_chunk returned. DONE, ROWS_FULL and PROGRESS end a chunk at a cycle boundary;
// YIELD: the next cycle needs the Python path (a stop, a sensor timeout, ...) and nothing of
// it has happened; INTERRUPTED: an interrupt of the arm ended in a stop (interrupt_end, the
// arm's InterruptEnd; the Python arm raises it in its words).
enum ChunkEnd : int { DONE = 0, ROWS_FULL = 1, PROGRESS = 2, YIELD = 3, INTERRUPTED = 4 };

struct Chunk {
  Coefficients parallel;
  Frozen frozen;
  Columns columns;
  DhChain dh;
  long tick = 0;
  long servo_us = 1000;
  int interrupts_per_servo = 1, parallel_every = 1, force_every = 1, progress_every = 100;
  Vec6 q_hold_rad = Vec6::Zero();
};

// the chunk's buffers, owned by the caller
struct ChunkBuffers {
  double* rows = nullptr;            // the history's chunk, rows x columns.width
  long rows_free = 0;                // rows left in it from `rows`
  long* ring_ticks = nullptr;        // the last force reads: tick and packet, a ring
  std::uint16_t* ring_words = nullptr;
  int ring_size = 0;
};

struct ChunkResult {
  long cycles = 0, rows = 0, reads = 0;
  int end = DONE, interrupt_end = 0;
};

class Servo2 {
 public:
  Servo2();
  ~Servo2();

  // the rigid-body model: joints 1..6 about z (in order), their placements in the parent
  // joint's frame and the inertia each carries; the tool tip's placement in joint 6's frame
  void add_joint(const Mat4& X_parent_joint, double mass_kg, const Vec3& com_m,
                 const Mat3& inertia_kg_m2);
  void set_tool(const Mat4& X_joint6_tip, const Vec3& gravity_m_s2, const Vec6& armature_kg_m2);
  void set_table(const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>>&
                     positions_xz,
                 const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>>&
                     velocities_xz,
                 int interpolations);
  void set_loss_window(int window);
  void set_lost(const std::vector<bool>& lost);
  const std::vector<bool>& lost() const { return lost_; }

  // One servo cycle (ServoProcessor.run_impedance's loop body up to the command): q the
  // encoder reading, packet_in/packet the force read of this tick, coefficients (the 14
  // numbers in CIMPG2VAX order) and their age for the simplified law, q_hold_rad the pose
  // of the PD joints. Fills out; returns a Status.
  int cycle(const Vec6& q, int packet_in, const Packet& packet, const Vec14& coefficients,
            int coefficient_age, const Vec6& q_hold_rad);

  // SixDofLaw.torque (eq. 3.20 for six joints, operational-space form): the torques for the
  // state (q, q_d), the target pose (p0_W, R0_W), the target twist v0_W and F_int_W
  const SixDofOutput& six_dof_torque(const Vec6& q, const Vec6& qd, const Vec3& p0_W,
                                     const Mat3& R0_W, const Vec6& v0_W, const Vec6& F_int_W);

  // AdmittanceLaw.torque (the same target impedance, eq. 3.9 in six dimensions, integrated
  // into the commanded pose state.p_c_W, R_c_W, v_c_W; one Newton step of state.q_c_rad onto
  // it; the joint loop with its bounded integral): the same arguments and output as
  // six_dof_torque, the admittance state in `state` advanced by one servo period
  const SixDofOutput& admittance_torque(const Vec6& q, const Vec6& qd, const Vec3& p0_W,
                                        const Mat3& R0_W, const Vec6& v0_W,
                                        const Vec6& F_int_W);

  // One six-DOF servo cycle (ServoProcessor._run_six_dof's loop body up to the command), by
  // six_dof.realisation: q the encoder reading, packet_in/packet this tick's force read; the target is
  // six_dof.y0_m and R0_W with x0 (x, z) from the set-point table. Fills out (x_xz: the
  // 2-DOF kinematics' tool position, as logged) and six_dof_out; returns a Status.
  int cycle6(const Vec6& q, int packet_in, const Packet& packet);

  // The closed loop for up to n servo cycles on the simulated arm (see Chunk, ChunkEnd):
  // each cycle reads the encoders and the JR3, runs cycle() with the Parallel processor's
  // coefficients, posts q, checks for a frozen encoder, sends the currents, logs the row and
  // steps the plant through its interrupts.
  ChunkResult run_chunk(Chunk& chunk, SimArm& arm, long n, ChunkBuffers& buffers);
  // InProcessParallel.compute with the exact model: the 14 numbers at q23
  Vec14 coefficients(const Coefficients& p, const Vec2& q23) const;

  Vec6 gravity(const Vec6& q);          // S(q), Pinocchio's generalized gravity
  Mat3 sensor_rotation(const Vec6& q);  // R_WS = 0R6 (joint offsets not added)

  Constants constants;
  State state;
  Output out;
  SixDof six_dof;
  SixDofOutput six_dof_out;

 private:
  int measure(const Vec6& q);
  int read_force(const Vec6& q, int packet_in, const Packet& packet);
  void count_loss(bool lost);
  int interface_force(const Vec6& counts, int saturation_bits, const Vec6& q, Vec6& F_int);
  void next_set_point();
  Vec2 law_simplified(const Vec14& c, const Vec2& x0, const Vec2& v0, const Vec2& x,
                      const Vec2& qd23, const Vec2& F_xz) const;
  Vec2 law_full(const Vec2& q23, const Vec2& qd23, const Vec2& x0, const Vec2& v0,
                const Vec2& F_xz) const;
  Mat2 force_term(const Mat2& J, const Mat2& IJM) const;
  void add_friction(const Vec6& qd, const Vec6& gravity_Nm, Vec6& tau) const;
  int to_current(const Vec6& tau, Vec6& current);
  bool frozen_ok(Frozen& f, const Vec6& q, const Vec6& tau, Frozen& next);

  std::unique_ptr<RigidBody> rigid_;
  std::vector<Vec2> positions_, velocities_;
  int interpolations_ = 0;
  std::vector<bool> lost_;
};

// operator new calls made by the code of this module so far (allocation_count.cpp)
long heap_allocations();

}  // namespace forcer
