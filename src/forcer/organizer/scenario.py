"""Run configurations: the run file's schema as nested sections (:class:`RunConfig` and its
sections mirror the TOML's tables), each key with its unit, default and allowed values, read
by :func:`forcer.config.load_section` (unknown keys, wrong types and out-of-range values are
refused with the file, the key path and what is allowed). ``--set key.path=value`` items are
applied to the file's values first (:func:`forcer.config.apply_overrides`).

docs/configuration.md lists every key with its unit, default and allowed values (``forcer
keys`` prints the same tables).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from forcer.config import (
    REQUIRED,
    TomlTable,
    apply_overrides,
    context,
    load_section,
    load_toml,
    rest_setting,
    setting,
    subsection,
)
from forcer.control.design import target_dynamics
from forcer.control.impedance import FORCE_TERMS, ImpedanceGains
from forcer.control.impedance6 import FORCE_TERMS as FORCE_TERMS_6
from forcer.control.impedance6 import SingularityRobustness
from forcer.coordinator.state import FRICTION_MODES as COMPENSATIONS
from forcer.coordinator.state import LAWS, REALISATIONS
from forcer.errors import ConfigError
from forcer.hardware.sim.mjcf import FRICTION_MODES, TOOL_FACE_HALF_WIDTH_RANGE_M
from forcer.hardware.sim.scenes import SCENES
from forcer.model.parameters import available_presets

__all__ = [
    "ControllerConfig",
    "PlantConfig",
    "RunConfig",
    "SceneConfig",
    "SensorConfig",
    "SixDofSection",
    "TrajectoryConfig",
    "builtin_scenarios",
    "load_run_config",
    "parse_run_config",
]

TRAJECTORIES = ("hold", "step", "linear", "circular", "csv")


def _payloads() -> list[str]:
    from forcer.model.payload import available_payloads

    return available_payloads()


def _faults(t: TomlTable, key: str) -> tuple:
    from forcer.hardware.sim.faults import parse_faults

    return parse_faults(t.tables(key, optional=True))


@dataclass(frozen=True)
class SceneConfig:
    """``[plant.scene]``: the scene and its parameters."""

    name: str = setting(
        "free-space", choices=tuple(SCENES), doc="the scene (forcer.hardware.sim.scenes)"
    )
    params: dict = rest_setting(doc="the scene's parameters, by their names (docs/hardware.md)")

    def resolve(self, t: TomlTable) -> SceneConfig:
        from forcer.hardware.sim.scenes import Scene

        for key, value in self.params.items():  # each parameter is checked on its own
            try:
                Scene.make(self.name, **{key: value})
            except ConfigError as exc:
                raise t.error(key, str(exc)) from None
        return self


@dataclass(frozen=True)
class PlantConfig:
    """``[plant]``: the simulated arm."""

    parameter_set: str = setting(
        "corke-1994",
        choices=available_presets,
        doc="the plant's parameter set, independent of the controller's",
    )
    friction: str = setting("stiction", choices=FRICTION_MODES, doc="the plant's joint friction")
    timestep_us: int = setting(1000, unit="us", low=100, high=5000, doc="the physics step")
    encoder_offsets_deg: tuple = setting(
        (0.0,) * 6, unit="deg", low=-10, high=10, length=6, doc="the encoders' zero errors"
    )
    tool_face_half_width_m: float = setting(
        0.0,
        unit="m",
        low=0.0,
        high=TOOL_FACE_HALF_WIDTH_RANGE_M[1],
        doc=f"0, or a flat square pad on the tool's end of this half width (at least "
        f"{TOOL_FACE_HALF_WIDTH_RANGE_M[0]:g} m)",
    )
    scene: SceneConfig = subsection(SceneConfig)

    def resolve(self, t: TomlTable) -> PlantConfig:
        low, high = TOOL_FACE_HALF_WIDTH_RANGE_M
        if 0.0 < self.tool_face_half_width_m < low:
            raise t.error(
                "tool_face_half_width_m",
                f"{self.tool_face_half_width_m!r} is not allowed; allowed: 0 (no tool "
                f"face) or [{low:g}, {high:g}] m",
            )
        return self


@dataclass(frozen=True)
class SensorConfig:
    """``[sensor]``: the JR3's defects and its conversion."""

    cycle_us: int = setting(
        10_000, unit="us", low=100, high=100_000, doc="the JR3's conversion cycle"
    )
    noise_counts: float = setting(
        0.0,
        unit="counts",
        low=0.0,
        high=100.0,
        doc="white noise on each reading (standard deviation)",
    )
    bias: tuple = setting(
        (0.0,) * 6,
        unit="N, N m",
        low=-100,
        high=100,
        length=6,
        doc="the readings' bias (Fx Fy Fz Mx My Mz)",
    )
    drift_per_min: tuple = setting(
        (0.0,) * 6,
        unit="N/min, N m/min",
        low=-100,
        high=100,
        length=6,
        doc="the bias's thermal drift, a ramp from t = 0",
    )
    lowpass_Hz: float = setting(
        0.0,
        unit="Hz",
        low=0.0,
        high=10_000.0,
        doc="first-order low-pass ahead of the JR3's A/D; 0: none",
    )


