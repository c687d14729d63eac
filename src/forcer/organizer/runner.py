"""Build the simulated hardware and the coordinator from a RunConfig, let the coordinator run
its sequence, and save the run: config.json first, the history as it streams, then
summary.json (also after a safety stop or an interruption) and the figures.

Ctrl-C and SIGTERM during a run stop the arm at the next servo-cycle boundary (the handlers
only set a :class:`~forcer.coordinator.safety.StopRequest`); the summary then names the
interruption as the stop. A second Ctrl-C raises KeyboardInterrupt at once.
"""

from __future__ import annotations

import contextlib
import multiprocessing.context
import signal
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np

from forcer.control import trajectory as paths
from forcer.control.joint_pd import JointPD
from forcer.control.trajectory import Interpolator, SetPointTable
from forcer.coordinator.history import History, write_json_atomic
from forcer.coordinator.parallel import InProcessParallel, ParallelProcessor, ProcessParallel
from forcer.coordinator.safety import SafetyLimits, StopRequest
from forcer.coordinator.sequence import RunSequence, Stop, run_sequence
from forcer.coordinator.servo import ServoConfig, ServoProcessor, servo_history
from forcer.errors import ConfigError, Interrupted
from forcer.hardware.interface import ArmInterface
from forcer.hardware.sim.arm import SimulatedArm
from forcer.hardware.sim.faults import FaultyArm, FaultyParallel
from forcer.hardware.sim.plant import MujocoPlant
from forcer.hardware.sim.scenes import Scene
from forcer.organizer.outdir import prepare_out_dir
from forcer.organizer.results import impedance_rows, sampled_design, summarize
from forcer.organizer.scenario import RunConfig
from forcer.sensing.jr3 import JR3Defects
from forcer.sensing.pipeline import ForcePipeline

__all__ = [
    "BuiltRun",
    "RunResult",
    "build",
    "execute",
    "handle_signals",
    "note_interrupts",
    "noted_signal",
    "plant_of",
    "pool_context",
    "run",
    "run_experiment",
    "run_sequence_of",
    "simulated_length_s",
    "write_experiment",
]


@dataclass
class RunResult:
    """What a run produced: the config, the history, why it stopped (None: ran to the end),
    the summary metrics and where it was written."""

    config: RunConfig
    history: History
    stop: Stop | None
    summary: dict
    out_dir: Path | None

    @property
    def stop_reason(self) -> str | None:
        return self.stop.reason if self.stop is not None else None


@dataclass
class BuiltRun:
    """Everything wired, nothing run yet (tests inject faults in between)."""

    servo: ServoProcessor
    interpolator: Interpolator
    sequence: RunSequence


def _table(config: RunConfig, model, planar, start_q, thesis_limit: bool) -> SetPointTable:
    # the tool tip at the start: the 2-DOF kinematics, or the six joints' for the six-dof law
    start = (
        model.fkine(start_q)[[0, 2], 3]
        if config.controller.law == "six-dof"
        else planar.position(start_q[1:3])
    )
    target_xz = config.trajectory.target_xz_m
    target = np.array(target_xz) if target_xz is not None else start
    if config.trajectory.step is not None:  # the six-dof step: from the start pose
        target = start + np.array(config.trajectory.step)[[0, 2]]
    if config.trajectory.kind == "hold":
        return SetPointTable([start, target])
    if config.trajectory.kind == "step":
        return SetPointTable([target])
    if config.trajectory.kind == "linear":
        return SetPointTable(
            paths.linear_path_xz(config.trajectory.set_points), thesis_limit=thesis_limit
        )
    if config.trajectory.kind == "csv":
        return paths.load_set_points_csv(config.trajectory.csv, thesis_limit=thesis_limit)
    return SetPointTable(
        paths.circle_path_xz(config.trajectory.set_points), thesis_limit=thesis_limit
    )


def plant_of(config: RunConfig):
    """The MuJoCo plant a run of ``config`` simulates (parameter set, payload, scene as it
    ran, friction, physics step, tool face), without the rest of the hardware: to replay or
    re-check a saved run (``load_run(folder).config()``)."""
    return MujocoPlant.from_names(
        config.plant.parameter_set,
        config.payload,
        Scene.make(config.plant.scene.name, **config.plant.scene.params),
        config.plant.friction,
        config.plant.timestep_us,
        config.plant.tool_face_half_width_m,
    )


