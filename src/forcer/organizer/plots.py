"""Figures of saved runs, read through :mod:`forcer.organizer.results` only: the thesis's
three figure types of a closed-loop run, and the plate-press group figure.

- ``xz_path.png``: the tool's XZ path against the desired path (x0), with the true tip from all
  six joints beside the thesis's 2-DOF position (joints 1, 4, 5, 6 taken as zero); in a contact
  scene the surface is drawn across the plotted X range;
- ``xz_time.png``: X and Z against time, with their errors x0 - x;
- ``force_time.png``: F_int X and Z against time, with the deadband (if any) drawn as +-band;
- ``plate-press-comparison.png`` (:func:`press_comparison_figure`): the press on the plate
  against time for several runs, each beside its predicted steady force.

Every title names the run (:func:`~forcer.organizer.registry.run_heading`: its experiment and
what sets it apart, in words) and says when it was interrupted, stopped or its history is
truncated. Lines against time start at the start of impedance control (the test; a run of the
thesis's sequence calibrates and moves first) and say where that was in the run. Long
histories are thinned before plotting, at most :data:`MAX_POINTS` points per line: lines
against time keep each bucket's minimum and maximum (an envelope, so spikes survive), the XZ
path takes every n-th sample (a path has no envelope).
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from forcer.organizer.results import LoadedRun, contact_surface, impedance_rows, load_run

__all__ = [
    "MAX_POINTS",
    "draw_figures",
    "draw_histogram",
    "draw_press_comparison",
    "envelope",
    "press_comparison_figure",
    "status_note",
    "surface_label",
    "write_figures",
    "write_histogram",
]

MAX_POINTS = 20_000
PRESS_FIGURE = "plate-press-comparison.png"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS):
    """``(t, y)`` thinned to at most ``max_points`` points: each bucket of samples becomes
    its minimum and its maximum, both at the bucket's first time. Short lines are returned
    as they are."""
    n = len(y)
    if n <= max_points:
        return t, y
    size = int(np.ceil(2 * n / max_points))
    starts = np.arange(0, n, size)
    low, high = np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts)
    return np.repeat(t[starts], 2), np.column_stack([low, high]).ravel()


def _stride(n: int, max_points: int = MAX_POINTS) -> slice:
    return slice(None, None, max(1, int(np.ceil(n / max_points))))


def status_note(run: LoadedRun) -> str:
    """ "" for a run that ran to the end, else "(interrupted)", "(history truncated)" or
    "(safety stop)"."""
    if run.truncated:
        return " (history truncated)"
    if run.interrupted:
        return " (interrupted)"
    return " (safety stop)" if run.stop is not None else ""


def _title(run: LoadedRun, what: str) -> str:
    from forcer.organizer.registry import run_heading

    return textwrap.fill(f"{run_heading(run)}: {what}{status_note(run)}", 80)


def _test_time(t: np.ndarray) -> tuple[np.ndarray, str]:
    """Times from the start of impedance control, and the axis label that says so (with where
    that was in the run, when it was not its start)."""
    start = float(t[0]) if len(t) else 0.0
    label = "time in impedance control (s)"
    return t - start, label + (f", from t = {start:.2f} s of the run" if start > 0 else "")


def _deadband(run: LoadedRun):
    """The force deadband (N, N m) the run's controller used, or None."""
    if run.summary is not None:
        band = run.summary.get("controller", {}).get("deadband")
    else:
        band = run.config().controller.deadband
    return tuple(band) if band and any(b > 0 for b in band) else None


def _impedance_rows(run: LoadedRun) -> slice:
    """The impedance-control rows; all rows if the run never got there."""
    return impedance_rows(run.history) or slice(None)


