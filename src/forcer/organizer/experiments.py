"""The experiments that are more than one closed-loop run: ``force-accuracy`` (Table 5.2),
``timing`` (Table 5.3 on this machine) and ``sample-time`` (compliance-active at 14 and 7 ms
with the JR3's 10 ms, and at 1 ms with a 1 ms sensor). Each is registered in
:mod:`forcer.organizer.registry`; each writes summary.json (``"kind": "experiment"``) and its
tables as data (tables.json) into its folder, and has a verdict over the loaded result.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from forcer.coordinator.history import write_json_atomic
from forcer.organizer.registry import NOT, PARTLY, REPRODUCED, Verdict
from forcer.organizer.tables import Table

__all__ = ["force_accuracy", "force_accuracy_headline", "force_accuracy_verdict", "sample_time",
           "sample_time_configs", "sample_time_headline", "sample_time_verdict", "timing",
           "timing_headline", "timing_verdict", "velocity_term_headline", "write_experiment"]


def write_experiment(out: Path, summary: dict, tables: list[Table], stop=None) -> dict:
    """Save an experiment's summary and tables (atomically); ``stop``: the
    :class:`~forcer.coordinator.sequence.Stop` that cut it short, if one did."""
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "tables.json", [t.as_dict() for t in tables])
    write_json_atomic(out / "summary.json", {"kind": "experiment", **summary,
                                             "stop": None if stop is None else stop.as_dict()})
    return summary


# -- force-accuracy ---------------------------------------------------------------------------
def _accuracy_table(result) -> Table:
    from forcer.sensing.accuracy import TABLE_5_2_POSES_DEG, TABLE_5_2_THESIS
    from forcer.sensing.jr3 import AXES

    table = Table(f"F_int error after {result.calibration} calibration: Forcer / thesis "
                  "(N, N m)", ["case", "pose (deg)", "run", *AXES])
    for case, pose in enumerate(TABLE_5_2_POSES_DEG):
        for run in range(result.errors.shape[1]):
            thesis = TABLE_5_2_THESIS[case, run] if run < 2 else np.full(6, np.nan)
            table.add(case + 1, str(tuple(int(v) for v in pose)), run + 1,
                      *(f"{f:+.3f} / {t:+.3f}" for f, t in zip(result.errors[case, run], thesis)))
    table.notes.append("noise level (4 sd): " + ", ".join(
        f"{a} {v:.3f}" for a, v in zip(AXES, result.noise_level)))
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
    study_table = Table("Largest |F| (N) / |M| (N m) error per Table 5.2 case, ready-pose "
                        "calibration, by error source", ["error source", *cases])
    for label, rows in study.rows.items():
        study_table.add(label, *(f"{f:.2f} / {m:.2f}" for f, m in rows))
    multi_table = _accuracy_table(multi)
    multi_table.notes.append("encoder corrections found (deg, joints 4-6), per run: " + "; ".join(
        np.array2string(o, precision=3) for o in multi.estimated_offsets_deg))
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
    return Verdict(PARTLY, f"encoder offsets alone give at most "
                           f"{s['ready_pose_max_force_error_N']:.2f} N, not the thesis's 4-6 N, "
                           "which a wrist-angle-dependent load reproduces; multi-pose "
                           "calibration brings every case to "
                           f"{s['multi_pose_max_force_error_N']:.3f} N")


def force_accuracy_headline(run, others) -> str:
    s = run.summary
    return (f"{s['ready_pose_max_force_error_N']:.2f} N from encoder offsets; "
            f"{s['multi_pose_max_force_error_N']:.3f} N after multi-pose calibration")


# -- timing -------------------------------------------------------------------------------------
TIMING_REPEATS = 3      # medians of 3 timings of >= 0.2 s each (benchmarks/servo.py takes 7)


def timing(out: Path, overrides, progress=None) -> dict:
    """Table 5.3 on this machine."""
    from forcer.organizer.timing import TABLE_5_3_MS, measure_servo_timing, speed_up_text

    result = measure_servo_timing(repeats=TIMING_REPEATS, progress=progress)
    table = Table("The servo cycle beside Table 5.3 (PDP-11/73)",
                  ["Table 5.3 row", "thesis ms", "Forcer us", "speed-up"])
    for row in ("basic law", "interpolation", "force calculations", "overhead", "total"):
        table.add(row, TABLE_5_3_MS[row], result["rows_us"][row],
                  speed_up_text(result["speed_up"][row]))
    table.notes.append(
        f"coefficient update (Parallel processor) {result['coefficient_update_us']:.1f} us; "
        f"full law (eq. 3.20) {result['full_law_us']:.1f} us; one bare mj_step of the "
        f"plate-press scene {result['mj_step_us']:.1f} us, so a servo cycle costs "
        f"{result['rows_us']['total'] / result['mj_step_us']:.1f} steps")
    return write_experiment(out, {"name": "timing", **result}, [table])


def timing_verdict(run, others) -> Verdict:
    from forcer.organizer.timing import speed_up_text

    total = run.summary["rows_us"]["total"]
    return Verdict(REPRODUCED, f"a servo cycle takes {total:.0f} us here, a speed-up of "
                               f"{speed_up_text(9850 / total)} over the PDP-11/73's 9.85 ms")


def timing_headline(run, others) -> str:
    from forcer.organizer.timing import speed_up_text

    total = run.summary["rows_us"]["total"]
    return f"{total:.0f} us per cycle ({speed_up_text(9850 / total)})"


# -- sample-time --------------------------------------------------------------------------------
# the same path speed at every servo period: a set point lasts (N + 1) Ts = 20 x 14 ms
SAMPLE_TIME_CASES = {
    "14ms": ("controller.interrupt_us=7000", "controller.servo_period_us=14000",
             "sensor.cycle_us=10000", "trajectory.interpolations=19"),
    "7ms": ("controller.interrupt_us=7000", "controller.servo_period_us=7000",
            "sensor.cycle_us=10000", "trajectory.interpolations=39"),
    "1ms": ("controller.interrupt_us=1000", "controller.servo_period_us=1000",
            "sensor.cycle_us=1000", "trajectory.interpolations=279"),
    # the six-DOF law at 1 ms, the same gains (x, y, z take K, B, M; rotation the defaults:
    # K_rot 20 N m/rad, M_rot 0.5 kg m^2, critical). compliance-active's start pose has
    # q5 = 0, the wrist singularity, and the law holds the start orientation round the circle,
    # so the tool must stay off the forearm's axis all the way: this pose tilts it 20 deg out
    # of the arm's plane (q4 157 deg, q5 60 deg; 40 deg from vertical in the plane), with the
    # tip at the circle's top (-0.934, 0.288, 0.019) m. The forearm stays in the plane, so q5
    # cannot come near 0 (forcer run sample-time prints |q5| over the impedance phase: 30.5 to
    # 55.5 deg).
    "1ms six-dof": ("controller.interrupt_us=1000", "controller.servo_period_us=1000",
                    "sensor.cycle_us=1000", "trajectory.interpolations=279",
                    "controller.law=six-dof",
                    "trajectory.start_q_deg=[0, -130.384, 43.165, 156.631, 59.574, 0]"),
}


def sample_time_configs(overrides) -> dict:
    """The three runs' configs (ConfigError for overrides they refuse)."""
    from forcer.organizer.scenario import load_run_config

    return {label: load_run_config("compliance-active", [*case, *overrides])
            for label, case in SAMPLE_TIME_CASES.items()}


