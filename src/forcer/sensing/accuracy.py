"""The force-sensing accuracy experiment of thesis section 5.1 (Table 5.2), as a function.

The arm holds the tool out of contact at the four Table 5.2 poses; the only load is the tool's
sensed weight, so F_int should be zero and whatever the pipeline reports is error. Each run
calibrates afresh (ready pose, or the multi-pose least squares), then tests the four poses.

Error sources (all configurable, all in :class:`ErrorSources`):
* encoder offsets: the encoders read q_true + offset, and the arm is servoed to the commanded
  angles *as read*, so the true orientation is off by -offset;
* the sensor's own bias (removed by calibration), noise and rounding;
* bias drift: a change of bias between calibration and test;
* a wrist-angle-dependent load (a cable, say): a wrench in the sensor frame proportional to
  the wrist joints' displacement from zero.

The sensed weight is only MTS g = 3.69 N, with at most 0.74 N m of moment about the tip, so
encoder offsets of a few degrees give tenths of a newton: the thesis's 4-6 N and 1.5 N m need
another defect; :func:`defect_study` shows which, of what size.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from forcer.errors import ConfigError, ModelInputError
from forcer.model.puma560 import Puma560
from forcer.sensing.calibration import PoseReadings, default_calibration_poses_deg
from forcer.sensing.jr3 import AXES, JR3Defects, JR3Sensor, JR3Spec
from forcer.sensing.pipeline import ForcePipeline

__all__ = [
    "TABLE_5_2_POSES_DEG",
    "TABLE_5_2_THESIS",
    "AccuracyResult",
    "ErrorSources",
    "DefectStudy",
    "defect_study",
    "force_accuracy_experiment",
]

READY_POSE_DEG = (0.0, -90.0, 90.0, 0.0, 0.0, 0.0)
TABLE_5_2_POSES_DEG = np.array(
    [
        (0.0, -90.0, 90.0, 0.0, 0.0, 0.0),
        (0.0, -90.0, 0.0, 0.0, 0.0, 0.0),
        (40.0, -120.0, -15.0, -25.0, 63.0, 75.0),
        (40.0, -120.0, -15.0, 0.0, 63.0, 0.0),
    ]
)
# Table 5.2, F_int errors (N, N m): [case][run] -> Fx, Fy, Fz, Mx, My, Mz
TABLE_5_2_THESIS = np.array(
    [
        [[0.054, -0.054, 0.0, -0.018, -0.018, -0.01], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]],
        [
            [-0.326, 0.326, 0.760, -0.029, -1.200, 0.113],
            [-0.222, 0.979, 0.271, -0.022, -1.030, 0.359],
        ],
        [
            [-0.170, 3.817, -4.760, 0.767, 1.150, 1.545],
            [-0.688, 3.505, -5.752, 0.814, 1.539, 1.364],
        ],
        [
            [0.215, 0.174, 0.689, -0.720, -0.865, 0.097],
            [0.620, 0.120, 0.122, -0.579, -0.753, 0.180],
        ],
    ]
)


def _vector(values, shape=(6,)) -> np.ndarray:
    array = np.array(values, dtype=float)
    if array.shape != shape:
        raise ModelInputError(f"expected shape {shape}, got {array.shape}")
    return array


@dataclass(frozen=True)
class ErrorSources:
    """What is wrong in the accuracy experiment.

    Attributes:
        encoder_offsets_deg: per joint, reading minus truth (default +2 deg on joint 4 and
            -2 deg on joint 6, the joints the thesis blamed).
        sensor_bias: the sensor's bias at calibration (N, N m); calibration removes it.
        noise_std_counts: sensor noise per axis, in counts (default 1).
        bias_drift: bias change between calibration and test (N, N m).
        wrist_load_per_rad: (6, 3) wrench in the sensor frame per rad of (q4, q5, q6).
        samples_per_reading: samples averaged per calibration or test reading.
    """

    encoder_offsets_deg: np.ndarray = field(
        default_factory=lambda: _vector([0, 0, 0, 2.0, 0, -2.0])
    )
    sensor_bias: np.ndarray = field(
        default_factory=lambda: _vector([1.5, -2.0, 3.0, 0.1, -0.15, 0.05])
    )
    noise_std_counts: np.ndarray = field(default_factory=lambda: np.ones(6))
    bias_drift: np.ndarray = field(default_factory=lambda: np.zeros(6))
    wrist_load_per_rad: np.ndarray = field(default_factory=lambda: np.zeros((6, 3)))
    samples_per_reading: int = 100

    def __post_init__(self) -> None:
        for name in ("encoder_offsets_deg", "sensor_bias", "noise_std_counts", "bias_drift"):
            object.__setattr__(self, name, _vector(getattr(self, name)))
        object.__setattr__(self, "wrist_load_per_rad", _vector(self.wrist_load_per_rad, (6, 3)))


@dataclass(frozen=True)
class AccuracyResult:
    """Table 5.2 as Forcer measures it.

    Attributes:
        errors: (4 cases, runs, 6) F_int errors (N, N m).
        noise_level: (6,) what noise and rounding alone can give (4 standard deviations).
        calibration: "ready-pose" or "multi-pose".
        estimated_offsets_deg: (runs, 3) joints 4-6 offsets found (multi-pose), else zeros.
        sources: the error sources used.
    """

    errors: np.ndarray
    noise_level: np.ndarray
    calibration: str
    estimated_offsets_deg: np.ndarray
    sources: ErrorSources

    def max_abs(self) -> tuple[float, float]:
        """Largest |force| (N) and |moment| (N m) error over every case and run."""
        return (
            float(np.max(np.abs(self.errors[..., :3]))),
            float(np.max(np.abs(self.errors[..., 3:]))),
        )

    def table(self) -> str:
        """The table in the thesis's layout, Forcer's value and the thesis's side by side."""
        head = "case  pose (deg)                    run " + " ".join(f"{a:>15s}" for a in AXES)
        lines = [f"F_int error, {self.calibration} calibration (Forcer / thesis), N and N m", head]
        for case, pose in enumerate(TABLE_5_2_POSES_DEG):
            for run in range(self.errors.shape[1]):
                label = (
                    f"{case + 1:<5d} {str(tuple(int(v) for v in pose)):29s}"
                    if run == 0
                    else " " * 36
                )
                thesis = TABLE_5_2_THESIS[case, run] if run < 2 else np.full(6, np.nan)
                cells = " ".join(
                    f"{f:+7.3f}/{t:+7.3f}" for f, t in zip(self.errors[case, run], thesis)
                )
                lines.append(f"{label}{run + 1:>3d}  {cells}")
        lines.append(
            "noise level (4 sd): "
            + ", ".join(f"{a} {v:.3f}" for a, v in zip(AXES, self.noise_level))
        )
        return "\n".join(lines)


