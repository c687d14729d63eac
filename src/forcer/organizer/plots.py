"""Figures from saved results only (history.npz): the thesis's figure types.

- ``xz_path.png``: the tool's XZ path against the desired path (x0), with the true tip from all
  six joints beside the thesis's 2-DOF position (joints 1, 4, 5, 6 taken as zero);
- ``xz_time.png``: X and Z against time, with their errors;
- ``force_time.png``: F_int X and Z against time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["write_figures"]


def _load(folder: Path) -> dict:
    with np.load(folder / "history.npz") as data:
        return {k: data[k] for k in data.files}


def write_figures(folder: str | Path) -> list[Path]:
    """Write the three figures of a run folder; return their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    h = _load(folder)
    active = h["phase"] == 1
    if not active.any():
        active = np.ones_like(h["phase"], dtype=bool)
    t, x2, tip, x0, F = (h["t"][active], h["x_2dof"][active], h["tip"][active][:, [0, 2]],
                         h["x0"][active], h["F_int"][active])
    paths = []

    fig, ax = plt.subplots(figsize=(6.4, 5.6), dpi=110)
    ax.plot(x0[:, 0], x0[:, 1], "k--", linewidth=1, label="desired path x0")
    ax.plot(x2[:, 0], x2[:, 1], label="tool, 2-DOF kinematics (as the thesis logged)")
    ax.plot(tip[:, 0], tip[:, 1], alpha=0.8, label="tool tip, all six joints")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Z (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title("XZ path")
    paths.append(_save(fig, folder / "xz_path.png"))

    fig, axes = plt.subplots(2, 2, figsize=(10, 6), dpi=110, sharex=True)
    for col, (i, name) in enumerate(((0, "X"), (1, "Z"))):
        axes[0, col].plot(t, x0[:, i], "k--", linewidth=1, label="desired")
        axes[0, col].plot(t, x2[:, i], label="2-DOF")
        axes[0, col].plot(t, tip[:, i], alpha=0.8, label="six joints")
        axes[0, col].set_ylabel(f"{name} (m)")
        axes[0, col].legend(fontsize=8)
        axes[1, col].plot(t, 1000 * (x0[:, i] - x2[:, i]))
        axes[1, col].set_ylabel(f"{name} error x0 - x (mm)")
        axes[1, col].set_xlabel("time (s)")
        for ax in axes[:, col]:
            ax.grid(alpha=0.3)
    fig.suptitle("Position against time")
    paths.append(_save(fig, folder / "xz_time.png"))

    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), dpi=110, sharex=True)
    for ax, (i, name) in zip(axes, ((0, "X"), (2, "Z"))):
        ax.plot(t, F[:, i])
        ax.set_ylabel(f"F_int {name} (N)")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle("Interface force (the force the tool applies), world axes")
    paths.append(_save(fig, folder / "force_time.png"))
    return paths


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path
