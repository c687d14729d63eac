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

from forcer.coordinator import compiled
from forcer.hardware.replay import RecordingArm, RecordingParallel, ReplayArm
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
# name: (scenario and its overrides, the faults injected while recording only)
STREAMS = {"press": (PRESS, []), "press-faults": (PRESS, [FAULTS]),
           "press-spike": (PRESS, [SPIKE]), "circle": (CIRCLE, []),
           "six-press": (SIX_PRESS, []), "six-rotational": (SIX_ROTATIONAL, [])}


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
    assert built_p.servo._core is None and built_c.servo._core is not None   # each ran its own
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


def test_run_recorded_matches_the_python_cycle(core, recordings):
    """The compiled chunk call over the per-cycle arrays of a recorded stream (encoder
    readings, packets, the Parallel processor's coefficients and ages) gives the Python
    servo's torques and currents, and allocates nothing on the heap."""
    recording = recordings["press"]
    built, result = _replay(recordings, "press", [], "python", record_parallel=True)
    servo, history = built.servo, result.history
    n = history.rows
    answers = servo.parallel.answers
    assert [tick for tick, _, _ in answers] == list(range(n))
    inputs = compiled.chunk_inputs(core, recording, answers, servo.config.clock, n)
    fresh = build(load_run_config(*PRESS), hardware=ReplayArm(recording))
    chunk = compiled.build_core(core, fresh.servo)
    compiled.set_pipeline(chunk, fresh.servo.pipeline)
    compiled.set_table(chunk, fresh.interpolator)
    compiled.load_state(chunk, fresh.servo, fresh.interpolator)
    tau, current = np.zeros((n, 6)), np.zeros((n, 6))
    done, status, allocations = core.run_recorded(chunk, **inputs, tau=tau, current=current)
    assert (done, status) == (n, 0)
    # no heap allocation in any of the n cycles; the counter does count this module's
    # allocations (building a core's rigid-body model allocates)
    assert allocations == 0
    before = core.heap_allocations()
    compiled.build_core(core, fresh.servo)
    assert core.heap_allocations() > before
    for got, want in ((tau, history.array("tau")), (current, history.array("current"))):
        scale = np.abs(want).max(axis=1, keepdims=True)
        assert (np.abs(got - want) / scale).max() <= RTOL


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