def _true_wrench(
    arm: Puma560, pipeline: ForcePipeline, q_true: np.ndarray, sources: ErrorSources
) -> np.ndarray:
    """F_So_S out of contact: the sensed weight at the true orientation, plus the wrist load."""
    p = arm.payload
    assert p is not None  # ForcePipeline.thesis refused an arm without a payload
    R_WS = arm.fkine(q_true)[:3, :3]
    weight_S = R_WS.T @ np.array([0.0, 0.0, -p.sensed_mass_kg * arm.gravity_m_s2])
    cg_So_S = np.array([0.0, 0.0, pipeline.sensor_to_tip_m - p.sensed_cg_from_tip_m])
    wrench = np.concatenate([weight_S, np.cross(cg_So_S, weight_S)])
    return wrench + sources.wrist_load_per_rad @ q_true[3:]


def _reading(sensor, arm, pipeline, q_commanded, sources) -> np.ndarray:
    q_true = q_commanded - np.deg2rad(sources.encoder_offsets_deg)
    wrench = _true_wrench(arm, pipeline, q_true, sources)
    return np.array([sensor.convert(wrench)[0] for _ in range(sources.samples_per_reading)])


def force_accuracy_experiment(
    arm: Puma560 | None = None,
    sources: ErrorSources | None = None,
    calibration: str = "ready-pose",
    runs: int = 2,
    seed: int = 0,
) -> AccuracyResult:
    """Run Table 5.2: ``runs`` calibrations, each followed by the four test poses.

    Args:
        arm: the arm (with its payload); default the thesis arm.
        sources: the error sources; default encoder offsets only (plus sensor bias and noise).
        calibration: "ready-pose" (eq. 3.61-3.65) or "multi-pose" (least squares over 24 poses
            with encoder-offset estimation).
        runs: calibrations (the thesis made 2).
        seed: seeds the sensor noise.
    """
    if calibration not in ("ready-pose", "multi-pose"):
        raise ConfigError(f"calibration must be 'ready-pose' or 'multi-pose', got {calibration!r}")
    arm = arm if arm is not None else Puma560.from_preset("thesis")
    sources = sources if sources is not None else ErrorSources()
    spec = JR3Spec()
    rng = np.random.default_rng(seed)
    errors = np.zeros((len(TABLE_5_2_POSES_DEG), runs, 6))
    offsets_found = np.zeros((runs, 3))
    for run in range(runs):
        pipeline = ForcePipeline.thesis(arm)
        sensor = JR3Sensor(
            spec,
            JR3Defects(
                bias=sources.sensor_bias, noise_std=sources.noise_std_counts * spec.count_size
            ),
            seed=int(rng.integers(2**63)),
        )
        if calibration == "ready-pose":
            q = np.deg2rad(READY_POSE_DEG)
            pipeline.calibrate_ready_pose(_reading(sensor, arm, pipeline, q, sources))
        else:
            poses = [
                PoseReadings(np.deg2rad(q), _reading(sensor, arm, pipeline, np.deg2rad(q), sources))
                for q in default_calibration_poses_deg()
            ]
            result = pipeline.calibrate_multi_pose(poses, estimate_offsets=True)
            offsets_found[run] = result.offsets_deg
        sensor.defects = replace(sensor.defects, bias=sources.sensor_bias + sources.bias_drift)
        for case, pose in enumerate(TABLE_5_2_POSES_DEG):
            q = np.deg2rad(pose)
            counts = _reading(sensor, arm, pipeline, q, sources).mean(axis=0)
            errors[case, run] = pipeline.interface_force(counts, q)
    return AccuracyResult(
        errors, _noise_level(spec, sources, arm), calibration, offsets_found, sources
    )


