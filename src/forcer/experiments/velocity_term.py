"""``velocity-term``: the linear test with and without the commanded-velocity term, at two
speeds, on the stiction plant and a frictionless one (the thesis's first recommendation,
section 6.2). Registered in :mod:`forcer.organizer.registry`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from forcer.organizer.registry import NOT, PARTLY, REPRODUCED, Verdict
from forcer.organizer.runner import write_experiment
from forcer.organizer.tables import Table

__all__ = [
    "VELOCITY_TERM_CASES",
    "VELOCITY_TERM_PLANTS",
    "velocity_term",
    "velocity_term_headline",
    "velocity_term_verdict",
]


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
                configs[speed, plant, term] = load_run_config(
                    scenario,
                    [*plant_overrides, f"controller.velocity_term={str(term).lower()}", *overrides],
                )
    total_s = sum(simulated_length_s(c) for c in configs.values())
    table = Table(
        "The linear test with and without the commanded-velocity term (section 6.2)",
        [
            "speed",
            "plant",
            "velocity term",
            "X RMS (mm)",
            "Z RMS (mm)",
            "Z largest (mm)",
            "lag B v / K (mm)",
            "stopped",
        ],
    )
    summary: dict[str, Any] = {"name": "velocity-term", "cases": []}
    done_s = 0.0
    for i, ((speed, plant, term), config) in enumerate(configs.items()):
        folder = out / f"run-{i}"
        report = None if progress is None else (lambda t, base=done_s: progress(base + t, total_s))
        result = run(config, folder, progress=report)
        done_s += result.summary["simulated_s"]
        s = result.summary
        speed_m_s = _path_speed_m_s(config)
        lag_mm = 1000 * config.controller.gains.B[1] * speed_m_s / config.controller.gains.K[1]
        case = {
            "speed": speed,
            "plant": plant,
            "velocity_term": term,
            "folder": folder.name,
            "tracking_x_rms_m": s.get("tracking_x_rms_m"),
            "tracking_z_rms_m": s.get("tracking_z_rms_m"),
            "tracking_z_max_m": s.get("tracking_z_max_m"),
            "lag_m": lag_mm / 1000,
            "stop": result.stop_reason,
        }
        summary["cases"].append(case)
        # a run stopped before impedance control has no tracking: "-" in its cells
        table.add(
            speed,
            plant,
            "with" if term else "without",
            *(
                "-" if case[key] is None else round(1000 * case[key], 2)
                for key in ("tracking_x_rms_m", "tracking_z_rms_m", "tracking_z_max_m")
            ),
            round(lag_mm, 2),
            result.stop_reason or "no",
        )
        if result.stop is not None and result.stop.kind == "interrupted":
            return write_experiment(out, summary, [table], stop=result.stop)
    if progress is not None:
        progress(done_s, done_s)  # all of it (the plan counted the calibration's cycles)
    table.notes.append(
        "lag B v / K: the steady error of the law without the term at the path's "
        "speed v (eq. 3.9 at constant velocity); the runs are in run-0 .. run-7"
    )
    return write_experiment(out, summary, [table])


def _path_speed_m_s(config) -> float:
    """The linear test's set-point speed: its length over the set points' time."""
    from forcer.control.trajectory import LINEAR_Z_END_M, LINEAR_Z_START_M

    tr = config.trajectory
    seconds = (tr.set_points - 1) * (tr.interpolations + 1) * config.clock().servo_period_s
    return abs(LINEAR_Z_START_M - LINEAR_Z_END_M) / seconds


def velocity_term_verdict(run, others) -> Verdict:
    cases = run.summary["cases"]
    free = {(c["speed"], c["velocity_term"]): c for c in cases if c["plant"].startswith("friction")}
    if len(free) < 4:
        return Verdict(PARTLY, "not every case ran")
    removed = {
        speed: 1 - (free[speed, True]["tracking_z_rms_m"] / free[speed, False]["tracking_z_rms_m"])
        for speed in VELOCITY_TERM_CASES
    }
    ok = all(r > 0.9 for r in removed.values())
    return Verdict(
        REPRODUCED if ok else NOT,
        "on the frictionless plant the term removes "
        + " and ".join(f"{100 * r:.0f} % of the Z RMS error at {s}" for s, r in removed.items())
        + "; on the stiction plant friction sets the error",
    )


def velocity_term_headline(run, others) -> str:
    free = {
        (c["speed"], c["velocity_term"]): c["tracking_z_rms_m"]
        for c in run.summary["cases"]
        if c["plant"].startswith("friction")
    }
    removed = [
        f"{100 * (1 - free[s, True] / free[s, False]):.0f} %"
        for s in VELOCITY_TERM_CASES
        if (s, True) in free and (s, False) in free
    ]
    return (
        (
            "removes " + " / ".join(removed) + " of the Z RMS error (4 / 19 interpolations, "
            "frictionless)"
        )
        if removed
        else "not every case ran"
    )