def build(
    config: RunConfig,
    out_dir: str | Path | None = None,
    stop_request: StopRequest | None = None,
    progress=None,
    hardware: ArmInterface | None = None,
    parallel: ParallelProcessor | None = None,
    overwrite: bool = False,
    backend: str | None = None,
) -> BuiltRun:
    """Wire the hardware, the force pipeline, the Parallel and Servo processors and the
    history for ``config``. ``hardware``: another arm to run on (default: the simulated arm
    the config describes; e.g. a :class:`~forcer.hardware.fake.KinematicArm`); ``parallel``:
    another coefficient processor (default: the one the config names); ``backend``: the
    servo backend, "compiled" or "python" (default: :func:`forcer.backend.backend`). The output
    folder is made (and, with ``overwrite``, cleared) only after every check has passed: see
    :func:`forcer.organizer.outdir.prepare_out_dir`.

    Everything that can be wrong with the configuration is checked before any output exists
    (ConfigError), so a refused run leaves nothing that looks like a result.
    """
    model = config.controller_model()
    planar = model.planar()
    sequence = run_sequence_of(config)
    start_q = sequence.start_q_rad
    clock = config.clock()
    if not model.within_limits(start_q):
        low, high = np.degrees(model.joint_limits_rad).T
        j = int(
            np.argmax(
                (start_q < model.joint_limits_rad[:, 0]) | (start_q > model.joint_limits_rad[:, 1])
            )
        )
        raise ConfigError(
            f"{config.origin}: trajectory.start_q_deg: joint {j + 1} at "
            f"{config.trajectory.start_q_deg[j]:g} deg is outside the joint ranges; "
            "allowed "
            f"for it: {low[j]:g} to {high[j]:g} deg"
        )
    _check_sampled_design(config)
    seconds_per_set_point = (config.trajectory.interpolations + 1) * clock.servo_period_s
    # the commanded velocity v0 of a path (the full and six-DOF laws use it, the simplified
    # law with velocity_term); a hold or a step commands none
    table = _table(config, model, planar, start_q, clock.is_thesis_hardware)
    if config.trajectory.kind in ("linear", "circular", "csv"):
        table = paths.with_path_velocities(table, seconds_per_set_point)
    if config.controller.law == "six-dof":
        # the links 2-3 inverse kinematics assume the wrist at zero, which the six-dof law does
        # not keep: its set points are checked for speed only (reach: its own stops)
        angles = np.zeros((0, 2))
    else:
        angles = paths.validate_table(
            table,
            planar,
            model.joint_limits_rad,
            config.trajectory.elbow,
            source=f"{config.origin}: trajectory",
        )
    paths.check_set_point_rates(
        table, angles, seconds_per_set_point, source=f"{config.origin}: trajectory"
    )
    spec = config.sensor_spec()  # the one sensor description
    defects = JR3Defects(
        bias=np.asarray(config.sensor.bias, dtype=float),
        noise_std=config.sensor.noise_counts * spec.count_size,
        drift_per_min=np.asarray(config.sensor.drift_per_min, dtype=float),
    )
    safety = SafetyLimits()
    servo_config = ServoConfig(
        clock=clock,
        gains=config.controller.gains,
        law=config.controller.law,
        force_term=config.controller.force_term,
        joint_pd=JointPD.from_design(
            config.controller.wrist_wn_rad_s, config.controller.wrist_zeta
        ),
        friction_compensation=config.controller.friction_compensation,
        observer_gain_per_s=config.controller.observer_gain_per_s,
        velocity_filter_Hz=config.controller.velocity_filter_Hz or None,
        safety=safety,
        six_dof=config.six_dof,
        velocity_term=config.controller.velocity_term,
    )
    pipeline = ForcePipeline.thesis(
        model,
        spec=spec,
        deadband=config.controller.deadband,
        limit_factors=np.full(6, safety.over_force_fraction),
    )
    if hardware is None:
        hardware = SimulatedArm.build(
            plant_set=config.plant.parameter_set,
            payload=config.payload,
            scene=Scene.make(config.plant.scene.name, **config.plant.scene.params),
            friction=config.plant.friction,
            q0=sequence.ready_q_rad if sequence.calibrate else start_q,
            timestep_us=config.plant.timestep_us,
            sensor_spec=spec,
            sensor_defects=defects,
            tool_face_half_width_m=config.plant.tool_face_half_width_m,
            seed=config.seed,
            interrupt_period_us=config.controller.interrupt_us,
            encoder_offsets_rad=np.deg2rad(config.plant.encoder_offsets_deg),
        )
        _check_start_clear(config, hardware)
    if parallel is None and config.controller.parallel_mode == "process":
        parallel = ProcessParallel(
            model, config.controller.gains, config.controller.force_term, config.controller.model
        )
    elif parallel is None:
        parallel = InProcessParallel(
            planar, config.controller.gains, config.controller.force_term, config.controller.model
        )
    if config.faults:  # injected between the coordinator and the healthy devices
        if not isinstance(hardware, SimulatedArm):
            raise ConfigError(
                f"{config.origin}: faults are injected into the simulated arm; "
                f"this run's arm is a {type(hardware).__name__}"
            )
        hardware = FaultyArm(hardware, config.faults, seed=config.seed)
        # a ParallelProcessor by its methods: the hardware level may not import the
        # coordinator's base class
        parallel = cast(
            ParallelProcessor,
            FaultyParallel(
                parallel,
                config.faults,
                lambda: hardware.time_us,
                config.controller.parallel_servo_periods,
            ),
        )
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        prepare_out_dir(out, overwrite)
        write_json_atomic(out / "config.json", config.record())
    history = servo_history(model, clock, out, meta={"name": config.name})
    servo = ServoProcessor(
        hardware, model, pipeline, parallel, servo_config, history, stop_request, progress, backend
    )
    return BuiltRun(servo, Interpolator(table, config.trajectory.interpolations), sequence)