@dataclass(frozen=True)
class SixDofSection:
    """``[controller.six_dof]`` (law = "six-dof" only): x, y, z take K, M, B from
    ``[controller]``; the rotational axes' gains, the task frame, the DLS schedule, the
    limits and the realisation."""

    task_frame: str = setting(
        "world", choices=("world", "tool", "fixed"), doc="the axes the gains are given in"
    )
    R_WF_rotation_vector_deg: tuple | None = setting(
        None,
        unit="deg",
        low=-180,
        high=180,
        length=3,
        doc="task_frame fixed: the frame's orientation in the world (rotation vector)",
    )
    K_rot_Nm_per_rad: float = setting(
        20.0, unit="N m/rad", low=0.0, high=1e4, low_open=True, doc="rotational stiffness"
    )
    M_rot_kg_m2: float = setting(
        0.5,
        unit="kg m^2",
        low=0.0,
        high=100.0,
        low_open=True,
        doc="rotational target inertia (or wn_rot_rad_s and zeta_rot)",
    )
    B_rot_N_m_s_per_rad: float | None = setting(
        None,
        unit="N m s/rad",
        low=0.0,
        high=1e4,
        doc="rotational damping; default: critical, 2 sqrt(K_rot M_rot)",
    )
    wn_rot_rad_s: float | None = setting(
        None,
        unit="rad/s",
        low=0.0,
        high=1000,
        low_open=True,
        doc="rotational natural frequency, with zeta_rot",
    )
    zeta_rot: float | None = setting(
        None, low=0.0, high=10.0, doc="rotational damping ratio, with wn_rot_rad_s"
    )
    K: tuple | None = setting(
        None,
        unit="N/m, N m/rad",
        low=0.0,
        high=1e6,
        low_open=True,
        length=6,
        doc="per-axis stiffness (x y z rx ry rz), instead of the scalars",
    )
    M: tuple | None = setting(
        None,
        unit="kg, kg m^2",
        low=0.0,
        high=1000.0,
        low_open=True,
        length=6,
        doc="per-axis target inertia",
    )
    B: tuple | None = setting(
        None, unit="N s/m, N m s/rad", low=0.0, high=1e5, length=6, doc="per-axis damping"
    )
    length_scale_m: float = setting(
        SingularityRobustness.length_scale_m,
        unit="m",
        low=0.0,
        high=10.0,
        low_open=True,
        doc="DLS: one radian counts as this length",
    )
    damping_mass_kg: float = setting(
        SingularityRobustness.damping_mass_kg,
        unit="kg",
        low=0.0,
        high=1e9,
        low_open=True,
        doc="DLS starts past this effective Cartesian mass",
    )
    stop_mass_kg: float = setting(
        SingularityRobustness.stop_mass_kg,
        unit="kg",
        low=0.0,
        high=1e12,
        doc="manipulability stop; 0: off",
    )
    max_orientation_error_deg: float = setting(
        30.0, unit="deg", low=0.0, high=180.0, low_open=True, doc="orientation-error stop"
    )
    realisation: str = setting(
        "torque",
        choices=REALISATIONS,
        doc="torque (eq. 3.20) | admittance (a commanded pose, joint PD "
        "+ integral, forcer.control.admittance6)",
    )
    integral_time_s: float = setting(
        0.1,
        unit="s",
        low=0.0,
        high=100.0,
        low_open=True,
        doc="admittance: the joint integral's time constant",
    )

    def resolve(self, t: TomlTable) -> SixDofSection:
        if self.task_frame == "fixed" and self.R_WF_rotation_vector_deg is None:
            raise t.error("R_WF_rotation_vector_deg", "missing (required)")
        if self.task_frame != "fixed" and self.R_WF_rotation_vector_deg is not None:
            raise t.error("R_WF_rotation_vector_deg", "is for task_frame = 'fixed' only")
        if t.has("wn_rot_rad_s") or t.has("zeta_rot"):
            if t.has("M_rot_kg_m2") or t.has("B_rot_N_m_s_per_rad"):
                raise t.error(
                    "wn_rot_rad_s",
                    "give either wn_rot_rad_s and zeta_rot, or M_rot_kg_m2 and B_rot_N_m_s_per_rad",
                )
            for key in ("wn_rot_rad_s", "zeta_rot"):
                if not t.has(key):
                    raise t.error(key, "missing (required)")
            assert self.wn_rot_rad_s is not None and self.zeta_rot is not None  # both given
            M_rot, B_rot = target_dynamics(self.wn_rot_rad_s, self.zeta_rot, self.K_rot_Nm_per_rad)
            return replace(self, M_rot_kg_m2=M_rot, B_rot_N_m_s_per_rad=B_rot)
        if self.B_rot_N_m_s_per_rad is None:
            return replace(
                self, B_rot_N_m_s_per_rad=2.0 * math.sqrt(self.K_rot_Nm_per_rad * self.M_rot_kg_m2)
            )
        return self


