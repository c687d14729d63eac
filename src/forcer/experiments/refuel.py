"""``forcer run refuel``: the 2-DOF refuelling demonstration on the UARRSI mock-up.

Set-up (the thesis's proposal, section 6.2): Hogan's law on links 2-3, the wrist held stiff at
zero, the port axis in the arm's plane. The mock-up is placed so that at the design pose
q = (0, -120, 0, 0, 0, 0) deg the forearm and nozzle lie on the port axis, 30 deg below the
horizontal, with the tip 50 mm into the bore: with the wrist at zero the links 2-3 kinematics
are the tool tip's, and along the insertion the nozzle's angle changes by under 0.2 deg.

Elevation error: the task's port estimate is the nominal installation (axis 30 deg below the
surface); the simulated port's axis is turned by ``task.elevation_error_deg`` (the lip and
the slipway stay), so the nozzle meets the bore that far off its axis: the thesis's vision
error, the only one of the 2-DOF case. Full-scale tolerance: +-4 deg with the ball joint; the
rigid mock-up nozzle enters within about 1.8 deg (docs/hardware.md).

The run folder: config.json and the servo history as for any run, task.json (the task's
timeline and events), plant_truth.npz (the simulation's poppet position, tool tip and tool axis
after every chunk: what the task never sees), summary.json, refuel-timeline.png and
refuel.gif (the run replayed in MuJoCo's offscreen renderer).

``forcer run refuel-elevation`` runs the task over elevation errors 0-4 deg, ``trials`` times
each, and tabulates the success rate.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from forcer.config import TomlTable, apply_overrides, load_section, parse_override, setting
from forcer.coordinator.history import write_json_atomic
from forcer.errors import ConfigError, Interrupted, RenderingUnavailable, SetError
from forcer.task.arm import ServoArm
from forcer.task.phases import PHASES
from forcer.task.port import PortEstimate
from forcer.task.refuel import RefuelTask
from forcer.task.settings import RefuelSettings

__all__ = [
    "DESIGN_Q_DEG",
    "elevation_trials",
    "judge_seated",
    "refuel",
    "refuel_elevation",
    "refuel_elevation_headline",
    "refuel_elevation_verdict",
    "refuel_headline",
    "refuel_setup",
    "refuel_sweep_headline",
    "refuel_verdict",
    "validate_elevation",
    "sensor_frame_peaks",
    "write_timeline_figure",
]

DESIGN_Q_DEG = (0.0, -120.0, 0.0, 0.0, 0.0, 0.0)
# the six-DOF law's design pose: the same tool orientation (q3 + 20 deg, q5 - 20 deg), the wrist
# tilted off the singularity q5 = 0 of the 2-DOF pose. With the orientation held along the port
# axis q5 falls as the tip rises (-20 deg seated, -25 at the approach point, -38 at the start
# 10 cm above it; the task's orientation trim moves it by about 1.6 deg), so a run stays
# between -38 and -14 deg: largest effective mass about 3.1 kg / sin^2 q5 = 51 kg or less, far
# below the DLS's 500 kg. (A tilt the other way, q5 > 0, crosses q5 = 0 on the way up and
# takes q3 below its -45 deg limit at the start.)
DESIGN_Q6_DEG = (0.0, -120.0, 20.0, 0.0, -20.0, 0.0)
LAWS = {
    "two-dof": "refuel-2dof.toml",
    "six-dof": "refuel-6dof.toml",
    "six-dof-torque": "refuel-6dof-torque.toml",
}
TABLE_LAWS = ("two-dof", "six-dof")  # refuel-elevation's columns, side by side
DESIGN_DEPTH_M = 0.05
START_ABOVE_M = 0.10  # the start pose: this far above the approach point
JR3_LIMITS = (111.2, 111.2, 222.4, 8.473, 8.473, 8.473)  # Table 4.1: N, N m
SEATED_TOLERANCE_M = 0.001  # the simulation check's allowance on the seated depth
RADIAL_TOLERANCE_M = 0.0005  # ... and on the clearance (contact penetration, faceted staves)


def _scenario_path(law: str = "two-dof") -> Path:
    from importlib import resources

    return Path(str(resources.files("forcer.data") / "tasks" / LAWS[law]))


@dataclass(frozen=True)
class RefuelKeys:
    """The ``task.`` keys of a refuel run besides the task's settings: the law (its task
    file) and the true port's pose error against the estimate (the estimate stays the nominal
    installation)."""

    law: str = setting(
        "two-dof",
        choices=tuple(LAWS),
        doc="two-dof: refuel-2dof.toml; six-dof: refuel-6dof.toml, the six-DOF "
        "law realised by admittance; six-dof-torque: refuel-6dof-torque.toml",
    )
    elevation_error_deg: float = setting(
        0.0, unit="deg", low=-10.0, high=10.0, doc="the true port's axis turned down by this"
    )
    azimuth_error_deg: float = setting(
        0.0, unit="deg", low=-10.0, high=10.0, doc="the true port's axis turned about the vertical"
    )
    port_dx_m: float = setting(
        0.0, unit="m", low=-0.02, high=0.02, doc="the true port shifted along world x"
    )
    port_dy_m: float = setting(
        0.0, unit="m", low=-0.02, high=0.02, doc="the true port shifted along world y"
    )
    port_dz_m: float = setting(
        0.0, unit="m", low=-0.02, high=0.02, doc="the true port shifted along world z"
    )


PORT_ERRORS = tuple(f.name for f in dataclasses.fields(RefuelKeys) if f.name != "law")


def _split(overrides) -> tuple[list[str], RefuelKeys, RefuelSettings]:
    """(run-config overrides, the refuel keys, the task's settings) from ``key=value`` items:
    ``task.`` items are read as :class:`RefuelKeys` and :class:`RefuelSettings` (an error
    names the item), the others are the run file's."""
    run: list[str] = []
    task: list[str] = []
    for item in overrides:
        key, _ = parse_override(item)
        (task if key.startswith("task.") else run).append(item)
    data: dict = {}
    set_by = apply_overrides(data, task)
    table = TomlTable(data, "--set", "", set_by).table("task", optional=True)
    keys = load_section(RefuelKeys, table, finish=False)
    settings = load_section(RefuelSettings, table, finish=False)
    table.finish(
        allowed=[f.name for cls in (RefuelKeys, RefuelSettings) for f in dataclasses.fields(cls)]
    )
    return run, keys, settings


def _pose_for(model, q_guess, tip_xz, axis_xz) -> np.ndarray:
    """Joints (0, q2, q3, 0, q5, 0) near ``q_guess`` that put the tool tip at ``tip_xz``
    with the tool axis along ``axis_xz`` (world x, z; the arm's plane): Newton on q2, q3, q5
    with a finite-difference Jacobian. ConfigError if it does not converge (out of reach)."""
    q = np.asarray(q_guess, dtype=float).copy()
    idx = [1, 2, 4]
    X = model.fkine(q)
    first = np.array([X[0, 3], X[2, 3], X[0, 2]])
    goal = np.array([tip_xz[0], tip_xz[1], axis_xz[0]])

    def residual(q, target):
        X = model.fkine(q)
        return np.array([X[0, 3], X[2, 3], X[0, 2]]) - target

    # continuation from the guess's own tip to the goal, so Newton stays on its branch
    for s in np.linspace(0.1, 1.0, 10):
        target = first + s * (goal - first)
        for _ in range(30):
            r = residual(q, target)
            if np.linalg.norm(r) < 1e-10:
                break
            J = np.empty((3, 3))
            for j, i in enumerate(idx):
                dq = q.copy()
                dq[i] += 1e-7
                J[:, j] = (residual(dq, target) - r) / 1e-7
            q[idx] -= np.linalg.solve(J, r)
    if np.linalg.norm(residual(q, goal)) < 1e-9:
        return q
    raise ConfigError(
        f"refuel: no six-dof pose puts the tip at {tuple(tip_xz)} along the port "
        "axis (out of reach)"
    )


def refuel_setup(overrides=()):
    """Everything the run needs, checked before anything is written: (RunConfig, RefuelSettings,
    PortEstimate, the nominal scene parameters, the start pose (rad; also the PD joints' and
    the six-DOF law's first held pose), the true port's errors against the estimate
    ({PORT_ERRORS key: value}))."""
    from forcer.hardware.sim.geometry import NOZZLE_HEAD_RADIUS_M
    from forcer.hardware.sim.scenes import Scene, port_geometry
    from forcer.organizer.scenario import load_run_config

    run_overrides, keys, task = _split(overrides)
    law, errors = keys.law, {name: getattr(keys, name) for name in PORT_ERRORS}
    base = load_run_config(_scenario_path(law), run_overrides)
    if base.plant.scene.name != "uarrsi-mockup":
        raise ConfigError(
            f"refuel: plant.scene.name must be 'uarrsi-mockup', got {base.plant.scene.name!r}"
        )
    model = base.controller_model()
    design = np.deg2rad(DESIGN_Q_DEG if law == "two-dof" else DESIGN_Q6_DEG)
    tip = model.fkine(design)[:3, 3]
    nominal = Scene.make(
        "uarrsi-mockup",
        **{k: v for k, v in base.plant.scene.params.items() if k not in ("port_x_m", "height_m")},
    ).params
    alpha, ramp = math.radians(nominal.port_axis_deg), math.radians(nominal.ramp_deg)
    u = np.array([-math.cos(alpha), 0.0, -math.sin(alpha)])
    mouth = tip - DESIGN_DEPTH_M * u
    from forcer.hardware.sim.geometry import PORT_RADIUS_M

    height = mouth[2] - PORT_RADIUS_M * math.cos(alpha) + nominal.slipway_length_m * math.sin(ramp)
    placed = {**base.plant.scene.params, "port_x_m": float(mouth[0]), "height_m": float(height)}
    nominal = Scene.make("uarrsi-mockup", **{**placed}).params
    geo = port_geometry(nominal)
    port = PortEstimate(
        mouth_W_m=tuple(geo["mouth"]),
        lip_W_m=tuple(geo["lip"]),
        axis_elevation_deg=nominal.port_axis_deg,
        ramp_deg=nominal.ramp_deg,
        poppet_depth_m=nominal.port_depth_m,
        poppet_stroke_m=nominal.poppet_stroke_m,
    )
    # the start: above the approach point (joint 1 at zero: the controller's model puts the
    # tip at y = d2 = 0.14909 m, the plant's corke-1994 set at 0.15005 m, the port at 0.15)
    planar = model.planar()
    above = (
        port.lip
        + task.contact_up_ramp_m * port.up_ramp
        + (task.standoff_m + START_ABOVE_M) * port.ramp_normal
        - NOZZLE_HEAD_RADIUS_M * port.down
    )
    if law == "two-dof":
        q23 = planar.inverse_position(float(above[0]), float(above[2]), elbow="up")
        start = np.array([0.0, q23[0], q23[1], 0.0, 0.0, 0.0])
    else:
        # the six-DOF law holds the start's orientation: the nozzle along the estimated axis
        start = _pose_for(model, design, above[[0, 2]], port.u[[0, 2]])
    true_params = {
        **placed,
        "port_axis_deg": nominal.port_axis_deg + errors["elevation_error_deg"],
        "azimuth_deg": errors["azimuth_error_deg"],
        "port_x_m": placed["port_x_m"] + errors["port_dx_m"],
        "port_y_m": nominal.port_y_m + errors["port_dy_m"],
        "height_m": placed["height_m"] + errors["port_dz_m"],
    }
    try:  # the port errors may take the true port out of the scene's ranges
        Scene.make("uarrsi-mockup", **true_params)
    except ConfigError as exc:
        raise ConfigError(
            f"refuel: the true port, the estimate with {_errors_text(errors)}: {exc}"
        ) from None
    config = load_run_config(
        _scenario_path(law),
        run_overrides,
        values={
            "plant": {"scene": true_params},
            "trajectory": {"start_q_deg": [float(v) for v in np.degrees(start)]},
        },
    )
    # the placement is in the recorded document; the label shows the user's settings only
    config = dataclasses.replace(config, overrides=tuple(overrides))
    return config, task, port, nominal, start, errors


def refuel(
    out: Path, overrides, progress=None, video_frames: int = 80, figures: bool = True
) -> dict:
    """Run the task into ``out``; write task.json, plant_truth.npz, summary.json and, with
    ``figures``, the timeline figure and (``video_frames`` > 0) the video; return the
    summary."""
    from forcer.coordinator.safety import StopRequest
    from forcer.coordinator.sequence import run_stopping_safely
    from forcer.hardware.sim.arm import SimulatedArm
    from forcer.organizer.runner import build, handle_signals

    config, task_config, port, nominal, start, errors = refuel_setup(overrides)
    out = Path(out)
    stop_request = StopRequest()  # Ctrl-C / SIGTERM stop the arm at a cycle
    built = build(config, out, stop_request, overwrite=True)  # the folder the caller prepared
    servo = built.servo
    assert isinstance(servo.hw, SimulatedArm)  # the run file's arm: no faults, no fake
    plant = servo.hw.plant
    poppet = plant.model.joint("poppet_slide")
    poppet_adr = plant.model.jnt_qposadr[poppet.id]
    tip_site = plant.model.site("tool_tip").id
    truth: dict[str, list] = {"t": [], "poppet_m": [], "tip_W": [], "axis_W": []}
    total = sum(task_config.timeouts_s.limit_s(phase) for phase in PHASES)

    def observe(t):
        data = plant.data
        truth["t"].append(t)
        truth["poppet_m"].append(float(data.qpos[poppet_adr]))
        truth["tip_W"].append(data.site_xpos[tip_site].copy())
        truth["axis_W"].append(data.site_xmat[tip_site].reshape(3, 3)[:, 2].copy())
        if progress is not None and len(truth["t"]) % 50 == 0:
            progress(t, total)

    wall = time.perf_counter()
    from forcer.hardware.sim.geometry import NOZZLE_HEAD_RADIUS_M

    task = RefuelTask(
        ServoArm(servo, q_hold_rad=start),
        port,
        task_config,
        nozzle_radius_m=NOZZLE_HEAD_RADIUS_M,
        observer=observe,
    )
    with handle_signals(stop_request):
        stop = run_stopping_safely(servo, task.run)  # the coordinator's one stop path
    result = task.result
    wall_s = time.perf_counter() - wall
    if progress is not None and truth["t"]:
        progress(truth["t"][-1], total)  # where the task ended
    np.savez(
        out / "plant_truth.npz",
        t=np.array(truth["t"]),
        poppet_m=np.array(truth["poppet_m"]),
        tip_W=np.array(truth["tip_W"]),
        axis_W=np.array(truth["axis_W"]),
    )
    write_json_atomic(out / "task.json", result.as_dict())
    summary = _summary(config, task_config, port, result, stop, errors, out, wall_s)
    write_json_atomic(out / "summary.json", summary)
    write_json_atomic(out / "tables.json", [_phase_table(summary).as_dict()])
    if figures:
        write_timeline_figure(out)
        if video_frames > 0:
            try:
                write_video(out, max_frames=video_frames)
            except RenderingUnavailable as exc:  # the run stands without its video
                summary["figure_notes"] = [f"{VIDEO_NAME} left out: {exc}"]
                write_json_atomic(out / "summary.json", summary)
                print(f"refuel: {summary['figure_notes'][0]}", file=sys.stderr, flush=True)
    return summary


def _phase_table(summary: dict):
    from forcer.organizer.tables import Table

    table = Table(
        "Refuel phase timeline (simulated seconds)",
        ["phase", "start (s)", "end (s)", "duration (s)", "outcome"],
    )
    for entry in summary["timeline"]:
        end = entry["end_s"]
        table.add(
            entry["phase"],
            round(entry["start_s"], 3),
            "-" if end is None else round(end, 3),
            "-" if end is None else round(end - entry["start_s"], 3),
            entry["outcome"],
        )
    if summary["abort"]:
        table.notes.append(f"abort in {summary['abort']['phase']}: {summary['abort']['reason']}")
    return table


def seated_depth_required_m(scene_params) -> float:
    """The tip depth along the true bore's axis, from its mouth, that the simulation counts
    as seated: where the latch engages (the closed poppet's face plus its stroke less the
    latch's margin), less SEATED_TOLERANCE_M for contact penetration."""
    return (
        scene_params.port_depth_m + scene_params.poppet_stroke_m - scene_params.latch_margin_m
    ) - SEATED_TOLERANCE_M


def judge_seated(scene_params, tip_W, axis_W, poppet_m) -> dict:
    """The simulation's verdict at one instant, ``seated``: the nozzle tip inside the true
    bore (radially within the clearance, RADIAL_TOLERANCE_M more allowed), at least
    :func:`seated_depth_required_m` deep, and the latch joint engaged. The nozzle's axis
    against the bore's is measured (``axis_misalignment_deg``) and reported, not judged: the
    bore's walls and the engaged latch are what hold a seated nozzle."""
    from forcer.hardware.sim.geometry import NOZZLE_CLEARANCE_M
    from forcer.hardware.sim.scenes import latch_engaged, port_geometry

    geo = port_geometry(scene_params)
    rel = np.asarray(tip_W, float) - geo["mouth"]
    depth = float(rel @ geo["u"])
    radial = float(np.linalg.norm(rel - depth * geo["u"]))
    required = seated_depth_required_m(scene_params)
    misalignment = math.degrees(math.acos(min(1.0, abs(float(np.asarray(axis_W) @ geo["u"])))))
    checks = {
        "depth_m": depth,
        "seated_depth_required_m": required,
        "radial_offset_m": radial,
        "axis_misalignment_deg": misalignment,
        "poppet_m": float(poppet_m),
        "inside_bore": radial <= NOZZLE_CLEARANCE_M + RADIAL_TOLERANCE_M,
        "at_seated_depth": depth >= required,
        "latch_engaged": bool(latch_engaged(scene_params, poppet_m)),
    }
    checks["seated"] = (
        checks["inside_bore"] and checks["at_seated_depth"] and checks["latch_engaged"]
    )
    return checks


def sensor_frame_peaks(model, q, F_int, sensor_to_tip_m: float, stride: int = 1) -> np.ndarray:
    """Largest |Fx|, |Fy|, |Fz|, |Mx|, |My|, |Mz| at the sensor, in its frame (the frame of the
    JR3 limits): F_int (world, about the tip) turned into the tool frame, its moment carried
    from the tip to the sensor centre (the force pipeline's eq. 3.51 and 3.42-3.46 run
    backwards)."""
    from forcer.sensing.pipeline import rotate_to_world, shift_to_tool_tip

    peaks = np.zeros(6)
    for qi, Fi in zip(q[::stride], F_int[::stride]):
        R = model.fkine(qi)[:3, :3]
        wrench = shift_to_tool_tip(rotate_to_world(Fi, R.T), -sensor_to_tip_m)
        peaks = np.maximum(peaks, np.abs(wrench))
    return peaks


def _summary(config, task_config, port, result, stop, errors, out, wall_s) -> dict:
    from forcer.hardware.sim.scenes import Scene
    from forcer.organizer.results import load_run
    from forcer.sensing.pipeline import OVER_FORCE

    run = load_run(out)
    history = run.history
    assert history is not None, out  # the run just written
    t, q, F = history.array("t"), history.array("q"), history.array("F_int")
    model = config.controller_model()
    peaks = sensor_frame_peaks(model, q, F, model.payload.sensor_to_tip_m, stride=2)
    truth = np.load(out / "plant_truth.npz")
    scene = Scene.make(config.plant.scene.name, **config.plant.scene.params).params
    latched = result.events.get("latched")
    simulation = None
    if latched is not None:
        k = int(np.searchsorted(truth["t"], latched["time_s"]))
        k = min(k, len(truth["t"]) - 1)
        simulation = judge_seated(
            scene, truth["tip_W"][k], truth["axis_W"][k], truth["poppet_m"][k]
        )
    phases: dict[str, float] = {}
    for entry in result.timeline:
        if entry["end_s"] is not None:
            phases[entry["phase"]] = (
                phases.get(entry["phase"], 0.0) + entry["end_s"] - entry["start_s"]
            )
    opened = result.events.get("poppet_open")
    # the history's peaks, and not a run the coordinator stopped on its over-force check
    # (MAXFOR: a reading at 95 % of the JR3's full scale or at its rail, the load perhaps
    # beyond it; the reading that stopped the run is not in the history)
    over_force = stop is not None and OVER_FORCE in stop.reason
    within = bool(np.all(peaks < np.array(JR3_LIMITS))) and not over_force
    task_success = result.completed
    success = bool(task_success and simulation is not None and simulation["seated"] and within)
    return {
        "kind": "experiment",
        "name": "refuel",
        "law": config.controller.law,
        "six_dof_realisation": None if config.six_dof is None else config.six_dof.realisation,
        "success": success,
        "task_completed": task_success,
        "elevation_error_deg": errors["elevation_error_deg"],
        "port_error": errors,
        "criteria": {
            "seated_depth_m": None if latched is None else latched["depth_m"],
            "seated_depth_required_m": seated_depth_required_m(scene),
            "poppet_open": opened is not None,
            "poppet_opened_at_axial_force_N": None if opened is None else opened["axial_force_N"],
            "latch_engaged": latched is not None,
            "simulation": simulation,
            "peak_sensor_wrench": dict(
                zip(("Fx_N", "Fy_N", "Fz_N", "Mx_Nm", "My_Nm", "Mz_Nm"), peaks.tolist())
            ),
            "jr3_limits": dict(
                zip(("Fx_N", "Fy_N", "Fz_N", "Mx_Nm", "My_Nm", "Mz_Nm"), JR3_LIMITS)
            ),
            "within_jr3_limits": within,
            "peak_interface_force_N": float(np.linalg.norm(F[:, :3], axis=1).max()),
        },
        "phase_time_s": phases,
        "timeline": result.timeline,
        "abort": result.abort,
        "events": result.events,
        "stop": None if stop is None else stop.as_dict(),
        "simulated_s": float(t[-1]) if len(t) else 0.0,
        "timing": {"wall_s": wall_s},
        "force_scaling": "the mock-up's 40 N poppet stands for 60-100 lbf (267-445 N); "
        "taking 40 N for 100 lbf, the 500 lbf disconnect limit is "
        f"{task_config.tension_limit_N:g} N",
    }


PHASE_COLOURS = dict(
    zip(
        PHASES + ("ABORT",),
        ("#dde", "#fde", "#efd", "#dfe", "#fed", "#edf", "#ffd", "#ddd", "#f99"),
    )
)


def write_timeline_figure(out: Path) -> Path:
    """refuel-timeline.png: the interface force, the tip position and the depth along the
    estimated port axis over time, the phases shaded and named."""
    import json

    from forcer.organizer.plots import _pyplot, _save
    from forcer.organizer.results import load_run

    run = load_run(out)
    task = json.loads((Path(out) / "task.json").read_text())
    h = run.history
    assert h is not None, out  # the run just written
    t, F, x = h.array("t"), h.array("F_int"), h.array("x_2dof")
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(11, 8), sharex=True)
    axes[0].plot(t, F[:, 0], label="F_int x (N)")
    axes[0].plot(t, F[:, 2], label="F_int z (N)")
    axes[0].plot(t, F[:, 4], label="My about the tip (N m)")
    axes[1].plot(t, x[:, 0], label="tip x")
    axes[1].plot(t, x[:, 1], label="tip z")
    truth = np.load(Path(out) / "plant_truth.npz")
    axes[2].plot(truth["t"], 1000 * truth["poppet_m"], label="poppet travel (simulation)")
    for ax, unit in zip(
        axes, ("force (N), moment (N m)", "tip position (m)", "poppet travel (mm)")
    ):
        for entry in task["timeline"]:
            end = entry["end_s"] if entry["end_s"] is not None else t[-1]
            ax.axvspan(
                entry["start_s"],
                end,
                color=PHASE_COLOURS.get(entry["phase"], "#eee"),
                alpha=0.6,
                lw=0,
            )
        ax.set_ylabel(unit)
        # beside the panel, clear of the phase names inside it
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0)
        ax.grid(alpha=0.3)
    for entry in task["timeline"]:
        axes[0].text(
            entry["start_s"],
            axes[0].get_ylim()[1],
            entry["phase"],
            fontsize=7,
            rotation=90,
            va="top",
        )
    axes[2].set_xlabel("time (s)")
    summary = json.loads((Path(out) / "summary.json").read_text())
    verdict = "success" if summary.get("success") else "no success"
    abort = summary.get("abort")
    law = (
        f"six-DOF ({summary.get('six_dof_realisation')})"
        if summary.get("law") == "six-dof"
        else "2-DOF"
    )
    fig.suptitle(
        f"refuel, {law} law, {_errors_text(summary.get('port_error') or {})}: "
        f"{verdict}" + (f" (abort in {abort['phase']}: {abort['reason']})" if abort else ""),
        fontsize=9,
    )
    return _save(fig, Path(out) / "refuel-timeline.png")


