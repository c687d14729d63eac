// The simulated arm's devices (forcer.hardware.sim.arm.SimulatedArm binds them; the compiled
// servo loop drives them directly): the encoders (quantised, with calibration offsets), the
// amplifiers (current limits, current to joint torque), the interrupt clock stepping the
// MuJoCo plant's own mjModel/mjData through MuJoCo's C API, the JR3 latched at the first plant
// step of each of its cycles (its low-pass fed every step), the joint-range check and
// MuJoCo's warnings. Written once: both servo backends run the plant through this code.
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "sensing/jr3.hpp"

namespace forcer {

using Mat62 = Eigen::Matrix<double, 6, 2>;

// what SimulatedArm is made of (fixed while it runs)
struct ArmConstants {
  int interrupt_steps = 1;               // plant steps per interrupt
  long timestep_us = 1000;               // the plant step
  Vec6 encoder_offsets_rad = Vec6::Zero();     // reading minus truth
  Vec6 encoder_resolution_rad = Vec6::Ones();  // one count
  Vec6 counts_per_rad = Vec6::Ones();          // 1 / resolution
  Vec6 current_limit_A = Vec6::Zero();
  Vec6 torque_per_A = Vec6::Ones();      // G Km: joint torque per motor ampere (N m/A)
  Mat62 joint_limits_rad = Mat62::Zero();  // the plant's joint ranges (lower, upper)
  Vec6i ft_address = Vec6i::Zero();      // the F/T site's six values in mjData.sensordata
  double lowpass_weight = 0.0;           // the JR3's low-pass weight per plant step (0: none)
  std::uintptr_t model = 0, data = 0;    // the plant's mjModel* and mjData*
};

struct ArmState {
  long steps = 0;                        // plant steps so far (time = steps * timestep)
  long latch_step = -1;                  // the plant step of the JR3's next latch (-1: none)
  long interrupts = 0;
  Vec6 current_A = Vec6::Zero();         // the held command, within the limits
  bool stopped = false;                  // stop(): currents zero, writes ignored
};

// how an interrupt ended (SimulatedArm.wait_for_interrupt raises on the last three)
enum InterruptEnd : int { INTERRUPT_DONE = 0, OUT_OF_RANGE = 1, PLANT_UNSTABLE = 2,
                          BAD_WRENCH = 3 };

// MuJoCo's mj_step in the library the mujoco module has loaded (path to libmujoco); throws
// if it is not loaded or its version is not the headers' version
void bind_mujoco(const char* library_path);

class SimArm {
 public:
  // jr3: the wrist sensor fed by the F/T site, or nullptr for a bare arm (not owned)
  SimArm(const ArmConstants& constants, Jr3* jr3);

  ArmConstants constants;
  ArmState state;
  Jr3* jr3;

  // the first latch, at time 0 (SimulatedArm's construction)
  bool start();
  long time_us() const { return state.steps * constants.timestep_us; }
  // SimulatedArm.read_encoders: round((q + offset) / resolution) * resolution
  Vec6 read_encoders() const;
  // SimulatedArm.write_currents (the caller has checked the command is finite): clipped to
  // the limits, held, and set as the plant's motor torques; nothing after stop()
  void write_currents(const Vec6& current_A);
  // SimulatedArm.wait_for_interrupt: the plant to the next interrupt (an InterruptEnd)
  int wait_for_interrupt();
  // a new JR3 sample to read now (SimulatedArm.read_force_packet would return it)
  bool force_sample_ready();
  // read it (after force_sample_ready)
  const Packet& take_force_packet();
  // SimulatedArm.stop_arm's device part: currents and motor torques zero
  void stop();

 private:
  long latch_after(long step) const;
  bool plant_step(long n);
  Vec6 plant_load() const;
};

}  // namespace forcer
