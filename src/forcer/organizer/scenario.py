"""Run configurations: one validated schema, read from TOML, every key checked (unknown keys,
wrong types and out-of-range values are refused with the file, the key path and what is
allowed). ``--set key.path=value`` style overrides go through :func:`apply_overrides`.

Schema (defaults in brackets)::

    name = "..."                      # required
    duration_s = 5.0                  # impedance phase length, (0, 3600]
    seed = 0
    sequence = "direct"               # "direct": start at the start pose; "thesis": power on at
                                      # the ready pose, calibrate there, move to the start pose
    payload = "thesis"                # transducer + tool, on the plant and in the controller's
                                      # model: a preset or a payload .toml file
    [plant]
    parameter_set = "corke-1994"      # the plant's set, independent of the controller's
    friction = "stiction"             # none | coulomb-viscous | stiction
    timestep_us = 1000
    encoder_offsets_deg = [0, 0, 0, 0, 0, 0]
    tool_face_half_width_m = 0.0      # 0, or a flat square pad on the tool's end, 0.005-0.1 m
                                      # half width (forcer.hardware.sim.mjcf.payload_xml)
    [plant.scene]
    name = "free-space"               # and that scene's parameters (see forcer.hardware.sim.scenes)
    [sensor]
    cycle_us = 10000                  # the JR3's conversion cycle
    noise_counts = 0.0
    bias = [0, 0, 0, 0, 0, 0]         # N, N m
    drift_per_min = [0, 0, 0, 0, 0, 0]   # the bias's thermal drift, a ramp from t = 0:
                                      # N/min (Fx Fy Fz), N m/min (Mx My Mz)
    lowpass_Hz = 0.0                  # first-order low-pass ahead of the JR3's A/D; 0: none
    [controller]
    parameter_set = "thesis"         # a preset, or a parameter file (.toml; relative to this
                                      # file), e.g. the identified set of forcer run friction-id
    law = "simplified"                # simplified (eq. 3.21) | full (eq. 3.20) | six-dof (eq.
                                      # 3.20 on all six joints, forcer.control.impedance6)
    force_term = "hogan"              # hogan | thesis | positive | passive (six-dof: | stiffness)
    model = "exact"                   # exact | thesis (printed eq. 3.32-3.35)
    K_N_per_m = 300.0
    M_kg = ... and B_N_s_per_m = ...  # or wn_rad_s and zeta
    interrupt_us = 7000               # the arm's interrupt
    servo_period_us = 14000           # a multiple of the interrupt
    parallel_servo_periods = 1
    parallel_mode = "in-process"      # in-process | process (an OS process, shared memory)
    wrist_wn_rad_s = 15.0             # PD of joints 1, 4, 5, 6 (GAININP.DAT is not in the thesis)
    wrist_zeta = 1.0
    friction_compensation = "none"    # none | coulomb-viscous | stiction | observer
    observer_gain_per_s = 50.0        # the friction observer's bandwidth (observer only)
    deadband_N = 0.0                  # 0: off
    deadband_Nm = 0.0
    velocity_filter_Hz = 50.0         # low-pass on encoder-difference velocities; 0: raw
    allow_unstable_design = false     # run a design that breaks the sampled-stability rule
    velocity_term = false             # simplified law: + IJM B v0 (section 6.2's recommendation)
    [controller.six_dof]              # law = "six-dof" only; x, y, z take K, M, B from above
    task_frame = "world"              # world | tool | fixed (then R_WF_rotation_vector_deg)
    K_rot_Nm_per_rad = 20.0
    M_rot_kg_m2 = 0.5 and B_rot_N_m_s_per_rad = ...  # or wn_rot_rad_s and zeta_rot
    K = [6 values] ... M, B           # per axis (x, y, z, rx, ry, rz), instead of the scalars
    length_scale_m = 0.35             # DLS: one radian counts as this length
    damping_mass_kg = 500.0           # DLS starts past this effective Cartesian mass
    stop_mass_kg = 1e5                # manipulability stop; 0: off
    max_orientation_error_deg = 30.0  # orientation-error stop
    realisation = "torque"            # torque (eq. 3.20) | admittance (forcer.control.admittance6:
                                      # the same impedance as a commanded pose, joint PD + integral)
    integral_time_s = 0.1             # admittance: the joint integral's time constant
    [trajectory]
    kind = "hold"                     # hold | step | linear | circular | csv
    csv = "path.csv"                  # kind csv: columns x_m,z_m[,vx_m_s,vz_m_s]
    elbow = "up"                      # the links 2-3 branch the set points are checked on
    start_q_deg = [0, -115, 0, 0, 0, 0]
    target_xz_m = [x, z]              # hold / step: where x0 goes (default: the start tip)
    step_W_m = [dx, dy, dz]           # six-dof step: the position set point jumps by this from
                                      # the start pose (m, world axes; instead of target_xz_m)
    rotation_step_W_deg = [rx, ry, rz]  # six-dof step: the orientation set point is
                                      # exp([r]x) R_start (rotation vector, deg, world axes)
    interpolations = 19
    set_points = 200                  # linear / circular: set points along the path
    [[faults]]                        # any number: injected faults (forcer.hardware.sim.faults)
    kind = "encoder-jump"             # and start_s, duration_s, size, channel
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from forcer.config import TomlTable, load_toml
from forcer.control.design import target_dynamics
from forcer.control.impedance import FORCE_TERMS, ImpedanceGains
from forcer.control.impedance6 import FORCE_TERMS as FORCE_TERMS_6
from forcer.errors import ConfigError, SetError
from forcer.hardware.sim.mjcf import FRICTION_MODES
from forcer.hardware.sim.scenes import SCENES
from forcer.model.parameters import available_presets

__all__ = ["RunConfig", "apply_overrides", "builtin_scenarios", "load_run_config",
           "parse_override", "parse_run_config"]

TRAJECTORIES = ("hold", "step", "linear", "circular", "csv")


@dataclass(frozen=True)
class RunConfig:
    """A validated run (see the module docstring for the keys)."""

    name: str
    duration_s: float = 5.0
    seed: int = 0
    sequence: str = "direct"
    payload: str = "thesis"
    plant_set: str = "corke-1994"
    plant_friction: str = "stiction"
    plant_timestep_us: int = 1000
    encoder_offsets_deg: tuple = (0.0,) * 6
    scene: str = "free-space"
    scene_params: dict = field(default_factory=dict)
    sensor_cycle_us: int = 10_000
    sensor_noise_counts: float = 0.0
    sensor_bias: tuple = (0.0,) * 6
    sensor_lowpass_Hz: float = 0.0
    controller_set: str = "thesis"
    law: str = "simplified"
    force_term: str = "hogan"
    model: str = "exact"
    gains: ImpedanceGains = field(default_factory=lambda: ImpedanceGains.from_design(7.0, 1.0, 300.0))
    interrupt_us: int = 7000
    servo_period_us: int = 14_000
    parallel_servo_periods: int = 1
    parallel_mode: str = "in-process"
    wrist_wn_rad_s: float = 15.0
    wrist_zeta: float = 1.0
    friction_compensation: str = "none"
    deadband: tuple | None = None
    velocity_filter_Hz: float | None = 50.0
    allow_unstable_design: bool = False
    trajectory: str = "hold"
    start_q_deg: tuple = (0.0, -115.0, 0.0, 0.0, 0.0, 0.0)
    target_xz_m: tuple | None = None
    interpolations: int = 19
    set_points: int = 200
    csv: str | None = None
    elbow: str = "up"
    faults: tuple = ()
    source: str = "<built in>"
    overrides: tuple = ()
    document: dict = field(default_factory=dict, compare=False)
    six_dof: object | None = None     # a SixDofConfig with law "six-dof"
    step_W_m: tuple | None = None     # six-dof step: the position step (m, world x, y, z)
    velocity_term: bool = False
    tool_face_half_width_m: float = 0.0   # plant: a flat square pad on the tool's end (0: none)
    observer_gain_per_s: float = 50.0     # the friction observer's bandwidth (1/s)
    sensor_drift_per_min: tuple = (0.0,) * 6   # the JR3 bias's ramp (N/min, N m/min)

    def record(self) -> dict:
        """What config.json holds: the scenario document as it ran (file values with the
        overrides applied), the overrides, the source file, and the resolved values."""
        from dataclasses import asdict

        resolved = asdict(self)
        resolved.pop("document")
        resolved["faults"] = [f.as_dict() for f in self.faults]
        resolved["gains"] = {"K_N_per_m": self.gains.K.tolist(),
                             "B_N_s_per_m": self.gains.B.tolist(), "M_kg": self.gains.M.tolist()}
        if self.six_dof is not None:
            six, g = self.six_dof, self.six_dof.gains
            resolved["six_dof"] = {
                "K": g.K.tolist(), "B": g.B.tolist(), "M": g.M.tolist(),
                "task_frame": g.task_frame,
                "R_WF": None if g.R_WF is None else g.R_WF.tolist(),
                "length_scale_m": six.robustness.length_scale_m,
                "damping_mass_kg": six.robustness.damping_mass_kg,
                "stop_mass_kg": six.robustness.stop_mass_kg,
                "max_orientation_error_deg": six.max_orientation_error_deg,
                "y_step_m": six.y_step_m,
                "rotation_step_W_rad": list(six.rotation_step_W_rad),
                "realisation": six.realisation, "integral_time_s": six.integral_time_s}
        return {"source": self.source, "overrides": list(self.overrides),
                "document": self.document, "resolved": resolved}

    def sensor_spec(self):
        """The JR3's description for this run (Table 4.1's full scales, the scenario's cycle
        and low-pass)."""
        from forcer.sensing.jr3 import JR3Spec

        return JR3Spec(cycle_us=self.sensor_cycle_us, lowpass_Hz=self.sensor_lowpass_Hz)

    def clock(self):
        """The run's rates as a validated :class:`~forcer.coordinator.clock.Clock`."""
        from forcer.coordinator.clock import Clock

        return Clock(self.plant_timestep_us, self.interrupt_us, self.servo_period_us,
                     self.parallel_servo_periods, self.sensor_cycle_us)

    def controller_model(self):
        """The controller's model of the arm: its parameter set (a preset name or a .toml
        file, such as an identified set) with the payload."""
        from forcer.model.parameters import parameters_path
        from forcer.model.puma560 import Puma560

        return Puma560.from_file(parameters_path(self.controller_set), payload=self.payload)

    @property
    def origin(self) -> str:
        """Where the values came from, for messages about them together: the file, and the
        ``--set`` items applied to it."""
        return self.source + (" with " + ", ".join(f"--set {item}" for item in self.overrides)
                              if self.overrides else "")

    @property
    def label(self) -> str:
        """The name and what was overridden, e.g. ``plate-press [controller.force_term=thesis]``."""
        return self.name + (f" [{', '.join(self.overrides)}]" if self.overrides else "")