def _check_sampled_design(config: RunConfig) -> None:
    """ConfigError if the target dynamics break the sampled-stability rule of section 5.2.2
    (a pole left of -0.1/Ts: the sampled system will not behave as designed), unless the
    config allows it (``controller.allow_unstable_design``)."""
    gains, _, design = sampled_design(config)
    if design.warnings and not config.controller.allow_unstable_design:
        raise ConfigError(
            f"{config.origin}: controller: M = {gains.M.tolist()} kg, "
            f"B = {gains.B.tolist()} N s/m, K = {gains.K.tolist()} "
            f"N/m at a {config.controller.servo_period_us} us servo: "
            f"{'; '.join(design.warnings)}; set "
            "controller.allow_unstable_design = true to run it anyway"
        )


START_PENETRATION_LIMIT_M = 0.001


def _check_start_clear(config: RunConfig, hardware: SimulatedArm) -> None:
    """ConfigError if the arm starts more than 1 mm inside a scene body (the contact would
    kick it with hundreds of newtons in the first millisecond)."""
    overlaps = hardware.plant.penetrations()
    if overlaps and overlaps[0][2] > START_PENETRATION_LIMIT_M:
        a, b, depth = overlaps[0]
        raise ConfigError(
            f"{config.origin}: at the start pose {a} is {1000 * depth:.1f} mm "
            f"inside {b} (allowed: at most {1000 * START_PENETRATION_LIMIT_M:g} "
            "mm); move the scene (plant.scene.height_m) or the start pose"
        )


def run_sequence_of(config: RunConfig) -> RunSequence:
    """The coordinator's sequence for a config."""
    return RunSequence(
        np.deg2rad(config.trajectory.start_q_deg),
        config.duration_s,
        calibrate=config.sequence == "thesis",
    )


def simulated_length_s(config: RunConfig) -> float:
    """How many simulated seconds the whole run takes (moves and calibration included)."""
    return run_sequence_of(config).simulated_s(config.clock())


def execute(config: RunConfig, built: BuiltRun, out_dir: str | Path | None = None) -> RunResult:
    """Let the coordinator run what :func:`build` wired, then summarise (and save the
    summary)."""
    wall = time.perf_counter()
    stop = run_sequence(built.servo, built.sequence, built.interpolator)
    history = built.servo.history
    summary = summarize(config, history, stop, time.perf_counter() - wall)
    impedance = impedance_rows(history)
    if impedance is not None:  # where the simulated time went
        clock = config.clock()
        summary["sequence_s"] = built.sequence.parts_s(
            clock, impedance.start * clock.servo_period_s, summary["simulated_s"]
        )
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        write_json_atomic(out / "summary.json", summary)
    return RunResult(config, history, stop, summary, out)