def _errors_text(errors: dict) -> str:
    """The port's errors in words, e.g. 'elevation error 2 deg, port off by dy 5.0 mm'."""
    angles = [
        f"{name} error {errors[f'{name}_error_deg']:.3g} deg"
        for name in ("elevation", "azimuth")
        if errors.get(f"{name}_error_deg")
    ]
    shifts = [
        f"d{axis} {1000 * errors[f'port_d{axis}_m']:.1f} mm"
        for axis in "xyz"
        if errors.get(f"port_d{axis}_m")
    ]
    words = angles + ([f"port off by {', '.join(shifts)}"] if shifts else [])
    return ", ".join(words) or "no port error"


def refuel_verdict(run, others):
    """Seated or not, and the seat's figures: the tip's depth along the bore's axis (the
    simulation's at the latch; without a latch, the task's reading where it ended) against
    the depth the seat needs (:func:`seated_depth_required_m`), the nozzle's axis against
    the bore's (the simulation's reading at the latch), the peak interface force and the
    JR3's most loaded axis against its limit; for a failure, the phase it ended in and
    why."""
    from forcer.organizer.registry import NOT, REPRODUCED, Verdict

    s = run.summary
    c = s["criteria"]
    law = (
        "two-dof"
        if s["law"] != "six-dof"
        else "six-dof-torque"
        if s["six_dof_realisation"] == "torque"
        else "six-dof"
    )
    abort, sim = s.get("abort"), c["simulation"]
    depth = sim["depth_m"] if sim is not None else (abort or {}).get("depth_m")
    need = f" against the {1000 * c['seated_depth_required_m']:.1f} mm the latch needs"
    seat = [
        "no depth in the port read"
        if depth is None
        else f"{1000 * depth:.1f} mm deep{need}"
        if depth >= 0
        else f"{-1000 * depth:.1f} mm outside the port's mouth{need}"
    ]
    if sim is not None:
        seat.append(
            f"the nozzle's axis {sim['axis_misalignment_deg']:.2f} deg off the bore's, "
            f"its tip {1000 * sim['radial_offset_m']:.1f} mm off the bore's axis"
        )
    if c["poppet_open"]:
        seat.append(f"poppet opened at {c['poppet_opened_at_axial_force_N']:.1f} N")
    if c["latch_engaged"]:
        seat.append("latch engaged")
    peaks, limits = c["peak_sensor_wrench"], c["jr3_limits"]
    axis = max(peaks, key=lambda k: peaks[k] / limits[k])
    name, unit = axis.split("_")
    loads = (
        f"peak |F_int| {c['peak_interface_force_N']:.1f} N, the JR3 at "
        f"{100 * peaks[axis] / limits[axis]:.0f} % of its {name} limit ({peaks[axis]:.3g} of "
        f"{limits[axis]:g} {'N m' if unit == 'Nm' else 'N'})"
    )
    if s["success"]:
        return Verdict(
            REPRODUCED, f"seated under the {LAW_NAMES[law]} law: {', '.join(seat)}; {loads}"
        )
    if abort:
        why = f"ended in {abort['phase']}: {abort['reason']}"
    elif not c["within_jr3_limits"]:
        why = "over the JR3's limits"
    else:
        flags = (
            ("inside_bore", "outside the bore"),
            ("at_seated_depth", "short of the seated depth"),
            ("latch_engaged", "the latch joint not engaged"),
        )
        why = (
            f"ended in {s['timeline'][-1]['phase']}"
            if sim is None
            else "the task finished, but the simulation has the nozzle "
            + ", ".join(text for flag, text in flags if not sim[flag])
        )
    return Verdict(
        NOT, f"not seated under the {LAW_NAMES[law]} law: {why}; {', '.join(seat)}; {loads}"
    )