@dataclass(frozen=True)
class ControllerConfig:
    """``[controller]``: the controller's model, law, gains and rates."""

    parameter_set: str = setting(
        "thesis",
        choices=available_presets,
        or_file="parameter-set preset",
        doc="the controller's model: a preset, or a parameter file "
        "(relative to the run file), e.g. one forcer run "
        "friction-id wrote",
    )
    law: str = setting(
        "simplified",
        choices=LAWS,
        doc="simplified (eq. 3.21) | full (eq. 3.20) | six-dof (eq. 3.20 on all "
        "six joints, forcer.control.impedance6)",
    )
    force_term: str = setting(
        "hogan", choices=FORCE_TERMS_6, doc=f"the force term; {FORCE_TERMS_6[-1]}: six-dof only"
    )
    model: str = setting(
        "exact", choices=("exact", "thesis"), doc="exact | thesis (the printed eq. 3.32-3.35)"
    )
    K_N_per_m: float = setting(
        300.0, unit="N/m", low=0.0, high=1e6, low_open=True, doc="target stiffness"
    )
    M_kg: float = setting(
        6.122,
        unit="kg",
        low=0.0,
        high=1000.0,
        low_open=True,
        doc="target mass (or wn_rad_s and zeta)",
    )
    B_N_s_per_m: float | None = setting(
        None, unit="N s/m", low=0.0, high=1e5, doc="target damping; default: critical, 2 sqrt(K M)"
    )
    wn_rad_s: float | None = setting(
        None,
        unit="rad/s",
        low=0.0,
        high=1000,
        low_open=True,
        doc="target natural frequency, with zeta (instead of M, B)",
    )
    zeta: float | None = setting(
        None, low=0.0, high=10.0, doc="target damping ratio, with wn_rad_s"
    )
    interrupt_us: int = setting(7000, unit="us", low=100, high=100_000, doc="the arm's interrupt")
    servo_period_us: int = setting(
        14_000,
        unit="us",
        low=100,
        high=1_000_000,
        doc="the servo period, a multiple of the interrupt",
    )
    parallel_servo_periods: int = setting(
        1, low=1, high=1000, doc="servo periods per Parallel-processor update"
    )
    parallel_mode: str = setting(
        "in-process",
        choices=("in-process", "process"),
        doc="the Parallel processor: in-process, or an OS process (shared memory)",
    )
    wrist_wn_rad_s: float = setting(
        15.0,
        unit="rad/s",
        low=0.0,
        high=1000.0,
        low_open=True,
        doc="PD of joints 1, 4, 5, 6: natural frequency",
    )
    wrist_zeta: float = setting(
        1.0, low=0.0, high=10.0, doc="PD of joints 1, 4, 5, 6: damping ratio"
    )
    friction_compensation: str = setting(
        "none", choices=COMPENSATIONS, doc="the controller's friction compensation"
    )
    observer_gain_per_s: float = setting(
        50.0,
        unit="1/s",
        low=1.0,
        high=400.0,
        doc="the friction observer's bandwidth (observer only)",
    )
    deadband_N: float = setting(0.0, unit="N", low=0.0, high=1000.0, doc="force deadband; 0: off")
    deadband_Nm: float = setting(
        0.0, unit="N m", low=0.0, high=100.0, doc="moment deadband; 0: off"
    )
    velocity_filter_Hz: float = setting(
        50.0,
        unit="Hz",
        low=0.0,
        high=10_000.0,
        doc="low-pass on encoder-difference velocities; 0: raw",
    )
    allow_unstable_design: bool = setting(
        False, doc="run a design that breaks the sampled-stability rule"
    )
    velocity_term: bool = setting(
        False, doc="simplified law: + IJM B v0 (section 6.2's recommendation)"
    )
    six_dof: SixDofSection = subsection(SixDofSection)

    def resolve(self, t: TomlTable) -> ControllerConfig:
        law = self.law
        if law != "six-dof" and self.force_term not in FORCE_TERMS:
            raise t.error(
                "force_term",
                f"{self.force_term!r} is not allowed; allowed: {', '.join(FORCE_TERMS)}",
            )
        resolved = self
        if t.has("wn_rad_s") or t.has("zeta"):
            if t.has("M_kg") or t.has("B_N_s_per_m"):
                given = [k for k in ("wn_rad_s", "zeta", "M_kg", "B_N_s_per_m") if t.has(k)]
                raise t.error(
                    "wn_rad_s",
                    "give either wn_rad_s and zeta, or M_kg and "
                    f"B_N_s_per_m, not both (given: {', '.join(given)})",
                    also=tuple(given),
                )
            for key in ("wn_rad_s", "zeta"):
                if not t.has(key):
                    raise t.error(key, "missing (required)")
            assert self.wn_rad_s is not None and self.zeta is not None  # both given
            M, B = target_dynamics(self.wn_rad_s, self.zeta, self.K_N_per_m)
            resolved = replace(self, M_kg=M, B_N_s_per_m=B)
        elif self.B_N_s_per_m is None:
            resolved = replace(self, B_N_s_per_m=2.0 * math.sqrt(self.K_N_per_m * self.M_kg))
        if self.velocity_term and law != "simplified":
            raise t.error(
                "velocity_term",
                f"is for the simplified law; the {law} law has the commanded-velocity term always",
                also=("law",),
            )
        if t.has("six_dof") and law != "six-dof":
            raise t.error("six_dof", f"is for law = 'six-dof' only (law is {law!r})", also=("law",))
        if law == "six-dof" and self.parallel_mode != "in-process":
            raise t.error(
                "parallel_mode",
                "the six-dof law computes every term in the servo "
                "cycle; allowed with it: 'in-process'",
                also=("law",),
            )
        return resolved

    @property
    def gains(self) -> ImpedanceGains:
        """The target impedance of x and z."""
        assert self.B_N_s_per_m is not None, "resolve() sets the damping"
        return ImpedanceGains(
            K=np.full(2, self.K_N_per_m), B=np.full(2, self.B_N_s_per_m), M=np.full(2, self.M_kg)
        )

    @property
    def deadband(self) -> tuple[float, float] | None:
        """(N, N m), or None when both are 0."""
        if self.deadband_N > 0 or self.deadband_Nm > 0:
            return (self.deadband_N, self.deadband_Nm)
        return None


