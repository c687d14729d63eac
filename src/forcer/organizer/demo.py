"""``forcer demo``: the main job for a new user. It runs the sign proof (the plate press under
Hogan's, the thesis's printed and the passive law), the compliance pair of section 5.4 (with
Hogan's law and with the printed term), the tracking tests of chapter 5, the force-accuracy
and timing experiments and the sample-time study, then writes the report into ./forcer-demo/.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from forcer.control.design import quasi_static_force
from forcer.model.puma560 import Puma560
from forcer.organizer.experiments import run_experiment
from forcer.organizer.plots import write_figures
from forcer.organizer.report import write_report
from forcer.organizer.runner import run
from forcer.organizer.scenario import load_run_config

__all__ = ["run_demo"]

PRESS_CASES = (("hogan", "Hogan +(J^T - IJM)"), ("thesis", "thesis's printed -(J^T + IJM)"),
               ("passive", "passive (force terms removed)"))


def _runs(quick: bool):
    """(folder name, scenario, overrides) of every scenario run in the demo."""
    short = ["duration_s=1.0"] if quick else []
    runs = [(f"plate-press-{term}", "plate-press", [f"controller.force_term={term}", *short])
            for term, _ in PRESS_CASES]
    runs += [("compliance-active", "compliance-active", short),
             ("compliance-active-thesis-law", "compliance-active",
              ["controller.force_term=thesis", *short]),
             ("compliance-passive", "compliance-passive", short)]
    runs += [(name, name, short) for name in ("linear", "circular", "stationary")]
    return runs


def run_demo(out_dir: str | Path = "forcer-demo", quick: bool = False, echo=print) -> Path:
    """Run everything into ``out_dir`` and return the report's path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    folders = []
    runs = _runs(quick)
    experiments = ["force-accuracy"] + ([] if quick else ["timing", "sample-time"])
    total = len(runs) + len(experiments)
    for i, (folder, scenario, overrides) in enumerate(runs, start=1):
        echo(f"[{i}/{total}] {folder} ...", flush=True)
        result = run(load_run_config(scenario, overrides), out / folder)
        write_figures(out / folder)
        if not folder.startswith("plate-press-"):      # the three presses get one section
            folders.append(out / folder)
        line = f"      {result.summary['simulated_s']:.1f} s simulated"
        if result.stop_reason:
            line += f", stopped: {result.stop_reason}"
        echo(line)
    for j, name in enumerate(experiments, start=len(runs) + 1):
        echo(f"[{j}/{total}] {name} ...", flush=True)
        run_experiment(name, out / name)
        folders.append(out / name)
    _press_figure(out, out / "plate-press.png")
    folders.insert(0, _press_folder(out))
    html_path, md_path = write_report(folders, out)
    echo(f"done in {time.perf_counter() - start:.0f} s: {html_path} and {md_path}")
    return html_path


def _press_folder(out: Path) -> Path:
    """A folder holding the side-by-side press figure and its summary, for the report."""
    import json

    folder = out / "plate-press"
    folder.mkdir(exist_ok=True)
    summaries = {term: json.loads((out / f"plate-press-{term}" / "summary.json").read_text())
                 for term, _ in PRESS_CASES}
    config = load_run_config("plate-press")
    model = Puma560.from_preset(config.controller_set)
    Lam = model.planar().cartesian_inertia(np.deg2rad(config.start_q_deg)[1:3])
    error = np.array([0.0, config.target_xz_m[1] - config.scene_params["height_m"]])  # -d
    lines = ["| force term | steady press, last second (N) | closed-loop statics (N) |",
             "|---|---|---|"]
    formula = {"hogan": "K d", "thesis": "K d / (1 + 2 M / Lambda)",
               "passive": "Lambda M^-1 K d"}
    for term, label in PRESS_CASES:
        with np.load(out / f"plate-press-{term}" / "history.npz") as h:
            steady = float(-h["F_int"][-1000:, 2].mean())
        predicted = -quasi_static_force(term, Lam, config.gains.M, config.gains.K, error)[1]
        lines.append(f"| {label} | {steady:.2f} | {formula[term]} = {predicted:.2f} |")
    (folder / "table.md").write_text("\n".join(lines) + "\n")
    (folder / "summary.json").write_text(json.dumps({"name": "plate-press",
                                                     **summaries["hogan"]}, indent=2))
    (out / "plate-press.png").replace(folder / "plate-press.png")
    return folder


def _press_figure(out: Path, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    for term, label in PRESS_CASES:
        with np.load(out / f"plate-press-{term}" / "history.npz") as h:
            ax.plot(h["t"], -h["F_int"][:, 2], label=label)
    config = load_run_config("plate-press")
    kd = config.gains.K[1] * (config.scene_params["height_m"] - config.target_xz_m[1])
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
