"""Named experiments that are more than one scenario run: ``force-accuracy`` (Table 5.2),
``timing`` (Table 5.3 on this machine) and ``sample-time`` (compliance-active at 14 and 7 ms
with the JR3's 10 ms, and at 1 ms with a 1 ms sensor). Each writes summary.json and a
Markdown table into its folder; single scenarios run through ``forcer run NAME`` directly."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["EXPERIMENTS", "run_experiment"]


def _force_accuracy(out: Path, overrides) -> dict:
    from forcer.sensing.accuracy import defect_study, force_accuracy_experiment

    ready = force_accuracy_experiment(calibration="ready-pose")
    multi = force_accuracy_experiment(calibration="multi-pose")
    study = defect_study()
    (out / "table.md").write_text("```\n" + "\n\n".join([ready.table(), multi.table(),
                                                         study.table()]) + "\n```\n")
    return {
        "name": "force-accuracy",
        "ready_pose_max_force_error_N": ready.max_abs()[0],
        "ready_pose_max_moment_error_Nm": ready.max_abs()[1],
        "multi_pose_max_force_error_N": multi.max_abs()[0],
        "multi_pose_max_moment_error_Nm": multi.max_abs()[1],
        "multi_pose_offsets_found_deg": multi.estimated_offsets_deg.tolist(),
        "noise_level_N_Nm": ready.noise_level.tolist(),
        "defect_study_max_force_moment_per_case": {k: v.tolist() for k, v in study.rows.items()},
    }


def _timing(out: Path, overrides) -> dict:
    from forcer.organizer.timing import measure_servo_timing, timing_table

    result = measure_servo_timing()
    (out / "table.md").write_text(timing_table(result) + "\n")
    return {"name": "timing", **result}


def _sample_time(out: Path, overrides) -> dict:
    from forcer.organizer.runner import run
    from forcer.organizer.scenario import load_run_config

    # the same path speed at every servo period: a set point lasts (N + 1) Ts = 20 x 14 ms
    cases = {
        "14ms": ["controller.interrupt_us=7000", "controller.servo_period_us=14000",
                 "sensor.cycle_us=10000", "trajectory.interpolations=19"],
        "7ms": ["controller.interrupt_us=7000", "controller.servo_period_us=7000",
                "sensor.cycle_us=10000", "trajectory.interpolations=39"],
        "1ms": ["controller.interrupt_us=1000", "controller.servo_period_us=1000",
                "sensor.cycle_us=1000", "trajectory.interpolations=279"],
    }
    summary = {"name": "sample-time", "cases": {}}
    rows = ["| servo | sensor | F_int Z peak N | F_int Z ripple in contact N | stopped |",
            "|---|---|---|---|---|"]
    for label, case in cases.items():
        result = run(load_run_config("compliance-active", [*case, *overrides]), out / label)
        F = result.history.array("F_int")
        sd = _ripple(F[:, 2], round(0.1 / (result.config.servo_period_us * 1e-6)))
        summary["cases"][label] = {"summary": result.summary, "Fz_ripple_in_contact_N": sd}
        rows.append(f"| {label} | {result.config.sensor_cycle_us / 1000:g} ms | "
                    f"{np.abs(F[:, 2]).max():.1f} | {sd:.2f} | {result.stop_reason or 'no'} |")
    (out / "table.md").write_text("\n".join(rows) + "\n")
    return summary


def _ripple(force: np.ndarray, window: int) -> float:
    """Standard deviation, over the samples in contact, of the force minus its moving average
    over ``window`` samples (0.1 s): the chatter, without the slow force profile."""
    window = max(1, window)
    smooth = np.convolve(force, np.ones(window) / window, mode="same")
    contact = np.abs(smooth) > 0.5
    return float((force - smooth)[contact].std()) if contact.any() else 0.0


EXPERIMENTS = {
    "force-accuracy": (_force_accuracy, "thesis Table 5.2: force-sensing accuracy, ready-pose and "
                                        "multi-pose calibration, and which defect explains it"),
    "timing": (_timing, "thesis Table 5.3 on this machine: the servo cycle piece by piece"),
    "sample-time": (_sample_time, "compliance-active at a 14 and a 7 ms servo (10 ms JR3) and at "
                                  "1 ms with a 1 ms sensor"),
}


def run_experiment(name: str, out_dir: str | Path, overrides=()) -> dict:
    """Run a named experiment into ``out_dir``; return (and write) its summary."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = EXPERIMENTS[name][0](out, list(overrides))
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    return summary