def run(
    config: RunConfig, out_dir: str | Path | None = None, progress=None, overwrite: bool = False
) -> RunResult:
    """Run the configured sequence; a stop ends the run safely and is reported, not raised.
    Ctrl-C and SIGTERM stop it the same way (see :func:`handle_signals`). ``progress`` is
    called with the simulated seconds done; ``overwrite`` lets a non-empty Forcer output
    folder be cleared first."""
    stop_request = StopRequest()
    built = build(config, out_dir, stop_request, progress, overwrite=overwrite)
    with handle_signals(stop_request):
        return execute(config, built, out_dir)


def _silent(label, total, unit="s simulated"):
    """A progress reporter that shows nothing."""
    import io

    from forcer.organizer.progress import Progress

    return Progress(total, label, stream=io.StringIO())


def run_experiment(
    experiment,
    out_dir: str | Path,
    overrides=(),
    progress=None,
    overwrite: bool = False,
    figures: bool = True,
):
    """Run a registry entry into ``out_dir`` and return the saved run (a LoadedRun): a
    scenario experiment as one run with its figures, any other through its ``run`` function.
    The one way the command line and the demo run an experiment.

    Args:
        experiment: a :class:`~forcer.organizer.registry.Experiment`.
        out_dir: its folder (see :func:`forcer.organizer.outdir.prepare_out_dir`).
        overrides: ``key=value`` items; refused before anything is written if wrong.
        progress: ``progress(label, total, unit)`` -> a context manager with
            ``update(done, total=None)``; default silent.
        overwrite: clear an earlier Forcer output in ``out_dir`` first.
        figures: write the run's figures (a sweep's trials leave them out: a scenario run's,
            and those of a ``lean_run`` experiment).
    """
    from forcer.organizer.plots import write_figures
    from forcer.organizer.results import load_run
    from forcer.organizer.scenario import load_run_config

    progress = progress or _silent
    out = Path(out_dir)
    experiment.check_overrides(overrides)
    if experiment.scenario is not None:
        config = load_run_config(experiment.scenario, list(overrides))
        with progress(config.label, simulated_length_s(config)) as line:
            summary = run(config, out, progress=line.update, overwrite=overwrite).summary
            done = summary["simulated_s"]  # a run to the end: all of it, 100 %
            line.update(done, total=done if summary["stop"] is None else None)
            _end_progress(line, summary)
        if figures:
            write_figures(load_run(out))
    else:
        prepare_out_dir(out, overwrite)
        with progress(experiment.name, 0.0, experiment.progress_unit) as line:
            lean = {"figures": False} if experiment.lean_run and not figures else {}
            try:
                with _signals_interrupt():
                    experiment.run(out, list(overrides), line.update, **lean)
            except (Interrupted, KeyboardInterrupt) as exc:
                _save_interrupted(out, experiment.name, exc)
            _end_progress(line, load_run(out).summary)
    return load_run(out)


@contextlib.contextmanager
def _signals_interrupt():
    """While an experiment's own function runs, SIGINT and SIGTERM raise Interrupted at once
    (the runs inside it install :func:`handle_signals` for their own length, so a signal
    there stops the arm at the next servo cycle and the function ends early itself); a
    signal a pool worker noted before raises at the start. Main thread of a process that is
    not a pool worker only."""
    if _NOTED_SIGNAL[0] is not None:
        raise Interrupted(_SIGNAL_NAMES[_NOTED_SIGNAL[0]], _NOTED_SIGNAL[0])
    if _POOL_WORKER[0] or threading.current_thread() is not threading.main_thread():
        # a pool worker keeps noting signals (no exception raised inside a pool of its
        # own): its runs stop at their first cycle and its pools start nothing more
        yield
        return

    def handler(signum, frame):
        raise Interrupted(_SIGNAL_NAMES[signum], signum)

    previous = {s: signal.signal(s, handler) for s in _SIGNAL_NAMES}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _save_interrupted(out: Path, name: str, exc: BaseException) -> None:
    """An experiment stopped from outside: its summary names the interruption (one it wrote
    itself with its stop is kept); what it wrote before is in its folder."""
    from forcer.organizer.results import ResultsError, load_run

    try:
        summary = load_run(out).summary
    except ResultsError:
        summary = None
    if summary is not None and summary.get("stop") is not None:
        return
    signum = getattr(exc, "signal", None) or signal.SIGINT
    stop = Stop("interrupted", f"interrupted by {_SIGNAL_NAMES[signum]}", signum)
    write_json_atomic(
        out / "summary.json",
        {
            **(summary or {"name": name}),
            "kind": "experiment",
            "stop": stop.as_dict(),
            "note": "interrupted before it finished: what it had written is in its folder",
        },
    )