def _choice(t: TomlTable, key: str, allowed, default: str) -> str:
    value = t.string(key, default=default)
    if value not in allowed:
        raise t.error(key, f"{value!r} is not allowed; allowed: {', '.join(allowed)}")
    return value


def _preset_or_file(t: TomlTable, key: str, presets, default: str, what: str,
                    hint: str = "") -> str:
    """A preset's name, or a .toml file (relative to the scenario file) as an absolute path."""
    value = t.string(key, default=default)
    if value in presets:
        return value
    path = Path(value) if Path(value).is_absolute() else Path(t.file).parent / value
    if path.suffix != ".toml" or not path.is_file():
        raise t.error(key, f"{value!r} is neither a {what} ({', '.join(presets)}) nor a .toml "
                           f"file{hint}")
    return str(path)


def parse_run_config(t: TomlTable, overrides=()) -> RunConfig:
    """Validate a parsed TOML table into a RunConfig (``overrides``: the ``key=value`` items
    already applied to it, kept for the record)."""
    import copy

    document = copy.deepcopy(t.raw)
    d = RunConfig(name="")
    name = t.string("name")
    duration = t.number("duration_s", low=0.0, high=3600.0, low_open=True, default=d.duration_s)
    seed = t.integer("seed", low=0, high=2**31, default=d.seed)
    sequence = _choice(t, "sequence", ("direct", "thesis"), d.sequence)
    from forcer.model.payload import available_payloads

    payload = _preset_or_file(t, "payload", available_payloads(), d.payload, "payload preset")

    plant = t.table("plant", optional=True)
    plant_set = _choice(plant, "parameter_set", available_presets(), d.plant_set)
    friction = _choice(plant, "friction", FRICTION_MODES, d.plant_friction)
    timestep = plant.integer("timestep_us", low=100, high=5000, default=d.plant_timestep_us)
    offsets = tuple(plant.vector("encoder_offsets_deg", 6, low=-10, high=10,
                                 default=d.encoder_offsets_deg))
    from forcer.hardware.sim.mjcf import TOOL_FACE_HALF_WIDTH_RANGE_M

    low, high = TOOL_FACE_HALF_WIDTH_RANGE_M
    tool_face = plant.number("tool_face_half_width_m", low=0.0, high=high, default=0.0)
    if 0.0 < tool_face < low:
        raise plant.error("tool_face_half_width_m", f"{tool_face!r} is not allowed; allowed: "
                                                    f"0 (no tool face) or [{low:g}, {high:g}] m")
    scene_table = plant.table("scene", optional=True)
    scene = _choice(scene_table, "name", tuple(SCENES), d.scene)
    scene_params = scene_table.rest()
    from forcer.hardware.sim.scenes import Scene

    for key, value in scene_params.items():          # each parameter is checked on its own
        try:
            Scene.make(scene, **{key: value})
        except ConfigError as exc:
            raise scene_table.error(key, str(exc)) from None
    scene_table.finish()
    plant.finish()

    sensor = t.table("sensor", optional=True)
    cycle = sensor.integer("cycle_us", low=100, high=100_000, default=d.sensor_cycle_us)
    noise = sensor.number("noise_counts", low=0.0, high=100.0, default=d.sensor_noise_counts)
    bias = tuple(sensor.vector("bias", 6, low=-100, high=100, default=d.sensor_bias))
    drift = tuple(sensor.vector("drift_per_min", 6, low=-100, high=100,
                                default=d.sensor_drift_per_min))
    lowpass = sensor.number("lowpass_Hz", low=0.0, high=10_000.0, default=d.sensor_lowpass_Hz)
    sensor.finish()

    c = t.table("controller", optional=True)
    controller_set = _preset_or_file(c, "parameter_set", available_presets(), d.controller_set,
                                     "parameter-set preset",
                                     " (e.g. one forcer run friction-id wrote)")
    law = _choice(c, "law", ("simplified", "full", "six-dof"), d.law)
    force_term = _choice(c, "force_term", FORCE_TERMS_6 if law == "six-dof" else FORCE_TERMS,
                         d.force_term)
    model = _choice(c, "model", ("exact", "thesis"), d.model)
    K = c.number("K_N_per_m", low=0.0, high=1e6, low_open=True, default=300.0)
    if c.has("wn_rad_s") or c.has("zeta"):
        if c.has("M_kg") or c.has("B_N_s_per_m"):
            given = [k for k in ("wn_rad_s", "zeta", "M_kg", "B_N_s_per_m") if c.has(k)]
            raise c.error("wn_rad_s", "give either wn_rad_s and zeta, or M_kg and B_N_s_per_m, "
                                      f"not both (given: {', '.join(given)})", also=tuple(given))
        gains = ImpedanceGains.from_design(c.number("wn_rad_s", low=0.0, high=1000, low_open=True),
                                           c.number("zeta", low=0.0, high=10.0), K)
    else:
        M = c.number("M_kg", low=0.0, high=1000.0, low_open=True, default=6.122)
        B = c.number("B_N_s_per_m", low=0.0, high=1e5, default=2.0 * math.sqrt(K * M))
        gains = ImpedanceGains(K=K, B=B, M=M)
    interrupt = c.integer("interrupt_us", low=100, high=100_000, default=d.interrupt_us)
    servo = c.integer("servo_period_us", low=100, high=1_000_000, default=d.servo_period_us)
    parallel = c.integer("parallel_servo_periods", low=1, high=1000, default=1)
    parallel_mode = _choice(c, "parallel_mode", ("in-process", "process"), d.parallel_mode)
    wrist_wn = c.number("wrist_wn_rad_s", low=0.0, high=1000.0, low_open=True,
                        default=d.wrist_wn_rad_s)
    wrist_zeta = c.number("wrist_zeta", low=0.0, high=10.0, default=d.wrist_zeta)
    comp = _choice(c, "friction_compensation", ("none", "coulomb-viscous", "stiction",
                                                "observer"), d.friction_compensation)
    observer_gain = c.number("observer_gain_per_s", low=1.0, high=400.0, default=50.0)
    band_N = c.number("deadband_N", low=0.0, high=1000.0, default=0.0)
    band_Nm = c.number("deadband_Nm", low=0.0, high=100.0, default=0.0)
    velocity_filter = c.number("velocity_filter_Hz", low=0.0, high=10_000.0, default=50.0)
    allow_unstable = c.boolean("allow_unstable_design", default=False)
    velocity_term = c.boolean("velocity_term", default=False)
    if velocity_term and law != "simplified":
        raise c.error("velocity_term", f"is for the simplified law; the {law} law has the "
                                       "commanded-velocity term always", also=("law",))
    six_dof = None
    if c.has("six_dof") and law != "six-dof":
        raise c.error("six_dof", f"is for law = 'six-dof' only (law is {law!r})",
                      also=("law",))
    if law == "six-dof":
        six_dof = _six_dof(c.table("six_dof", optional=True), gains)
        if parallel_mode != "in-process":
            raise c.error("parallel_mode", "the six-dof law computes every term in the servo "
                                           "cycle; allowed with it: 'in-process'",
                          also=("law",))
    c.finish()
    if duration < servo * 1e-6:
        raise t.error("duration_s", f"{duration:g} s is shorter than one servo period "
                                    f"({servo} us); allowed: at least {servo * 1e-6:g} s")

    tr = t.table("trajectory", optional=True)
    kind = _choice(tr, "kind", TRAJECTORIES, d.trajectory)
    start = tuple(tr.vector("start_q_deg", 6, low=-360, high=360, default=d.start_q_deg))
    target = (tuple(tr.vector("target_xz_m", 2, low=-2.0, high=2.0))
              if tr.has("target_xz_m") else None)
    interpolations = tr.integer("interpolations", low=0, high=100_000, default=d.interpolations)
    set_points = tr.integer("set_points", low=2, high=100_000, default=d.set_points)
    csv_path = None
    if kind == "csv":
        csv_path = tr.string("csv")
        if not Path(csv_path).is_absolute():
            csv_path = str(Path(t.file).parent / csv_path)
    elbow = _choice(tr, "elbow", ("up", "down"), d.elbow)
    step_W_m = None
    if tr.has("step_W_m") or tr.has("rotation_step_W_deg"):
        import dataclasses

        import numpy as np

        key = "step_W_m" if tr.has("step_W_m") else "rotation_step_W_deg"
        if law != "six-dof" or kind != "step":
            raise tr.error(key, f"is for kind = 'step' under law = 'six-dof' only (kind is "
                                f"{kind!r}, law {law!r})")
        if tr.has("step_W_m") and target is not None:
            raise tr.error("step_W_m", "give either target_xz_m or step_W_m, not both")
        step_W_m = tuple(tr.vector("step_W_m", 3, low=-0.5, high=0.5, default=(0.0,) * 3))
        rotation = np.radians(tr.vector("rotation_step_W_deg", 3, low=-90.0, high=90.0,
                                        default=(0.0,) * 3))
        try:
            six_dof = dataclasses.replace(six_dof, y_step_m=step_W_m[1],
                                          rotation_step_W_rad=tuple(rotation.tolist()))
        except ConfigError as exc:
            raise tr.error("rotation_step_W_deg", str(exc)) from None
    tr.finish()
    from forcer.hardware.sim.faults import parse_faults

    faults = parse_faults(t.tables("faults", optional=True))
    if any(f.kind.startswith("parallel-") and f.kind != "parallel-late" for f in faults) \
            and parallel_mode != "process":
        raise t.error("faults", "parallel-stop and parallel-kill need "
                                "controller.parallel_mode = 'process'")
    t.finish()
    return RunConfig(name, duration, seed, sequence, payload, plant_set, friction, timestep, offsets, scene,
                     scene_params, cycle, noise, bias, lowpass, controller_set, law, force_term, model,
                     gains, interrupt, servo, parallel, parallel_mode, wrist_wn, wrist_zeta, comp,
                     (band_N, band_Nm) if band_N > 0 or band_Nm > 0 else None,
                     velocity_filter if velocity_filter > 0 else None, allow_unstable, kind,
                     start,
                     target, interpolations, set_points, csv_path, elbow, faults, t.file,
                     tuple(overrides), document, six_dof, step_W_m, velocity_term,
                     tool_face, observer_gain, sensor_drift_per_min=drift)


