"""``timing``: the servo cycle's cost, piece by piece, beside the thesis's PDP-11/73 (Table
5.3).

The servo runs against :class:`~forcer.hardware.fake.KinematicArm`, which answers at once
(fixed encoders and force packet), so the figures are the coordinator's own work, without the
plant. Used by the ``timing``
experiment and by benchmarks/servo.py.
"""

from __future__ import annotations

import statistics
import timeit
from pathlib import Path

import mujoco
import numpy as np

from forcer.control.impedance import full_law_torque, impedance_coefficients, simplified_law_torque
from forcer.control.trajectory import Interpolator, SetPointTable
from forcer.coordinator.parallel import InProcessParallel, ParallelProcessor
from forcer.hardware.fake import KinematicArm
from forcer.hardware.sim.arm import SimulatedArm
from forcer.hardware.sim.scenes import Scene
from forcer.organizer.registry import REPRODUCED, Verdict
from forcer.organizer.runner import write_experiment
from forcer.organizer.tables import Table
from forcer.sensing import decode_packet

__all__ = [
    "TABLE_5_3_MS",
    "measure_compiled_cycle",
    "measure_compiled_six_dof_cycle",
    "measure_servo_timing",
    "measure_six_dof_cycle",
    "measure_six_dof_law",
    "recorded_cycles",
    "speed_up_text",
    "timing",
    "timing_headline",
    "timing_verdict",
]

TABLE_5_3_MS = {
    "basic law": 7.50,
    "interpolation": 0.70,
    "force calculations": 1.40,
    "overhead": 0.25,
    "total": 9.85,
}


def speed_up_text(speed_up: float | None) -> str:
    """A speed-up over the PDP-11/73 as the tables print it: "130x", "2.5x", and below 1
    "0.79x (slower)"; "n/a" for none."""
    if speed_up is None:
        return "n/a"
    if speed_up < 1:
        return f"{speed_up:.2f}x (slower)"
    return f"{speed_up:.1f}x" if speed_up < 10 else f"{speed_up:.0f}x"


def median_us(fn, repeats: int) -> float:
    """Median microseconds per call over ``repeats`` runs of >= 0.2 s each."""
    timer = timeit.Timer(fn)
    number, _ = timer.autorange()
    return statistics.median(timer.repeat(repeat=repeats, number=number)) / number * 1e6


class _AnsweredParallel(ParallelProcessor):
    """The Servo processor's side of the coefficient handshake only: the coefficients are
    computed on the Parallel processor (another processor, timed on its own as the
    coefficient update), so here they are there at once."""

    def __init__(self, inner: ParallelProcessor) -> None:
        self.inner = inner

    def prime(self, servo_index: int, q23) -> None:
        self.inner.prime(servo_index, q23)
        self._coefficients, _ = self.inner.coefficients(servo_index)

    def post(self, servo_index: int, q23) -> None:
        """Nothing to hand over: the answer is always there."""

    def coefficients(self, servo_index: int):
        return self._coefficients, 1

    def close(self) -> None:
        self.inner.close()


def _kinematic_arm(config) -> KinematicArm:
    """The timed arm: still at the scenario's start pose, its sensor under a fixed load."""
    spec = config.sensor_spec()
    wrench = np.array([10, -20, -300, 5, 2, 1]) * spec.count_size
    return KinematicArm(
        np.deg2rad(config.trajectory.start_q_deg), config.controller.interrupt_us, wrench, spec
    )


