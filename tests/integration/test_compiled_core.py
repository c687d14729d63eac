"""Recorded-stream tests of the compiled servo core (forcer._core) against the Python
reference: the inputs a real closed-loop Python run of the plate press saw (encoder readings,
sensor packets and faults) are recorded, then served open loop to a Servo processor of each
backend, for every 2-DOF law, force term and friction compensation; the torques and currents
of every cycle must agree within 1e-12 of the cycle's largest value, and the stops must be
the same stops at the same cycle with the same words.

These tests are skipped only with FORCER_BACKEND=python; anywhere else a missing compiled
module fails them.
"""


import numpy as np
import pytest

from forcer.control.impedance6 import SixDofLaw
from forcer.coordinator import compiled
from forcer.coordinator.reference import ReferenceCycle
from forcer.coordinator.state import to_core
from forcer.coordinator.parallel import RecordingParallel
from forcer.hardware.replay import RecordingArm, ReplayArm
from forcer.organizer.runner import build, execute
from forcer.organizer.scenario import load_run_config

RTOL = 1e-12
# a stream with the sensor's faults the servo rides through: lost packets over 0.1 s, then
# in the last 50 reads (those the fault report keeps, with why each was not used) a lost, a
# corrupted, a repeated (stuck sensor) and a misframed packet; and one that ends in a stop
FAULTS = ('faults=[{kind = "packet-drop", start_s = 0.2, duration_s = 0.1, size = 0.2}, '
          '{kind = "packet-drop", start_s = 0.7555, duration_s = 0.001}, '
          '{kind = "corrupt-checksum", start_s = 0.7605, duration_s = 0.001}, '
          '{kind = "sensor-stuck", start_s = 0.7705, duration_s = 0.002}, '
          '{kind = "corrupt-header", start_s = 0.7805, duration_s = 0.001}]')
SPIKE = 'faults=[{kind = "sensor-spike", start_s = 0.4, size = 150.0, channel = 3}]'
PRESS = ("plate-press", ["duration_s=0.8"])
# the thesis's sequence on a rough surface with joint stiction at a 14 ms servo: calibration at
# the ready pose, the move, the lead-in and the circle's moving set points, under the full law
CIRCLE = ("compliance-active", ["duration_s=3.0", "controller.law='full'",
                                "controller.friction_compensation='stiction'"])
# the six-DOF law: the press on the plate, and the rotational press on a face (an orientation
# error held against the contact)
SIX_PRESS = ("six-dof-press", ["duration_s=0.6"])
SIX_ROTATIONAL = ("six-dof-rotational-press", ["duration_s=0.6"])
# the six-DOF law's admittance realisation (forcer.control.admittance6) with the refuelling
# task's admittance gains (heavily damped: M 25 kg, B 1000 N s/m; 1 kg m^2, 30 N m s/rad) and
# joint loop (60 rad/s on every joint): the press, the rotational press (joint 2's integral
# winds up to its bound against the contact) and a free-space step in y with a turn (the
# commanded orientation integrated through the exponential map)
ADMITTANCE = ["controller.six_dof.realisation='admittance'", "controller.wrist_wn_rad_s=60",
              "controller.six_dof.M=[25.0, 25.0, 25.0, 1.0, 1.0, 1.0]",
              "controller.six_dof.B=[1000.0, 1000.0, 1000.0, 30.0, 30.0, 30.0]"]
ADM_PRESS = ("six-dof-press", ["duration_s=0.6", *ADMITTANCE])
ADM_ROTATIONAL = ("six-dof-rotational-press", ["duration_s=0.6", *ADMITTANCE])
ADM_STEP = ("six-dof-step", ["duration_s=0.6", "trajectory.step_W_m=[0.0, 0.03, 0.0]",
                             "trajectory.rotation_step_W_deg=[6.0, -8.0, 4.0]", *ADMITTANCE])