def _six_dof(t: TomlTable, gains: ImpedanceGains):
    """The [controller.six_dof] table: rotational gains (x, y, z take the controller's), the
    task frame, the DLS schedule and the limits."""
    import numpy as np

    from forcer.control.impedance6 import Gains6, SingularityRobustness, rotation_matrix
    from forcer.coordinator.servo import REALISATIONS, SixDofConfig

    frame = _choice(t, "task_frame", ("world", "tool", "fixed"), "world")
    R_WF = None
    if frame == "fixed":
        R_WF = rotation_matrix(np.radians(t.vector("R_WF_rotation_vector_deg", 3, low=-180,
                                                   high=180)))
    K_rot = t.number("K_rot_Nm_per_rad", low=0.0, high=1e4, low_open=True, default=20.0)
    if t.has("wn_rot_rad_s") or t.has("zeta_rot"):
        if t.has("M_rot_kg_m2") or t.has("B_rot_N_m_s_per_rad"):
            raise t.error("wn_rot_rad_s", "give either wn_rot_rad_s and zeta_rot, or "
                                          "M_rot_kg_m2 and B_rot_N_m_s_per_rad")
        M_rot, B_rot = target_dynamics(t.number("wn_rot_rad_s", low=0.0, high=1000,
                                                low_open=True),
                                       t.number("zeta_rot", low=0.0, high=10.0), K_rot)
    else:
        M_rot = t.number("M_rot_kg_m2", low=0.0, high=100.0, low_open=True, default=0.5)
        B_rot = t.number("B_rot_N_m_s_per_rad", low=0.0, high=1e4,
                         default=2.0 * math.sqrt(K_rot * M_rot))
    K = np.concatenate([gains.K[:1].repeat(3), [K_rot] * 3])
    B = np.concatenate([gains.B[:1].repeat(3), [B_rot] * 3])
    M = np.concatenate([gains.M[:1].repeat(3), [M_rot] * 3])
    K = t.vector("K", 6, low=0.0, high=1e6, low_open=True, default=K)
    B = t.vector("B", 6, low=0.0, high=1e5, default=B)
    M = t.vector("M", 6, low=0.0, high=1000.0, low_open=True, default=M)
    stop = t.number("stop_mass_kg", low=0.0, high=1e12, default=1e5)
    try:
        robustness = SingularityRobustness(
            length_scale_m=t.number("length_scale_m", low=0.0, high=10.0, low_open=True,
                                    default=0.35),
            damping_mass_kg=t.number("damping_mass_kg", low=0.0, high=1e9, low_open=True,
                                     default=500.0),
            stop_mass_kg=stop if stop > 0 else None)
    except ConfigError as exc:           # stop_mass_kg against damping_mass_kg
        raise t.error("stop_mass_kg", str(exc), also=("damping_mass_kg",)) from None
    limit = t.number("max_orientation_error_deg", low=0.0, high=180.0, low_open=True,
                     default=30.0)
    realisation = _choice(t, "realisation", REALISATIONS, "torque")
    integral_time = t.number("integral_time_s", low=0.0, high=100.0, low_open=True, default=0.1)
    t.finish()
    try:
        return SixDofConfig(Gains6(K, B, M, frame, R_WF), robustness, limit,
                            realisation=realisation, integral_time_s=integral_time)
    except ConfigError as exc:
        raise t.error("", str(exc)) from None


