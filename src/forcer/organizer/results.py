"""Saved runs, loaded: the one way plots, statics, the report, the demo and the tests read a run.

A run folder holds (see docs/results.md):

- ``config.json``: the scenario as it ran (the file's values with the overrides applied), the
  overrides, the source file and the resolved values;
- ``history.json`` + ``history.f64``: the streamed history (written as the run goes; a run
  killed without warning leaves it readable up to the last flush, and :class:`RunHistory` says
  it is truncated); ``history.csv`` and ``history.npz``: the same, written at the end;
- ``events.json``: stops and other events; ``summary.json``: the metrics (written at the end,
  also after a safety stop or an interruption); ``fault_report.json`` after a safety stop:
  the last servo cycles of every stage and the last sensor packets (docs/reliability.md);
- ``tables.json`` (experiments): tables as data, rendered by the report; ``*.png`` figures.

The summary's headline quantities for contact runs (``summary["contact"]``) are over the last
second of impedance control: the contact-normal force, mean and standard deviation, *positive
when the tool pushes on the surface* (minus F_int along the surface's outward normal), beside
the closed-form prediction of the law that ran
(:func:`forcer.control.design.quasi_static_force` from the logged x0 - x and the arm's
Cartesian inertia there; under the six-dof law
:func:`forcer.control.impedance6.quasi_static_wrench` from the logged pose error and the
six-DOF Cartesian inertia) and their relative difference. Under the six-dof law with a flat
tool face, also the moment part (``summary["contact"]["moment"]``: the moment on the surface
beside K_rot times the orientation error with the tool's end held flat on it); under Hogan's
six-dof term, the sampled force loop on the contact (``summary["contact"]["force_loop"]``).
Under the six-dof law the tool's (x, z) is the six-joint one, x0 minus the logged pose error,
not the 2-DOF ``x_2dof``.

The summary computes the closed forms for every contact run; :func:`comparison_applies` says
where each means something (a static press; a flat tool face held tilted on the surface; a
free-space step), :func:`comparison_tolerance` what it is held to, and :func:`design_checks`
gives each check that applies with its criterion and verdict, as the command line prints
them and the report shows them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from forcer.coordinator.history import HISTORY_FORMAT, read_columns, row_range
from forcer.errors import ChannelError, ForcerError
from forcer.organizer.criteria import FLAT_TILT_MIN_DEG, TOLERANCES

__all__ = [
    "COMPARISONS",
    "Check",
    "LoadedRun",
    "ResultsError",
    "RunHistory",
    "comparison_applies",
    "comparison_tolerance",
    "contact_surface",
    "design_checks",
    "drop_history",
    "force_loop_check",
    "impedance_rows",
    "load_run",
    "sampled_design_check",
    "step_response",
    "summarize",
    "STEADY_WINDOW_S",
]

STEADY_WINDOW_S = 1.0  # "steady": the last second of impedance control
_CONTACT_N = 0.5  # |F| above this counts as contact


class ResultsError(ForcerError):
    """A folder is not a readable run (missing or malformed files)."""


class RunHistory:
    """A saved history, read from its stream (``history.f64``) in chunks, channel by channel
    (memory: what is asked for, whatever the run's length).

    ``truncated`` is True when the run never closed its history (killed): the rows are those
    flushed before the kill.
    """

    def __init__(self, folder: Path) -> None:
        header_path = folder / "history.json"
        try:
            header = json.loads(header_path.read_text())
        except (OSError, ValueError) as exc:
            raise ResultsError(f"{folder}: no readable history.json ({exc})") from None
        if header.get("format") != HISTORY_FORMAT:
            raise ResultsError(
                f"{header_path}: format {header.get('format')!r}, expected {HISTORY_FORMAT!r}"
            )
        self.folder = folder
        self.width = int(header["width"])
        self.complete = bool(header["complete"])
        self.channels = {c["name"]: c for c in header["channels"]}
        self._slices = {}
        start = 0
        for c in header["channels"]:
            self._slices[c["name"]] = slice(start, start + len(c["units"]))
            start += len(c["units"])
        self._stream = folder / "history.f64"
        size = self._stream.stat().st_size if self._stream.exists() else 0
        rows = size // (8 * self.width)
        if self.complete and header.get("rows") is not None:
            rows = min(rows, int(header["rows"]))
        self.rows = rows

    @property
    def truncated(self) -> bool:
        return not self.complete

    def units(self, name: str) -> list[str]:
        return list(self._channel(name)["units"])

    def _channel(self, name: str) -> dict:
        if name not in self.channels:
            raise ChannelError(f"no channel {name!r}; channels: {', '.join(self.channels)}")
        return self.channels[name]

    def array(self, name: str, rows: slice = slice(None)) -> np.ndarray:
        """One channel; 1-D for a scalar channel. ``rows``: a slice of rows, e.g.
        ``slice(-1000, None)`` for the last 1000 or ``slice(None, None, 10)`` for every
        tenth (plots of long runs)."""
        self._channel(name)
        data = read_columns(
            self._stream, self.width, self._slices[name], row_range(rows, self.rows)
        )
        return data[:, 0] if data.shape[1] == 1 else data


@dataclass
class LoadedRun:
    """One run folder, read.

    Attributes:
        folder: where it is.
        name: the scenario or experiment name.
        kind: "scenario" (a closed-loop run with a history) or "experiment".
        record: config.json (None for experiments that have none).
        summary: summary.json, or None if the run never wrote it (killed).
        history: the history (None for experiments without one).
        events: events.json.
        tables: tables.json (experiments), a list of table dicts.
        figures: the PNG figures in the folder, and GIF animations (a refuel run's video).
        fault_report: fault_report.json (after a safety stop), else None.
    """

    folder: Path
    name: str
    kind: str
    record: dict | None
    summary: dict | None
    history: RunHistory | None
    events: list = field(default_factory=list)
    tables: list = field(default_factory=list)
    figures: list = field(default_factory=list)
    fault_report: dict | None = None

    @property
    def overrides(self) -> list[str]:
        return list((self.record or {}).get("overrides", []))

    @property
    def label(self) -> str:
        """Name plus overrides: what tells runs of one scenario apart."""
        return self.name + (f" [{', '.join(self.overrides)}]" if self.overrides else "")

    @property
    def sweep_of(self) -> str | None:
        """The experiment a sweep folder (``forcer sweep``: sweep.json) swept; None for a run."""
        if not (self.folder / "sweep.json").exists():
            return None
        return (self.summary or {}).get("experiment") or self.name.removeprefix("sweep ")

    @property
    def stop(self) -> dict | None:
        """Why the run ended early ({"kind", "reason", ...}), None if it ran to the end.
        A run killed before writing its summary is reported as "killed"."""
        if self.summary is None:
            return {
                "kind": "killed",
                "reason": "the run was killed before it finished "
                "(no summary.json); its history ends at the last flush",
            }
        return self.summary.get("stop")

    @property
    def interrupted(self) -> bool:
        return self.stop is not None and self.stop["kind"] in ("interrupted", "killed")

    @property
    def truncated(self) -> bool:
        return self.history is not None and self.history.truncated

    def config(self):
        """The RunConfig as it ran, rebuilt from config.json (scenario runs only)."""
        from forcer.config import TomlTable
        from forcer.organizer.scenario import parse_run_config

        if self.record is None:
            raise ResultsError(f"{self.folder}: no config.json")
        table = TomlTable(
            json.loads(json.dumps(self.record["document"])), self.record["source"], ""
        )
        return parse_run_config(table, self.record.get("overrides", ()))


def _read_json(path: Path, what: str):
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        raise ResultsError(f"{path}: unreadable {what} ({exc})") from None


def load_run(folder) -> LoadedRun:
    """Read a run folder written by ``forcer run`` (or an experiment). Raises ResultsError
    with one line when the folder holds no run."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ResultsError(f"{folder}: no such run folder")
    record = _read_json(folder / "config.json", "config")
    summary = _read_json(folder / "summary.json", "summary")
    has_history = (folder / "history.json").exists()
    if record is None and summary is None and not has_history:
        raise ResultsError(
            f"{folder}: no summary.json, config.json or history; run it with 'forcer run' first"
        )
    history = RunHistory(folder) if has_history else None
    name = (
        (summary or {}).get("name") or (record or {}).get("document", {}).get("name") or folder.name
    )
    kind = (summary or {}).get("kind", "scenario" if has_history else "experiment")
    return LoadedRun(
        folder,
        name,
        kind,
        record,
        summary,
        history,
        _read_json(folder / "events.json", "events") or [],
        _read_json(folder / "tables.json", "tables") or [],
        sorted([*folder.glob("*.png"), *folder.glob("*.gif")]),
        _read_json(folder / "fault_report.json", "fault report"),
    )


def drop_history(folder) -> None:
    """Remove a finished run's history (history.f64 and history.json) and say so in its
    summary (``summary["history"]``): what a sweep's trials do once judged, when the sweep is
    not asked to keep them. The folder keeps config.json, from which ``forcer run`` makes the
    same run again, bit for bit."""
    from forcer.coordinator.history import write_json_atomic

    folder = Path(folder)
    summary = _read_json(folder / "summary.json", "summary")
    if summary is None:
        raise ResultsError(
            f"{folder}: no summary.json; a history is dropped only after the run is summarised"
        )
    header = _read_json(folder / "history.json", "history") or {}
    summary["history"] = {
        "kept": False,
        "rows": header.get("rows"),
        "note": "not kept (a sweep's trial); config.json reruns it",
    }
    write_json_atomic(folder / "summary.json", summary)
    for name in ("history.f64", "history.json"):
        (folder / name).unlink(missing_ok=True)


# -- the summary ---------------------------------------------------------------------------------
def impedance_rows(history) -> slice | None:
    """The rows of impedance control: the run's last stretch (every run sequence ends with
    it), from the first such row to the end; None if the run never got there. ``history``:
    a live History or a RunHistory."""
    from forcer.coordinator.servo import PHASES

    active = history.array("phase") == PHASES["impedance"]
    return slice(int(np.argmax(active)), len(active)) if active.any() else None


def contact_surface(config) -> tuple[np.ndarray, float] | None:
    """(outward normal in world, height along it) of the scene's contact surface, or None in
    free space. The platform scenes are horizontal: normal +z, at ``height_m``; the flat face
    has its own normal n, at n . centre."""
    if config.plant.scene.name == "free-space":
        return None
    if config.plant.scene.name == "flat-face":
        from forcer.hardware.sim.scenes import FlatFace, Scene, face_frame

        p = Scene.make(config.plant.scene.name, **config.plant.scene.params).params
        assert isinstance(p, FlatFace)  # the flat-face scene's parameters
        normal = face_frame(p)[:, 2]
        return normal, float(normal @ [p.centre_x_m, p.centre_y_m, p.centre_z_m])
    height = config.plant.scene.params.get("height_m")
    if height is None:
        from forcer.hardware.sim.scenes import Scene

        height = getattr(Scene.make(config.plant.scene.name).params, "height_m", None)
    if height is None:
        return None
    return np.array([0.0, 0.0, 1.0]), float(height)


COMPARISONS = ("steady press", "flat moment", "step response")
# the steady press each force term's closed form predicts
CLOSED_FORMS = {
    "hogan": "K (x0 - x)",
    "thesis": "K (x0 - x) / (1 + 2 M / Lambda)",
    "passive": "Lambda M^-1 K (x0 - x)",
    "stiffness": "K (x0 - x)",
}


def comparison_tolerance(comparison: str, config) -> float:
    """The largest relative difference at which ``comparison`` agrees for a run (its
    RunConfig): the steady press within 2 % of its closed form under the six-dof law, 5 %
    under the 2-DOF laws; the flat moment within 5 % of K_rot theta; the step response an RMS
    deviation from the design below 2 % of the step. The one definition the command line, the
    verdicts and the report use."""
    if comparison not in COMPARISONS:
        raise ResultsError(f"no comparison {comparison!r}; comparisons: {', '.join(COMPARISONS)}")
    return TOLERANCES.get((comparison, config.controller.law), TOLERANCES[(comparison, None)])


def comparison_applies(comparison: str, config, summary: dict | None = None) -> bool:
    """Whether one of the summary's closed-form comparisons means something for a run (its
    RunConfig, and its summary once it has run): the one definition the command line, the
    verdicts and the report use.

    - "steady press": the steady contact force beside its law's closed form
      (``contact.predicted_normal_force_N``): a static press, a contact scene with a set point
      that holds still ("hold" or "step"), under a force term that has a closed form; not a
      contact along a moving path (compliance-active's circle).
    - "flat moment": the moment on the face beside K_rot theta for the tool's end held flat
      (``contact.moment``): a steady press under the six-dof law with a flat tool face
      (``plant.tool_face_half_width_m`` > 0); with the summary, the tool held at least
      ``FLAT_TILT_MIN_DEG`` from its orientation set point (below that there is no moment
      to compare, only noise).
    - "step response": the pose error beside the designed free response (``step``): a step
      of the set point in free space under the six-dof law.

    With ``summary``, all three also need the run to have run to its end: a run that stopped
    (a safety stop, an interruption) keeps its numbers over the window before the stop, but
    its press had not reached a steady state there; and the press comparisons need a contact
    section (the tool touched the surface).
    """
    if comparison not in COMPARISONS:
        raise ResultsError(f"no comparison {comparison!r}; comparisons: {', '.join(COMPARISONS)}")
    if summary is not None and summary.get("stop") is not None:
        return False
    if comparison == "step response":
        return (
            config.plant.scene.name == "free-space"
            and config.controller.law == "six-dof"
            and config.trajectory.kind == "step"
            and (summary is None or "step" in summary)
        )
    if summary is not None and not summary.get("contact"):
        return False
    press = (
        config.plant.scene.name != "free-space"
        and config.trajectory.kind in ("hold", "step")
        and config.controller.force_term in CLOSED_FORMS
    )
    if comparison == "steady press":
        return press
    if not (
        press and config.controller.law == "six-dof" and config.plant.tool_face_half_width_m > 0
    ):
        return False
    if summary is None:
        return True
    moment = summary["contact"].get("moment") or {}
    return moment.get("flat_angle_deg", 0.0) >= FLAT_TILT_MIN_DEG


@dataclass(frozen=True)
class Check:
    """A design check of a run: what was measured or computed against what (``text``, with
    the numbers), the criterion it is held to (``criterion``), whether it holds (``passed``)
    and what the outcome means for the run (``meaning``)."""

    name: str
    text: str
    criterion: str
    passed: bool
    meaning: str

    def line(self) -> str:
        return (
            f"{self.name}: {self.text}; criterion: {self.criterion}: "
            f"{'pass' if self.passed else 'fail'}, {self.meaning}"
        )


def _relative(difference: float, tolerance: float) -> tuple[str, str, bool]:
    """(the difference in words, the criterion, whether it holds)."""
    return (
        f"{100 * difference:+.1f} %",
        f"|difference| below {100 * tolerance:g} %",
        abs(difference) < tolerance,
    )


def design_checks(config, summary: dict | None = None) -> list[Check]:
    """The design checks that apply to a closed-loop run (its RunConfig, and its summary once
    it has run), each with its criterion and verdict: the sampled-design rule of section
    5.2.2; the steady press, the flat moment and the step response against their closed
    forms where :func:`comparison_applies` says they apply, held to
    :func:`comparison_tolerance`; the sampled force loop of Hogan's six-dof term on the
    contact (``contact.force_loop``). The command line prints them, the report shows them,
    the verdicts of the presses, the flat moments and the steps judge by them."""
    checks = [sampled_design_check(config)]
    if summary is None or summary.get("stop") is not None:
        return checks
    c = summary.get("contact") or {}
    if (
        comparison_applies("steady press", config, summary)
        and c.get("relative_difference") is not None
    ):
        difference, criterion, passed = _relative(
            c["relative_difference"], comparison_tolerance("steady press", config)
        )
        checks.append(
            Check(
                "steady press",
                f"{c['normal_force_mean_N']:.2f} N on the surface (sd "
                f"{c['normal_force_sd_N']:.2f} N) over the last {c['window_s']:.3g} s against "
                f"{c['predicted_normal_force_N']:.2f} N from the closed form {c['prediction']} "
                f"({difference})",
                criterion,
                passed,
                "the law presses as its statics say"
                if passed
                else "the press departs from the law's statics",
            )
        )
    m = c.get("moment") or {}
    if (
        comparison_applies("flat moment", config, summary)
        and m.get("relative_difference") is not None
    ):
        tolerance = comparison_tolerance("flat moment", config)
        difference, criterion, passed = _relative(m["relative_difference"], tolerance)
        checks.append(
            Check(
                "flat moment",
                f"{m['along_expected_mean_Nm']:.4f} N m on the face (sd "
                f"{m['along_expected_sd_Nm']:.4f} N m) against K_rot theta = "
                f"{m['expected_size_Nm']:.4f} N m for the tool held flat (theta "
                f"{m['flat_angle_deg']:.3f} deg) ({difference})",
                criterion,
                passed,
                "the face holds the tool flat and the law presses K_rot theta"
                if passed
                else "the moment departs from K_rot theta",
            )
        )
        if m.get("statics_relative_difference") is not None:
            difference, criterion, passed = _relative(m["statics_relative_difference"], tolerance)
            checks.append(
                Check(
                    "moment statics",
                    "the same moment against K_rot e of the logged orientation "
                    f"error ({difference})",
                    criterion,
                    passed,
                    "the law's statics hold" if passed else "the law's statics do not hold",
                )
            )
    if c.get("force_loop") is not None:
        checks.append(force_loop_check(c["force_loop"]))
    if comparison_applies("step response", config, summary):
        checks.append(_step_check(summary["step"], comparison_tolerance("step response", config)))
    return checks


def sampled_design(config) -> tuple:
    """(the gains, the axes, :func:`forcer.control.design.check_design`'s result) of a run's
    target dynamics on every axis its law has: x and z for the 2-DOF laws, the six axes of
    the six-dof law."""
    from forcer.control.design import check_design

    gains = config.controller.gains
    axes: tuple[str, ...] = ("x", "z")
    if config.six_dof is not None:
        from forcer.control.impedance6 import AXES

        gains, axes = config.six_dof.gains, AXES
    return (
        gains,
        axes,
        check_design(gains.M, gains.B, gains.K, config.clock().servo_period_s, axes=axes),
    )


def sampled_design_check(config) -> Check:
    """The sampled-design rule of thesis section 5.2.2 (:func:`sampled_design`): every
    s-plane pole of the target dynamics right of -0.1/Ts, on every axis, for the sampled
    system to behave as the continuous design. A rule of thumb, not a stability limit: a
    design left of it still runs, only not as designed. A run refuses such a design unless
    ``controller.allow_unstable_design`` is set."""
    _, axes, design = sampled_design(config)
    worst = min(p.real for row in design.poles_s for p in row)
    passed = not design.warnings
    return Check(
        "sampled design",
        f"leftmost s-plane pole of the target dynamics at sigma = {worst:.2f} 1/s "
        f"(axes {', '.join(axes)}; {config.controller.servo_period_us / 1000:g} ms servo)",
        f"sigma right of -0.1/Ts = {design.sigma_limit:.2f} 1/s (section 5.2.2)",
        passed,
        "the sampled loop behaves as the continuous design"
        if passed
        else "the sampled loop does not behave as the continuous design (run as set by "
        "controller.allow_unstable_design)",
    )


def force_loop_check(loop: dict) -> Check:
    """The sampled force loop of Hogan's term on a stiff contact (``contact.force_loop``;
    :func:`forcer.control.design.contact_force_loop`): along the directions N the contact
    constrains, the force error one servo period on is (I - Lambda_c N^T M^-1 N) times this
    one's, so it dies out when every eigenvalue is inside the unit circle (spectral radius
    below 1). The argument assumes a contact stiff enough to stop the arm within one servo
    period; a softer contact or a shorter period can settle beyond it, so a radius of 1 or
    more says the design has no margin on such a contact, not that this run diverged."""
    values = ", ".join(f"{v:.3f}" for v in loop["eigenvalues"])
    passed = loop["spectral_radius"] < 1.0
    return Check(
        f"contact force loop ({loop['directions']})",
        f"eigenvalues of I - Lambda_c N^T M^-1 N {values}, spectral radius "
        f"{loop['spectral_radius']:.3f}",
        "spectral radius below 1",
        passed,
        "the force settles even on a contact that stops the arm within one servo period"
        if passed
        else "on a contact that stops the arm within one servo period the force error "
        "would grow each period; this contact settles only because it is softer "
        "than that or the period shorter (per direction, a target inertia above "
        "Lambda_c / 2 = " + ", ".join(f"{v:.3g}" for v in loop["safe_mass"]) + " settles on it)",
    )


def _step_check(step: dict, tolerance: float) -> Check:
    parts, deviations = [], []
    for name, unit, scale, shown in (
        ("position", "m", 100.0, "cm"),
        ("orientation", "rad", 180.0 / np.pi, "deg"),
    ):
        s = step[name]
        if "rms_deviation_fraction" in s:
            deviations.append(s["rms_deviation_fraction"])
            parts.append(
                f"{name} step {scale * s[f'step_{unit}']:.2f} {shown}: RMS deviation "
                f"from the designed response {100 * s['rms_deviation_fraction']:.2f} % "
                f"of the step over {s['window_s']:.2f} s"
            )
        else:
            parts.append(
                f"no {name} step ({name} moved at most "
                f"{scale * s[f'largest_excursion_{unit}']:.3f} {shown})"
            )
    passed = bool(deviations) and max(deviations) < tolerance
    return Check(
        "step response",
        "; ".join(parts),
        f"RMS deviation below {100 * tolerance:g} % of the step",
        passed,
        "each stepped axis follows M e'' + B e' + K e = 0"
        if passed
        else ("no step to compare" if not deviations else "the response departs from the design"),
    )


def _tool_xz(config, history, rows: slice) -> np.ndarray:
    """The tool's (x, z) as the law saw it: the 2-DOF kinematics, or under the six-dof law
    the six-joint tool tip (x0 minus the logged pose error)."""
    if config.controller.law == "six-dof":
        return history.array("x0", rows) - history.array("pose_error_W", rows)[:, [0, 2]]
    return history.array("x_2dof", rows)


def summarize(config, history, stop, wall_s: float) -> dict:
    """Named metrics with units over the impedance phase. ``history`` is anything with
    ``array(name)`` (a live History or a RunHistory); ``stop`` a
    :class:`~forcer.coordinator.sequence.Stop` or None."""
    servo_s, c = config.clock().servo_period_s, config.controller
    metrics = {
        "name": config.name,
        "label": config.label,
        "kind": "scenario",
        "stopped": stop.reason if stop is not None else None,
        "stop": None if stop is None else stop.as_dict(),
        "simulated_s": history.rows * servo_s,  # row k is servo tick k
        "timing": {"wall_s": wall_s},  # the only field that differs between equal runs
        "overrides": list(config.overrides),
        "controller": {
            "parameter_set": c.parameter_set,
            "law": c.law,
            "force_term": c.force_term,
            "K_N_per_m": c.gains.K.tolist(),
            "B_N_s_per_m": c.gains.B.tolist(),
            "M_kg": c.gains.M.tolist(),
            "servo_period_us": c.servo_period_us,
            "deadband": list(c.deadband) if c.deadband else None,
        },
        "plant": {
            "parameter_set": config.plant.parameter_set,
            "friction": config.plant.friction,
            "scene": config.plant.scene.name,
        },
        "payload": config.payload,
    }
    impedance = impedance_rows(history)
    if impedance is None:  # stopped while moving or calibrating
        metrics["impedance_control_s"] = 0.0
        metrics["note"] = (
            "the run ended before impedance control began: it has no metrics "
            "of impedance control, and its figures show the moves before it"
        )
        return metrics
    metrics["impedance_control_s"] = (impedance.stop - impedance.start) * servo_s
    # read in chunks so memory stays flat however long the run
    first, rows = impedance.start, impedance.stop
    surface = contact_surface(config)
    # the virtual-penetration fit is along z: for horizontal surfaces only
    horizontal = (
        None if surface is None or not np.allclose(surface[0], [0.0, 0.0, 1.0]) else surface[1]
    )
    sums = _Sums()
    for start in range(first, rows, _SUMMARY_ROWS):
        part = slice(start, min(start + _SUMMARY_ROWS, rows))
        sums.add(
            history.array("F_int", part),
            history.array("x0", part),
            _tool_xz(config, history, part),
            horizontal,
        )
    metrics.update(sums.metrics())
    if surface is None:
        if config.controller.law == "six-dof" and config.trajectory.kind == "step":
            metrics["step"] = step_response(config, history, impedance)
        return metrics
    window = min(rows - first, config.clock().servo_cycles(STEADY_WINDOW_S))
    last = slice(rows - window, rows)
    error = history.array("x0", last) - _tool_xz(config, history, last)
    q = history.array("q", last).mean(axis=0)
    pose_error = history.array("pose_error_W", last).mean(axis=0)
    metrics["contact"] = steady_contact(
        config,
        history.array("F_int", last),
        error,
        q,
        surface[0],
        window * servo_s,
        pose_error,
        history.array("q", slice(first, first + 1))[0],
    )
    return metrics


_SUMMARY_ROWS = 50_000
_STEPPED = (1e-4, 1e-4)  # a position step of at least 0.1 mm, an orientation step 0.1 mrad


def step_response(config, history, rows: slice) -> dict:
    """The six-dof step against its design (``summary["step"]``): the pose error e (logged
    ``pose_error_W``, in the task frame at the start) beside e0 times
    :func:`forcer.control.design.free_response` of each axis's M, B, K, from the first
    impedance cycle (e0: the error there). For position and for orientation: the step (|e0|
    over the three axes), the RMS over the window of |e - e_design| (vector norm) as a
    fraction of the step, the window being three designed 2 % settling times of the slowest
    stepped axis (or the run, if shorter); without a step, the largest excursion |e| (what
    the other kind of step moved it). The orientation comparison is exact for equal
    rotational gains (the motion then stays about the step's axis) and to first order
    otherwise."""
    from forcer.control.design import free_response, settling_time_s

    t = history.array("t", rows)
    t = t - t[0]
    error = history.array("pose_error_W", rows)
    gains = config.six_dof.gains
    arm = config.controller_model()
    R_WF = gains.R_WF_now(
        arm.fkine(history.array("q", slice(rows.start, rows.start + 1))[0])[:3, :3]
    )
    error_F = np.hstack([error[:, :3] @ R_WF, error[:, 3:] @ R_WF])  # R_WF^T e per row
    e0 = error_F[0]
    out = {"frame": gains.task_frame, "initial_error_F": e0.tolist()}
    for name, axes, unit, stepped in (
        ("position", slice(0, 3), "m", _STEPPED[0]),
        ("orientation", slice(3, 6), "rad", _STEPPED[1]),
    ):
        size = float(np.linalg.norm(e0[axes]))
        if size < stepped:
            out[name] = {
                f"step_{unit}": size,
                f"largest_excursion_{unit}": float(np.linalg.norm(error_F[:, axes], axis=1).max()),
            }
            continue
        moved = [i for i in range(axes.start, axes.stop) if abs(e0[i]) >= stepped / 10]
        design = np.column_stack(
            [
                e0[i] * free_response(gains.M[i], gains.B[i], gains.K[i], t)
                for i in range(axes.start, axes.stop)
            ]
        )
        settle = max(settling_time_s(gains.M[i], gains.B[i], gains.K[i]) for i in moved)
        window = t <= min(3.0 * settle, t[-1])
        deviation = np.linalg.norm(error_F[window, axes] - design[window], axis=1)
        out[name] = {
            f"step_{unit}": size,
            "settling_s_designed": settle,
            "window_s": float(t[window][-1]),
            "rms_deviation_fraction": float(np.sqrt(np.mean(deviation**2)) / size),
            f"largest_deviation_{unit}": float(deviation.max()),
        }
    return out


class _Sums:
    """Running sums over chunks of the impedance phase, for :func:`summarize`."""

    def __init__(self) -> None:
        self.n = 0
        self.F_sum, self.F_peak = np.zeros(6), np.zeros(6)
        self.e_sum, self.e_sq, self.e_max = np.zeros(2), np.zeros(2), np.zeros(2)
        self.contact, self.Fz_contact = 0, 0.0
        self.fit = np.zeros(5)  # n, sum p, sum f, sum p^2, sum p f (force on penetration)
        self.max_penetration = -np.inf

    def add(self, F, x0, x, surface_height) -> None:
        error = x0 - x
        self.n += len(F)
        self.F_sum += F.sum(axis=0)
        self.F_peak = np.maximum(self.F_peak, np.abs(F).max(axis=0))
        self.e_sum += error.sum(axis=0)
        self.e_sq += (error**2).sum(axis=0)
        self.e_max = np.maximum(self.e_max, np.abs(error).max(axis=0))
        contact = np.linalg.norm(F[:, :3], axis=1) > _CONTACT_N
        self.contact += int(contact.sum())
        self.Fz_contact += float(F[contact, 2].sum())
        if surface_height is not None:
            penetration = surface_height - x0[:, 1]
            pressing = (penetration > 0.005) & (np.abs(F[:, 2]) > _CONTACT_N)
            p, f = penetration[pressing], -F[pressing, 2]
            self.fit += [len(p), p.sum(), f.sum(), (p * p).sum(), (p * f).sum()]
            self.max_penetration = max(self.max_penetration, float(penetration.max()))

    def metrics(self) -> dict:
        out = {}
        for i, axis in enumerate(("Fx", "Fy", "Fz", "Mx", "My", "Mz")):
            unit = "N" if i < 3 else "Nm"
            out[f"F_int_{axis}_mean_{unit}"] = float(self.F_sum[i] / self.n)
            out[f"F_int_{axis}_peak_{unit}"] = float(self.F_peak[i])
        for i, axis in enumerate(("x", "z")):
            out[f"tracking_{axis}_mean_m"] = float(self.e_sum[i] / self.n)  # x0 - x
            out[f"tracking_{axis}_rms_m"] = float(np.sqrt(self.e_sq[i] / self.n))
            out[f"tracking_{axis}_max_m"] = float(self.e_max[i])
        out["contact_fraction"] = self.contact / self.n
        out["F_int_Fz_mean_in_contact_N"] = self.Fz_contact / self.contact if self.contact else 0.0
        n, sp, sf, spp, spf = self.fit
        if n > 10 and n * spp - sp * sp > 0:
            out["force_vs_virtual_penetration_N_per_m"] = float(
                (n * spf - sp * sf) / (n * spp - sp * sp)
            )
            out["max_virtual_penetration_m"] = self.max_penetration
        return out


def steady_contact(
    config, F_window, error_window, q, normal, window_s: float, pose_error_W=None, q_start=None
) -> dict:
    """The headline contact quantities over a window (see the module docstring); ``q`` the
    mean joint angles (6) over it, ``pose_error_W`` the six-dof law's mean pose error,
    ``q_start`` the joint angles where impedance control began (six-dof: the moment part)."""
    from forcer.control.design import quasi_static_force

    press = -(F_window[:, :3] @ normal)
    result = {
        "window_s": float(window_s),
        "normal_W": normal.tolist(),
        "sign": "positive when the tool pushes on the surface: -F_int . n",
        "in_contact_fraction": float(np.mean(np.linalg.norm(F_window[:, :3], axis=1) > _CONTACT_N)),
        "normal_force_mean_N": float(press.mean()),
        "normal_force_sd_N": float(press.std()),
        "predicted_normal_force_N": None,
        "prediction": None,
        "relative_difference": None,
    }
    if config.controller.force_term not in CLOSED_FORMS:
        return result
    arm = config.controller_model()
    if config.controller.law == "six-dof":
        from forcer.control.impedance6 import SixDofLaw, quasi_static_wrench

        law = SixDofLaw(
            arm, config.six_dof.gains, config.controller.force_term, config.six_dof.robustness
        )
        Lam = law.cartesian_inertia(arm.jacobian(q), arm.inertia(q))[0]
        K_W, _, Minv_W = config.six_dof.gains.in_world(arm.fkine(q)[:3, :3])
        F = quasi_static_wrench(config.controller.force_term, Lam, Minv_W, K_W, pose_error_W)
        predicted = -float(F[:3] @ normal)
        flat_face = config.plant.tool_face_half_width_m > 0
        if q_start is not None and flat_face:
            result["moment"] = _steady_moment(config, arm, F_window, F, K_W, normal, q_start)
        if config.controller.force_term == "hogan":
            result["force_loop"] = _force_loop(Lam, Minv_W, normal, flat_face)
    else:
        Lam = arm.planar().cartesian_inertia(q[1:3])
        F_xz = quasi_static_force(
            config.controller.force_term,
            Lam,
            config.controller.gains.M,
            config.controller.gains.K,
            error_window.mean(axis=0),
        )
        predicted = -float(np.array([F_xz[0], 0.0, F_xz[1]]) @ normal)
    result.update(
        predicted_normal_force_N=predicted,
        prediction=f"{config.controller.force_term}: {CLOSED_FORMS[config.controller.force_term]}",
        relative_difference=(
            float((press.mean() - predicted) / abs(predicted)) if abs(predicted) > 1e-9 else None
        ),
    )
    return result


def _steady_moment(config, arm, F_window, F_statics, K_W, normal, q_start) -> dict:
    """The six-dof contact's moment part (``summary["contact"]["moment"]``): the mean moment
    F_int[3:] (N m, about the tool tip, world axes: the moment the tool applies to the face)
    beside K_rot times the orientation error the tool would have with its end held flat on
    the face (:func:`forcer.control.impedance6.flat_contact_orientation_error`; the
    orientation set point is the start orientation turned by ``rotation_step_W_rad``), and
    beside the statics of the logged error (``quasi_static_wrench``); the relative
    difference is along the expected moment."""
    from forcer.control.impedance6 import flat_contact_orientation_error, rotation_matrix

    R_start = arm.fkine(q_start)[:3, :3]
    R_target = rotation_matrix(config.six_dof.rotation_step_W_rad) @ R_start
    e_flat = flat_contact_orientation_error(R_target, R_start, normal)
    expected = (K_W @ np.concatenate([np.zeros(3), e_flat]))[3:]
    measured = F_window[:, 3:]
    size = float(np.linalg.norm(expected))
    along = measured @ (expected / size) if size > 1e-9 else None
    statics = None if along is None else float(np.asarray(F_statics[3:]) @ (expected / size))
    return {
        "moment_W_mean_Nm": measured.mean(axis=0).tolist(),
        "moment_W_sd_Nm": measured.std(axis=0).tolist(),
        "flat_orientation_error_W_rad": e_flat.tolist(),
        "flat_angle_deg": float(np.degrees(np.linalg.norm(e_flat))),
        "expected_flat_W_Nm": expected.tolist(),
        "expected": "K_rot log(R0 R_flat^T): the tool's end held flat on the face",
        "statics_W_Nm": np.asarray(F_statics[3:]).tolist(),
        "along_expected_mean_Nm": None if along is None else float(along.mean()),
        "along_expected_sd_Nm": None if along is None else float(along.std()),
        "expected_size_Nm": size,
        "relative_difference": None if along is None else float((along.mean() - size) / size),
        "statics_relative_difference": (
            None
            if along is None or statics is None or abs(statics) < 1e-9
            else float((along.mean() - statics) / abs(statics))
        ),
    }


def _force_loop(Lam, Minv_W, normal, flat_face: bool) -> dict:
    """The one-period force loop of Hogan's term on the contact (``summary["contact"]
    ["force_loop"]``; :func:`forcer.control.design.contact_force_loop`), restricted to the
    directions the contact constrains: the normal for the tool's tip, the normal and the two
    tilts of the face for a flat tool face held flat on it."""
    from forcer.control.design import contact_directions, contact_force_loop

    loop = contact_force_loop(Lam, Minv_W, contact_directions(normal, flat_face))
    return {
        "directions": "normal, two tilts" if flat_face else "normal",
        "eigenvalues": [complex(v).real for v in loop.eigenvalues],
        "eigenvalues_imag": [complex(v).imag for v in loop.eigenvalues],
        "spectral_radius": loop.spectral_radius,
        "constrained_inertia": loop.cartesian_inertia.tolist(),
        "safe_mass": loop.safe_mass.tolist(),
    }