def refuel_headline(run, others) -> str:
    s = run.summary
    law = "six-DOF" if s.get("law") == "six-dof" else "2-DOF"
    if s["success"]:
        return (
            f"seated at {1000 * s['criteria']['seated_depth_m']:.1f} mm, {law} law, peak "
            f"|F| {s['criteria']['peak_interface_force_N']:.0f} N"
        )
    return f"not seated ({(s.get('abort') or {}).get('phase')}), {law} law"


def refuel_sweep_headline(run) -> str:
    """A refuelling sweep: the trials seated, the law and the largest port errors drawn."""
    s = run.summary
    # without common_overrides in the summary the law is not known
    law = (
        None
        if "common_overrides" not in s
        else next(
            (o.split("=", 1)[1] for o in s["common_overrides"] if o.startswith("task.law=")),
            "two-dof",
        )
    )
    swept = s.get("swept", {})
    offset = [max(map(abs, swept[k])) for k in ("task.port_dx_m", "task.port_dy_m") if k in swept]
    angle = [
        max(map(abs, swept[k]))
        for k in ("task.elevation_error_deg", "task.azimuth_error_deg")
        if k in swept
    ]
    errors = ([f"{100 * max(offset):.1f} cm"] if offset else []) + (
        [f"{max(angle):.1f} deg"] if angle else []
    )
    return (
        f"seated {round(s['success_rate'] * s['done'])} of {s['done']} trials"
        + (f", {LAW_NAMES.get(law, law)} law" if law else "")
        + (f", port errors up to {' / '.join(errors)}" if errors else "")
    )