def _noise_level(spec: JR3Spec, sources: ErrorSources, arm: Puma560) -> np.ndarray:
    """4 standard deviations of an F_int error made by noise and rounding alone: one averaged
    reading at calibration and one at test, moments shifted by LTS, in any orientation."""
    se = spec.mean_reading_std(
        sources.noise_std_counts * spec.count_size, sources.samples_per_reading
    )
    assert arm.payload is not None  # ForcePipeline.thesis refused an arm without a payload
    lts = arm.payload.sensor_to_tip_m
    force = np.max(se[:3])
    moment = np.max(np.sqrt(se[3:] ** 2 + (lts * force) ** 2))
    return 4.0 * np.sqrt(2.0) * np.array([force] * 3 + [moment] * 3)


@dataclass(frozen=True)
class DefectStudy:
    """Largest |force| (N) and |moment| (N m) error per Table 5.2 case, per error source.

    Attributes:
        rows: error-source label -> (4, 2) array of (force, moment) maxima per case; the
            last row is the thesis's Table 5.2.
    """

    rows: dict

    def table(self) -> str:
        lines = [
            "largest |F| (N) / |M| (N m) error per Table 5.2 case, ready-pose calibration",
            f"{'error source':52s}" + "".join(f"{'case ' + str(c + 1):>14s}" for c in range(4)),
        ]
        for label, cases in self.rows.items():
            lines.append(f"{label:52s}" + "".join(f"{f:8.2f}/{m:<5.2f}" for f, m in cases))
        return "\n".join(lines)


def _maxima(errors: np.ndarray) -> np.ndarray:
    return np.array([[np.max(np.abs(e[:, :3])), np.max(np.abs(e[:, 3:]))] for e in errors])


def defect_study(arm: Puma560 | None = None, seed: int = 0) -> DefectStudy:
    """Which defect, of what size, gives the thesis's case-3 magnitudes (ready-pose
    calibration, as the thesis did)."""
    arm = arm if arm is not None else Puma560.from_preset("thesis")
    none = ErrorSources(encoder_offsets_deg=np.zeros(6))
    # Sizes chosen so case 3 shows about the thesis's 3.7 N (Fy), 5.3 N (Fz), 1.5 N m (Mz).
    cable = np.zeros((6, 3))
    cable[1, 2], cable[2, 2], cable[5, 2] = 2.8, 4.0, -1.1  # per rad of joint 6
    studies = {
        "noise and rounding only": none,
        "encoder offsets +2 deg (j4), -2 deg (j6)": ErrorSources(),
        "bias drift 3.7 N (Fy), -5.3 N (Fz), 1.5 N m (Mz)": replace(
            none, bias_drift=_vector([0, 3.7, -5.3, 0, 0, 1.5])
        ),
        "wrist load 2.8, 4.0 N and 1.1 N m per rad of q6": replace(none, wrist_load_per_rad=cable),
    }
    rows = {
        label: _maxima(
            force_accuracy_experiment(arm, sources, "ready-pose", runs=2, seed=seed).errors
        )
        for label, sources in studies.items()
    }
    rows["thesis Table 5.2"] = _maxima(TABLE_5_2_THESIS)
    return DefectStudy(rows)
