// The servo as a system with explicit state: its frozen constants, its state between cycles,
// one cycle's inputs and outputs (the cycle contract, cycle(constants, state, inputs) ->
// outputs, of forcer.coordinator.state). Each struct's fields are listed once, in an X-macro
// list the struct and the bindings are both made from; forcer.coordinator.state's dataclasses
// hold the same fields in the same order (tests/unit/test_architecture.py compares the lists
// through the binding).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>

#include "sensing/jr3.hpp"

namespace forcer {

using Vec2 = Eigen::Vector2d;
using Mat2 = Eigen::Matrix2d;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Mat4 = Eigen::Matrix4d;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Vec14 = Eigen::Matrix<double, 14, 1>;
using Mat62 = Eigen::Matrix<double, 6, 2>;
constexpr int MAX_LOSS_WINDOW = 256;
using LossRing = Eigen::Matrix<std::uint8_t, MAX_LOSS_WINDOW, 1>;  // 1: that read was lost

// the codes the fields hold (forcer.coordinator.state names them)
enum Law : int { SIMPLIFIED = 0, FULL = 1, SIX_DOF = 2 };
enum ForceTerm : int { HOGAN = 0, THESIS = 1, POSITIVE = 2, PASSIVE = 3, STIFFNESS = 4 };
enum FrictionMode : int { FRICTION_NONE = 0, COULOMB_VISCOUS = 1, STICTION = 2, OBSERVER = 3 };
enum TaskFrame : int { WORLD = 0, TOOL = 1, FIXED = 2 };
enum Realisation : int { TORQUE_FORM = 0, ADMITTANCE = 1 };
enum Mode : int { MOVE = 0, IMPEDANCE = 1 };               // Inputs::mode
enum PacketIn : int { NOT_FORCE_TICK = 0, PACKET = 1, HARDWARE_FAULT = 2 };  // Inputs::packet_in
enum Read : int { NO_READ = 0, FRESH = 1, FAULT = 2, DECODE_FAULT = 3, STALE = 4 };  // Outputs::read

// Outputs::status: OK, or the stop the cycle found, at the point the check stands in the
// cycle (forcer.coordinator.safety's check of the same name words it)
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
  MANIPULABILITY = 12,    // check_six_dof: the largest effective mass over stop_mass_kg
  FROZEN_ENCODER = 13     // check_frozen_encoder
};