def measure_servo_timing(repeats: int = 7, cycles: int = 2000, progress=None) -> dict:
    """Microseconds per Table 5.3 row, per coefficient update, per full-law evaluation, and one
    bare mj_step of the plate-press scene, all measured in this call. The total is a whole
    servo cycle of the impedance loop (history included) on the Python path, averaged over
    ``cycles``."""
    from forcer.organizer.runner import build
    from forcer.organizer.scenario import load_run_config

    config = load_run_config("plate-press")
    start_q = np.deg2rad(config.trajectory.start_q_deg)
    arm = _kinematic_arm(config)
    model = config.controller_model()
    controller = config.controller
    answered = _AnsweredParallel(
        InProcessParallel(model.planar(), controller.gains, controller.force_term, controller.model)
    )
    built = build(config, hardware=arm, parallel=answered, backend="python")
    servo, interpolator = built.servo, built.interpolator
    packet = arm.read_force_packet()
    servo.parallel.prime(0, start_q[1:3])
    model, planar, gains = servo.model, servo.planar, config.controller.gains
    q23, qd23 = start_q[1:3], np.array([0.01, -0.02])
    c = impedance_coefficients(planar, q23, gains)
    x, F = planar.position(q23), np.array([1.0, -5.0])
    x0 = x + 0.01
    table = Interpolator(SetPointTable(np.zeros((1000, 2))), 19)

    def basic_law():
        tau = servo.config.joint_pd.torque(start_q, start_q, np.zeros(6)) + model.gravity(start_q)
        tau[1:3] = simplified_law_torque(c, gains, x0, x, qd23, F)
        return model.motors.torque_to_current(tau)

    def force_calculations():
        reading = decode_packet(packet)
        return servo.pipeline.interface_force(reading.counts, start_q, reading.saturated)

    step = progress or (lambda done, total: None)
    pieces = {
        "basic law": basic_law,
        "interpolation": table.next,
        "force calculations": force_calculations,
        "total": lambda: servo.run_impedance(interpolator, cycles),
    }
    rows = {}
    for i, (name, fn) in enumerate(pieces.items()):
        rows[name] = median_us(fn, repeats) / (cycles if name == "total" else 1)
        step(i + 1, 7)
    rows["overhead"] = max(
        rows["total"] - rows["basic law"] - rows["interpolation"] - rows["force calculations"], 0.0
    )
    sim = SimulatedArm.build(
        plant_set="thesis",
        friction="none",
        q0=start_q,
        scene=Scene.make(config.plant.scene.name, **config.plant.scene.params),
    )
    servo.history.close()
    extra = {
        "coefficient_update_us": lambda: impedance_coefficients(planar, q23, gains),
        "full_law_us": lambda: full_law_torque(planar, q23, qd23, gains, x0, np.zeros(2), F),
        "mj_step_us": lambda: mujoco.mj_step(sim.plant.model, sim.plant.data),
    }
    result = {
        "rows_us": rows,
        "speed_up": {k: TABLE_5_3_MS[k] * 1000 / v if v > 0 else None for k, v in rows.items()},
    }
    for i, (name, fn) in enumerate(extra.items()):
        result[name] = median_us(fn, repeats)
        step(5 + i, 7)
    return result


def measure_six_dof_law(repeats: int = 7) -> dict:
    """Microseconds per evaluation of the six-DOF law alone at the six-dof-press start pose
    (moving, with a contact wrench): ``python`` SixDofLaw.torque, ``compiled`` the compiled
    cycle's six_dof_torque called from Python (the call's own cost included)."""
    from forcer.backend import backend, compiled_core
    from forcer.control.impedance6 import SixDofLaw
    from forcer.coordinator.compiled import compiled_cycle
    from forcer.coordinator.state import to_core
    from forcer.organizer.runner import build
    from forcer.organizer.scenario import load_run_config

    backend("compiled")
    module = compiled_core()
    config = load_run_config("six-dof-press")
    built = build(config, hardware=_kinematic_arm(config), backend="python")
    try:
        servo = built.servo
        q = np.deg2rad(config.trajectory.start_q_deg)
        qd = np.array([0.01, -0.02, 0.03, 0.01, -0.01, 0.02])
        p0, R0 = np.array([0.67, 0.0, -0.82]), np.eye(3)
        v0, F = np.zeros(6), np.array([1.0, -2.0, 15.0, 0.1, 0.2, 0.0])
        six = servo.config.six_dof
        assert six is not None  # six-dof-press runs the six-DOF law
        law = SixDofLaw(servo.model, six.gains, servo.config.force_term, six.robustness)
        cycle = compiled_cycle(module, servo.model, servo.planar)
        constants = to_core(servo.constants, module)
        return {
            "python": median_us(lambda: law.torque(q, qd, p0, R0, v0, F), repeats),
            "compiled": median_us(
                lambda: cycle.six_dof_torque(constants, q, qd, p0, R0, v0, F), repeats
            ),
        }
    finally:
        built.servo.history.close()