def builtin_scenarios() -> list[str]:
    """Names of the shipped run files (the chapter-5 parameter sets)."""
    from importlib import resources

    folder = resources.files("forcer.data") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def scenario_description(name: str) -> str:
    """The first sentence of a shipped scenario file's leading comment."""
    from importlib import resources

    text = (resources.files("forcer.data") / "scenarios" / f"{name}.toml").read_text()
    comment = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        comment.append(line[1:].strip())
    words = " ".join(comment)
    end = words.find(". ")
    return words if end < 0 else words[:end + 1]


def load_run_config(path: str | Path, overrides: list[str] = ()) -> RunConfig:
    """Read a run file (or a shipped scenario by name), apply ``key.path=value`` overrides,
    validate."""
    if isinstance(path, str) and path in builtin_scenarios():
        from importlib import resources

        path = Path(str(resources.files("forcer.data") / "scenarios" / f"{path}.toml"))
    elif not Path(path).exists() and not str(path).endswith(".toml"):
        raise ConfigError(f"no run file or scenario {str(path)!r}; scenarios: "
                          f"{', '.join(builtin_scenarios())}")
    table = load_toml(path)
    set_by = apply_overrides(table.raw, overrides)
    return parse_run_config(TomlTable(table.raw, table.file, "", set_by), overrides)