// X(type, name, initial value) for each field, in order
#define FORCER_CONSTANTS_FIELDS(X)                                                        \
  /* the law (ServoConfig) */                                                             \
  X(int, law, SIMPLIFIED)                                                                 \
  X(int, force_term, HOGAN)                                                               \
  X(bool, velocity_term, false)                                                           \
  X(Vec2, K_N_per_m, Vec2::Zero())                                                        \
  X(Vec2, B_N_s_per_m, Vec2::Zero())                                                      \
  X(Vec2, M_kg, Vec2::Ones())                                                             \
  /* joint PD of the joints outside the 2-DOF law and of the admittance's joint loop */   \
  X(Vec6, kp_Nm_per_rad, Vec6::Zero())                                                    \
  X(Vec6, kv_Nm_s_per_rad, Vec6::Zero())                                                  \
  /* joint PD of the moves between poses */                                               \
  X(Vec6, move_kp_Nm_per_rad, Vec6::Zero())                                               \
  X(Vec6, move_kv_Nm_s_per_rad, Vec6::Zero())                                             \
  /* the six-DOF law: K, B, M per task-frame axis (x, y, z in N/m, N s/m, kg; rx, ry, rz */ \
  /* in N m/rad, N m s/rad, kg m^2), the frame, the DLS schedule and the realisation */    \
  X(Vec6, six_dof_K, Vec6::Zero())                                                        \
  X(Vec6, six_dof_B, Vec6::Zero())                                                        \
  X(Vec6, six_dof_M, Vec6::Ones())                                                        \
  X(int, task_frame, WORLD)                                                               \
  X(Mat3, R_WF, Mat3::Identity())                                                         \
  X(double, length_scale_m, 0.35)                                                         \
  X(double, damping_mass_kg, 500.0)                                                       \
  X(double, stop_mass_kg, std::numeric_limits<double>::infinity())                        \
  X(double, max_orientation_error_rad, M_PI)                                              \
  X(int, realisation, TORQUE_FORM)                                                        \
  X(double, integral_time_s, 0.1)                                                         \
  X(Vec6, integral_bound_Nm, Vec6::Zero())                                                \
  /* the joint velocity estimate: first-order filter gain, or raw differences (< 0) */    \
  X(double, servo_period_s, 0.001)                                                        \
  X(double, velocity_alpha, -1.0)                                                         \
  /* friction compensation (forcer.control.joint_pd, forcer.control.observer) */          \
  X(int, friction, FRICTION_NONE)                                                         \
  X(double, velocity_deadband_rad_s, 0.002)                                               \
  X(Vec6, viscous_Nm_s_per_rad, Vec6::Zero())                                             \
  X(Vec6, coulomb_positive_Nm, Vec6::Zero())                                              \
  X(Vec6, coulomb_negative_Nm, Vec6::Zero())                                              \
  X(Vec6, static_positive_Nm, Vec6::Zero())                                               \
  X(Vec6, static_negative_Nm, Vec6::Zero())                                               \
  X(Vec6, gravity_error_Nm, Vec6::Zero())                                                 \
  X(double, observer_gain_per_s, 50.0)                                                    \
  X(Vec6, observer_limit_Nm, Vec6::Zero())                                                \
  /* the motors: joint torque = G Km current */                                           \
  X(Vec6, gear_times_Km_Nm_per_A, Vec6::Ones())                                           \
  X(Vec6, current_limit_A, Vec6::Zero())                                                  \
  /* safety (SafetyLimits, in the cycle's units) */                                       \
  X(Mat62, joint_limits_rad, Mat62::Zero())                                               \
  X(double, max_joint_rate_rad_s, 10.0)                                                   \
  X(double, singularity_margin_rad, 0.0)                                                  \
  X(int, max_missed_packets, 2)                                                           \
  X(int, loss_window, 20)                                                                 \
  X(int, loss_allowed, 5)                                                                 \
  X(Vec6, force_step_counts, Vec6::Zero())                                                \
  X(int, max_coefficient_age, 3)                                                          \
  X(int, max_saturated_cycles, 500)                                                       \
  X(int, frozen_every, 50)                                                                \
  X(double, frozen_window_s, 0.3)                                                         \
  X(Vec6, frozen_torque_limit_Nm, Vec6::Zero())                                           \
  /* the force pipeline (ForcePipeline with its calibration, eq. 3.36-3.60) */            \
  X(Vec6, count_size, Vec6::Ones())                                                       \
  X(Vec6, calibration_So_S, Vec6::Zero())                                                 \
  X(Vec6, force_limits, Vec6::Zero())                                                     \
  X(Vec6, joint_offsets_rad, Vec6::Zero())                                                \
  X(double, sensor_to_tip_m, 0.0)                                                         \
  X(double, sensed_mass_kg, 0.0)                                                          \
  X(double, gravity_m_s2, 9.81)                                                           \
  X(Vec3, sensed_cg_Tt_S, Vec3::Zero())                                                   \
  X(bool, deadband, false)                                                                \
  X(double, deadband_N, 0.0)                                                              \
  X(double, deadband_Nm, 0.0)

#define FORCER_STATE_FIELDS(X)                                                            \
  X(long, tick, 0)                        /* the servo tick (the driver advances it) */   \
  X(Vec6, q_prev, Vec6::Zero())           /* the last encoder reading */                  \
  X(Vec6, qd, Vec6::Zero())               /* the filtered joint velocities */             \
  X(Vec6, F_int, Vec6::Zero())            /* the interface wrench, held between samples */\
  X(int, missed, 0)                       /* force reads in a row without a new sample */ \
  X(long, readings, 0)                    /* new samples so far */                        \
  X(long, readings_tried, 0)              /* force reads so far */                        \
  X(bool, has_last_counts, false)                                                         \
  X(Vec6, last_counts, Vec6::Zero())      /* the newest sample's counts */                \
  X(int, last_sequence, -1)               /* its sequence number (-1: none yet) */        \
  X(LossRing, lost, LossRing::Zero())     /* the last loss_window reads, a ring */        \
  X(int, lost_count, 0)                                                                   \
  X(Vec6i, saturated, Vec6i::Zero())      /* cycles in a row at the amplifier limit */    \
  X(Vec6, frozen_q, Vec6::Zero())         /* the readings at the last frozen check */     \
  X(Vec6i, frozen_count, Vec6i::Zero())   /* checks in a row each joint showed none */    \
  /* the admittance (AdmittanceLaw): live, or to start at the arm's pose; the commanded */ \
  /* tool pose and twist (world), joints and their rates, each joint's bounded integral */\
  X(bool, admittance_live, false)                                                         \
  X(Vec3, p_c_W, Vec3::Zero())                                                            \
  X(Mat3, R_c_W, Mat3::Identity())                                                        \
  X(Vec6, v_c_W, Vec6::Zero())                                                            \
  X(Vec6, q_c_rad, Vec6::Zero())                                                          \
  X(Vec6, qd_c_rad_s, Vec6::Zero())                                                       \
  X(Vec6, integral_Nm, Vec6::Zero())                                                      \
  /* the torque sent last cycle and the friction observer (MomentumObserver) */           \
  X(Vec6, tau_sent_Nm, Vec6::Zero())                                                      \
  X(bool, observer_started, false)                                                        \
  X(Vec6, observer_p0, Vec6::Zero())                                                      \
  X(Vec6, observer_integral, Vec6::Zero())                                                \
  X(Vec6, observer_residual_Nm, Vec6::Zero())

