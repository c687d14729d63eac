"""``force-accuracy``: thesis Table 5.2, force-sensing accuracy after ready-pose and multi-pose
calibration, and which defect explains the thesis's errors (:mod:`forcer.sensing.accuracy`).
Registered in :mod:`forcer.organizer.registry`; writes summary.json (``"kind":
"experiment"``) and its tables (tables.json) into its folder, and has a verdict and a headline
over the loaded result.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from forcer.organizer.registry import PARTLY, Verdict
from forcer.organizer.runner import write_experiment
from forcer.organizer.tables import Table

__all__ = ["force_accuracy", "force_accuracy_headline", "force_accuracy_verdict"]


def _accuracy_table(result) -> Table:
    from forcer.sensing.accuracy import TABLE_5_2_POSES_DEG, TABLE_5_2_THESIS
    from forcer.sensing.jr3 import AXES

    table = Table(
        f"F_int error after {result.calibration} calibration: Forcer / thesis (N, N m)",
        ["case", "pose (deg)", "run", *AXES],
    )
    for case, pose in enumerate(TABLE_5_2_POSES_DEG):
        for run in range(result.errors.shape[1]):
            thesis = TABLE_5_2_THESIS[case, run] if run < 2 else np.full(6, np.nan)
            table.add(
                case + 1,
                str(tuple(int(v) for v in pose)),
                run + 1,
                *(f"{f:+.3f} / {t:+.3f}" for f, t in zip(result.errors[case, run], thesis)),
            )
    table.notes.append(
        "noise level (4 sd): " + ", ".join(f"{a} {v:.3f}" for a, v in zip(AXES, result.noise_level))
    )
    return table


def force_accuracy(out: Path, overrides, progress=None) -> dict:
    """Table 5.2 after ready-pose and after multi-pose calibration, and the defect study
    (``progress(done, total)`` is told the steps done of 3)."""
    from forcer.sensing.accuracy import defect_study, force_accuracy_experiment

    step = progress or (lambda done, total: None)
    ready = force_accuracy_experiment(calibration="ready-pose")
    step(1, 3)
    multi = force_accuracy_experiment(calibration="multi-pose")
    step(2, 3)
    study = defect_study()
    step(3, 3)
    cases = [f"case {c + 1}" for c in range(4)]
    study_table = Table(
        "Largest |F| (N) / |M| (N m) error per Table 5.2 case, ready-pose "
        "calibration, by error source",
        ["error source", *cases],
    )
    for label, rows in study.rows.items():
        study_table.add(label, *(f"{f:.2f} / {m:.2f}" for f, m in rows))
    multi_table = _accuracy_table(multi)
    multi_table.notes.append(
        "encoder corrections found (deg, joints 4-6), per run: "
        + "; ".join(np.array2string(o, precision=3) for o in multi.estimated_offsets_deg)
    )
    summary = {
        "name": "force-accuracy",
        "ready_pose_max_force_error_N": ready.max_abs()[0],
        "ready_pose_max_moment_error_Nm": ready.max_abs()[1],
        "multi_pose_max_force_error_N": multi.max_abs()[0],
        "multi_pose_max_moment_error_Nm": multi.max_abs()[1],
        "multi_pose_offsets_found_deg": multi.estimated_offsets_deg.tolist(),
        "noise_level_N_Nm": ready.noise_level.tolist(),
        "defect_study_max_force_moment_per_case": {k: v.tolist() for k, v in study.rows.items()},
    }
    return write_experiment(out, summary, [_accuracy_table(ready), multi_table, study_table])


def force_accuracy_verdict(run, others) -> Verdict:
    s = run.summary
    return Verdict(
        PARTLY,
        f"encoder offsets alone give at most "
        f"{s['ready_pose_max_force_error_N']:.2f} N, not the thesis's 4-6 N, "
        "which a wrist-angle-dependent load reproduces; multi-pose "
        "calibration brings every case to "
        f"{s['multi_pose_max_force_error_N']:.3f} N",
    )


def force_accuracy_headline(run, others) -> str:
    s = run.summary
    return (
        f"{s['ready_pose_max_force_error_N']:.2f} N from encoder offsets; "
        f"{s['multi_pose_max_force_error_N']:.3f} N after multi-pose calibration"
    )