def sample_time(out: Path, overrides, progress=None) -> dict:
    """compliance-active at three servo periods under the 2-DOF law and at 1 ms under the
    six-DOF law; the force ripple on the plate of each. Each case's folder keeps its config,
    summary and figures, not its history (66 s at 1 ms is 25 MB; config.json reruns it)."""
    from forcer.organizer.plots import write_figures
    from forcer.organizer.results import drop_history, impedance_rows, load_run
    from forcer.organizer.runner import run, simulated_length_s

    summary = {"name": "sample-time", "cases": {}}
    table = Table("Force ripple on the plate against the servo period (compliance-active)",
                  ["case", "law", "servo", "sensor", "F_int Z peak (N)",
                   "F_int Z ripple in contact (N)", "q5 least / largest (deg)", "stopped"])
    configs = sample_time_configs(overrides)
    total_s = sum(simulated_length_s(c) for c in configs.values())
    done_s = 0.0
    for label, config in configs.items():
        report = (None if progress is None
                  else (lambda t, base=done_s: progress(base + t, total_s)))
        result = run(config, out / label, progress=report)
        done_s += result.summary["simulated_s"]
        write_figures(load_run(out / label))
        F = result.history.array("F_int")
        sd = _ripple(F[:, 2], config.clock().servo_cycles(0.1))
        summary["cases"][label] = {"summary": result.summary, "Fz_ripple_in_contact_N": sd}
        q5 = np.degrees(np.abs(result.history.array("q", impedance_rows(result.history))[:, 4]))
        summary["cases"][label].update(q5_abs_min_deg=float(q5.min()),
                                       stopped=result.stop_reason)
        drop_history(out / label)
        table.add(label, config.law, f"{config.servo_period_us / 1000:g} ms",
                  f"{config.sensor_cycle_us / 1000:g} ms", float(np.abs(F[:, 2]).max()),
                  round(sd, 2), f"{q5.min():.1f} / {q5.max():.1f}", result.stop_reason or "no")
        if result.stop is not None and result.stop.kind == "interrupted":
            return write_experiment(out, summary, [table], stop=result.stop)
    if progress is not None:
        progress(done_s, done_s)        # all of it (the plan counted the calibration's cycles)
    return write_experiment(out, summary, [table])


