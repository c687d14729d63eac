"""``sample-time``: compliance-active at a 14 and a 7 ms servo with the JR3's 10 ms, at 1 ms
with a 1 ms sensor, and the six-DOF law at 1 ms: the force ripple on the plate of each (the
thesis's recommendation of a shorter sample time, chapter 6). Registered in
:mod:`forcer.organizer.registry`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from forcer.organizer.registry import NOT, PARTLY, REPRODUCED, Verdict
from forcer.organizer.runner import write_experiment
from forcer.organizer.tables import Table

__all__ = [
    "SAMPLE_TIME_CASES",
    "sample_time",
    "sample_time_configs",
    "sample_time_headline",
    "sample_time_verdict",
]


# the same path speed at every servo period: a set point lasts (N + 1) Ts = 20 x 14 ms
SAMPLE_TIME_CASES = {
    "14ms": (
        "controller.interrupt_us=7000",
        "controller.servo_period_us=14000",
        "sensor.cycle_us=10000",
        "trajectory.interpolations=19",
    ),
    "7ms": (
        "controller.interrupt_us=7000",
        "controller.servo_period_us=7000",
        "sensor.cycle_us=10000",
        "trajectory.interpolations=39",
    ),
    "1ms": (
        "controller.interrupt_us=1000",
        "controller.servo_period_us=1000",
        "sensor.cycle_us=1000",
        "trajectory.interpolations=279",
    ),
    # the six-DOF law at 1 ms, the same gains (x, y, z take K, B, M; rotation the defaults:
    # K_rot 20 N m/rad, M_rot 0.5 kg m^2, critical). compliance-active's start pose has
    # q5 = 0, the wrist singularity, and the law holds the start orientation round the circle,
    # so the tool must stay off the forearm's axis all the way: this pose tilts it 20 deg out
    # of the arm's plane (q4 157 deg, q5 60 deg; 40 deg from vertical in the plane), with the
    # tip at the circle's top (-0.934, 0.288, 0.019) m. The forearm stays in the plane, so q5
    # cannot come near 0 (forcer run sample-time prints |q5| over the impedance phase: 30.5 to
    # 55.5 deg).
    "1ms six-dof": (
        "controller.interrupt_us=1000",
        "controller.servo_period_us=1000",
        "sensor.cycle_us=1000",
        "trajectory.interpolations=279",
        "controller.law=six-dof",
        "trajectory.start_q_deg=[0, -130.384, 43.165, 156.631, 59.574, 0]",
    ),
}


def sample_time_configs(overrides) -> dict:
    """The three runs' configs (ConfigError for overrides they refuse)."""
    from forcer.organizer.scenario import load_run_config

    return {
        label: load_run_config("compliance-active", [*case, *overrides])
        for label, case in SAMPLE_TIME_CASES.items()
    }


def sample_time(out: Path, overrides, progress=None) -> dict:
    """compliance-active at three servo periods under the 2-DOF law and at 1 ms under the
    six-DOF law; the force ripple on the plate of each. Each case's folder keeps its config,
    summary and figures, not its history (66 s at 1 ms is 25 MB; config.json reruns it)."""
    from forcer.organizer.plots import write_figures
    from forcer.organizer.results import drop_history, impedance_rows, load_run
    from forcer.organizer.runner import run, simulated_length_s

    summary: dict[str, Any] = {"name": "sample-time", "cases": {}}
    table = Table(
        "Force ripple on the plate against the servo period (compliance-active)",
        [
            "case",
            "law",
            "servo",
            "sensor",
            "F_int Z peak (N)",
            "F_int Z ripple in contact (N)",
            "q5 least / largest (deg)",
            "stopped",
        ],
    )
    configs = sample_time_configs(overrides)
    total_s = sum(simulated_length_s(c) for c in configs.values())
    done_s = 0.0
    for label, config in configs.items():
        report = None if progress is None else (lambda t, base=done_s: progress(base + t, total_s))
        result = run(config, out / label, progress=report)
        done_s += result.summary["simulated_s"]
        write_figures(load_run(out / label))
        F = result.history.array("F_int")
        sd = _ripple(F[:, 2], config.clock().servo_cycles(0.1))
        summary["cases"][label] = {"summary": result.summary, "Fz_ripple_in_contact_N": sd}
        rows = impedance_rows(result.history)
        if rows is None:  # stopped before impedance control: no wrist to show
            q5_text = "never reached impedance control"
            summary["cases"][label].update(q5_abs_min_deg=None, stopped=result.stop_reason)
        else:
            q5 = np.degrees(np.abs(result.history.array("q", rows)[:, 4]))
            q5_text = f"{q5.min():.1f} / {q5.max():.1f}"
            summary["cases"][label].update(
                q5_abs_min_deg=float(q5.min()), stopped=result.stop_reason
            )
        drop_history(out / label)
        table.add(
            label,
            config.controller.law,
            f"{config.controller.servo_period_us / 1000:g} ms",
            f"{config.sensor.cycle_us / 1000:g} ms",
            float(np.abs(F[:, 2]).max()),
            round(sd, 2),
            q5_text,
            result.stop_reason or "no",
        )
        if result.stop is not None and result.stop.kind == "interrupted":
            return write_experiment(out, summary, [table], stop=result.stop)
    if progress is not None:
        progress(done_s, done_s)  # all of it (the plan counted the calibration's cycles)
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
        return Verdict(
            PARTLY,
            "not every servo period ran: ripple "
            + ", ".join(f"{k} {v:.2f} N" for k, v in ripple.items()),
        )
    falls = ripple["1ms"] < ripple["14ms"]
    text = (
        f"the force ripple on the plate is {ripple['14ms']:.2f} N at 14 ms and "
        f"{ripple['1ms']:.2f} N at 1 ms with a 1 ms sensor (2-DOF law)"
    )
    six = run.summary["cases"].get("1ms six-dof")
    if six is not None:
        stop = six["stopped"]
        text += f"; the six-DOF law at 1 ms: {six['Fz_ripple_in_contact_N']:.2f} N" + (
            f", stopped: {stop}" if stop else ", no stop"
        )
    return Verdict(REPRODUCED if falls else NOT, text)


def sample_time_headline(run, others) -> str:
    ripple = {k: v["Fz_ripple_in_contact_N"] for k, v in run.summary["cases"].items()}
    return "force ripple " + ", ".join(
        f"{ripple[k]:.2f} N at {k[:-2]} ms" for k in ("14ms", "1ms") if k in ripple
    )