def draw_figures(run: LoadedRun) -> dict:
    """The three figures of a closed-loop run, drawn, not saved.

    Args:
        run: a loaded run with a history.

    Returns:
        {file name: matplotlib Figure}; empty if the run has no history rows.
    """
    plt = _pyplot()
    if run.history is None or run.history.rows == 0:
        return {}
    rows = _impedance_rows(run)
    h = run.history
    t, time_label = _test_time(h.array("t", rows))
    x0 = h.array("x0", rows)
    x2 = h.array("x_2dof", rows)
    tip = h.array("tip", rows)[:, [0, 2]]
    F = h.array("F_int", rows)[:, [0, 2]]
    units = h.units("F_int")
    surface = contact_surface(run.config()) if run.record is not None else None
    figures = {}

    fig, ax = plt.subplots(figsize=(6.4, 5.6), dpi=110)
    step = _stride(len(t))
    ax.plot(x0[step, 0], x0[step, 1], "k--", linewidth=1, label="desired path x0")
    ax.plot(x2[step, 0], x2[step, 1], label="tool, 2-DOF kinematics (as the thesis logged)")
    ax.plot(tip[step, 0], tip[step, 1], alpha=0.8, label="tool tip, all six joints")
    if surface is not None:
        _draw_surface(
            ax,
            surface,
            [min(a[:, 0].min() for a in (x0, x2, tip)), max(a[:, 0].max() for a in (x0, x2, tip))],
        )
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Z (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(_title(run, "XZ path"), fontsize=9)
    figures["xz_path.png"] = fig

    fig, axes = plt.subplots(2, 2, figsize=(10, 6), dpi=110, sharex=True)
    for col, (i, name) in enumerate(((0, "X"), (1, "Z"))):
        axes[0, col].plot(*envelope(t, x0[:, i]), "k--", linewidth=1, label="desired x0")
        axes[0, col].plot(*envelope(t, x2[:, i]), label="2-DOF")
        axes[0, col].plot(*envelope(t, tip[:, i]), alpha=0.8, label="six joints")
        if surface is not None and name == "Z" and surface[0][2] == 1.0:
            axes[0, col].axhline(
                surface[1], color="tab:brown", linewidth=1.5, zorder=1, label="contact surface"
            )
        axes[0, col].set_ylabel(f"{name} (m)")
        axes[0, col].legend(fontsize=8)
        axes[1, col].plot(*envelope(t, 1000 * (x0[:, i] - x2[:, i])))
        axes[1, col].set_ylabel(f"{name} error x0 - x (mm)")
        axes[1, col].set_xlabel(time_label)
        for ax in axes[:, col]:
            ax.grid(alpha=0.3)
    fig.suptitle(_title(run, "position against time"), fontsize=10)
    figures["xz_time.png"] = fig

    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), dpi=110, sharex=True)
    band = _deadband(run)
    zero = not np.any(F)
    for ax, (i, column, name) in zip(axes, ((0, 0, "X"), (2, 1, "Z"))):
        ax.plot(*envelope(t, F[:, column]), label=f"F_int {name}")
        if band is not None and band[0] > 0:
            for sign in (1, -1):
                ax.axhline(
                    sign * band[0],
                    color="grey",
                    linestyle=":",
                    linewidth=1,
                    label=f"deadband ±{band[0]:g} N" if sign == 1 else None,
                )
            ax.legend(fontsize=8, loc="upper right")
        ax.set_ylabel(f"F_int {name} ({units[i]})")
        ax.grid(alpha=0.3)
        if zero:
            ax.text(
                0.5,
                0.75,
                _zero_text(band),
                transform=ax.transAxes,
                ha="center",
                va="center",
                fontsize=10,
                color="tab:red",
                bbox={"facecolor": "white", "edgecolor": "tab:red"},
            )
    axes[-1].set_xlabel(time_label)
    what = "interface force (the force the tool applies), world axes"
    if band is not None:
        what += f"; deadband ±{band[0]:g} N" + (f", ±{band[1]:g} N m" if band[1] else "")
    fig.suptitle(_title(run, what), fontsize=10)
    figures["force_time.png"] = fig
    return figures


def _zero_text(band) -> str:
    if band is not None:
        return f"the ±{band[0]:g} N deadband zeroed every sample"
    return "F_int was zero in every sample"


def _draw_surface(ax, surface, x_range) -> None:
    """The surface n . p = height as a line across ``x_range`` (low, high) of the XZ plane,
    widened to at least 6 cm."""
    normal, height = surface
    if abs(normal[2]) < 1e-9:
        return
    low, high = x_range
    half = max(0.6 * (high - low), 0.03)
    x = np.array([-half, half]) + 0.5 * (low + high)
    z = (height - normal[0] * x) / normal[2]
    ax.plot(x, z, color="tab:brown", linewidth=2, zorder=1, label=surface_label(surface))