def _ripple(force: np.ndarray, window: int) -> float:
    """Standard deviation, over the samples in contact, of the force minus its moving average
    over ``window`` samples (0.1 s): the chatter, without the slow force profile."""
    window = max(1, window)
    smooth = np.convolve(force, np.ones(window) / window, mode="same")
    contact = np.abs(smooth) > 0.5
    return float((force - smooth)[contact].std()) if contact.any() else 0.0


def sample_time_verdict(run, others) -> Verdict:
    ripple = {k: v["Fz_ripple_in_contact_N"] for k, v in run.summary["cases"].items()}
    if "14ms" not in ripple or "1ms" not in ripple:
        return Verdict(PARTLY, "not every servo period ran: ripple " + ", ".join(
            f"{k} {v:.2f} N" for k, v in ripple.items()))
    falls = ripple["1ms"] < ripple["14ms"]
    text = (f"the force ripple on the plate is {ripple['14ms']:.2f} N at 14 ms and "
            f"{ripple['1ms']:.2f} N at 1 ms with a 1 ms sensor (2-DOF law)")
    six = run.summary["cases"].get("1ms six-dof")
    if six is not None:
        stop = six["stopped"]
        text += (f"; the six-DOF law at 1 ms: {six['Fz_ripple_in_contact_N']:.2f} N"
                 + (f", stopped: {stop}" if stop else ", no stop"))
    return Verdict(REPRODUCED if falls else NOT, text)


def sample_time_headline(run, others) -> str:
    ripple = {k: v["Fz_ripple_in_contact_N"] for k, v in run.summary["cases"].items()}
    return "force ripple " + ", ".join(f"{ripple[k]:.2f} N at {k[:-2]} ms" for k in ("14ms", "1ms")
                                       if k in ripple)


# -- velocity-term ------------------------------------------------------------------------------
# the linear test at 4 interpolations (Table 5.7's gains) and at 19 (Table 5.5's), with and
# without the commanded-velocity term, on the stiction plant and on a frictionless one whose
# set the controller's model matches (so what remains is the law's own lag, B v / K)
VELOCITY_TERM_CASES = {
    "4 interpolations": "velocity-effects",
    "19 interpolations": "linear",
}
VELOCITY_TERM_PLANTS = {
    "corke-1994, stiction": (),
    "frictionless, model = plant": ("plant.friction=none", "controller.parameter_set=corke-1994"),
}