# name: (scenario and its overrides, the faults injected while recording only)
STREAMS = {"press": (PRESS, []), "press-faults": (PRESS, [FAULTS]),
           "press-spike": (PRESS, [SPIKE]), "circle": (CIRCLE, []),
           "six-press": (SIX_PRESS, []), "six-rotational": (SIX_ROTATIONAL, []),
           "adm-press": (ADM_PRESS, []), "adm-rotational": (ADM_ROTATIONAL, []),
           "adm-step": (ADM_STEP, [])}


def _record(stream):
    """A closed-loop run on the Python path, its inputs recorded."""
    (scenario, overrides), faults = STREAMS[stream]
    config = load_run_config(scenario, overrides + faults)
    built = build(config, backend="python")
    arm = RecordingArm(built.servo.hw, built.servo.q_prev)
    built.servo.hw = arm
    execute(config, built)
    return arm.recording


@pytest.fixture(scope="module")
def recordings():
    return {name: _record(name) for name in STREAMS}


def _replay(recordings, stream, overrides, backend, record_parallel=False):
    """The recorded stream through a Servo processor of ``backend`` with the stream's
    scenario and ``overrides`` (the faults, if any, are in the stream, not injected again)."""
    (scenario, base), _ = STREAMS[stream]
    config = load_run_config(scenario, base + overrides)
    built = build(config, hardware=ReplayArm(recordings[stream]), backend=backend)
    if record_parallel:
        built.servo.parallel = RecordingParallel(built.servo.parallel)
    result = execute(config, built)
    return built, result


def _assert_same_cycles(python, compiled_run):
    (built_p, result_p), (built_c, result_c) = python, compiled_run
    # each ran its own
    assert isinstance(built_p.servo.cycle, ReferenceCycle)
    assert not isinstance(built_c.servo.cycle, ReferenceCycle)
    assert result_c.stop_reason == result_p.stop_reason
    h_p, h_c = result_p.history, result_c.history
    assert h_c.rows == h_p.rows > 100
    worst = 0.0
    for channel in ("tau", "current", "pose_error_W"):
        a, b = h_p.array(channel), h_c.array(channel)
        scale = np.abs(a).max(axis=1, keepdims=True)
        assert np.all(scale > 0) or channel == "pose_error_W"    # zero under the 2-DOF laws
        error = np.abs(b - a) / np.where(scale > 0, scale, 1.0)
        worst = max(worst, float(error.max()))
        assert error.max() <= RTOL, (channel, int(np.argmax(error.max(axis=1))))
    for channel in ("F_int", "x0", "set_point", "sensor_missed", "coefficient_age", "phase"):
        np.testing.assert_array_equal(h_c.array(channel), h_p.array(channel), err_msg=channel)
    assert [(t, why) for t, _, why in built_c.servo.packets] == \
        [(t, why) for t, _, why in built_p.servo.packets]
    return worst


LAWS = [
    ("simplified", "hogan", "none", False),
    ("simplified", "thesis", "none", False),
    ("simplified", "positive", "none", False),
    ("simplified", "passive", "none", False),
    ("simplified", "hogan", "coulomb-viscous", True),
    ("simplified", "thesis", "stiction", True),
    ("full", "hogan", "none", False),
    ("full", "thesis", "coulomb-viscous", False),
    ("full", "positive", "none", False),
    ("full", "passive", "stiction", False),
    # the friction observer (MomentumObserver; compiled with the rest of the cycle)
    ("simplified", "hogan", "observer", False),
    ("full", "hogan", "observer", False),
]


@pytest.mark.parametrize("stream", ["press", "circle"])
@pytest.mark.parametrize("law, force_term, friction, velocity_term", LAWS,
                         ids=["-".join(map(str, case)) for case in LAWS])
def test_every_law_and_force_term_gives_the_same_torques(core, recordings, stream, law,
                                                         force_term, friction, velocity_term):
    overrides = [f"controller.law='{law}'", f"controller.force_term='{force_term}'",
                 f"controller.friction_compensation='{friction}'",
                 f"controller.velocity_term={str(velocity_term).lower()}"]
    python = _replay(recordings, stream, overrides, "python")
    assert python[1].stop is None
    _assert_same_cycles(python, _replay(recordings, stream, overrides, "compiled"))