def surface_label(surface) -> str:
    """How figures and captions name a surface, e.g. "contact surface, z = -0.839 m"."""
    normal, height = surface
    if tuple(normal) == (0.0, 0.0, 1.0):
        return f"contact surface, z = {height:.3f} m"
    return f"contact surface, n . p = {height:.3f} m (n = {np.round(normal, 3).tolist()})"


def write_figures(run: LoadedRun | str | Path) -> list[Path]:
    """Draw the three figures of a run and save them into its folder.

    Args:
        run: a loaded run, or a run folder (loaded with :func:`load_run`).

    Returns:
        the paths written (none for a run without history rows).
    """
    if not isinstance(run, LoadedRun):
        run = load_run(run)
    return [_save(fig, run.folder / name) for name, fig in draw_figures(run).items()]


def _run_label(run: LoadedRun) -> str:
    """A press line's label: what sets the run apart in words (its force term)."""
    from forcer.organizer.registry import run_words

    return (run_words(run) or run.name) + status_note(run)


def draw_press_comparison(runs: list[LoadedRun]):
    """The press on the plate (-F_int . n, positive when the tool pushes) against time, one
    line per run, each with a dashed line at its predicted steady force.

    Returns:
        the matplotlib Figure, or None if no run has a history.
    """
    plt = _pyplot()
    runs = [r for r in runs if r.history is not None and r.history.rows]
    if not runs:
        return None
    fig, ax = plt.subplots(figsize=(8, 4.8), dpi=110)
    for index, run in enumerate(runs):
        color = f"C{index % 10}"
        history = run.history
        assert history is not None  # the runs without one were left out
        rows = _impedance_rows(run)
        t, _ = _test_time(history.array("t", rows))
        surface = contact_surface(run.config()) if run.record is not None else None
        normal = surface[0] if surface is not None else np.array([0.0, 0.0, 1.0])
        press = -(history.array("F_int", rows)[:, :3] @ normal)
        predicted = ((run.summary or {}).get("contact") or {}).get("predicted_normal_force_N")
        label = _run_label(run) + ("" if predicted is None else f"; predicted {predicted:.2f} N")
        ax.plot(*envelope(t, press), color=color, label=label)
        if predicted is not None:
            ax.axhline(predicted, color=color, linestyle="--", linewidth=1)
    ax.set_xlabel("time in impedance control (s)")
    ax.set_ylabel("press on the plate, -F_int z (N)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(
        "plate-press: the press on the plate under each run's force term "
        "(dashed: predicted steady force)",
        fontsize=9,
    )
    return fig


def press_comparison_figure(runs: list[LoadedRun], out_dir: Path) -> list[Path]:
    """The plate-press group figure (the registry's ``figures`` hook).

    Args:
        runs: loaded plate-press runs.
        out_dir: where to write ``plate-press-comparison.png`` (made if missing).

    Returns:
        the path written, in a list (empty if no run has a history).
    """
    fig = draw_press_comparison(runs)
    if fig is None:
        return []
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [_save(fig, out / PRESS_FIGURE)]


def draw_histogram(values, label: str, title: str):
    """The distribution of ``values`` (a sweep's trials) as a histogram, its y axis counting
    whole trials; drawn, not saved."""
    from matplotlib.ticker import MaxNLocator

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.5))
    values = np.asarray(values, dtype=float)
    spread = values.max() - values.min() if len(values) else 0.0
    # values (nearly) all alike get one bar: finer bins than the floats can tell apart fail
    bins = min(20, max(5, len(values) // 3)) if spread > 1e-9 * max(1.0, abs(values).max()) else 1
    ax.hist(values, bins=bins, color="#4477aa")
    ax.set_xlabel(label)
    ax.set_ylabel("trials")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_title(title)
    return fig


def write_histogram(values, label: str, title: str, path: Path) -> Path:
    """:func:`draw_histogram`, saved as a PNG."""
    return _save(draw_histogram(values, label, title), path)


def _save(fig, path: Path) -> Path:
    """Save and close; Agg renders long lines in chunks (dense envelopes otherwise take
    seconds and ~100 MB each)."""
    plt = _pyplot()
    fig.tight_layout()
    with plt.rc_context({"agg.path.chunksize": 2000}):
        fig.savefig(path)
    plt.close(fig)
    return path
