"""The closed-loop statics check of a saved contact run: at every slow sample in contact,
the measured F_int against the prediction of :func:`forcer.control.design.quasi_static_force`
from the logged x0, x and q, with the controller's model of the arm as it ran (its parameter
set and payload). The 2-DOF statics: they apply under the 2-DOF laws on a frictionless plant
(friction holds the arm where the statics say it moves). Reads the run through
:mod:`forcer.organizer.results` only."""

from __future__ import annotations

import numpy as np

from forcer.control.design import quasi_static_force
from forcer.organizer.criteria import STATICS_AGREEMENT
from forcer.organizer.results import Check, LoadedRun, impedance_rows

__all__ = ["STATICS_AGREEMENT", "statics_check", "statics_design_check"]

STATIC_TERMS = ("hogan", "thesis", "passive")


def statics_check(
    run: LoadedRun,
    min_force_N: float = 3.0,
    max_joint_speed_rad_s: float = 0.05,
    max_samples: int = 400,
) -> dict | None:
    """Median relative error of the quasi-static prediction of F_int along Z.

    Args:
        run: a loaded closed-loop run (config.json and a history).
        min_force_N: a sample is in contact when |F_int z| exceeds this.
        max_joint_speed_rad_s: and slow when |(qd2, qd3)| is below this.
        max_samples: at most this many samples are compared (evenly spread).

    Returns:
        {"force_term", "samples", "median_relative_error"}; None if the run has no history,
        no 2-DOF statics (the six-dof law, a plant with friction, a force term without
        statics), or fewer than 10 slow samples in contact.
    """
    if run.history is None or run.record is None:
        return None
    config = run.config()
    if (
        config.controller.force_term not in STATIC_TERMS
        or config.controller.law == "six-dof"
        or config.plant.friction != "none"
    ):
        return None
    planar = config.controller_model().planar()
    h, impedance = run.history, impedance_rows(run.history)
    if impedance is None:
        return None
    F, x, x0, q, qd = (h.array(k, impedance) for k in ("F_int", "x_2dof", "x0", "q", "qd"))
    slow = (np.abs(F[:, 2]) > min_force_N) & (
        np.linalg.norm(qd[:, 1:3], axis=1) < max_joint_speed_rad_s
    )
    rows = np.nonzero(slow)[0]
    if len(rows) < 10:
        return None
    errors = []
    for k in rows[:: int(np.ceil(len(rows) / max_samples))]:
        gains = config.controller.gains
        predicted = quasi_static_force(
            config.controller.force_term,
            planar.cartesian_inertia(q[k, 1:3]),
            gains.M,
            gains.K,
            x0[k] - x[k],
        )[1]
        errors.append(abs(F[k, 2] - predicted) / max(abs(predicted), 1e-9))
    return {
        "force_term": config.controller.force_term,
        "samples": len(errors),
        "median_relative_error": float(np.median(errors)),
    }


def statics_design_check(run: LoadedRun) -> Check | None:
    """:func:`statics_check` as a design check, held to :data:`STATICS_AGREEMENT` for its
    force term; None where it does not apply."""
    check = statics_check(run)
    if check is None:
        return None
    tolerance = STATICS_AGREEMENT[check["force_term"]]
    passed = check["median_relative_error"] < tolerance
    return Check(
        "contact statics",
        f"the {check['force_term']} law's closed-loop statics "
        f"against F_int z at {check['samples']} slow samples in contact: median "
        f"|difference| {100 * check['median_relative_error']:.1f} %",
        f"median below {100 * tolerance:g} %",
        passed,
        "the contact forces follow the law's statics"
        if passed
        else "the contact forces depart from the law's statics",
    )
