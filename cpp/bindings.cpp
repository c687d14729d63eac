// forcer._core: the nanobind module of the compiled servo core (servo_core.hpp).
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/vector.h>

#include "coordinator/servo_core.hpp"
#include "hardware/sim/arm.hpp"
#include "sensing/jr3.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using namespace forcer;

namespace {

template <typename T, long... Shape>
using Array = nb::ndarray<T, nb::numpy, nb::shape<Shape...>, nb::c_contig, nb::device::cpu>;

// The cycle (cycle6 under the six-DOF law, either realisation) over recorded inputs, n cycles, writing tau and
// current per cycle into the given arrays; returns (cycles done, status of the last, heap allocations the cycles made): it
// ends early at the first stop.
nb::tuple run_recorded(Servo2& servo, Array<const double, -1, 6> q,
                       Array<const std::int32_t, -1> packet_in,
                       Array<const std::uint16_t, -1, 11> packets,
                       Array<const double, -1, 14> coefficients,
                       Array<const std::int32_t, -1> ages, const Vec6& q_hold,
                       Array<double, -1, 6> tau, Array<double, -1, 6> current) {
  const std::size_t n = q.shape(0);
  for (const std::size_t rows : {packet_in.shape(0), packets.shape(0), coefficients.shape(0),
                                 ages.shape(0), tau.shape(0), current.shape(0)})
    if (rows != n) throw std::invalid_argument("run_recorded: every array needs one row a cycle");
  std::size_t done = 0;
  int status = OK;
  long allocations = 0;
  {
    nb::gil_scoped_release release;
    const long before = heap_allocations();
    for (; done < n; ++done) {
      const Eigen::Map<const Vec6> q_now(q.data() + 6 * done);
      const Eigen::Map<const Packet> packet(packets.data() + 11 * done);
      status = servo.constants.law == SIX_DOF
                   ? servo.cycle6(q_now, packet_in(done), packet)
                   : servo.cycle(q_now, packet_in(done), packet,
                                 Eigen::Map<const Vec14>(coefficients.data() + 14 * done),
                                 ages(done), q_hold);
      if (status != OK) break;
      Eigen::Map<Vec6>(tau.data() + 6 * done) = servo.out.tau_Nm;
      Eigen::Map<Vec6>(current.data() + 6 * done) = servo.out.current_A;
    }
    allocations = heap_allocations() - before;
  }
  return nb::make_tuple(done, status, allocations);
}

// Servo2::run_chunk on the simulated arm's devices and the history's chunk ``rows`` from
// row ``start_row``, with a ring of the last force reads; returns (cycles done, rows written,
// ChunkEnd, the arm's InterruptEnd, force reads, heap allocations the chunk made)
nb::tuple run_chunk(Servo2& servo, Chunk& chunk, SimArm& arm, long n, Array<double, -1, -1> rows,
                    long start_row, Array<std::int64_t, -1> ring_ticks,
                    Array<std::uint16_t, -1, 11> ring_words) {
  if (static_cast<long>(rows.shape(1)) != chunk.columns.width)
    throw std::invalid_argument("run_chunk: the history rows have the wrong width");
  if (start_row < 0 || start_row > static_cast<long>(rows.shape(0)))
    throw std::invalid_argument("run_chunk: start_row outside the history chunk");
  if (ring_ticks.shape(0) != ring_words.shape(0) || ring_ticks.shape(0) == 0)
    throw std::invalid_argument("run_chunk: ring_ticks and ring_words need the same rows");
  ChunkBuffers buffers;
  buffers.rows = rows.data() + start_row * chunk.columns.width;
  buffers.rows_free = static_cast<long>(rows.shape(0)) - start_row;
  static_assert(sizeof(long) == sizeof(std::int64_t), "ring ticks are int64");
  buffers.ring_ticks = reinterpret_cast<long*>(ring_ticks.data());
  buffers.ring_words = ring_words.data();
  buffers.ring_size = static_cast<int>(ring_ticks.shape(0));
  const long before = heap_allocations();
  const ChunkResult r = servo.run_chunk(chunk, arm, n, buffers);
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

}  // namespace

NB_MODULE(_core, m) {
  m.doc() = "The compiled servo core: the 2-DOF servo cycle (see forcer.coordinator.compiled)";

  nb::class_<Planar>(m, "Planar")
      .def(nb::init<>())
      .def_rw("a2", &Planar::a2).def_rw("a3", &Planar::a3).def_rw("d64", &Planar::d64)
      .def_rw("g", &Planar::g).def_rw("psi", &Planar::psi)
      .def_rw("m2", &Planar::m2).def_rw("x2c", &Planar::x2c).def_rw("y2c", &Planar::y2c)
      .def_rw("I2_axis", &Planar::I2_axis).def_rw("armature2", &Planar::armature2)
      .def_rw("m3", &Planar::m3).def_rw("x3c", &Planar::x3c).def_rw("z3c", &Planar::z3c)
      .def_rw("I3_axis", &Planar::I3_axis).def_rw("armature3", &Planar::armature3);

#define FIELD(name) def_rw(#name, &Constants::name)
  nb::class_<Constants>(m, "Constants")
      .def(nb::init<>())
      .FIELD(planar).FIELD(law).FIELD(force_term).FIELD(velocity_term)
      .FIELD(K_N_per_m).FIELD(B_N_s_per_m).FIELD(M_kg).FIELD(kp_Nm_per_rad)
      .FIELD(kv_Nm_s_per_rad).FIELD(servo_period_s).FIELD(velocity_alpha).FIELD(friction)
      .FIELD(velocity_deadband_rad_s).FIELD(viscous_Nm_s_per_rad).FIELD(coulomb_positive_Nm)
      .FIELD(coulomb_negative_Nm).FIELD(static_positive_Nm).FIELD(static_negative_Nm)
      .FIELD(gravity_error_Nm).FIELD(gear_times_Km_Nm_per_A).FIELD(current_limit_A)
      .FIELD(joint_limits_rad).FIELD(max_joint_rate_rad_s).FIELD(singularity_margin_rad)
      .FIELD(max_missed_packets).FIELD(loss_allowed).FIELD(force_step_counts)
      .FIELD(max_coefficient_age).FIELD(max_saturated_cycles).FIELD(count_size)
      .FIELD(calibration_So_S).FIELD(force_limits).FIELD(joint_offsets_rad)
      .FIELD(sensor_to_tip_m).FIELD(sensed_weight_N).FIELD(sensed_cg_Tt_S).FIELD(deadband)
      .FIELD(deadband_N).FIELD(deadband_Nm);
#undef FIELD

#define FIELD(name) def_rw(#name, &State::name)
  nb::class_<State>(m, "State")
      .def(nb::init<>())
      .def(nb::init<const State&>(), "other"_a, "A copy of another state.")
      .FIELD(q_prev).FIELD(qd).FIELD(F_int).FIELD(missed).FIELD(readings)
      .FIELD(readings_tried).FIELD(has_last_counts).FIELD(last_counts).FIELD(last_sequence)
      .FIELD(lost_count).FIELD(saturated).FIELD(cycle).FIELD(lead_cycles).FIELD(lead_done)
      .FIELD(lead_from).FIELD(p_c_W).FIELD(R_c_W).FIELD(v_c_W).FIELD(q_c_rad).FIELD(qd_c_rad_s)
      .FIELD(integral_Nm);
#undef FIELD

#define FIELD(name) def_ro(#name, &Output::name)
  nb::class_<Output>(m, "Output")
      .FIELD(tau_Nm).FIELD(current_A).FIELD(x_xz).FIELD(x0_xz).FIELD(v0_xz).FIELD(read)
      .FIELD(sequence).FIELD(counts).FIELD(saturation_bits).FIELD(set_point);
#undef FIELD

#define FIELD(name) def_rw(#name, &SixDof::name)
  nb::class_<SixDof>(m, "SixDof")
      .def(nb::init<>())
      .FIELD(K).FIELD(B).FIELD(M).FIELD(task_frame).FIELD(R_WF).FIELD(length_scale_m)
      .FIELD(damping_mass_kg).FIELD(force_term).FIELD(y0_m).FIELD(R0_W)
      .FIELD(max_orientation_error_rad).FIELD(stop_mass_kg).FIELD(realisation)
      .FIELD(integral_time_s).FIELD(integral_bound_Nm);
#undef FIELD

#define FIELD(name) def_ro(#name, &SixDofOutput::name)
  nb::class_<SixDofOutput>(m, "SixDofOutput")
      .FIELD(tau).FIELD(error_W).FIELD(gravity_Nm).FIELD(effective_mass_kg).FIELD(damping);
#undef FIELD

  nb::class_<Servo2>(m, "Servo2")
      .def(nb::init<>())
      .def("add_joint", &Servo2::add_joint, "X_parent_joint"_a, "mass_kg"_a, "com_m"_a,
           "inertia_kg_m2"_a)
      .def("set_tool", &Servo2::set_tool, "X_joint6_tip"_a, "gravity_m_s2"_a,
           "armature_kg_m2"_a)
      .def("set_table", &Servo2::set_table, "positions_xz"_a, "velocities_xz"_a,
           "interpolations"_a)
      .def("set_loss_window", &Servo2::set_loss_window, "window"_a)
      .def_prop_rw("lost", &Servo2::lost, &Servo2::set_lost)
      .def("cycle", &Servo2::cycle, "q"_a, "packet_in"_a, "packet"_a, "coefficients"_a,
           "coefficient_age"_a, "q_hold_rad"_a)
      .def("cycle6", &Servo2::cycle6, "q"_a, "packet_in"_a, "packet"_a)
      .def("six_dof_torque", &Servo2::six_dof_torque, "q"_a, "qd"_a, "p0_W"_a, "R0_W"_a,
           "v0_W"_a, "F_int_W"_a, nb::rv_policy::reference_internal)
      .def("admittance_torque", &Servo2::admittance_torque, "q"_a, "qd"_a, "p0_W"_a, "R0_W"_a,
           "v0_W"_a, "F_int_W"_a, nb::rv_policy::reference_internal)
      .def("gravity", &Servo2::gravity, "q"_a)
      .def("sensor_rotation", &Servo2::sensor_rotation, "q"_a)
      .def_rw("constants", &Servo2::constants)
      .def_rw("state", &Servo2::state)
      .def_ro("out", &Servo2::out)
      .def_rw("six_dof", &Servo2::six_dof)
      .def_ro("six_dof_out", &Servo2::six_dof_out);
  m.def("run_recorded", &run_recorded, "servo"_a, "q"_a, "packet_in"_a, "packets"_a,
        "coefficients"_a, "ages"_a, "q_hold_rad"_a, "tau"_a, "current"_a);

#define FIELD(name) def_rw(#name, &Coefficients::name)
  nb::class_<Coefficients>(m, "Coefficients")
      .def(nb::init<>())
      .FIELD(M_kg).FIELD(B_N_s_per_m).FIELD(force_term).FIELD(singularity_margin_rad)
      .FIELD(ready).FIELD(pending).FIELD(ready_tick).FIELD(pending_tick).FIELD(ready_c)
      .FIELD(pending_c).FIELD(ready_q23).FIELD(pending_q23);
#undef FIELD
#define FIELD(name) def_rw(#name, &Frozen::name)
  nb::class_<Frozen>(m, "Frozen")
      .def(nb::init<>())
      .FIELD(every).FIELD(window_s).FIELD(torque_limit_Nm).FIELD(q).FIELD(count);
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
      .FIELD(parallel).FIELD(frozen).FIELD(columns).FIELD(dh).FIELD(tick).FIELD(servo_us)
      .FIELD(interrupts_per_servo).FIELD(parallel_every).FIELD(force_every)
      .FIELD(progress_every).FIELD(q_hold_rad);
#undef FIELD
  m.def("run_chunk", &run_chunk, "servo"_a, "chunk"_a, "arm"_a, "n"_a, "rows"_a,
        "start_row"_a, "ring_ticks"_a, "ring_words"_a);
  m.def("coefficients", [](const Servo2& s, const Coefficients& p, const Vec2& q23) {
          return s.coefficients(p, q23);
        }, "servo"_a, "parallel"_a, "q23"_a);
  m.attr("CHUNK_ENDS") = nb::make_tuple("done", "rows full", "progress", "yield",
                                        "interrupted");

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

  m.def("heap_allocations", &heap_allocations,
        "operator new calls made by this module's code so far (Eigen, Pinocchio and the "
        "standard containers as instantiated here)");

  m.attr("NOT_FORCE_TICK") = static_cast<int>(NOT_FORCE_TICK);
  m.attr("PACKET") = static_cast<int>(PACKET);
  m.attr("HARDWARE_FAULT") = static_cast<int>(HARDWARE_FAULT);
}