def recorded_cycles(module, built_on, cycles: int, parallel: bool = False):
    """The compiled cycle alone over a recording: ``cycles`` cycles of a Python-path build
    (``built_on("python")``) run with their arm's reads recorded (and the Parallel
    processor's answers, ``parallel``), then a callable that runs those inputs
    (:func:`~forcer.coordinator.compiled.recorded_inputs`) through the compiled cycle of a
    second build of the same run, from its servo's state each time (SafetyStop if it stops
    early); returns (the callable, the two builds, to close)."""
    from forcer.coordinator.compiled import compiled_cycle, recorded_inputs
    from forcer.coordinator.parallel import RecordingParallel
    from forcer.coordinator.state import State, from_core, to_core
    from forcer.errors import SafetyStop
    from forcer.hardware.replay import RecordingArm

    recorded, fresh = built_on("python"), built_on("python")
    servo = recorded.servo
    servo.hw = RecordingArm(servo.hw, servo.q_prev)
    if parallel:
        servo.parallel = RecordingParallel(servo.parallel)
    servo.run_impedance(recorded.interpolator, cycles)
    inputs = recorded_inputs(
        module,
        servo.hw.recording,
        servo.parallel.answers if parallel else [],
        fresh.interpolator,
        servo.config.clock,
        cycles,
    )
    servo = fresh.servo
    cycle = compiled_cycle(module, servo.model, servo.planar)
    constants = to_core(servo.constants, module)
    state = servo.state if isinstance(servo.state, State) else from_core(servo.state, State)
    start = to_core(state, module)
    fixed = module.Inputs()
    arrays = dict(inputs)
    fixed.q_ref_rad = arrays.pop("q_hold_rad")
    if servo.config.six_dof is not None:
        fixed.y0_m, fixed.R0_W = servo.six_dof_target(fixed.q_ref_rad)
    tau, current = np.zeros((cycles, 6)), np.zeros((cycles, 6))

    def run():
        done, status, _ = module.run_recorded(
            cycle, constants, module.State(start), fixed, **arrays, tau=tau, current=current
        )
        if done != cycles:
            raise SafetyStop(f"the timed cycles stopped after {done} ({status})")

    return run, (recorded, fresh)


def measure_compiled_cycle(repeats: int = 7, cycles: int = 2000) -> dict:
    """Microseconds per 2-DOF servo cycle of the compiled core (forcer._core; the plate
    press's simplified law) on the same KinematicArm, sensor load and answered Parallel
    processor as :func:`measure_servo_timing`'s total: ``cycle_us`` the compiled cycle alone
    (``run_recorded`` over the per-cycle inputs a Python call of ``cycles`` cycles read, from
    the same state each time), ``servo_us`` a whole servo cycle through ServoProcessor on the
    compiled backend (the hardware reads, the Parallel handshake and the history in Python
    around the compiled cycle). ConfigError if the core is not built."""
    from forcer.backend import backend, compiled_core
    from forcer.organizer.runner import build
    from forcer.organizer.scenario import load_run_config

    backend("compiled")  # the clear error when the core is not built
    module = compiled_core()
    config = load_run_config("plate-press")
    model = config.controller_model()

    def built_on(backend_name):
        c = config.controller
        answered = _AnsweredParallel(
            InProcessParallel(model.planar(), c.gains, c.force_term, c.model)
        )
        return build(
            config, hardware=_kinematic_arm(config), parallel=answered, backend=backend_name
        )

    run, (recorded, fresh) = recorded_cycles(module, built_on, cycles, parallel=True)
    seam = built_on("compiled")
    try:
        return {
            "cycle_us": median_us(run, repeats) / cycles,
            "servo_us": median_us(
                lambda: seam.servo.run_impedance(seam.interpolator, cycles), repeats
            )
            / cycles,
        }
    finally:
        for built in (recorded, fresh, seam):
            built.servo.history.close()


def measure_compiled_six_dof_cycle(repeats: int = 7, cycles: int = 2000) -> float:
    """Microseconds per six-DOF servo cycle of the compiled cycle alone (``run_recorded``
    over the per-cycle inputs a Python call of ``cycles`` cycles of the six-dof-press read on
    the same KinematicArm as :func:`measure_six_dof_cycle`, from the same state each time).
    ConfigError if the core is not built."""
    from forcer.backend import backend, compiled_core
    from forcer.organizer.runner import build
    from forcer.organizer.scenario import load_run_config

    backend("compiled")
    module = compiled_core()
    config = load_run_config("six-dof-press")
    run, builds = recorded_cycles(
        module, lambda name: build(config, hardware=_kinematic_arm(config), backend=name), cycles
    )
    try:
        return median_us(run, repeats) / cycles
    finally:
        for built in builds:
            built.servo.history.close()