def velocity_term(out: Path, overrides, progress=None) -> dict:
    """Section 6.2's first recommendation, measured: the linear test with and without the
    commanded-velocity term IJM B v0, at two speeds, on two plants."""
    from forcer.organizer.runner import run, simulated_length_s
    from forcer.organizer.scenario import load_run_config

    configs = {}
    for speed, scenario in VELOCITY_TERM_CASES.items():
        for plant, plant_overrides in VELOCITY_TERM_PLANTS.items():
            for term in (False, True):
                configs[speed, plant, term] = load_run_config(scenario, [
                    *plant_overrides, f"controller.velocity_term={str(term).lower()}",
                    *overrides])
    total_s = sum(simulated_length_s(c) for c in configs.values())
    table = Table("The linear test with and without the commanded-velocity term (section 6.2)",
                  ["speed", "plant", "velocity term", "X RMS (mm)", "Z RMS (mm)",
                   "Z largest (mm)", "lag B v / K (mm)", "stopped"])
    summary, done_s = {"name": "velocity-term", "cases": []}, 0.0
    for i, ((speed, plant, term), config) in enumerate(configs.items()):
        folder = out / f"run-{i}"
        report = (None if progress is None
                  else (lambda t, base=done_s: progress(base + t, total_s)))
        result = run(config, folder, progress=report)
        done_s += result.summary["simulated_s"]
        s = result.summary
        speed_m_s = _path_speed_m_s(config)
        lag_mm = 1000 * config.gains.B[1] * speed_m_s / config.gains.K[1]
        case = {"speed": speed, "plant": plant, "velocity_term": term, "folder": folder.name,
                "tracking_x_rms_m": s.get("tracking_x_rms_m"),
                "tracking_z_rms_m": s.get("tracking_z_rms_m"),
                "tracking_z_max_m": s.get("tracking_z_max_m"), "lag_m": lag_mm / 1000,
                "stop": result.stop_reason}
        summary["cases"].append(case)
        table.add(speed, plant, "with" if term else "without",
                  round(1000 * case["tracking_x_rms_m"], 2),
                  round(1000 * case["tracking_z_rms_m"], 2),
                  round(1000 * case["tracking_z_max_m"], 2), round(lag_mm, 2),
                  result.stop_reason or "no")
        if result.stop is not None and result.stop.kind == "interrupted":
            return write_experiment(out, summary, [table], stop=result.stop)
    if progress is not None:
        progress(done_s, done_s)        # all of it (the plan counted the calibration's cycles)
    table.notes.append("lag B v / K: the steady error of the law without the term at the path's "
                       "speed v (eq. 3.9 at constant velocity); the runs are in run-0 .. run-7")
    return write_experiment(out, summary, [table])


def _path_speed_m_s(config) -> float:
    """The linear test's set-point speed: its length over the set points' time."""
    from forcer.control.trajectory import LINEAR_Z_END_M, LINEAR_Z_START_M

    seconds = (config.set_points - 1) * (config.interpolations + 1) * config.clock().servo_period_s
    return abs(LINEAR_Z_START_M - LINEAR_Z_END_M) / seconds


def velocity_term_verdict(run, others) -> Verdict:
    cases = run.summary["cases"]
    free = {(c["speed"], c["velocity_term"]): c for c in cases if c["plant"].startswith("friction")}
    if len(free) < 4:
        return Verdict(PARTLY, "not every case ran")
    removed = {speed: 1 - free[speed, True]["tracking_z_rms_m"] / free[speed, False]["tracking_z_rms_m"]
               for speed in VELOCITY_TERM_CASES}
    ok = all(r > 0.9 for r in removed.values())
    return Verdict(REPRODUCED if ok else NOT,
                   "on the frictionless plant the term removes " + " and ".join(
                       f"{100 * r:.0f} % of the Z RMS error at {s}" for s, r in removed.items())
                   + "; on the stiction plant friction sets the error")


def velocity_term_headline(run, others) -> str:
    free = {(c["speed"], c["velocity_term"]): c["tracking_z_rms_m"] for c in run.summary["cases"]
            if c["plant"].startswith("friction")}
    removed = [f"{100 * (1 - free[s, True] / free[s, False]):.0f} %" for s in VELOCITY_TERM_CASES
               if (s, True) in free and (s, False) in free]
    return ("removes " + " / ".join(removed) + " of the Z RMS error (4 / 19 interpolations, "
            "frictionless)") if removed else "not every case ran"
