// forcer._core: the nanobind module of the compiled core: the servo cycle (coordinator/), the
// JR3 device (sensing/) and the simulated arm's devices (hardware/sim/). The state structs
// are bound from their field lists (coordinator/state.hpp), each with FIELDS, the names in
// order, which forcer.coordinator.state's dataclasses must repeat.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/vector.h>

#include "coordinator/cycle.hpp"
#include "hardware/sim/arm.hpp"
#include "sensing/jr3.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using namespace forcer;

namespace {

template <typename T, long... Shape>
using Array = nb::ndarray<T, nb::numpy, nb::shape<Shape...>, nb::c_contig, nb::device::cpu>;

// the cycle over recorded inputs (`inputs` for the fields that do not change, then per cycle
// the encoder reading, the force read, the coefficients and their age, the set point), n
// cycles, writing tau and current per cycle into the given arrays; returns (cycles done,
// status of the last, heap allocations the cycles made): it ends early at the first stop
nb::tuple run_recorded(Cycle& cycle, const Constants& constants, State& state, Inputs inputs,
                       Array<const double, -1, 6> q, Array<const std::int32_t, -1> packet_in,
                       Array<const std::uint16_t, -1, 11> packets,
                       Array<const double, -1, 14> coefficients,
                       Array<const std::int32_t, -1> ages, Array<const double, -1, 2> x0_xz,
                       Array<const double, -1, 2> v0_xz, Array<double, -1, 6> tau,
                       Array<double, -1, 6> current) {
  const std::size_t n = q.shape(0);
  for (const std::size_t rows : {packet_in.shape(0), packets.shape(0), coefficients.shape(0),
                                 ages.shape(0), x0_xz.shape(0), v0_xz.shape(0), tau.shape(0),
                                 current.shape(0)})
    if (rows != n) throw std::invalid_argument("run_recorded: every array needs one row a cycle");
  std::size_t done = 0;
  Outputs out;
  long allocations = 0;
  {
    nb::gil_scoped_release release;
    const long before = heap_allocations();
    for (; done < n; ++done) {
      inputs.q_rad = Eigen::Map<const Vec6>(q.data() + 6 * done);
      inputs.packet_in = packet_in(done);
      inputs.packet = Eigen::Map<const Packet>(packets.data() + 11 * done);
      inputs.coefficients = Eigen::Map<const Vec14>(coefficients.data() + 14 * done);
      inputs.coefficient_age = ages(done);
      inputs.x0_xz = Eigen::Map<const Vec2>(x0_xz.data() + 2 * done);
      inputs.v0_xz = Eigen::Map<const Vec2>(v0_xz.data() + 2 * done);
      cycle(constants, state, inputs, out);
      if (out.status != OK) break;
      Eigen::Map<Vec6>(tau.data() + 6 * done) = out.tau_Nm;
      Eigen::Map<Vec6>(current.data() + 6 * done) = out.current_A;
      state.tick += 1;
    }
    allocations = heap_allocations() - before;
  }
  return nb::make_tuple(done, out.status, allocations);
}

// Cycle::run_chunk on the simulated arm's devices and the history's chunk ``rows`` from row
// ``start_row``, the set points of the next cycles and a ring of the last force reads;
// returns (cycles done, rows written, ChunkEnd, the arm's InterruptEnd, force reads, heap
// allocations the chunk made)
nb::tuple run_chunk(Cycle& cycle, const Constants& constants, State& state, Inputs& inputs,
                    ParallelState& parallel, const Chunk& chunk, SimArm& arm, long n,
                    Array<double, -1, -1> rows, long start_row, Array<const double, -1, 2> x0_xz,
                    Array<const double, -1, 2> v0_xz, Array<const std::int64_t, -1> set_point,
                    Array<std::int64_t, -1> ring_ticks, Array<std::uint16_t, -1, 11> ring_words) {
  if (static_cast<long>(rows.shape(1)) != chunk.columns.width)
    throw std::invalid_argument("run_chunk: the history rows have the wrong width");
  if (start_row < 0 || start_row > static_cast<long>(rows.shape(0)))
    throw std::invalid_argument("run_chunk: start_row outside the history chunk");
  if (ring_ticks.shape(0) != ring_words.shape(0) || ring_ticks.shape(0) == 0)
    throw std::invalid_argument("run_chunk: ring_ticks and ring_words need the same rows");
  if (static_cast<long>(x0_xz.shape(0)) < n || static_cast<long>(v0_xz.shape(0)) < n ||
      static_cast<long>(set_point.shape(0)) < n)
    throw std::invalid_argument("run_chunk: a set point for each of the n cycles");
  if (constants.loss_window < 1 || constants.loss_window > MAX_LOSS_WINDOW)
    throw std::invalid_argument("run_chunk: loss_window outside 1..MAX_LOSS_WINDOW");
  ChunkBuffers buffers;
  buffers.rows = rows.data() + start_row * chunk.columns.width;
  buffers.rows_free = static_cast<long>(rows.shape(0)) - start_row;
  buffers.x0_xz = x0_xz.data();
  buffers.v0_xz = v0_xz.data();
  buffers.set_point = set_point.data();
  static_assert(sizeof(long) == sizeof(std::int64_t), "ring ticks are int64");
  buffers.ring_ticks = reinterpret_cast<long*>(ring_ticks.data());
  buffers.ring_words = ring_words.data();
  buffers.ring_size = static_cast<int>(ring_ticks.shape(0));
  const long before = heap_allocations();
  const ChunkResult r =
      cycle.run_chunk(constants, state, inputs, parallel, chunk, arm, n, buffers);
  const long allocations = heap_allocations() - before;
  return nb::make_tuple(r.cycles, r.rows, r.end, r.interrupt_end, r.reads, allocations);
}

// JR3Sensor.convert: (counts, saturation flags), or None for a wrench that is not finite
nb::object jr3_convert(Jr3& jr3, const Vec6& wrench_So_S, long time_us) {
  Vec6i counts;
  int flags = 0;
  if (!jr3.convert(wrench_So_S, time_us, counts, flags)) return nb::none();
  return nb::make_tuple(counts, flags);
}

#define FORCER_BIND_FIELD(type, name, init) .def_rw(#name, &Bound::name)
#define FORCER_FIELD_NAME(type, name, init) #name,

// a state struct from its field list: a copy constructor and FIELDS
template <typename T>
nb::class_<T> bind_state(nb::module_& m, const char* name,
                         std::initializer_list<const char*> names) {
  nb::class_<T> bound(m, name);
  bound.def(nb::init<>()).def(nb::init<const T&>(), "other"_a, "A copy of another value.");
  nb::list fields;
  for (const char* field : names) fields.append(field);
  bound.attr("FIELDS") = nb::tuple(fields);
  return bound;
}

}  // namespace

