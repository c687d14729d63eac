// The simulated arm's devices; see arm.hpp. Each piece names its place in
// forcer.hardware.sim.arm.SimulatedArm.
#include "hardware/sim/arm.hpp"

#include <dlfcn.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <mujoco/mujoco.h>

namespace forcer {

namespace {
using StepFn = void (*)(const mjModel*, mjData*);
StepFn mj_step_fn = nullptr;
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

SimArm::SimArm(const ArmConstants& c, Jr3* sensor) : constants(c), jr3(sensor) {
  if (mj_step_fn == nullptr) throw std::runtime_error("SimArm: bind_mujoco was not called");
  if (c.model == 0 || c.data == 0) throw std::runtime_error("SimArm: no plant");
  if (c.interrupt_steps < 1 || c.timestep_us < 1)
    throw std::invalid_argument("SimArm: interrupt_steps and timestep_us must be >= 1");
}

// SimulatedArm.__init__'s first sample: the load at time 0 (through the low-pass, started
// there); false: the load is not finite
bool SimArm::start() {
  if (jr3 == nullptr) return true;
  state.latch_step = latch_after(0);
  Vec6 load = plant_load();
  if (constants.lowpass_weight > 0) {
    jr3->state.filtering = false;
    load = jr3->low_pass(load, constants.lowpass_weight);
  }
  return jr3->update(0, load);
}

// SimulatedArm._latch_after: the first plant step at or after the JR3's next cycle boundary
long SimArm::latch_after(long step) const {
  const long dt = constants.timestep_us, cycle = jr3->constants.cycle_us;
  const long boundary = ((step * dt) / cycle + 1) * cycle;
  return (boundary + dt - 1) / dt;
}

// MujocoPlant.step(n): n mj_steps; true if MuJoCo warned meanwhile (it calls the Python
// warning hook the first time a kind of warning is counted)
bool SimArm::plant_step(long n) {
  const mjModel* m = reinterpret_cast<const mjModel*>(constants.model);
  mjData* d = reinterpret_cast<mjData*>(constants.data);
  int before[mjNWARNING];
  for (int i = 0; i < mjNWARNING; ++i) before[i] = d->warning[i].number;
  for (long k = 0; k < n; ++k) mj_step_fn(m, d);
  for (int i = 0; i < mjNWARNING; ++i)
    if (before[i] == 0 && d->warning[i].number != 0) return true;
  return false;
}

// MujocoPlant.ft_wrench_So_S: the load on the tool side of the transducer, the negative of
// MuJoCo's F/T reading
Vec6 SimArm::plant_load() const {
  const mjData* d = reinterpret_cast<const mjData*>(constants.data);
  Vec6 load;
  for (int i = 0; i < 6; ++i) load[i] = -d->sensordata[constants.ft_address[i]];
  return load;
}

Vec6 SimArm::read_encoders() const {
  const mjData* d = reinterpret_cast<const mjData*>(constants.data);
  Vec6 q;
  for (int j = 0; j < 6; ++j)
    q[j] = std::nearbyint((d->qpos[j] + constants.encoder_offsets_rad[j]) *
                          constants.counts_per_rad[j]) *
           constants.encoder_resolution_rad[j];
  return q;
}

void SimArm::write_currents(const Vec6& current_A) {
  if (state.stopped) return;
  mjData* d = reinterpret_cast<mjData*>(constants.data);
  for (int j = 0; j < 6; ++j) {
    const double limit = constants.current_limit_A[j];
    state.current_A[j] = std::min(std::max(current_A[j], -limit), limit);
    d->ctrl[j] = state.current_A[j] * constants.torque_per_A[j];  // MujocoPlant.set_joint_torques
  }
}

void SimArm::stop() {
  state.stopped = true;
  mjData* d = reinterpret_cast<mjData*>(constants.data);
  state.current_A.setZero();
  for (int j = 0; j < 6; ++j) d->ctrl[j] = 0.0;
}

// SimulatedArm.wait_for_interrupt: the plant to the next interrupt, latching the JR3 at each
// of its cycle boundaries on the way (at the first plant step at or after it; with the
// low-pass, its output then, fed every step); the joint-range check at the end
int SimArm::wait_for_interrupt() {
  const long end = state.steps + constants.interrupt_steps;
  if (jr3 == nullptr) {
    if (plant_step(constants.interrupt_steps)) return PLANT_UNSTABLE;
    state.steps = end;
  } else if (constants.lowpass_weight > 0) {  // the low-pass sees every step's load
    while (state.steps < end) {
      if (plant_step(1)) return PLANT_UNSTABLE;
      state.steps += 1;
      const Vec6& load = jr3->low_pass(plant_load(), constants.lowpass_weight);
      if (state.steps == state.latch_step) {
        if (!jr3->update(time_us(), load)) return BAD_WRENCH;
        state.latch_step = latch_after(state.steps);
      }
    }
  } else {
    while (state.steps < end) {
      const long stop = end < state.latch_step ? end : state.latch_step;
      if (plant_step(stop - state.steps)) return PLANT_UNSTABLE;
      state.steps = stop;
      if (stop == state.latch_step) {
        if (!jr3->update(time_us(), plant_load())) return BAD_WRENCH;
        state.latch_step = latch_after(stop);
      }
    }
  }
  state.interrupts += 1;
  if (state.stopped) return INTERRUPT_DONE;
  const mjData* d = reinterpret_cast<const mjData*>(constants.data);
  for (int j = 0; j < 6; ++j) {  // SimulatedArm._check_range
    const double x = d->qpos[j];
    if (x < constants.joint_limits_rad(j, 0) || x > constants.joint_limits_rad(j, 1))
      return OUT_OF_RANGE;
  }
  return INTERRUPT_DONE;
}

bool SimArm::force_sample_ready() { return jr3 != nullptr && jr3->sample_ready(time_us()); }

const Packet& SimArm::take_force_packet() { return jr3->take(); }

}  // namespace forcer