SIX_DOF = [
    ("hogan", "world", []),
    ("thesis", "world", []),
    ("positive", "world", []),
    ("passive", "tool", []),
    ("stiffness", "fixed", ["controller.six_dof.R_WF_rotation_vector_deg=[10.0, -5.0, 20.0]"]),
    # the damped least-squares branch: damping from 5 kg of effective mass on
    ("hogan", "tool", ["controller.six_dof.damping_mass_kg=5.0"]),
]


@pytest.mark.parametrize("stream", ["six-press", "six-rotational"])
@pytest.mark.parametrize("force_term, frame, extra", SIX_DOF,
                         ids=[f"{t}-{f}{'-damped' if e and 'damping' in e[0] else ''}"
                              for t, f, e in SIX_DOF])
def test_the_six_dof_law_gives_the_same_torques(core, recordings, stream, force_term, frame,
                                                extra):
    """The six-DOF law's torques from the core, every force term and task frame."""
    overrides = [f"controller.force_term='{force_term}'",
                 f"controller.six_dof.task_frame='{frame}'", *extra]
    python = _replay(recordings, stream, overrides, "python")
    assert python[1].stop is None
    _assert_same_cycles(python, _replay(recordings, stream, overrides, "compiled"))


ADMITTANCE_STATE = ("p_c_W", "R_c_W", "v_c_W", "q_c_rad", "qd_c_rad_s", "integral_Nm")


def _assert_same_admittance_state(python_servo, compiled_state):
    """The admittance's state the compiled run left is the Python run's, to rounding (of
    each quantity's scale: the integral's, its bound)."""
    for name in ADMITTANCE_STATE:
        want, got = getattr(python_servo.state, name), getattr(compiled_state, name)
        scale = max(1.0, float(np.abs(want).max()))
        if name == "integral_Nm":
            scale = float(python_servo.constants.integral_bound_Nm.max())
        np.testing.assert_allclose(got, want, rtol=0, atol=RTOL * scale, err_msg=name)


ADMITTANCE_CASES = [
    ("adm-press", "world", []),
    ("adm-press", "tool", []),
    ("adm-press", "fixed", ["controller.six_dof.R_WF_rotation_vector_deg=[10.0, -5.0, 20.0]"]),
    ("adm-step", "world", []),
    ("adm-step", "tool", []),
    # the damped least-squares schedule on (it changes only the reported damping here)
    ("adm-rotational", "world", ["controller.six_dof.damping_mass_kg=5.0"]),
    # the friction observer (compiled with the rest of the cycle)
    ("adm-rotational", "world", ["controller.friction_compensation='observer'"]),
]


def _case_id(stream, frame, extra) -> str:
    label = "".join("-damped" if "damping" in e else "-observer" if "observer" in e else ""
                    for e in extra)
    return f"{stream}-{frame}{label}"


@pytest.mark.parametrize("stream, frame, extra", ADMITTANCE_CASES,
                         ids=[_case_id(*case) for case in ADMITTANCE_CASES])
def test_the_admittance_gives_the_same_torques(core, recordings, stream, frame, extra):
    """The admittance realisation's cycle from the core (forcer._core.Cycle with
    admittance_torque), every task frame: the same torques per cycle as AdmittanceLaw, and
    the same admittance state left in the servo's state."""
    overrides = [f"controller.six_dof.task_frame='{frame}'", *extra]
    python = _replay(recordings, stream, overrides, "python")
    assert python[1].stop is None
    compiled_run = _replay(recordings, stream, overrides, "compiled")
    _assert_same_cycles(python, compiled_run)
    state = python[0].servo.state
    assert np.abs(state.v_c_W).max() > 0 and np.abs(state.integral_Nm).max() > 0   # it moved
    _assert_same_admittance_state(python[0].servo, compiled_run[0].servo.state)


