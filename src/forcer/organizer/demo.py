"""``forcer demo``: the thesis's central question in one minute. The same press on a stiff
plate under Hogan's impedance law and under the force term the thesis printed, side by side,
with a figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from forcer.model.puma560 import Puma560
from forcer.organizer.runner import run
from forcer.organizer.scenario import load_run_config

__all__ = ["run_demo"]

CASES = (("hogan", "Hogan +(J^T - IJM)"), ("thesis", "thesis's printed -(J^T + IJM)"),
         ("passive", "passive (force terms removed)"))


def run_demo(out_dir: str | Path = "out/demo", echo=print) -> Path:
    """Run the plate press with each force term; write results and ``plate-press.png``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    base = load_run_config("plate-press")
    K, d = float(base.gains.K[1]), 0.05
    M = float(base.gains.M[1])
    lam = Puma560.from_preset("thesis").planar().cartesian_inertia(
        np.deg2rad(base.start_q_deg)[1:3])[1, 1]
    expected = {"hogan": K * d, "thesis": K * d / (1 + 2 * M / lam), "passive": None}
    results = {}
    for term, label in CASES:
        echo(f"  running the plate press with {label} ...", flush=True)
        config = load_run_config("plate-press", [f"controller.force_term={term}"])
        result = run(config, out / term)
        results[term] = result
        F = -result.history.array("F_int")[-1000:, 2].mean()
        target = f" (expected {expected[term]:.2f} N)" if expected[term] is not None else ""
        stop = f", stopped: {result.stop_reason}" if result.stop_reason else ""
        echo(f"    steady press {F:6.2f} N{target}{stop}")
    figure = _plot(results, out / "plate-press.png", K * d)
    echo(f"  figure: {figure}")
    return figure


def _plot(results: dict, path: Path, kd: float) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    for term, label in CASES:
        h = results[term].history
        ax.plot(h.array("t"), -h.array("F_int")[:, 2], label=label)
    ax.axhline(kd, color="k", linestyle="--", linewidth=0.8, label="K d (designed)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("press on the plate, -F_int z (N)")
    ax.set_title("Virtual trajectory 5 cm below a stiff plate, K = 300 N/m, 1 ms servo")
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