# -- success against elevation error -------------------------------------------------------
ELEVATION_ERRORS_DEG = (0.0, 1.0, 2.0, 3.0, 4.0)
POSITION_ERROR_M = 0.002  # each trial's port is off the estimate by up to this in x and in z


def elevation_trials(seed: int, trials: int) -> list[tuple[float, int, list[str]]]:
    """(elevation error, trial, overrides) of every run of the table. Trial k of every angle
    draws the port's position error (uniform, +-POSITION_ERROR_M in x and z) and its
    sensor-noise seed from (seed, k) alone, so the angles see the same draws."""
    runs = []
    for k in range(trials):
        rng = np.random.default_rng([seed, k])
        dx, dz = rng.uniform(-POSITION_ERROR_M, POSITION_ERROR_M, 2)
        for angle in ELEVATION_ERRORS_DEG:
            runs.append(
                (
                    angle,
                    k,
                    [
                        f"task.elevation_error_deg={angle:g}",
                        # the port off by -(dx, dz): the draws of the earlier
                        # table, which moved the estimate by +(dx, dz)
                        f"task.port_dx_m={-dx:.6f}",
                        f"task.port_dz_m={-dz:.6f}",
                        f"seed={seed * 1000 + k}",
                        "sensor.noise_counts=1.0",
                    ],
                )
            )
    return runs