def test_the_admittance_integral_at_its_bound_alike(core, recordings):
    """The rotational press holds joint 2 against the contact: its integral winds up to its
    bound (the controller model's breakaway torque) on both backends, and is held there."""
    python = _replay(recordings, "adm-rotational", [], "python")
    compiled_run = _replay(recordings, "adm-rotational", [], "compiled")
    _assert_same_cycles(python, compiled_run)
    servo_p, servo_c = python[0].servo, compiled_run[0].servo
    bound = servo_p.constants.integral_bound_Nm
    at_bound = np.abs(servo_p.state.integral_Nm) == bound
    assert at_bound[1] and not at_bound.all()
    np.testing.assert_array_equal(np.abs(servo_c.state.integral_Nm) == bound, at_bound)
    _assert_same_admittance_state(servo_p, servo_c.state)


def test_the_admittance_manipulability_stop_at_the_commanded_joints(core, recordings):
    """The manipulability stop of the admittance is evaluated at the commanded joints q_c
    (as AdmittanceLaw does), not at the measured q: with a limit the rotational press's
    largest effective mass crosses on its way up (86.1 kg at the start, 87.2 kg at most after
    0.2 s), both backends stop on the same cycle in the same words, and that cycle is not
    the one where the mass at q would first cross it (about 25 cycles earlier)."""
    limit_kg = 87.1
    overrides = ["controller.six_dof.damping_mass_kg=5.0",
                 f"controller.six_dof.stop_mass_kg={limit_kg}"]
    python = _replay(recordings, "adm-rotational", overrides, "python")
    assert "manipulability limit" in python[1].stop_reason
    _assert_same_cycles(python, _replay(recordings, "adm-rotational", overrides, "compiled"))
    stopped = python[1].history.rows               # the cycle that stopped logged nothing
    assert 100 < stopped < 550
    servo = python[0].servo
    six = servo.config.six_dof
    model = servo.model
    law = SixDofLaw(model, six.gains, servo.config.force_term, six.robustness)
    mass_at_q = [law.cartesian_inertia(model.jacobian(q), model.inertia(q))[1]
                 for q in python[1].history.array("q")]
    crossed_at_q = next((k for k, mass in enumerate(mass_at_q) if mass > limit_kg), None)
    assert crossed_at_q != stopped


def test_a_non_finite_admittance_is_the_same_stop(core, recordings):
    """A commanded twist gone non-finite (set on the law between calls): no torque is sent,
    the compiled cycle stops where the Python path does, in its words (check_finite)."""
    runs = []
    for backend in ("python", "compiled"):
        config = load_run_config(*ADM_PRESS)
        built = build(config, hardware=ReplayArm(recordings["adm-press"]), backend=backend)
        servo = built.servo
        q = servo.q_prev
        X = servo.model.fkine(q)
        state = servo.state         # the admittance live at the arm's pose, its twist NaN
        state.p_c_W, state.R_c_W, state.q_c_rad = X[:3, 3], X[:3, :3], q
        state.v_c_W = np.array([0.0, np.nan, 0.0, 0.0, 0.0, 0.0])
        state.admittance_live = True
        runs.append((built, execute(config, built)))
    (built_p, result_p), (built_c, result_c) = runs
    assert not isinstance(built_c.servo.cycle, ReferenceCycle)
    assert "non-finite joint torques" in result_p.stop_reason
    assert result_c.stop_reason == result_p.stop_reason
    assert result_c.history.rows == result_p.history.rows == 0
    assert built_c.servo.hw.currents == built_p.servo.hw.currents == []


