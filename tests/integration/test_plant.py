"""The simulated hardware level: plant/model consistency, the F/T site and JR3 feed, friction,
encoders, amplifiers and stops."""

from contextlib import suppress

import numpy as np
import pytest

from forcer import ConfigError, Puma560, SafetyStop, SensorTimeout
from forcer.hardware.sim.arm import SimulatedArm
from forcer.sensing import ForcePipeline, JR3Defects, JR3Spec, decode_packet

D = np.deg2rad
HOLD_POSES_DEG = [(0, -90, 90, 0, 0, 0), (0, -115, 0, 0, 0, 0), (10, -135, 135, 20, 30, 40),
                  (0, -60, 30, 0, 45, 0), (-20, -100, 60, 30, -40, 10)]


@pytest.mark.parametrize("plant_set", ["thesis", "corke-1994"])
def test_plant_mass_properties_are_the_models(plant_set):
    import mujoco

    arm = SimulatedArm.build(plant_set=plant_set, friction="none")
    model = Puma560.from_preset(plant_set)
    plant = arm.plant
    for q in np.random.default_rng(0).uniform(-2, 2, (10, 6)):
        plant.reset(q)
        np.testing.assert_allclose(plant.data.qfrc_bias[plant._dof], model.gravity(q), atol=1e-9)
        M = np.zeros((plant.model.nv, plant.model.nv))
        mujoco.mj_fullM(plant.model, plant.data, M)
        # corke-1994's link-3 tensor is balanced for MuJoCo (see mjcf.physical_inertia)
        tol = 1e-9 if plant_set == "thesis" else 5e-3
        np.testing.assert_allclose(M[np.ix_(plant._dof, plant._dof)], model.inertia(q), atol=tol)


@pytest.mark.slow
def test_gravity_currents_hold_the_arm_within_a_millimetre_for_10_s():
    arm = SimulatedArm.build(plant_set="thesis", friction="none")
    model = Puma560.from_preset("thesis")
    for pose in HOLD_POSES_DEG:
        q0 = D(pose)
        arm.plant.reset(q0)
        for _ in range(round(10e6 / arm.interrupt_period_us)):
            torque = model.gravity(arm.plant.q)
            arm.write_currents(arm.motors.torque_to_current(torque))
            arm.wait_for_interrupt()
        drift_mm = 1000 * np.linalg.norm(model.fkine(arm.plant.q)[:3, 3] - model.fkine(q0)[:3, 3])
        print(f"\npose {pose}: tool drift {drift_mm:.2e} mm in 10 s")
        assert drift_mm < 1.0


def _hold_still(arm, model, seconds):
    for _ in range(round(seconds * 1e6 / arm.interrupt_period_us)):
        arm.write_currents(arm.motors.torque_to_current(model.gravity(arm.plant.q)))
        arm.wait_for_interrupt()


def test_ft_site_reads_plus_weight_hanging_down_and_minus_pointing_up():
    model = Puma560.from_preset("thesis")
    W = model.payload.sensed_mass_kg * model.gravity_m_s2
    for pose, sign in (((0, 0, 180, 0, 0, 0), +1), ((0, -90, 90, 0, 0, 0), -1)):
        arm = SimulatedArm.build(plant_set="thesis", friction="none", q0=D(pose))
        _hold_still(arm, model, 0.2)
        wrench = arm.plant.ft_wrench_So_S()
        assert wrench[2] == pytest.approx(sign * W, rel=1e-3)
        np.testing.assert_allclose(wrench[[0, 1, 3, 4, 5]], 0.0, atol=1e-3)


@pytest.mark.slow
def test_pipeline_reads_zero_at_rest_at_20_random_poses():
    model = Puma560.from_preset("thesis")
    spec = JR3Spec()
    noise = spec.count_size * 1.5
    rng = np.random.default_rng(21)
    arm = SimulatedArm.build(plant_set="thesis", friction="none", interrupt_period_us=2000,
                             sensor_defects=JR3Defects(bias=[1.0, -2, 3, 0.1, 0.1, -0.1],
                                                       noise_std=noise), seed=4)
    pipeline = ForcePipeline.thesis(model)

    def samples(n):
        out = []
        while len(out) < n:
            arm.write_currents(arm.motors.torque_to_current(model.gravity(arm.plant.q)))
            arm.wait_for_interrupt()
            with suppress(SensorTimeout):          # between sensor samples
                out.append((decode_packet(arm.read_force_packet()).counts, arm.read_encoders()))
        return out

    arm.plant.reset(D([0, -90, 90, 0, 0, 0]))
    samples(3)
    pipeline.calibrate_ready_pose(np.array([c for c, _ in samples(100)]))
    lower, upper = model.joint_limits_rad.T
    for _ in range(20):
        q = rng.uniform(lower, upper)
        q[1:3] = rng.uniform(D([-150, 30]), D([-60, 150]))   # keep the arm clear of the pedestal
        arm.plant.reset(q)
        samples(3)   # let the sensor pipeline refill
        forces = np.array([pipeline.interface_force(c, qe) for c, qe in samples(60)])
        mean, se = forces.mean(axis=0), forces.std(axis=0, ddof=1) / np.sqrt(len(forces))
        assert np.all(np.abs(mean) <= 4 * se + 1e-3), (mean, se)
        sigma = np.concatenate([np.full(3, noise[2]), np.full(3, noise[3] + 0.34 * noise[0])])
        assert np.all(np.abs(forces - mean) <= 5 * sigma)