def measure_six_dof_cycle(repeats: int = 7, cycles: int = 2000, backend: str = "python") -> float:
    """Microseconds per servo cycle of the six-DOF law (Pinocchio's I, C, S, J and J_dot q_d,
    the 6x6 damped Lambda, every term in the cycle, history included) on the six-dof-press
    scenario, against the same KinematicArm and sensor load as :func:`measure_servo_timing`'s
    2-DOF total; ``backend`` "compiled": the cycle from forcer._core (``Cycle``),
    called cycle by cycle, the reads and the history in Python."""
    from forcer.organizer.runner import build
    from forcer.organizer.scenario import load_run_config

    config = load_run_config("six-dof-press")
    built = build(config, hardware=_kinematic_arm(config), backend=backend)
    try:
        return (
            median_us(lambda: built.servo.run_impedance(built.interpolator, cycles), repeats)
            / cycles
        )
    finally:
        built.servo.history.close()


def timing_table(result: dict) -> str:
    """Markdown table beside Table 5.3."""
    lines = [
        "| Table 5.3 row | thesis (PDP-11/73) ms | Forcer us | speed-up |",
        "|---|---|---|---|",
    ]
    for row in ("basic law", "interpolation", "force calculations", "overhead", "total"):
        us = result["rows_us"][row]
        lines.append(
            f"| {row} | {TABLE_5_3_MS[row]:.2f} | {us:.1f} | "
            f"{speed_up_text(result['speed_up'][row])} |"
        )
    lines += [
        "",
        "coefficient update (Parallel processor): "
        f"{result['coefficient_update_us']:.1f} us; "
        f"full law (eq. 3.20): {result['full_law_us']:.1f} us; one bare mj_step of the "
        f"plate-press scene: {result['mj_step_us']:.1f} us, so a servo cycle costs "
        f"{result['rows_us']['total'] / result['mj_step_us']:.1f} steps",
    ]
    return "\n".join(lines)


# -- the timing experiment -----------------------------------------------------------------
TIMING_REPEATS = 3  # medians of 3 timings of >= 0.2 s each (benchmarks/servo.py takes 7)


def timing(out: Path, overrides, progress=None) -> dict:
    """Table 5.3 on this machine."""
    from forcer.experiments.timing import TABLE_5_3_MS, measure_servo_timing, speed_up_text

    result = measure_servo_timing(repeats=TIMING_REPEATS, progress=progress)
    table = Table(
        "The servo cycle beside Table 5.3 (PDP-11/73)",
        ["Table 5.3 row", "thesis ms", "Forcer us", "speed-up"],
    )
    for row in ("basic law", "interpolation", "force calculations", "overhead", "total"):
        table.add(
            row, TABLE_5_3_MS[row], result["rows_us"][row], speed_up_text(result["speed_up"][row])
        )
    table.notes.append(
        f"coefficient update (Parallel processor) {result['coefficient_update_us']:.1f} us; "
        f"full law (eq. 3.20) {result['full_law_us']:.1f} us; one bare mj_step of the "
        f"plate-press scene {result['mj_step_us']:.1f} us, so a servo cycle costs "
        f"{result['rows_us']['total'] / result['mj_step_us']:.1f} steps"
    )
    return write_experiment(out, {"name": "timing", **result}, [table])


def timing_verdict(run, others) -> Verdict:
    from forcer.experiments.timing import speed_up_text

    total = run.summary["rows_us"]["total"]
    return Verdict(
        REPRODUCED,
        f"a servo cycle takes {total:.0f} us here, a speed-up of "
        f"{speed_up_text(9850 / total)} over the PDP-11/73's 9.85 ms",
    )


def timing_headline(run, others) -> str:
    from forcer.experiments.timing import speed_up_text

    total = run.summary["rows_us"]["total"]
    return f"{total:.0f} us per cycle ({speed_up_text(9850 / total)})"