def test_the_admittance_state_between_calls_is_the_python_paths(core, recordings):
    """What a task does between calls, on a recorded stream: the admittance carries on from
    one run_impedance call to the next, starts afresh at the arm's pose after joint-PD hold
    cycles (the move's cycles make it not live), and a commanded pose and integral set in the
    servo's state between calls are the ones the next call integrates from; both backends
    the same cycles and state."""
    scenario, base = ADM_PRESS

    config = load_run_config(scenario, base)
    moved_q = (np.radians(config.trajectory.start_q_deg)
               + np.radians([0.0, 0.1, -0.1, 0.0, 0.0, 0.0]))

    def calls(built):
        servo, interpolator = built.servo, built.interpolator
        servo.run_impedance(interpolator, 120)
        servo.run_impedance(interpolator, 120)
        servo.move_to(moved_q, 0.03, settle_s=0.03)
        state = servo.state
        assert not state.admittance_live
        q_c_before = np.array(state.q_c_rad)
        servo.run_impedance(interpolator, 1)       # started afresh at the arm's pose
        assert state.admittance_live
        assert np.abs(state.q_c_rad - servo.q_prev).max() < 1e-3
        assert np.abs(state.q_c_rad - q_c_before).max() > 1e-4
        servo.run_impedance(interpolator, 119)
        state.p_c_W = state.p_c_W + np.array([0.0, 0.001, -0.002])
        state.integral_Nm = 0.5 * state.integral_Nm
        servo.run_impedance(interpolator, 120)
        servo.history.close()
        return servo

    recorded = build(config, backend="python")
    recorded.servo.hw = arm = RecordingArm(recorded.servo.hw, recorded.servo.q_prev)
    calls(recorded)
    runs = []
    for backend in ("python", "compiled"):
        runs.append(calls(build(config, hardware=ReplayArm(arm.recording), backend=backend)))
    python, compiled_servo = runs
    assert isinstance(python.cycle, ReferenceCycle)
    assert not isinstance(compiled_servo.cycle, ReferenceCycle)
    h_p, h_c = python.history, compiled_servo.history
    assert h_c.rows == h_p.rows == 4 * 120 + 60
    assert np.count_nonzero(h_p.array("phase") == 0) == 60
    a, b = h_p.array("tau"), h_c.array("tau")
    assert (np.abs(b - a) / np.abs(a).max(axis=1, keepdims=True)).max() <= RTOL
    _assert_same_admittance_state(python, compiled_servo.state)


@pytest.mark.parametrize("law", ["simplified", "full"])
def test_sensor_faults_ridden_through_alike(core, recordings, law):
    """Lost, corrupted, stuck packets: the same held F_int, loss counts and reasons."""
    overrides = [f"controller.law='{law}'"]
    python = _replay(recordings, "press-faults", overrides, "python")
    assert python[1].stop is None
    reasons = {why for _, _, why in python[0].servo.packets if why is not None}
    # every way a read can bring no sample is in the stream
    assert any("packet-drop" in r for r in reasons), reasons
    assert any("checksum" in r for r in reasons) and any("header" in r for r in reasons)
    assert any("sequence number" in r for r in reasons), reasons
    _assert_same_cycles(python, _replay(recordings, "press-faults", overrides, "compiled"))


def test_a_stop_is_the_same_stop(core, recordings):
    python = _replay(recordings, "press-spike", [], "python")
    assert "changed by" in python[1].stop_reason
    _assert_same_cycles(python, _replay(recordings, "press-spike", [], "compiled"))


def test_deadband_and_a_calibrated_pipeline(core, recordings):
    """The force pipeline's other constants: a deadband and non-zero calibration constants
    with encoder offsets (set on both servos alike before the replay)."""
    from dataclasses import replace

    overrides = ["controller.deadband_N=6.0", "controller.deadband_Nm=0.2"]
    runs = []
    for backend in ("python", "compiled"):
        config = load_run_config(PRESS[0], PRESS[1] + overrides)
        built = build(config, hardware=ReplayArm(recordings["press"]), backend=backend)
        pipeline = built.servo.pipeline
        pipeline.calibration = replace(
            pipeline.calibration, constants_So_S=np.array([0.3, -0.2, 1.5, 0.01, -0.02, 0.0]),
            joint_offsets_rad=np.array([0.0, 0.0, 0.0, 1e-3, -2e-3, 5e-4]))
        runs.append((built, execute(config, built)))
    assert np.any(runs[0][1].history.array("F_int")[:, 0] == 0.0)     # the band at work
    _assert_same_cycles(*runs)