def _table_settings(overrides) -> tuple[int, int, tuple, list[str]]:
    """(trials, seed, laws, the other overrides): ``trials=N`` and ``seed=S`` (defaults 10
    and 1), ``task.law=L`` for one law only (default: both, side by side)."""
    trials, seed, rest = 10, 1, []
    laws: tuple[str, ...] = TABLE_LAWS
    for item in overrides:
        key, _, text = item.partition("=")
        if key in ("trials", "seed"):
            if not text.isdigit() or not (1 <= int(text) <= (1000 if key == "trials" else 10**6)):
                raise SetError(
                    item,
                    f"refuel-elevation's {key} = {text!r} is not "
                    "allowed; allowed: a whole number in "
                    f"[1, {1000 if key == 'trials' else 10**6}]",
                )
            trials, seed = (int(text), seed) if key == "trials" else (trials, int(text))
        elif key.strip() == "task.law":
            laws = (_split([item])[1].law,)
        else:
            rest.append(item)
    return trials, seed, laws, rest


def validate_elevation(overrides) -> None:
    trials, seed, laws, rest = _table_settings(overrides)
    for law in laws:
        refuel_setup([*rest, f"task.law={law}"])


LAW_NAMES = {"two-dof": "2-DOF", "six-dof": "six-DOF", "six-dof-torque": "six-DOF (torque)"}