@dataclass(frozen=True)
class TrajectoryConfig:
    """``[trajectory]``: the start pose and the set points."""

    kind: str = setting("hold", choices=TRAJECTORIES, doc="the set points' path")
    csv: str | None = setting(
        None, doc="kind csv: the file (columns x_m,z_m[,vx_m_s,vz_m_s]; relative to the run file)"
    )
    elbow: str = setting(
        "up", choices=("up", "down"), doc="the links 2-3 branch the set points are checked on"
    )
    start_q_deg: tuple = setting(
        (0.0, -115.0, 0.0, 0.0, 0.0, 0.0),
        unit="deg",
        low=-360,
        high=360,
        length=6,
        doc="the start pose",
    )
    target_xz_m: tuple | None = setting(
        None,
        unit="m",
        low=-2.0,
        high=2.0,
        length=2,
        doc="hold / step: where x0 goes (default: the start tip)",
    )
    step_W_m: tuple | None = setting(
        None,
        unit="m",
        low=-0.5,
        high=0.5,
        length=3,
        doc="six-dof step: the position set point's jump from the "
        "start pose (world axes; instead of target_xz_m)",
    )
    rotation_step_W_deg: tuple | None = setting(
        None,
        unit="deg",
        low=-90.0,
        high=90.0,
        length=3,
        doc="six-dof step: the orientation set point is exp([r]x) R_start (rotation vector, "
        "world axes)",
    )
    interpolations: int = setting(
        19, low=0, high=100_000, doc="interpolated set points between two table entries"
    )
    set_points: int = setting(
        200, low=2, high=100_000, doc="linear / circular: set points along the path"
    )

    def resolve(self, t: TomlTable) -> TrajectoryConfig:
        if self.kind == "csv":
            if self.csv is None:
                raise t.error("csv", "missing (required)")
            if not Path(self.csv).is_absolute():
                return replace(self, csv=str(Path(t.file).parent / self.csv))
        elif self.csv is not None:
            raise t.error("csv", f"is for kind = 'csv' only (kind is {self.kind!r})")
        return self

    @property
    def step(self) -> tuple | None:
        """The six-dof step's position jump (m, world x, y, z): None without a step."""
        if self.step_W_m is None and self.rotation_step_W_deg is None:
            return None
        return self.step_W_m or (0.0,) * 3


