"""The driver's chunked option (ServoProcessor on the compiled backend, the loop in C++:
cpp/coordinator/chunk.cpp) against its per-cycle path on the simulated arm: the same scenario
run both ways must give the same history, cycle by cycle and channel by channel, the same
stop in the same words, the same fault report, the same servo state and the arm, its sensor
and the noise generator's counter left in the same state.

The C++ loop computes the Parallel processor's coefficients itself (the per-cycle path takes
numpy's), so under the simplified law the two agree to rounding (1e-9 of each channel's
range); everything else is the same code: under the full and six-DOF laws the histories are
equal bit for bit (the tool tip, which the C++ loop derives itself, to rounding).

Skipped only with FORCER_BACKEND=python.
"""

import numpy as np
import pytest

from forcer.coordinator.state import State, from_core
from forcer.hardware.interface import ArmWrapper
from forcer.organizer.runner import build, execute
from forcer.organizer.scenario import load_run_config

ADMITTANCE = ["controller.six_dof.realisation='admittance'", "controller.wrist_wn_rad_s=60",
              "controller.six_dof.M=[25.0, 25.0, 25.0, 1.0, 1.0, 1.0]",
              "controller.six_dof.B=[1000.0, 1000.0, 1000.0, 30.0, 30.0, 30.0]"]
# name: scenario, overrides, bit for bit
RUNS = {
    # the sign proof at a 1 ms servo and a 1 ms JR3, simplified law
    "press": ("plate-press", ["duration_s=1.0"], False),
    # the full law, every force term and the stiction compensation, the thesis's 14 ms servo,
    # 7 ms interrupts, the 10 ms JR3, calibration, lead-in and the circle on a rough surface
    "circle-full": ("compliance-active", ["duration_s=2.5", "controller.law='full'",
                                          "controller.friction_compensation='stiction'"], True),
    # the thesis's law at 14 ms
    "circle": ("compliance-active", ["duration_s=2.5"], False),
    # a noisy, biased sensor (the noise drawn ahead in C++ and given back unused)
    "press-noise": ("plate-press", ["duration_s=0.6", "sensor.noise_counts=1.5",
                                    "controller.law='full'"], True),
    # the JR3's low-pass, fed every plant step: 7 steps an interrupt at 14 ms, 1 at 1 ms
    "circle-lowpass": ("compliance-active", ["duration_s=1.5", "controller.law='full'",
                                             "sensor.lowpass_Hz=50"], True),
    "press-lowpass": ("plate-press", ["duration_s=0.6", "controller.law='full'",
                                      "sensor.lowpass_Hz=100"], True),
    # positive force feedback: diverges on the plate until a stop
    "press-positive": ("plate-press", ["duration_s=2.0", "controller.force_term='positive'",
                                       "controller.law='full'"], True),
    # the friction observer under the full law, at the thesis's 14 ms on the circle
    "circle-observer": ("compliance-active", ["duration_s=2.5", "controller.law='full'",
                                              "controller.friction_compensation='observer'"],
                        True),
    # the six-DOF law: the press on the plate, the rotational press on a face
    # with stiction compensation, and with positive force feedback to a stop
    "six-press": ("six-dof-press", ["duration_s=1.0"], True),
    "six-rotational": ("six-dof-rotational-press",
                       ["duration_s=1.0", "controller.friction_compensation='stiction'"], True),
    "six-positive": ("six-dof-press", ["duration_s=2.0", "controller.force_term='positive'"],
                     True),
    # the six-DOF law's admittance realisation (Cycle::admittance_torque, the refuelling
    # task's admittance gains): the press, the rotational press with stiction compensation in
    # the tool frame (joint 2's integral at its bound), and a manipulability stop at the
    # commanded joints inside a chunk (the cycle handed back, its admittance state undone)
    "adm-press": ("six-dof-press", ["duration_s=1.0", *ADMITTANCE], True),
    "adm-rotational": ("six-dof-rotational-press",
                       ["duration_s=1.0", "controller.friction_compensation='stiction'",
                        "controller.six_dof.task_frame='tool'", *ADMITTANCE], True),
    "adm-stop": ("six-dof-rotational-press",
                 ["duration_s=1.0", "controller.six_dof.damping_mass_kg=5.0",
                  "controller.six_dof.stop_mass_kg=87.1", *ADMITTANCE], True),
}
ADMITTANCE_STATE = ("p_c_W", "R_c_W", "v_c_W", "q_c_rad", "qd_c_rad_s", "integral_Nm")


def _device_state(arm) -> dict:
    """The simulated arm's and its JR3's device state, field by field (the noise generator's
    counter included)."""
    fields = {"stopped": arm.stopped}
    for prefix, state in (("arm", arm.device.state), ("jr3", arm.sensor.state)):
        for name in dir(state):
            if not name.startswith("__"):
                value = getattr(state, name)
                fields[f"{prefix}.{name}"] = (value.tolist() if isinstance(value, np.ndarray)
                                              else value)
    return fields


def _servo_state(servo) -> dict:
    """The servo's state, field by field."""
    state = from_core(servo.state, State)
    return {name: (value.tolist() if isinstance(value, np.ndarray) else value)
            for name, value in vars(state).items()}


def _run(name, chunked):
    scenario, overrides, _ = RUNS[name]
    config = load_run_config(scenario, overrides)
    built = build(config, backend="compiled")
    built.servo.chunked = chunked
    return execute(config, built), built.servo