def _recorded_run(core, fresh, inputs):
    """``run_recorded`` over recorded ``inputs`` with a fresh build's compiled cycle,
    constants and state; returns (cycles done, status, heap allocations, tau, current, the
    state after)."""
    servo = fresh.servo
    n = len(inputs["q"])
    state = to_core(servo.state, core) if isinstance(servo.cycle, ReferenceCycle) \
        else servo.state
    fixed = core.Inputs()
    fixed.q_ref_rad = inputs.pop("q_hold_rad")
    if servo.config.six_dof is not None:
        fixed.y0_m, fixed.R0_W = servo.six_dof_target(fixed.q_ref_rad)
    tau, current = np.zeros((n, 6)), np.zeros((n, 6))
    cycle = compiled.compiled_cycle(core, servo.model, servo.planar)
    done, status, allocations = core.run_recorded(
        cycle, to_core(servo.constants, core), state, fixed, **inputs, tau=tau, current=current)
    return done, status, allocations, tau, current, state


def test_run_recorded_matches_the_python_cycle(core, recordings):
    """The compiled cycle over the per-cycle arrays of a recorded stream (encoder readings,
    packets, the Parallel processor's coefficients and ages, the set points) gives the
    Python servo's torques and currents, and allocates nothing on the heap."""
    recording = recordings["press"]
    built, result = _replay(recordings, "press", [], "python", record_parallel=True)
    servo, history = built.servo, result.history
    n = history.rows
    answers = servo.parallel.answers
    assert [tick for tick, _, _ in answers] == list(range(n))
    fresh = build(load_run_config(*PRESS), hardware=ReplayArm(recording))
    inputs = compiled.recorded_inputs(core, recording, answers, fresh.interpolator,
                                      servo.config.clock, n)
    done, status, allocations, tau, current, _ = _recorded_run(core, fresh, inputs)
    assert (done, status) == (n, 0)
    # no heap allocation in any of the n cycles; the counter does count this module's
    # allocations (building a cycle's rigid-body model allocates)
    assert allocations == 0
    before = core.heap_allocations()
    compiled.compiled_cycle(core, fresh.servo.model, fresh.servo.planar)
    assert core.heap_allocations() > before
    for got, want in ((tau, history.array("tau")), (current, history.array("current"))):
        scale = np.abs(want).max(axis=1, keepdims=True)
        assert (np.abs(got - want) / scale).max() <= RTOL


def test_run_recorded_admittance_matches_the_python_cycle(core, recordings):
    """The admittance realisation through the compiled cycle over a recorded stream's
    per-cycle arrays gives the Python servo's torques and currents and admittance state,
    and allocates nothing on the heap."""
    recording = recordings["adm-press"]
    built, result = _replay(recordings, "adm-press", [], "python")
    history = result.history
    n = history.rows
    fresh = build(load_run_config(*ADM_PRESS), hardware=ReplayArm(recording))
    # the call read the encoders for its target, then once a cycle
    inputs = compiled.recorded_inputs(core, recording, [], fresh.interpolator,
                                      built.servo.config.clock, n)
    done, status, allocations, tau, current, state = _recorded_run(core, fresh, inputs)
    assert (done, status) == (n, 0)
    assert allocations == 0
    print(f"\nadmittance over {n} recorded cycles: {allocations} heap allocations")
    worst = 0.0
    for got, want in ((tau, history.array("tau")), (current, history.array("current"))):
        scale = np.abs(want).max(axis=1, keepdims=True)
        worst = max(worst, float((np.abs(got - want) / scale).max()))
    print(f"largest difference from the Python cycle: {worst:.3g} of the cycle's largest value")
    assert worst <= RTOL
    _assert_same_admittance_state(built.servo, state)


def test_the_backend_switch(monkeypatch, core):
    from forcer.backend import backend
    from forcer.errors import ConfigError

    monkeypatch.delenv("FORCER_BACKEND", raising=False)
    assert backend() == "compiled"
    monkeypatch.setenv("FORCER_BACKEND", "python")
    assert backend() == "python"
    monkeypatch.setenv("FORCER_BACKEND", "fortran")
    with pytest.raises(ConfigError, match="FORCER_BACKEND 'fortran' is not allowed"):
        backend()
    monkeypatch.setenv("FORCER_BACKEND", "compiled")
    monkeypatch.setattr("importlib.util.find_spec", lambda name: None)
    with pytest.raises(ConfigError, match="forcer._core is not built"):
        backend()
