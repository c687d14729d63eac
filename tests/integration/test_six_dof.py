"""The six-DOF law in the servo cycle on the simulated arm: a move that ends 1.5 deg from the
wrist singularity, the manipulability stop at its threshold, the orientation-error stop, and
the scenario keys refused where they do not apply."""

import numpy as np
import pytest

from forcer import Puma560
from forcer.control.impedance6 import SixDofLaw
from forcer.errors import ConfigError
from forcer.organizer.runner import run
from forcer.organizer.scenario import load_run_config

ARM = Puma560.from_preset("thesis")
FREE = ["plant.scene.height_m=-1.5"]           # the plate far below: free space
MOVE_TORQUE_BOUND_NM = 5.0     # documented in docs/coordinator.md (measured 1.44 N m)


def _config(start_q_deg, target_q_deg=None, extra=()):
    start = np.deg2rad(start_q_deg)
    target = ARM.fkine(np.deg2rad(target_q_deg if target_q_deg is not None else start_q_deg))
    return load_run_config("six-dof-press", [
        *FREE, f"trajectory.start_q_deg={list(start_q_deg)}",
        f"trajectory.target_xz_m=[{target[0, 3]}, {target[2, 3]}]", *extra]), start


def _mass(config, q):
    six = config.six_dof
    law = SixDofLaw(ARM, six.gains, config.controller.force_term, six.robustness)
    return law.cartesian_inertia(ARM.jacobian(q), ARM.inertia(q))[1]


def test_a_move_to_within_2_deg_of_the_wrist_singularity_has_no_torque_spike():
    # the tool keeps its orientation (q2 + q3 + q5 = 156 deg at both ends) while the tip moves
    # 1.5 s from q5 = 6 deg to q5 = 1.5 deg, where the damped inverse is acting
    config, _ = _config((0, 0, 150, 0, 6, 0), (0, 0, 154.5, 0, 1.5, 0),
                        ["duration_s=2.5", "trajectory.interpolations=1500"])
    result = run(config)
    assert result.stop is None
    q, tau = result.history.array("q"), result.history.array("tau")
    excess = np.abs(tau - np.array([ARM.gravity(x) for x in q])).max()
    print(f"\nclosest |q5| {np.degrees(np.abs(q[:, 4]).min()):.2f} deg, largest |tau - S| "
          f"{excess:.2f} N m, effective mass there {_mass(config, q[-1]):.0f} kg")
    assert np.degrees(np.abs(q[:, 4]).min()) < 2.0
    assert _mass(config, q[-1]) > config.six_dof.robustness.damping_mass_kg    # DLS on
    assert excess < MOVE_TORQUE_BOUND_NM
    e = result.history.array("pose_error_W")
    assert np.degrees(np.linalg.norm(e[:, 3:], axis=1).max()) < 0.1


@pytest.mark.parametrize("factor, stops", [(0.9, True), (1.1, False)])
def test_manipulability_stop_acts_at_its_threshold(factor, stops):
    q5_deg = 0.5
    config, start = _config((0, 0, 150, 0, q5_deg, 0), extra=["duration_s=0.2"])
    mass = _mass(config, start)                   # about 3.1 kg / sin^2(q5)
    config, _ = _config((0, 0, 150, 0, q5_deg, 0),
                        extra=["duration_s=0.2", f"controller.six_dof.stop_mass_kg={factor * mass}"])
    result = run(config)
    if stops:
        assert result.stop_reason is not None and "manipulability limit" in result.stop_reason
        assert result.history.rows <= 2
    else:
        assert result.stop is None
    assert np.all(np.isfinite(result.history.array("current")))


def test_orientation_error_over_its_limit_stops_the_arm():
    config, _ = _config((0, 0, 150, 0, 30, 0), (0, 0, 154.5, 0, 25.5, 0),
                        ["duration_s=1.0", "trajectory.interpolations=500",
                         "controller.six_dof.max_orientation_error_deg=0.01"])
    result = run(config)
    assert result.stop_reason is not None and "orientation error" in result.stop_reason


@pytest.mark.parametrize("overrides, message", [
    (["controller.law='simplified'"], "controller.six_dof: is for law = 'six-dof' only"),
    (["controller.six_dof.task_frame='base'"], "allowed: world, tool, fixed"),
    (["controller.parallel_mode='process'"], "allowed with it: 'in-process'"),
    (["controller.six_dof.M=[20, 20, 20, 0.5, 0.5]"], "must be a list of 6 numbers"),
    (["controller.six_dof.wn_rot_rad_s=7.0"], "give either wn_rot_rad_s and zeta_rot"),
])
def test_six_dof_keys_are_checked(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_run_config("six-dof-press", overrides)


def test_the_stiffness_law_is_six_dof_only():
    with pytest.raises(ConfigError, match="'stiffness' is not allowed"):
        load_run_config("plate-press", ["controller.force_term='stiffness'"])


def test_the_six_dof_law_run_in_chunks_holds_one_target():
    """A task runs the law in chunks (the refuelling task does, 10 ms at a time): given the
    start pose as q_hold, every chunk keeps the same held y and orientation, so the chunks
    are the one long run cycle for cycle."""
    from forcer.organizer.runner import build

    overrides = ["trajectory.rotation_step_W_deg=[6, -8, 4]", "trajectory.step_W_m=[0, 0, 0]",
                 "duration_s=0.3"]
    errors = []
    for chunks in (1, 6):
        config = load_run_config("six-dof-step", overrides)
        built = build(config)
        servo = built.servo
        q_start = servo.hw.read_encoders()
        for _ in range(chunks):
            servo.run_impedance(built.interpolator, 300 // chunks, q_hold=q_start)
        errors.append(servo.history.array("pose_error_W"))
        servo.parallel.close()
    np.testing.assert_array_equal(errors[0], errors[1])
    assert np.linalg.norm(errors[0][-1, 3:]) < 0.5 * np.radians(np.linalg.norm([6, -8, 4]))