def parse_override(item: str) -> tuple[str, object]:
    """A ``--set`` item ``key.path=value`` -> (key path, value): the value in TOML syntax, a
    bare word a string. SetError if it has no "=", or an empty key or an empty name in the
    key path."""
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep:
        raise SetError(item, "expected key.path=value, e.g. duration_s=5")
    if not key:
        raise SetError(item, "the key is empty; expected key.path=value, e.g. "
                       "duration_s=5")
    if not all(part.strip() for part in key.split(".")):
        raise SetError(item, f"the key {key} has an empty name between its dots; "
                       "expected key.path=value, e.g. controller.K_N_per_m=500")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    except RecursionError:
        raise SetError(key, "the value is nested too deeply; allowed: a number, "
                       "a string, true/false or a short list") from None
    return key, value


def apply_overrides(data: dict, overrides) -> dict[str, str]:
    """Set ``a.b.c=value`` items (:func:`parse_override`) into nested dicts; return {key path:
    the item that set it} (the last item of a key wins)."""
    set_by = {}
    for item in overrides:
        key, value = parse_override(item)
        node = data
        parts = [part.strip() for part in key.split(".")]
        for i, part in enumerate(parts[:-1]):
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise SetError(item, f"{'.'.join(parts[:i + 1])} is not a table "
                               f"(it holds {node!r})")
        node[parts[-1]] = value
        set_by[".".join(parts)] = item
    return set_by