@dataclass(frozen=True)
class RunConfig:
    """A validated run: the run file's keys (docs/configuration.md), and where they came
    from."""

    name: str = setting(REQUIRED, doc="the run's name")
    duration_s: float = setting(
        5.0, unit="s", low=0.0, high=3600.0, low_open=True, doc="the impedance phase's length"
    )
    seed: int = setting(0, low=0, high=2**31, doc="the random draws' seed (noise, faults)")
    sequence: str = setting(
        "direct",
        choices=("direct", "thesis"),
        doc="direct: start at the start pose; thesis: power on at the ready "
        "pose, calibrate there, move to the start pose",
    )
    payload: str = setting(
        "thesis",
        choices=_payloads,
        or_file="payload preset",
        doc="transducer + tool, on the plant and in the controller's model",
    )
    plant: PlantConfig = subsection(PlantConfig)
    sensor: SensorConfig = subsection(SensorConfig)
    controller: ControllerConfig = subsection(ControllerConfig)
    trajectory: TrajectoryConfig = subsection(TrajectoryConfig)
    faults: tuple = setting(
        (),
        read=_faults,
        doc="[[faults]] tables: injected faults, each with kind, start_s, "
        "duration_s, size and channel (docs/reliability.md)",
    )
    source: str = context("<built in>")
    overrides: tuple = context(())
    document: dict = context()

    def resolve(self, t: TomlTable) -> RunConfig:
        servo = self.controller.servo_period_us
        if self.duration_s < servo * 1e-6:
            raise t.error(
                "duration_s",
                f"{self.duration_s:g} s is shorter than one servo "
                f"period ({servo} us); allowed: at least "
                f"{servo * 1e-6:g} s",
            )
        tr, law = self.trajectory, self.controller.law
        tr_table = t.table("trajectory", optional=True)
        if tr.step is not None:
            key = "step_W_m" if tr.step_W_m is not None else "rotation_step_W_deg"
            if law != "six-dof" or tr.kind != "step":
                raise tr_table.error(
                    key,
                    f"is for kind = 'step' under law = 'six-dof' only "
                    f"(kind is {tr.kind!r}, law {law!r})",
                )
            if tr.step_W_m is not None and tr.target_xz_m is not None:
                raise tr_table.error("step_W_m", "give either target_xz_m or step_W_m, not both")
        if law == "six-dof":
            six_table = t.table("controller", optional=True).table("six_dof", optional=True)
            try:
                self._robustness()
            except ConfigError as exc:  # stop_mass_kg against damping_mass_kg
                raise six_table.error("stop_mass_kg", str(exc), also=("damping_mass_kg",)) from None
            try:
                self.six_dof_config(rotation_step=False)
            except ConfigError as exc:
                raise six_table.error("", str(exc)) from None
            try:
                self.six_dof_config()
            except ConfigError as exc:
                raise tr_table.error("rotation_step_W_deg", str(exc)) from None
        if (
            any(f.kind.startswith("parallel-") and f.kind != "parallel-late" for f in self.faults)
            and self.controller.parallel_mode != "process"
        ):
            raise t.error(
                "faults",
                "parallel-stop and parallel-kill need controller.parallel_mode = 'process'",
            )
        return self

    def _robustness(self):
        from forcer.control.impedance6 import SingularityRobustness

        s = self.controller.six_dof
        return SingularityRobustness(
            length_scale_m=s.length_scale_m,
            damping_mass_kg=s.damping_mass_kg,
            stop_mass_kg=s.stop_mass_kg if s.stop_mass_kg > 0 else None,
        )

    def six_dof_config(self, rotation_step: bool = True):
        """The six-DOF law's SixDofConfig (law "six-dof"): x, y, z take the controller's K,
        M, B, the trajectory's step gives the y and orientation steps (``rotation_step``
        False: without them)."""
        from forcer.control.impedance6 import Gains6, rotation_matrix
        from forcer.coordinator.servo import SixDofConfig

        s, gains = self.controller.six_dof, self.controller.gains
        R_WF = (
            None
            if s.R_WF_rotation_vector_deg is None
            else rotation_matrix(np.radians(np.array(s.R_WF_rotation_vector_deg)))
        )
        K = np.concatenate([gains.K[:1].repeat(3), [s.K_rot_Nm_per_rad] * 3])
        B = np.concatenate([gains.B[:1].repeat(3), [s.B_rot_N_m_s_per_rad] * 3])
        M = np.concatenate([gains.M[:1].repeat(3), [s.M_rot_kg_m2] * 3])
        K, B, M = (
            np.array(v if v is not None else d, dtype=float)
            for v, d in ((s.K, K), (s.B, B), (s.M, M))
        )
        steps: dict[str, Any] = {}
        step = self.trajectory.step
        if rotation_step and step is not None:
            rotation = np.radians(np.array(self.trajectory.rotation_step_W_deg or (0.0,) * 3))
            steps = {"y_step_m": step[1], "rotation_step_W_rad": tuple(rotation.tolist())}
        return SixDofConfig(
            Gains6(K, B, M, s.task_frame, R_WF),
            self._robustness(),
            s.max_orientation_error_deg,
            realisation=s.realisation,
            integral_time_s=s.integral_time_s,
            **steps,
        )

    @property
    def six_dof(self):
        """The six-DOF law's SixDofConfig; None under the other laws."""
        return self.six_dof_config() if self.controller.law == "six-dof" else None

    def record(self) -> dict:
        """What config.json holds: the scenario document as it ran (file values with the
        overrides applied), the overrides, the source file, and the resolved values (the
        sections as loaded, with the gains they give)."""
        resolved = asdict(self)
        for key in ("document", "source", "overrides"):
            resolved.pop(key)
        resolved["faults"] = [f.as_dict() for f in self.faults]
        gains = self.controller.gains
        resolved["controller"]["gains"] = {
            "K_N_per_m": gains.K.tolist(),
            "B_N_s_per_m": gains.B.tolist(),
            "M_kg": gains.M.tolist(),
        }
        six = self.six_dof
        if six is not None:
            g = six.gains
            resolved["controller"]["six_dof"]["gains"] = {
                "K": g.K.tolist(),
                "B": g.B.tolist(),
                "M": g.M.tolist(),
                "R_WF": None if g.R_WF is None else g.R_WF.tolist(),
                "y_step_m": six.y_step_m,
                "rotation_step_W_rad": list(six.rotation_step_W_rad),
            }
        return {
            "source": self.source,
            "overrides": list(self.overrides),
            "document": self.document,
            "resolved": resolved,
        }

    def sensor_spec(self):
        """The JR3's description for this run (Table 4.1's full scales, the scenario's cycle
        and low-pass)."""
        from forcer.sensing.jr3 import JR3Spec

        return JR3Spec(cycle_us=self.sensor.cycle_us, lowpass_Hz=self.sensor.lowpass_Hz)

    def clock(self):
        """The run's rates as a validated :class:`~forcer.coordinator.clock.Clock`."""
        from forcer.coordinator.clock import Clock

        c = self.controller
        return Clock(
            self.plant.timestep_us,
            c.interrupt_us,
            c.servo_period_us,
            c.parallel_servo_periods,
            self.sensor.cycle_us,
        )

    def controller_model(self):
        """The controller's model of the arm: its parameter set (a preset name or a .toml
        file, such as an identified set) with the payload."""
        from forcer.model.parameters import parameters_path
        from forcer.model.puma560 import Puma560

        return Puma560.from_file(
            parameters_path(self.controller.parameter_set), payload=self.payload
        )

    @property
    def origin(self) -> str:
        """Where the values came from, for messages about them together: the file, and the
        ``--set`` items applied to it."""
        return self.source + (
            " with " + ", ".join(f"--set {item}" for item in self.overrides)
            if self.overrides
            else ""
        )

    @property
    def label(self) -> str:
        """The name and what was overridden, e.g. ``plate-press [controller.force_term=thesis]``."""
        return self.name + (f" [{', '.join(self.overrides)}]" if self.overrides else "")