NB_MODULE(_core, m) {
  m.doc() = "The compiled core: the servo cycle (forcer.coordinator.state's contract), the JR3 "
            "device and the simulated arm's devices";

  nb::class_<Planar>(m, "Planar")
      .def(nb::init<>())
      .def_rw("a2", &Planar::a2).def_rw("a3", &Planar::a3).def_rw("d64", &Planar::d64)
      .def_rw("g", &Planar::g).def_rw("psi", &Planar::psi)
      .def_rw("m2", &Planar::m2).def_rw("x2c", &Planar::x2c).def_rw("y2c", &Planar::y2c)
      .def_rw("I2_axis", &Planar::I2_axis).def_rw("armature2", &Planar::armature2)
      .def_rw("m3", &Planar::m3).def_rw("x3c", &Planar::x3c).def_rw("z3c", &Planar::z3c)
      .def_rw("I3_axis", &Planar::I3_axis).def_rw("armature3", &Planar::armature3);

  {
    using Bound = Constants;
    bind_state<Bound>(m, "Constants", {FORCER_CONSTANTS_FIELDS(FORCER_FIELD_NAME)})
        FORCER_CONSTANTS_FIELDS(FORCER_BIND_FIELD);
  }
  {
    using Bound = State;
    bind_state<Bound>(m, "State", {FORCER_STATE_FIELDS(FORCER_FIELD_NAME)})
        FORCER_STATE_FIELDS(FORCER_BIND_FIELD);
  }
  {
    using Bound = Inputs;
    bind_state<Bound>(m, "Inputs", {FORCER_INPUTS_FIELDS(FORCER_FIELD_NAME)})
        FORCER_INPUTS_FIELDS(FORCER_BIND_FIELD);
  }
  {
    using Bound = Outputs;
    bind_state<Bound>(m, "Outputs", {FORCER_OUTPUTS_FIELDS(FORCER_FIELD_NAME)})
        FORCER_OUTPUTS_FIELDS(FORCER_BIND_FIELD);
  }
  {
    using Bound = ParallelState;
    bind_state<Bound>(m, "ParallelState", {FORCER_PARALLEL_FIELDS(FORCER_FIELD_NAME)})
        FORCER_PARALLEL_FIELDS(FORCER_BIND_FIELD);
  }
  m.attr("MAX_LOSS_WINDOW") = MAX_LOSS_WINDOW;

#define FIELD(name) def_ro(#name, &LawOutput::name)
  nb::class_<LawOutput>(m, "LawOutput")
      .FIELD(tau).FIELD(error_W).FIELD(gravity_Nm).FIELD(effective_mass_kg).FIELD(damping);
#undef FIELD

  nb::class_<Cycle>(m, "Cycle")
      .def(nb::init<>())
      .def("add_joint", &Cycle::add_joint, "X_parent_joint"_a, "mass_kg"_a, "com_m"_a,
           "inertia_kg_m2"_a)
      .def("set_tool", &Cycle::set_tool, "X_joint6_tip"_a, "gravity_m_s2"_a,
           "armature_kg_m2"_a)
      .def("set_planar", &Cycle::set_planar, "planar"_a)
      .def(
          "__call__",
          [](Cycle& cycle, const Constants& c, State& s, const Inputs& in) {
            Outputs out;
            cycle(c, s, in, out);
            return out;
          },
          "constants"_a, "state"_a, "inputs"_a,
          "One servo cycle (the contract): the state advanced in place, the outputs returned.")
      .def("six_dof_torque", &Cycle::six_dof_torque, "constants"_a, "q"_a, "qd"_a, "p0_W"_a,
           "R0_W"_a, "v0_W"_a, "F_int_W"_a)
      .def("admittance_torque", &Cycle::admittance_torque, "constants"_a, "state"_a, "q"_a,
           "qd"_a, "p0_W"_a, "R0_W"_a, "v0_W"_a, "F_int_W"_a)
      .def("admittance_reset", &Cycle::admittance_reset, "state"_a, "q"_a)
      .def("coefficients", &Cycle::coefficients, "parallel"_a, "q23"_a)
      .def("gravity", &Cycle::gravity, "q"_a)
      .def("sensor_rotation", &Cycle::sensor_rotation, "q"_a);
  m.def("run_recorded", &run_recorded, "cycle"_a, "constants"_a, "state"_a, "inputs"_a, "q"_a,
        "packet_in"_a, "packets"_a, "coefficients"_a, "ages"_a, "x0_xz"_a, "v0_xz"_a, "tau"_a,
        "current"_a);

#define FIELD(name) def_rw(#name, &ParallelConstants::name)
  nb::class_<ParallelConstants>(m, "ParallelConstants")
      .def(nb::init<>())
      .FIELD(M_kg).FIELD(B_N_s_per_m).FIELD(force_term).FIELD(singularity_margin_rad);
#undef FIELD
#define FIELD(name) def_rw(#name, &Columns::name)
  nb::class_<Columns>(m, "Columns")
      .def(nb::init<>())
      .FIELD(t).FIELD(phase).FIELD(q).FIELD(qd).FIELD(x_2dof).FIELD(x0).FIELD(F_int).FIELD(tau)
      .FIELD(current).FIELD(age).FIELD(set_point).FIELD(missed).FIELD(pose_error).FIELD(tip)
      .FIELD(width);
#undef FIELD
#define FIELD(name) def_rw(#name, &DhChain::name)
  nb::class_<DhChain>(m, "DhChain")
      .def(nb::init<>())
      .FIELD(a_m).FIELD(d_m).FIELD(alpha_rad).FIELD(tool_length_m);
#undef FIELD
#define FIELD(name) def_rw(#name, &Chunk::name)
  nb::class_<Chunk>(m, "Chunk")
      .def(nb::init<>())
      .FIELD(parallel).FIELD(columns).FIELD(dh).FIELD(servo_us).FIELD(interrupts_per_servo)
      .FIELD(parallel_every).FIELD(force_every).FIELD(progress_every);
#undef FIELD
  m.def("run_chunk", &run_chunk, "cycle"_a, "constants"_a, "state"_a, "inputs"_a,
        "parallel"_a, "chunk"_a, "arm"_a, "n"_a, "rows"_a, "start_row"_a, "x0_xz"_a,
        "v0_xz"_a, "set_point"_a, "ring_ticks"_a, "ring_words"_a);
  m.attr("CHUNK_ENDS") = nb::make_tuple("done", "rows full", "progress", "yield",
                                        "interrupted");

  m.def("heap_allocations", &heap_allocations,
        "operator new calls made by this module's code so far (Eigen, Pinocchio and the "
        "standard containers as instantiated here)");

  // -- the devices: the JR3 (sensing/jr3.hpp) and the simulated arm (hardware/sim/arm.hpp)
#define FIELD(name) def_rw(#name, &Jr3Constants::name)
  nb::class_<Jr3Constants>(m, "Jr3Constants")
      .def(nb::init<>())
      .FIELD(cycle_us).FIELD(counts_per_unit).FIELD(gain).FIELD(bias_So_S).FIELD(drift_per_min)
      .FIELD(noise_std).FIELD(seed);
#undef FIELD
#define FIELD(name) def_rw(#name, &Jr3State::name)
  nb::class_<Jr3State>(m, "Jr3State")
      .def(nb::init<>())
      .def(nb::init<const Jr3State&>(), "other"_a, "A copy of another state.")
      .FIELD(converting).FIELD(converting_words).FIELD(converting_index).FIELD(finished)
      .FIELD(finished_words).FIELD(finished_index).FIELD(read_index).FIELD(filtering)
      .FIELD(lowpassed_So_S).FIELD(draws);
#undef FIELD
  nb::class_<Jr3>(m, "Jr3")
      .def(nb::init<>())
      .def_rw("constants", &Jr3::constants)
      .def_rw("state", &Jr3::state)
      .def("convert", &jr3_convert, "wrench_So_S"_a, "time_us"_a)
      .def("update", &Jr3::update, "time_us"_a, "wrench_So_S"_a)
      .def("low_pass", &Jr3::low_pass, "wrench_So_S"_a, "weight"_a, nb::rv_policy::copy)
      .def("sample_ready", &Jr3::sample_ready, "time_us"_a)
      .def("take", &Jr3::take);
  m.def("encode_packet", &encode_packet, "counts"_a, "flags"_a, "sequence"_a);
  m.def("standard_normal", &standard_normal, "seed"_a, "n"_a);
#define FIELD(name) def_rw(#name, &ArmConstants::name)
  nb::class_<ArmConstants>(m, "ArmConstants")
      .def(nb::init<>())
      .FIELD(interrupt_steps).FIELD(timestep_us).FIELD(encoder_offsets_rad)
      .FIELD(encoder_resolution_rad).FIELD(counts_per_rad).FIELD(current_limit_A)
      .FIELD(torque_per_A).FIELD(joint_limits_rad).FIELD(ft_address).FIELD(lowpass_weight)
      .FIELD(model).FIELD(data);
#undef FIELD
#define FIELD(name) def_rw(#name, &ArmState::name)
  nb::class_<ArmState>(m, "ArmState")
      .def(nb::init<>())
      .FIELD(steps).FIELD(latch_step).FIELD(interrupts).FIELD(current_A).FIELD(stopped);
#undef FIELD
  nb::class_<SimArm>(m, "SimArm")
      .def(nb::init<const ArmConstants&, Jr3*>(), "constants"_a, "jr3"_a.none(),
           nb::keep_alive<1, 3>())
      .def_rw("constants", &SimArm::constants)
      .def_rw("state", &SimArm::state)
      .def("start", &SimArm::start)
      .def("time_us", &SimArm::time_us)
      .def("read_encoders", &SimArm::read_encoders)
      .def("write_currents", &SimArm::write_currents, "current_A"_a)
      .def("wait_for_interrupt", &SimArm::wait_for_interrupt)
      .def("force_sample_ready", &SimArm::force_sample_ready)
      .def("take_force_packet", &SimArm::take_force_packet)
      .def("stop", &SimArm::stop);
  m.def("bind_mujoco", &bind_mujoco, "library_path"_a);
  m.attr("INTERRUPT_ENDS") = nb::make_tuple("done", "out of range", "plant unstable",
                                            "bad wrench");
}
