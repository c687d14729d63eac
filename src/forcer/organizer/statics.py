"""The closed-loop statics check of a saved contact run: at every slow sample in contact,
the measured F_int against the prediction of :func:`forcer.control.design.quasi_static_force`
from the logged x0, x and q. Reads saved results only."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from forcer.control.design import quasi_static_force
from forcer.model.puma560 import Puma560

__all__ = ["statics_check"]


def statics_check(folder: str | Path, min_force_N: float = 3.0,
                  max_joint_speed_rad_s: float = 0.05) -> dict | None:
    """Median relative error of the quasi-static prediction along Z, and how many samples were
    compared; None if the run had no slow contact or no statics for its force term."""
    folder = Path(folder)
    summary = json.loads((folder / "summary.json").read_text())
    controller = summary.get("controller", {})
    term = controller.get("force_term")
    if term not in ("hogan", "thesis", "passive"):
        return None
    planar = Puma560.from_preset(controller["parameter_set"]).planar()
    with np.load(folder / "history.npz") as h:
        F, x, x0, q, qd, phase = (h[k] for k in ("F_int", "x_2dof", "x0", "q", "qd", "phase"))
    slow = ((phase == 1) & (np.abs(F[:, 2]) > min_force_N)
            & (np.linalg.norm(qd[:, 1:3], axis=1) < max_joint_speed_rad_s))
    rows = np.nonzero(slow)[0]
    if len(rows) < 10:
        return None
    errors = []
    for k in rows[:: max(1, len(rows) // 400)]:
        predicted = quasi_static_force(term, planar.cartesian_inertia(q[k, 1:3]),
                                       controller["M_kg"], controller["K_N_per_m"],
                                       x0[k] - x[k])[1]
        errors.append(abs(F[k, 2] - predicted) / max(abs(predicted), 1e-9))
    return {"force_term": term, "samples": len(errors),
            "median_relative_error": float(np.median(errors))}
