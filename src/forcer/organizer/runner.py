"""Build the simulated hardware and the coordinator from a RunConfig, run, return a RunResult
(and write summary.json and the history to an output folder)."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forcer.control import trajectory as paths
from forcer.control.joint_pd import JointPD
from forcer.control.trajectory import Interpolator, SetPointTable
from forcer.coordinator.clock import Clock
from forcer.coordinator.history import History
from forcer.coordinator.parallel import InProcessParallel, ProcessParallel
from forcer.coordinator.servo import HISTORY_CHANNELS, ServoConfig, ServoProcessor
from forcer.errors import ConfigError, ForcerError
from forcer.hardware.sim.arm import SimulatedArm
from forcer.hardware.sim.scenes import Scene
from forcer.model.puma560 import Puma560
from forcer.organizer.scenario import RunConfig
from forcer.sensing.jr3 import JR3Defects, JR3Spec
from forcer.sensing.pipeline import ForcePipeline

__all__ = ["RunResult", "build", "execute", "run"]

READY_Q_DEG = (0.0, -90.0, 90.0, 0.0, 0.0, 0.0)


@dataclass
class RunResult:
    """What a run produced: the config, the history, why it stopped (None: ran to the end),
    the summary metrics and where it was written."""

    config: RunConfig
    history: History
    stop_reason: str | None
    summary: dict
    out_dir: Path | None


def _table(config: RunConfig, planar, start_q) -> SetPointTable:
    start = planar.position(start_q[1:3])
    target = np.array(config.target_xz_m) if config.target_xz_m is not None else start
    if config.trajectory == "hold":
        return SetPointTable([start, target])
    if config.trajectory == "step":
        return SetPointTable([target])
    thesis_hardware = config.interrupt_us == 7000     # the Servo processor's memory limit
    if config.trajectory == "linear":
        return SetPointTable(paths.linear_path_xz(config.set_points), thesis_limit=thesis_hardware)
    if config.trajectory == "csv":
        return paths.load_set_points_csv(config.csv, thesis_limit=thesis_hardware)
    return SetPointTable(paths.circle_path_xz(config.set_points), thesis_limit=thesis_hardware)


def build(config: RunConfig, out_dir: str | Path | None = None):
    """(servo, interpolator, n_cycles, start_q): everything wired, nothing run yet.

    Everything that can be wrong with the configuration is checked before any output exists
    (ConfigError), so a refused run leaves nothing that looks like a result.
    """
    model = Puma560.from_preset(config.controller_set, payload=config.payload)
    planar = model.planar()
    start_q = np.deg2rad(config.start_q_deg)
    clock = Clock(config.plant_timestep_us, config.interrupt_us, config.servo_period_us,
                  config.parallel_servo_periods, config.sensor_cycle_us)
    if not model.within_limits(start_q):
        raise ConfigError(f"{config.source}: trajectory.start_q_deg {list(config.start_q_deg)} "
                          "is outside the joint ranges")
    try:
        table = _table(config, planar, start_q)
        paths.validate_table(table, planar, model.joint_limits_rad, config.elbow,
                             source=f"{config.source}: trajectory")
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    scene = Scene.make(config.scene, **config.scene_params)
    q_power_on = np.deg2rad(READY_Q_DEG) if config.sequence == "thesis" else start_q
    spec = JR3Spec(cycle_us=config.sensor_cycle_us)
    defects = JR3Defects(bias=config.sensor_bias,
                         noise_std=config.sensor_noise_counts * spec.count_size)
    hardware = SimulatedArm.build(
        plant_set=config.plant_set, payload=config.payload, scene=scene, friction=config.plant_friction, q0=q_power_on,
        timestep_us=config.plant_timestep_us, sensor_defects=defects,
        sensor_cycle_us=config.sensor_cycle_us, seed=config.seed,
        interrupt_period_us=config.interrupt_us,
        encoder_offsets_rad=np.deg2rad(config.encoder_offsets_deg))
    servo_config = ServoConfig(
        clock=clock, gains=config.gains, law=config.law, force_term=config.force_term,
        joint_pd=JointPD.from_design(config.wrist_wn_rad_s, config.wrist_zeta),
        friction_compensation=config.friction_compensation, deadband=config.deadband,
        velocity_filter_Hz=config.velocity_filter_Hz)
    if config.parallel_mode == "process":
        parallel = ProcessParallel(model, config.gains, config.force_term, config.model)
    else:
        parallel = InProcessParallel(planar, config.gains, config.force_term, config.model)
    history = History(HISTORY_CHANNELS, out_dir, clock.servo_period_s)
    servo = ServoProcessor(hardware, model, ForcePipeline.thesis(model), parallel, servo_config,
                           history)
    interpolator = Interpolator(table, config.interpolations)
    n_cycles = round(config.duration_s / clock.servo_period_s)
    return servo, interpolator, n_cycles, start_q


def run(config: RunConfig, out_dir: str | Path | None = None) -> RunResult:
    """Run the configured sequence; a stop ends the run safely and is reported, not raised."""
    out = Path(out_dir) if out_dir is not None else None
    return execute(config, *build(config, out), out)


def execute(config: RunConfig, servo: ServoProcessor, interpolator: Interpolator, n_cycles: int,
            start_q: np.ndarray, out: Path | None = None) -> RunResult:
    """Run what :func:`build` wired (tests inject faults in between)."""
    wall = time.perf_counter()
    stop_reason = None
    try:
        if config.sequence == "thesis":
            servo.move_to(np.deg2rad(READY_Q_DEG), 0.5)
            servo.pipeline.calibrate_ready_pose(servo.collect_counts(50))
            servo.move_to(start_q, 4.0)
            # GO from where the tool really is: ramp x0 to the first set point over 1 s
            here = servo.planar.position(servo.hw.read_encoders()[1:3])
            interpolator.lead_in(here, round(1.0 / (config.servo_period_us * 1e-6)))
        servo.run_impedance(interpolator, n_cycles)
    except ForcerError as exc:
        stop_reason = f"{type(exc).__name__}: {exc}"
        servo.stop(stop_reason)
    except BaseException as exc:           # interrupted or crashed: stop, save, re-raise
        servo.stop(f"aborted: {type(exc).__name__}: {exc}")
        servo.history.close()
        servo.parallel.close()
        raise
    servo.history.close()
    servo.parallel.close()
    summary = summarize(servo.history, config, stop_reason, time.perf_counter() - wall)
    if out is not None:
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return RunResult(config, servo.history, stop_reason, summary, out)


def summarize(history: History, config: RunConfig, stop_reason, wall_s: float) -> dict:
    """Named metrics with units over the impedance phase."""
    phase = history.array("phase")
    active = phase == 1
    F = history.array("F_int")[active]
    error = (history.array("x0") - history.array("x_2dof"))[active]
    t = history.array("t")
    metrics = {
        "name": config.name, "stopped": stop_reason,
        "simulated_s": float(t[-1] + config.servo_period_us * 1e-6) if len(t) else 0.0,
        "timing": {"wall_s": wall_s},      # the only field that differs between equal runs
        "controller": {"parameter_set": config.controller_set, "force_term": config.force_term,
                       "K_N_per_m": config.gains.K.tolist(), "B_N_s_per_m": config.gains.B.tolist(),
                       "M_kg": config.gains.M.tolist(), "servo_period_us": config.servo_period_us},
        "plant": {"parameter_set": config.plant_set, "friction": config.plant_friction,
                  "scene": config.scene},
    }
    if len(F):
        for i, axis in enumerate(("Fx", "Fy", "Fz", "Mx", "My", "Mz")):
            unit = "N" if i < 3 else "N m"
            metrics[f"F_int_{axis}_mean_{unit.replace(' ', '')}"] = float(F[:, i].mean())
            metrics[f"F_int_{axis}_peak_{unit.replace(' ', '')}"] = float(np.abs(F[:, i]).max())
        for i, axis in enumerate(("x", "z")):
            metrics[f"tracking_{axis}_mean_m"] = float(error[:, i].mean())    # x0 - x
            metrics[f"tracking_{axis}_rms_m"] = float(np.sqrt(np.mean(error[:, i] ** 2)))
            metrics[f"tracking_{axis}_max_m"] = float(np.abs(error[:, i]).max())
        surface = config.scene_params.get("height_m") if config.scene != "free-space" else None
        if surface is not None:
            penetration = surface - history.array("x0")[active][:, 1]
            pressing = (penetration > 0.005) & (np.abs(F[:, 2]) > 0.5)
            if pressing.sum() > 10:
                slope = np.polyfit(penetration[pressing], -F[pressing, 2], 1)[0]
                metrics["force_vs_virtual_penetration_N_per_m"] = float(slope)
                metrics["max_virtual_penetration_m"] = float(penetration.max())
        contact = np.linalg.norm(F[:, :3], axis=1) > 0.5
        metrics["contact_fraction"] = float(np.mean(contact))
        metrics["F_int_Fz_mean_in_contact_N"] = float(F[contact, 2].mean()) if contact.any() else 0.0
    return metrics