@pytest.mark.parametrize("name", list(RUNS))
def test_the_chunk_loop_closes_the_loop_as_the_per_cycle_path(core, name):
    exact = RUNS[name][2]
    (chunked, servo_c), (reference, servo_r) = _run(name, True), _run(name, False)
    assert chunked.history.rows == reference.history.rows > 50
    for channel in chunked.history.channels:
        a, b = chunked.history.array(channel), reference.history.array(channel)
        if channel == "tip":         # filled in C++, the same DH product to rounding
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=channel)
        elif exact:
            np.testing.assert_array_equal(a, b, err_msg=channel)
        else:
            scale = max(1e-9, float(np.ptp(b)) if b.size else 1.0)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * scale, err_msg=channel)
    assert (chunked.stop and chunked.stop.reason) == (reference.stop and reference.stop.reason)
    if name.startswith("adm"):       # the admittance state in the servo's state
        for field in ADMITTANCE_STATE:
            np.testing.assert_array_equal(getattr(servo_c.state, field),
                                          getattr(servo_r.state, field), field)
    if name == "adm-stop":
        assert "manipulability limit" in chunked.stop.reason
    if name.endswith(("positive", "stop")):
        assert chunked.stop is not None
        assert [(t, None if w is None else list(w), why) for t, w, why in servo_c.packets] \
            == [(t, None if w is None else list(w), why) for t, w, why in servo_r.packets]
    hw_c, hw_r = servo_c.hw, servo_r.hw
    assert hw_c.stopped == hw_r.stopped
    assert _device_state(hw_c) == _device_state(hw_r)
    state_c, state_r = _servo_state(servo_c), _servo_state(servo_r)
    if not exact:                    # the coefficients' rounding reaches the velocities
        for field in ("qd", "F_int", "tau_sent_Nm"):
            np.testing.assert_allclose(state_c.pop(field), state_r.pop(field), rtol=1e-9,
                                       atol=1e-9, err_msg=field)
    assert state_c == state_r
    # the C++ loop ran the impedance cycles (each one it handed back ran on the per-cycle
    # path: a first read before the JR3's first sample, a stop), without one heap
    # allocation
    counts = servo_c.chunk_counts
    impedance = int(np.sum(chunked.history.array("phase") == 1))
    assert impedance - 2 <= counts.cycles <= impedance
    assert counts.yields <= 2 and counts.allocations == 0
    assert servo_r.chunk_counts.cycles == 0


def test_the_arms_own_range_stop_inside_a_chunk(core):
    """The plant's joint 3 leaves a narrowed range (the arm's own check, on the true angle,
    inside an interrupt; the press moves it by 0.7 mrad): the C++ loop stops where the Python
    arm does, in its words."""
    results = []
    for wrapped in (False, True):
        config = load_run_config("plate-press", ["duration_s=1.0"])
        built = build(config, backend="compiled")
        hw = built.servo.hw
        q3 = float(hw.plant.arm_qpos[2])
        limits = hw.joint_limits_rad
        limits[2] = (q3 - 0.0003, q3 + 0.0003)
        hw.joint_limits_rad = limits
        if wrapped:
            built.servo.hw = ArmWrapper(hw)
        results.append((execute(config, built), hw, built.servo.chunk_counts))
    (a, hw_a, counts), (b, hw_b, wrapped_counts) = results
    assert counts.cycles > 10 and wrapped_counts.cycles == 0   # the stop came inside a chunk
    assert a.stop is not None and "joint 3" in a.stop.reason and "left its range" in a.stop.reason
    assert a.stop.reason == b.stop.reason and hw_a.stopped == hw_b.stopped
    assert a.history.rows == b.history.rows
    np.testing.assert_array_equal(a.history.array("q"), b.history.array("q"))
    assert _device_state(hw_a) == _device_state(hw_b)


def test_the_admittance_state_between_chunks_as_the_per_cycle_path(core):
    """A task's calls on the admittance (run_impedance after run_impedance, joint-PD hold
    cycles in between, the commanded pose and integral set on the law between calls): the
    C++ loop loads the law's state at each call and stores it back, so the histories and
    the state are the per-cycle compiled path's bit for bit."""
    config = load_run_config("six-dof-press", ["duration_s=1.0", *ADMITTANCE])
    moved_q = (np.radians(config.trajectory.start_q_deg)
               + np.radians([0.0, 0.1, -0.1, 0.0, 0.0, 0.0]))
    runs = []
    for chunked in (True, False):
        built = build(config, backend="compiled")
        servo, interpolator = built.servo, built.interpolator
        servo.chunked = chunked
        servo.run_impedance(interpolator, 200)
        servo.run_impedance(interpolator, 200)
        servo.move_to(moved_q, 0.03, settle_s=0.03)
        servo.run_impedance(interpolator, 200)
        state = servo.state
        state.p_c_W = state.p_c_W + np.array([0.0, 0.001, -0.002])
        state.integral_Nm = 0.5 * state.integral_Nm
        servo.run_impedance(interpolator, 200)
        servo.history.close()
        runs.append(servo)
    chunked_servo, reference = runs
    assert chunked_servo.chunk_counts.cycles >= 4 * 200 - 8
    assert chunked_servo.history.rows == reference.history.rows == 4 * 200 + 60
    for channel in chunked_servo.history.channels:
        a, b = chunked_servo.history.array(channel), reference.history.array(channel)
        if channel == "tip":
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=channel)
        else:
            np.testing.assert_array_equal(a, b, err_msg=channel)
    assert _servo_state(chunked_servo) == _servo_state(reference)