def refuel_elevation(out: Path, overrides, progress=None) -> dict:
    """The success rate against elevation error (0-4 deg) of the 2-DOF and the six-DOF law
    side by side, ``trials`` runs per angle and law (``--set trials=N seed=S``; ``--set
    task.law=L`` for one law), each in its own folder, run in parallel on the sweep's
    local process pool."""
    from forcer.coordinator.sequence import Stop
    from forcer.organizer.runner import write_experiment
    from forcer.organizer.sweep import Trial, execute_trials
    from forcer.organizer.tables import Table

    trials, seed, laws, rest = _table_settings(overrides)
    planned: list = []
    where: dict = {}
    for law in laws:
        for angle, k, items in elevation_trials(seed, trials):
            where[len(planned)] = (law, angle, k)
            planned.append(
                Trial(
                    len(planned),
                    seed * 1000 + k,
                    (*rest, f"task.law={law}", *items),
                    f"{law}-{angle:g}deg-{k:03d}",
                )
            )
    wall = time.perf_counter()
    outcomes: dict = {}
    interrupted = None
    try:
        execute_trials(
            "refuel", Path(out), planned, progress=progress, outcomes=outcomes, keep_histories=False
        )
    except (KeyboardInterrupt, Interrupted) as exc:
        # Ctrl-C or SIGTERM: the table of the runs that finished is still written (then the
        # interrupt goes on to the runner)
        signum = getattr(exc, "signal", None) or 2
        name = "SIGTERM" if signum == 15 else "Ctrl-C"
        interrupted = Stop(
            "interrupted",
            f"interrupted ({name}) after {len(outcomes)} of {len(planned)} runs",
            signum,
        )
    rows: dict[str, dict[float, list]] = {
        law: {angle: [] for angle in ELEVATION_ERRORS_DEG} for law in laws
    }
    for index, outcome in sorted(outcomes.items()):
        law, angle, k = where[index]
        numbers = outcome["numbers"]
        rows[law][angle].append(
            {
                "trial": k,
                "success": bool(numbers.get("success")),
                "abort": outcome.get("abort"),
                "stop": outcome["stop"],
                "error": outcome["verdict_text"] if outcome["verdict"] == "error" else None,
                "peak_force_N": numbers.get("criteria.peak_interface_force_N"),
                "seated_depth_m": numbers.get("criteria.seated_depth_m"),
            }
        )
    header = ["elevation error (deg)"]
    for law in laws:
        header += [f"{LAW_NAMES[law]} success", f"{LAW_NAMES[law]} failures (phase: count)"]
    table = Table(
        "Refuelling success against elevation error, "
        + " against ".join(f"{LAW_NAMES[law]} law" for law in laws)
        + f" ({trials} trial{'' if trials == 1 else 's'} per angle, seed {seed})",
        header,
    )
    summary: dict[str, Any] = {
        "name": "refuel-elevation",
        "laws": list(laws),
        "trials": trials,
        "seed": seed,
        "rates": {law: {} for law in laws},
        "cases": {law: {} for law in laws},
        "wall_s": None,
    }
    for angle in ELEVATION_ERRORS_DEG:
        cells = [f"{angle:g}"]
        for law in laws:
            results = rows[law][angle]
            ok = sum(r["success"] for r in results)
            phases: dict[str, int] = {}
            for r in results:
                if not r["success"]:
                    phase = (r["abort"] or {}).get(
                        "phase", "error" if r["error"] else "no abort (criteria)"
                    )
                    phases[phase] = phases.get(phase, 0) + 1
            cells += [
                f"{ok}/{len(results)} ({100 * ok / max(1, len(results)):.0f} %)",
                ", ".join(f"{p}: {n}" for p, n in phases.items()) or "-",
            ]
            summary["rates"][law][f"{angle:g}"] = ok / max(1, len(results))
            summary["cases"][law][f"{angle:g}"] = results
        table.add(*cells)
    summary["wall_s"] = time.perf_counter() - wall
    table.notes.append(
        f"each trial: the port off the estimate by up to +-{1000 * POSITION_ERROR_M:g} "
        "mm in x and z, sensor noise 1 count; the same draws at every angle and "
        f"for both laws; {len(planned)} runs, wall time {summary['wall_s']:.0f} s"
    )
    table.notes.append(
        "the rigid mock-up nozzle enters within about 1.8 deg (docs/hardware.md); "
        "the six-DOF law turns the nozzle onto the bore (task/laws.py, SixDofLaw.align)"
    )
    if interrupted:
        table.notes.append(interrupted.reason)
    written = write_experiment(Path(out), summary, [table], stop=interrupted)
    if interrupted:
        raise KeyboardInterrupt
    return written