def _end_progress(line, summary: dict | None) -> None:
    """The progress line's end: the stop that ended the run, or done (100 %, or done before
    the total), with the wall time the summary gives (if it gives one)."""
    summary = summary or {}
    stop = summary.get("stop")
    wall_s = (summary.get("timing") or {}).get("wall_s")
    if stop is None:
        line.finish(wall_s)
    else:
        line.close(
            stop["reason"] if stop["kind"] == "interrupted" else f"stopped: {stop['reason']}",
            wall_s,
        )


def write_experiment(out: Path, summary: dict, tables, stop=None) -> dict:
    """Save an experiment's summary and tables (atomically): summary.json with ``"kind":
    "experiment"`` and tables.json (:class:`~forcer.organizer.tables.Table` s as data);
    ``stop``: the :class:`~forcer.coordinator.sequence.Stop` that cut it short, if one did."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "tables.json", [t.as_dict() for t in tables])
    write_json_atomic(
        out / "summary.json",
        {"kind": "experiment", **summary, "stop": None if stop is None else stop.as_dict()},
    )
    return summary


_NOTED_SIGNAL: list[int | None] = [None]  # a signal a pool worker got (note_interrupts)
_POOL_WORKER = [False]  # this process is a pool worker
_SIGNAL_NAMES: dict[int, str] = {signal.SIGINT: "Ctrl-C (SIGINT)", signal.SIGTERM: "SIGTERM"}


class _QuietStartProcess(multiprocessing.context.SpawnProcess):
    """A spawned process started with SIGINT and SIGTERM ignored (the child inherits the
    dispositions across exec) until its initializer takes them over."""

    def start(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return super().start()
        previous = {s: signal.signal(s, signal.SIG_IGN) for s in _SIGNAL_NAMES}
        try:
            super().start()
        finally:
            for s, h in previous.items():
                signal.signal(s, h)


class _QuietStartContext(multiprocessing.context.SpawnContext):
    Process = _QuietStartProcess


def pool_context():
    """The multiprocessing context of Forcer's process pools: spawn, each worker started with
    SIGINT and SIGTERM ignored until its initializer (:func:`note_interrupts`) takes them
    over, so a Ctrl-C that reaches a worker while it is still importing does not end it with
    a traceback (the parent has the signal too and starts nothing more)."""
    return _QuietStartContext()


def note_interrupts() -> None:
    """A pool worker's initializer: a Ctrl-C or SIGTERM that reaches the worker outside a run
    (setting one up, or saving one) is kept instead of raised or ending the worker, so every
    trial a worker has begun returns an outcome; the next :func:`handle_signals` block stops
    its run at the first servo cycle for it. One that reaches it during a run stops that run
    and is kept the same way: a worker told to stop stays stopped."""

    def note(signum, frame):
        _NOTED_SIGNAL[0] = signum

    _POOL_WORKER[0] = True
    for s in _SIGNAL_NAMES:
        signal.signal(s, note)


def noted_signal() -> int | None:
    """The signal a pool worker noted (:func:`note_interrupts`), or None."""
    return _NOTED_SIGNAL[0]


@contextlib.contextmanager
def handle_signals(stop_request: StopRequest):
    """While the block runs, SIGINT and SIGTERM ask ``stop_request`` for a stop instead of
    killing the process (a second SIGINT raises KeyboardInterrupt at once); a signal a pool
    worker noted before the block (:func:`note_interrupts`) asks for it at once. Outside the
    main thread nothing is installed."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    names = _SIGNAL_NAMES
    if _NOTED_SIGNAL[0] is not None:
        stop_request.request(names[_NOTED_SIGNAL[0]], _NOTED_SIGNAL[0])

    def handler(signum, frame):
        if signum == signal.SIGINT and stop_request.reason is not None:
            raise KeyboardInterrupt
        stop_request.request(names[signum], signum)
        if _POOL_WORKER[0]:  # a pool worker: its later runs stop at once too
            _NOTED_SIGNAL[0] = signum

    previous = {s: signal.signal(s, handler) for s in names}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