def parse_run_config(t: TomlTable, overrides=()) -> RunConfig:
    """Validate a parsed TOML table into a RunConfig (``overrides``: the ``key=value`` items
    already applied to it, kept for the record)."""
    import copy

    return load_section(
        RunConfig, t, source=t.file, overrides=tuple(overrides), document=copy.deepcopy(t.raw)
    )


def builtin_scenarios() -> list[str]:
    """Names of the shipped run files (the chapter-5 parameter sets)."""
    from importlib import resources

    folder = resources.files("forcer.data") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_run_config(path: str | Path, overrides=(), values: dict | None = None) -> RunConfig:
    """Read a run file (or a shipped scenario by name), apply ``key.path=value`` overrides,
    then ``values`` (nested dicts of values in place of the file's, e.g. ``{"trajectory":
    {"start_q_deg": [...]}}``: what a caller computed), validate."""
    if isinstance(path, str) and path in builtin_scenarios():
        from importlib import resources

        path = Path(str(resources.files("forcer.data") / "scenarios" / f"{path}.toml"))
    elif not Path(path).exists() and not str(path).endswith(".toml"):
        raise ConfigError(
            f"no run file or scenario {str(path)!r}; scenarios: {', '.join(builtin_scenarios())}"
        )
    table = load_toml(path)
    set_by = apply_overrides(table.raw, overrides)
    _merge(table.raw, values or {})
    return parse_run_config(TomlTable(table.raw, table.file, "", set_by), overrides)


def _merge(data: dict, values: dict) -> None:
    for key, value in values.items():
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            _merge(data[key], value)
        else:
            data[key] = value