def refuel_elevation_verdict(run, others):
    from forcer.organizer.registry import NOT, REPRODUCED, Verdict

    rates = run.summary["rates"]
    parts = [
        f"{LAW_NAMES[law]}: "
        + ", ".join(f"{100 * v:.0f} % at {k} deg" for k, v in by_angle.items())
        for law, by_angle in rates.items()
    ]
    two = rates.get("two-dof")
    if two is None:
        return Verdict(
            NOT,
            "; ".join(parts) + " (the target: the 2-DOF law at least 90 % at "
            "0 and 1 deg; it was not run)",
        )
    ok = two.get("0", 0) >= 0.9 and two.get("1", 0) >= 0.9
    return Verdict(
        REPRODUCED if ok else NOT,
        "; ".join(parts) + " (the target: the 2-DOF law at least 90 % at 0 and 1 deg)",
    )


def refuel_elevation_headline(run, others) -> str:
    rates = run.summary["rates"]
    return "; ".join(
        f"{LAW_NAMES[law]} "
        + ", ".join(f"{100 * by_angle[k]:.0f} % at {k} deg" for k in ("0", "1") if k in by_angle)
        for law, by_angle in rates.items()
    )


# -- the video -----------------------------------------------------------------------------
VIDEO_NAME = "refuel.gif"
VIDEO_LOOKAT = (-0.86, 0.15, -0.01)
VIDEO_CAMERA = (0.9, 120.0, -40.0)  # distance (m), azimuth, elevation (deg)