def test_friction_breaks_away_near_the_static_level_without_creep():
    model = Puma560.from_preset("corke-1994", payload=None)
    f = model.friction_model
    arm = SimulatedArm.build(plant_set="corke-1994", friction="stiction", payload=None,
                             interrupt_period_us=1000)
    plant = arm.plant
    q0 = D([0, -90, 90, 0, 0, 0])
    for direction, static in ((+1, f.static_positive_Nm[1]), (-1, f.static_negative_Nm[1])):
        plant.reset(q0)
        breakaway = None
        for k in range(15000):                      # 2 N m/s ramp on joint 2
            torque = model.gravity(plant.q)
            torque[1] += direction * 2.0 * k * 1e-3
            plant.set_joint_torques(torque)
            plant.step()
            if abs(plant.q[1] - q0[1]) > 1e-3:
                breakaway = torque[1] - model.gravity(plant.q)[1]
                break
        print(f"\njoint 2 breakaway {breakaway:+.2f} N m, configured {static:+.2f} N m")
        assert breakaway == pytest.approx(static, rel=0.10)
        # below breakaway (80 %, ramped in over 0.5 s as real loads are), no creep
        plant.reset(q0)
        for k in range(3000):
            torque = model.gravity(plant.q)
            torque[1] += 0.8 * static * min(1.0, k / 500)
            plant.set_joint_torques(torque)
            plant.step()
            if k == 999:
                q_start = plant.q[1]
        assert abs(plant.q[1] - q_start) / 2.0 < 1e-4      # rad/s: under 0.1 mrad/s


def test_kinetic_friction_is_the_coulomb_level():
    model = Puma560.from_preset("corke-1994", payload=None)
    f = model.friction_model
    arm = SimulatedArm.build(plant_set="corke-1994", friction="stiction", payload=None)
    plant = arm.plant
    for v_ref, coulomb in ((0.2, f.coulomb_positive_Nm[1]), (-0.2, f.coulomb_negative_Nm[1])):
        plant.reset(D([0, -90, 90, 0, 0, 0]))
        samples = []
        for k in range(3000):                       # velocity servo on joint 2
            torque = model.gravity(plant.q)
            extra = 2000.0 * (v_ref - plant.qd[1])
            torque[1] += extra
            plant.set_joint_torques(torque)
            plant.step()
            if k > 1500:
                samples.append(extra - f.viscous_Nm_s_per_rad[1] * plant.qd[1])
        kinetic = np.mean(samples)
        print(f"\njoint 2 kinetic {kinetic:+.2f} N m, Coulomb {coulomb:+.2f} N m")
        assert kinetic == pytest.approx(coulomb, rel=0.10)


def test_encoders_quantise_and_carry_their_offsets():
    offsets = D([0, 0, 0, 2.0, 0, -2.0])
    arm = SimulatedArm.build(plant_set="thesis", friction="none", encoder_offsets_rad=offsets)
    reading = arm.read_encoders()
    step = arm.encoder_resolution_rad
    assert np.all(np.abs(reading - (arm.plant.q + offsets)) <= step / 2 + 1e-15)
    np.testing.assert_allclose(np.round(reading / step) * step, reading)


def test_currents_saturate_and_non_finite_commands_stop_the_arm():
    arm = SimulatedArm.build(plant_set="thesis", friction="stiction")
    arm.write_currents(np.full(6, 100.0))
    np.testing.assert_allclose(arm.current_A, arm.motors.current_limit_A)
    with pytest.raises(SafetyStop, match="non-finite"):
        arm.write_currents([0, np.nan, 0, 0, 0, 0])
    assert "non-finite" in arm.stopped
    q_brake = arm.plant.q
    for _ in range(100):
        arm.write_currents(np.full(6, 5.0))      # ignored once stopped
        arm.wait_for_interrupt()
    np.testing.assert_allclose(arm.current_A, 0.0)
    np.testing.assert_allclose(arm.plant.q[:3], q_brake[:3], atol=1e-4)   # brakes hold 1-3