#define FORCER_INPUTS_FIELDS(X)                                                           \
  X(int, mode, IMPEDANCE)                 /* MOVE (joint PD to q_ref) or IMPEDANCE */     \
  X(Vec6, q_rad, Vec6::Zero())            /* the encoder reading */                       \
  X(int, packet_in, NOT_FORCE_TICK)       /* this tick's force read */                    \
  X(Packet, packet, Packet::Zero())                                                       \
  X(Vec14, coefficients, Vec14::Zero())   /* the Parallel processor's 14 (simplified) */  \
  X(int, coefficient_age, 0)                                                              \
  X(Vec2, x0_xz, Vec2::Zero())            /* the set point (x, z) and its velocity */     \
  X(Vec2, v0_xz, Vec2::Zero())                                                            \
  X(Vec6, q_ref_rad, Vec6::Zero())        /* MOVE: the pose; IMPEDANCE: the PD joints' */ \
  X(double, y0_m, 0.0)                    /* the six-DOF law's held y and orientation */  \
  X(Mat3, R0_W, Mat3::Identity())

#define FORCER_OUTPUTS_FIELDS(X)                                                          \
  X(int, status, OK)                                                                      \
  X(Vec6, tau_Nm, Vec6::Zero())           /* the torques and currents to send */          \
  X(Vec6, current_A, Vec6::Zero())                                                        \
  X(Vec2, x_xz, Vec2::Zero())             /* the tool (x, z), links 2-3 kinematics */     \
  X(Vec2, x0_xz, Vec2::Zero())            /* the set point logged */                      \
  X(int, read, NO_READ)                   /* how the force read went */                   \
  X(int, sequence, -1)                    /* a decoded packet's sequence number */        \
  X(Vec6, counts, Vec6::Zero())           /* and its counts */                            \
  X(int, saturation_bits, 0)                                                              \
  X(Vec6, error_W, Vec6::Zero())          /* six-DOF: the pose error, world axes */       \
  X(double, effective_mass_kg, 0.0)       /* six-DOF: 1 / mu_min */                       \
  X(double, damping, 0.0)                 /* six-DOF: the DLS lambda */                   \
  X(Vec6, gravity_Nm, Vec6::Zero())       /* S(q) */

#define FORCER_DECLARE_FIELD(type, name, init) type name = init;

struct Constants { FORCER_CONSTANTS_FIELDS(FORCER_DECLARE_FIELD) };
struct State { FORCER_STATE_FIELDS(FORCER_DECLARE_FIELD) };
struct Inputs { FORCER_INPUTS_FIELDS(FORCER_DECLARE_FIELD) };
struct Outputs { FORCER_OUTPUTS_FIELDS(FORCER_DECLARE_FIELD) };

// forcer.coordinator.parallel.InProcessParallel's state: the coefficients usable now (ready)
// and those posted, usable from the tick after (pending), with their ticks and q23
#define FORCER_PARALLEL_FIELDS(X)                                                         \
  X(bool, has_ready, false)                                                               \
  X(long, ready_tick, 0)                                                                  \
  X(Vec14, ready_coefficients, Vec14::Zero())                                             \
  X(Vec2, ready_q23, Vec2::Zero())                                                        \
  X(bool, has_pending, false)                                                             \
  X(long, pending_tick, 0)                                                                \
  X(Vec14, pending_coefficients, Vec14::Zero())                                           \
  X(Vec2, pending_q23, Vec2::Zero())

struct ParallelState { FORCER_PARALLEL_FIELDS(FORCER_DECLARE_FIELD) };

#undef FORCER_DECLARE_FIELD

}  // namespace forcer