def write_video(
    out: Path, max_frames: int = 120, fps: int = 10, width: int = 480, height: int = 360
) -> Path:
    """refuel.gif: the run replayed in MuJoCo's offscreen renderer (OSMesa) from the saved
    history (joint angles) and the simulation's poppet record, up to ``max_frames`` frames
    evenly spaced in time, each labelled with its time and phase. GIF through Pillow (no
    video library needed); RenderingUnavailable if no offscreen OpenGL is available."""
    import json

    import mujoco
    from PIL import Image, ImageDraw

    import forcer.hardware.sim  # noqa: F401  (chooses OSMesa before MuJoCo starts)
    from forcer.hardware.sim.render import offscreen_renderer
    from forcer.organizer.results import load_run
    from forcer.organizer.runner import plant_of

    out = Path(out)
    run = load_run(out)
    plant = plant_of(run.config())
    model, data = plant.model, plant.data
    poppet_adr = model.jnt_qposadr[model.joint("poppet_slide").id]
    assert run.history is not None, out  # the run just written
    t, q = run.history.array("t"), run.history.array("q")
    truth = np.load(out / "plant_truth.npz")
    timeline = json.loads((out / "task.json").read_text())["timeline"]
    rows = np.unique(np.linspace(0, len(t) - 1, max(1, max_frames)).astype(int))
    frames = []
    with offscreen_renderer(model, width, height, VIDEO_LOOKAT, *VIDEO_CAMERA) as render:
        for i in rows:
            data.qpos[:6] = q[i]
            k = min(int(np.searchsorted(truth["t"], t[i])), len(truth["t"]) - 1)
            data.qpos[poppet_adr] = truth["poppet_m"][k]
            mujoco.mj_kinematics(model, data)
            image = Image.fromarray(render(data))
            phase = next((e["phase"] for e in reversed(timeline) if e["start_s"] <= t[i]), "")
            ImageDraw.Draw(image).text((8, 8), f"t = {t[i]:5.2f} s  {phase}", fill=(255, 255, 0))
            frames.append(image)
    path = out / VIDEO_NAME
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return path
