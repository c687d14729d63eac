// forcer._core: the nanobind module of the compiled servo core (servo_core.hpp).
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/vector.h>

#include "servo_core.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using namespace forcer;

namespace {

template <typename T, long... Shape>
using Array = nb::ndarray<T, nb::numpy, nb::shape<Shape...>, nb::c_contig, nb::device::cpu>;

// The cycle over recorded inputs, n cycles, writing tau and current per cycle into the given
// arrays; returns (cycles done, status of the last, heap allocations the cycles made): it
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
      status = servo.cycle(Eigen::Map<const Vec6>(q.data() + 6 * done), packet_in(done),
                           Eigen::Map<const Packet>(packets.data() + 11 * done),
                           Eigen::Map<const Vec14>(coefficients.data() + 14 * done), ages(done),
                           q_hold);
      if (status != OK) break;
      Eigen::Map<Vec6>(tau.data() + 6 * done) = servo.out.tau_Nm;
      Eigen::Map<Vec6>(current.data() + 6 * done) = servo.out.current_A;
    }
    allocations = heap_allocations() - before;
  }
  return nb::make_tuple(done, status, allocations);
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
      .FIELD(lead_from);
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
      .FIELD(damping_mass_kg).FIELD(force_term);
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
      .def("six_dof_torque", &Servo2::six_dof_torque, "q"_a, "qd"_a, "p0_W"_a, "R0_W"_a,
           "v0_W"_a, "F_int_W"_a, nb::rv_policy::reference_internal)
      .def("gravity", &Servo2::gravity, "q"_a)
      .def("sensor_rotation", &Servo2::sensor_rotation, "q"_a)
      .def_rw("constants", &Servo2::constants)
      .def_rw("state", &Servo2::state)
      .def_ro("out", &Servo2::out)
      .def_rw("six_dof", &Servo2::six_dof);
  m.def("run_recorded", &run_recorded, "servo"_a, "q"_a, "packet_in"_a, "packets"_a,
        "coefficients"_a, "ages"_a, "q_hold_rad"_a, "tau"_a, "current"_a);

  m.def("heap_allocations", &heap_allocations,
        "operator new calls made by this module's code so far (Eigen, Pinocchio and the "
        "standard containers as instantiated here)");

  m.attr("NOT_FORCE_TICK") = static_cast<int>(NOT_FORCE_TICK);
  m.attr("PACKET") = static_cast<int>(PACKET);
  m.attr("HARDWARE_FAULT") = static_cast<int>(HARDWARE_FAULT);
}