def test_leaving_the_joint_range_stops_the_arm():
    arm = SimulatedArm.build(plant_set="thesis", friction="none", payload=None,
                             q0=D([0, 40, 90, 0, 0, 0]))   # 5 deg inside joint 2's +45 limit
    with pytest.raises(SafetyStop, match="joint 2 .* left its range"):
        for _ in range(2000):
            arm.write_currents(arm.motors.torque_to_current(np.array([0, 60.0, 0, 0, 0, 0])))
            arm.wait_for_interrupt()
    assert arm.stopped.startswith("joint 2")


def test_the_sensor_is_read_on_its_own_cycle():
    arm = SimulatedArm.build(plant_set="thesis", friction="none", interrupt_period_us=7000)
    model = Puma560.from_preset("thesis")
    ok, timeouts = 0, 0
    for _ in range(100):
        arm.write_currents(arm.motors.torque_to_current(model.gravity(arm.plant.q)))
        arm.wait_for_interrupt()
        try:
            arm.read_force_packet()
            ok += 1
        except SensorTimeout:
            timeouts += 1
    assert ok == 70 and timeouts == 30     # 700 ms: 70 samples of 10 ms, 7 ms reads


def test_bad_options_are_refused():
    with pytest.raises(ConfigError, match="not a positive multiple"):
        SimulatedArm.build(interrupt_period_us=7500, timestep_us=1000)
    with pytest.raises(ConfigError, match="plant friction 'sticky'"):
        SimulatedArm.build(friction="sticky")
    with pytest.raises(ConfigError, match="unknown scene"):
        SimulatedArm.build(scene="moon")


@pytest.mark.parametrize("timestep_us, interrupt_us, cycle_us", [
    (1000, 7000, 10_000), (1000, 1000, 10_000), (2000, 6000, 9_000), (2000, 4000, 1_500),
    (500, 3500, 10_000)])
def test_the_jr3_latches_at_the_first_plant_step_of_each_cycle(timestep_us, interrupt_us,
                                                               cycle_us):
    """The wait loop steps the plant in runs between latches; it must latch exactly where
    stepping one plant step at a time would: at every step time t with t % cycle < step,
    each latch the sample of the cycle t falls in, of the load at t. An arm interrupted at
    every plant step shows its latches one by one; the arm with the longer interrupt must
    hold the same JR3 state at every one of its interrupts."""
    def arm_with(interrupt):
        return SimulatedArm.build(plant_set="thesis", friction="none", timestep_us=timestep_us,
                                  interrupt_period_us=interrupt,
                                  sensor_spec=JR3Spec(cycle_us=cycle_us))

    stepped, arm = arm_with(timestep_us), arm_with(interrupt_us)
    per_interrupt = interrupt_us // timestep_us
    latched = []               # (time of the latch, the sample's cycle index)
    for step in range(60 * per_interrupt):
        before = stepped.device.state.latch_step
        stepped.wait_for_interrupt()
        state = stepped.sensor.state
        if stepped.device.state.latch_step != before:
            latched.append((before * timestep_us, state.converting_index))
            counts = decode_packet(state.converting_words).counts   # the load at the latch
            np.testing.assert_array_equal(counts,
                                          stepped.sensor.convert(stepped.plant.ft_wrench_So_S())[0])
        if (step + 1) % per_interrupt == 0:
            arm.wait_for_interrupt()
            for name in ("converting", "converting_index", "finished", "finished_index"):
                assert getattr(arm.sensor.state, name) == getattr(state, name), name
            np.testing.assert_array_equal(arm.sensor.state.converting_words,
                                          state.converting_words)
    end = 60 * interrupt_us
    expected = [t for t in range(timestep_us, end + 1, timestep_us) if t % cycle_us < timestep_us]
    assert [t for t, _ in latched] == expected
    assert [index for _, index in latched] == [t // cycle_us for t in expected]
    assert arm.time_us == end


def test_fast_encoders_and_currents_equal_the_plain_forms():
    offsets = D([0.3, -0.2, 0.1, 2.0, 0, -2.0])
    arm = SimulatedArm.build(plant_set="thesis", friction="stiction", encoder_offsets_rad=offsets)
    rng = np.random.default_rng(8)
    limit = arm.motors.current_limit_A
    torque_per_A = arm.motors.gear_ratio * arm.motors.torque_constant_Nm_per_A
    for _ in range(200):
        arm.plant.data.qpos[:6] = rng.uniform(-3, 3, 6)
        q = arm.plant.data.qpos[:6]
        step = arm.encoder_resolution_rad
        assert np.array_equal(arm.read_encoders(), np.round((q + offsets) * (1.0 / step)) * step)
        current = rng.normal(0, 1.5, 6) * limit
        arm.write_currents(current)
        plain = np.clip(current, -limit, limit)
        assert np.array_equal(arm.current_A, plain)
        assert np.array_equal(arm.plant.data.ctrl[:6], plain * torque_per_A)
    reading = arm.read_encoders()
    reading[:] = 0.0                                  # the caller owns what it got
    assert not np.array_equal(arm.read_encoders(), reading)
