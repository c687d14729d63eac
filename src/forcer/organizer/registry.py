"""The experiment registry: one entry per experiment, and everything the organizer does with
experiments (``forcer list``, ``forcer run``, ``forcer report``, ``forcer demo``) is driven by
it. Adding an experiment is one :class:`Experiment` entry (here, or in your own
:class:`Registry`) plus its scenario file.

An entry says what to run (a scenario file, or a function for experiments made of more than
one run), which thesis finding it reproduces (with table or section), how to judge a loaded
run against that finding (a verdict), its row of the report's headline table (what it is,
the thesis's figure and Forcer's, short), which demo runs it contributes (each named in
words), and which figures it draws beyond the standard three of a closed-loop run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from forcer.errors import ConfigError
from forcer.organizer.criteria import (
    CIRCULAR_OFFSET_MIN_M,
    COMPLIANCE_RATIO_MAX,
    LINEAR_Z_RATIO,
    PASSIVE_FORCE_N,
    STATIONARY_MAX_ERROR_M,
    TOLERANCES,
    percent,
)

__all__ = [
    "DEFAULT_REGISTRY",
    "MISALIGNMENTS",
    "ROTATIONAL_PRESSES",
    "WALL_PRESSES",
    "DemoRun",
    "DemoSweep",
    "Experiment",
    "Registry",
    "Verdict",
    "combined_status",
    "judge",
    "run_heading",
    "run_words",
    "sweep_headline",
]

REPRODUCED, PARTLY, NOT, INTERRUPTED, NO_FINDING = (
    "reproduced",
    "partly reproduced",
    "not reproduced",
    "interrupted",
    "no thesis figure",
)


@dataclass(frozen=True)
class Verdict:
    """A run judged against the thesis: ``status`` is one of "reproduced", "partly
    reproduced", "not reproduced", "interrupted", "no thesis figure"; ``text`` says why in one
    line, with the numbers."""

    status: str
    text: str

    def line(self) -> str:
        return f"{self.status}: {self.text}" if self.text else self.status


@dataclass(frozen=True)
class DemoRun:
    """One run the demo makes of an experiment: a folder-name suffix ("" for none), the
    overrides that set it apart ("{demo}" stands for the demo's folder), what sets it apart
    in words (its title in the report, e.g. "wall facing -y"; "" for an experiment's only
    run), the overrides ``forcer demo --full`` adds (its longer version), its rough wall time
    on one core (the demo's pool starts the longest first), and the demo runs (their folders)
    it needs finished first."""

    suffix: str = ""
    overrides: tuple[str, ...] = ()
    title: str = ""
    full_overrides: tuple[str, ...] = ()
    cost_s: float = 1.0
    needs: tuple[str, ...] = ()


@dataclass(frozen=True)
class DemoSweep:
    """The sweep the demo makes of an experiment (its own draws, ``sweep_draws``): the trials
    (``full_trials`` with ``forcer demo --full``), the sweep's seed, the overrides of every
    trial, and a trial's rough wall time on one core."""

    trials: int
    full_trials: int
    seed: int
    overrides: tuple[str, ...] = ()
    cost_s: float = 4.5


@dataclass(frozen=True)
class Experiment:
    """One experiment.

    Attributes:
        name: what ``forcer run NAME`` takes.
        summary: one line for ``forcer list``.
        finding: what the thesis reported (with its table or section); "" if it has none.
        scenario: a shipped scenario's name, or a TOML file, for a single closed-loop run.
        run: for experiments of several runs or none: ``run(out_dir, overrides, progress)``
            writes the folder (summary.json with ``"kind": "experiment"``, tables.json) and
            returns the summary.
        verdict: ``verdict(run, others)`` -> Verdict, from a loaded run and the other runs in
            the same report by experiment name (for comparisons such as active against
            passive); None: no verdict beyond the numbers.
        stop_is_finding: a safety stop is what the thesis found (else a run that ended on a
            safety stop is never called "reproduced").
        demo: the runs ``forcer demo`` makes of it (empty: not in the demo).
        demo_sweep: the sweep ``forcer demo`` makes of it (None: none).
        in_quick_demo: also in ``forcer demo --quick``.
        figures: ``figures(runs, out_dir)`` -> list of PNG paths: figures over all runs of the
            experiment in a report (the standard per-run figures are drawn anyway).
        progress_unit: what a ``run`` function's ``progress(done, total)`` counts.
        takes_overrides: a ``run`` function applies ``--set`` overrides (to its scenarios);
            if False, overrides are refused before anything is written.
        validate: ``validate(overrides)`` raises ConfigError for overrides the ``run``
            function would refuse, so they are refused before anything is written.
        lean_run: the ``run`` function also takes ``figures=False`` (a sweep's trials: no
            figures, no video).
        sweep_draws: {key: (low, high)}, the uniform draws ``forcer sweep NAME`` makes when
            it is given no --grid and no --uniform (the experiment's own randomisation).
        what: its row of the report's headline table, in words: the thesis table or section
            it reproduces, or the check it is ("Table 5.5: linear test"); "" for no row.
        thesis_figure: the thesis's figure (or the project's target), short ("errors up to
            4-6 N").
        headline: ``headline(run, others)`` -> Forcer's figure, short, with its numbers
            ("5.1 N"), from a loaded run (``others`` as for ``verdict``).
        sweep_headline: ``sweep_headline(run)`` -> Forcer's figure from a sweep of it (a
            loaded sweep folder); None: :func:`sweep_headline`, the trials' success count.
        sweep_defaults: {override: what it sets, in words}: the overrides every trial of
            ``forcer sweep NAME`` runs with unless its --set, --grid or --uniform give the
            key (a sweep's defaults that differ from a single run's).
    """

    name: str
    summary: str
    finding: str = ""
    scenario: str | Path | None = None
    run: Callable | None = None
    verdict: Callable | None = None
    stop_is_finding: bool = False
    demo: tuple[DemoRun, ...] = ()
    demo_sweep: DemoSweep | None = None
    in_quick_demo: bool = True
    figures: Callable | None = None
    progress_unit: str = "s simulated"
    takes_overrides: bool = True
    validate: Callable | None = None
    lean_run: bool = False
    sweep_draws: dict = field(default_factory=dict)
    what: str = ""
    thesis_figure: str = ""
    headline: Callable | None = None
    sweep_headline: Callable | None = None
    sweep_defaults: dict = field(default_factory=dict)

    def check_overrides(self, overrides) -> None:
        """ConfigError if ``overrides`` are given to an experiment that takes none, or are
        ones its ``run`` function would refuse."""
        if overrides and not self.takes_overrides:
            raise ConfigError(f"{self.name} takes no --set overrides (got {list(overrides)})")
        if self.validate is not None:
            self.validate(list(overrides))

    def __post_init__(self) -> None:
        if (self.scenario is None) == (self.run is None):
            raise ConfigError(f"experiment {self.name!r}: give exactly one of scenario and run")


def judge(experiment: Experiment | None, run, others: dict) -> Verdict:
    """The verdict on a loaded run, with the rules every experiment shares: an interrupted or
    killed run is "interrupted"; a run that ended on a safety stop is not "reproduced" unless
    that stop is the finding (it says so); a sweep is judged by its trials' verdicts
    (:func:`_sweep_verdict`)."""
    stop = run.stop
    if stop is not None and stop["kind"] in ("interrupted", "killed"):
        simulated = (run.summary or {}).get("simulated_s")
        after = f" after {simulated:.2f} s simulated" if simulated is not None else ""
        return Verdict(INTERRUPTED, f"{stop['reason']}{after}; the numbers cover what ran")
    if run.sweep_of is not None:
        return _sweep_verdict(run.summary)
    if experiment is None or experiment.verdict is None:
        text = "" if stop is None else f"stopped: {stop['reason']}"
        return Verdict(NO_FINDING, text)
    verdict = experiment.verdict(run, others)
    if stop is not None and not experiment.stop_is_finding:
        status = NOT if verdict.status == REPRODUCED else verdict.status
        return Verdict(status, f"ended on a safety stop ({stop['reason']}); {verdict.text}")
    return verdict


def _sweep_verdict(summary: dict) -> Verdict:
    """A sweep: "reproduced" if every trial succeeded (or was reproduced), "not reproduced" if
    none did, "partly reproduced" between; "interrupted" if not every planned trial ran."""
    done, trials = summary["done"], summary["trials"]
    if done < trials:
        return Verdict(INTERRUPTED, f"{done} of {trials} trials ran")
    if "success_rate" in summary:
        good, text = round(summary["success_rate"] * done), "success in {} of {} trials"
    else:
        verdicts = summary.get("verdicts", {})
        if set(verdicts) <= {NO_FINDING}:
            return Verdict(NO_FINDING, f"{done} trials, no thesis figure")
        good, text = verdicts.get(REPRODUCED, 0), "{} of {} trials reproduced"
    status = REPRODUCED if good == done else NOT if good == 0 else PARTLY
    return Verdict(status, text.format(good, done))


def sweep_headline(run) -> str:
    """Forcer's figure from a sweep folder: its verdict's count ("success in 4 of 4
    trials")."""
    return _sweep_verdict(run.summary).text


def combined_status(statuses) -> str:
    """The verdict of several runs of one experiment: theirs when they agree; "interrupted"
    when one was; "partly reproduced" when some were reproduced (or partly) and some not."""
    statuses = set(statuses)
    if len(statuses) == 1:
        return statuses.pop()
    if INTERRUPTED in statuses:
        return INTERRUPTED
    if statuses & {REPRODUCED, PARTLY}:
        return PARTLY
    return NOT if NOT in statuses else NO_FINDING


def run_words(run, registry: Registry | None = None) -> str:
    """What sets a run apart from the other runs of its experiment, in words: the title of the
    experiment's demo run whose overrides it has (of those, the one with the most), then its
    other overrides as "key = value"; "" for none."""
    experiment = (registry or DEFAULT_REGISTRY).find(run.name)
    overrides = run.overrides
    matched = None
    for demo_run in experiment.demo if experiment is not None else ():
        if set(demo_run.overrides) <= set(overrides) and (
            matched is None or len(demo_run.overrides) > len(matched.overrides)
        ):
            matched = demo_run
    matched = matched or DemoRun()
    rest = [" = ".join(o.split("=", 1)) for o in overrides if o not in matched.overrides]
    return ", ".join(([matched.title] if matched.title else []) + rest)


def run_heading(run, registry: Registry | None = None) -> str:
    """A run's name in the report and its figures: the experiment's name, then
    :func:`run_words` ("six-dof-wall-press: wall facing -y")."""
    words = run_words(run, registry)
    return f"{run.name}: {words}" if words else run.name


class Registry:
    """Experiments by name."""

    def __init__(self, experiments=()) -> None:
        self._entries: dict[str, Experiment] = {}
        for experiment in experiments:
            self.add(experiment)

    def add(self, experiment: Experiment) -> Experiment:
        if experiment.name in self._entries:
            raise ConfigError(f"experiment {experiment.name!r} is registered twice")
        self._entries[experiment.name] = experiment
        return experiment

    def get(self, name: str) -> Experiment:
        if name not in self._entries:
            raise ConfigError(f"no experiment {name!r}; experiments: {', '.join(self._entries)}")
        return self._entries[name]

    def find(self, name: str) -> Experiment | None:
        return self._entries.get(name)

    def resolve(self, name: str) -> Experiment:
        """The entry called ``name``, or else a scenario file: a shipped one by its name, or a
        file of the user's own (its loader says if it is not one). ConfigError when ``name``
        is neither: a path (it ends in .toml or has a /) that is not there, or a name, with
        every experiment and shipped scenario file and the closest of them."""
        import difflib

        from forcer.organizer.scenario import builtin_scenarios

        found = self.find(name)
        if found is not None:
            return found
        shipped = builtin_scenarios()
        if name in shipped or Path(name).exists():
            return Experiment(Path(name).stem, "", scenario=name)
        if name.endswith(".toml") or "/" in name:
            raise ConfigError(f"{name}: no such file")
        others = [n for n in shipped if n not in self]
        closest = difflib.get_close_matches(name, self.names() + others, n=1)
        raise ConfigError(
            f"no experiment or scenario file {name!r}; experiments: "
            + ", ".join(self.names())
            + (f"; other scenario files: {', '.join(others)}" if others else "")
            + (f"; did you mean {closest[0]!r}?" if closest else "")
        )

    def names(self) -> list[str]:
        return list(self._entries)

    def __iter__(self):
        return iter(self._entries.values())

    def __contains__(self, name: str) -> bool:
        return name in self._entries


# -- the shipped experiments' verdicts -------------------------------------------------------
def _cm(run, key: str) -> float:
    return 100 * run.summary.get(key, 0.0)


def _linear(run, others) -> Verdict:
    x, z = _cm(run, "tracking_x_max_m"), _cm(run, "tracking_z_max_m")
    low, high = LINEAR_Z_RATIO
    ok = low < z / 6.8 < high
    return Verdict(
        REPRODUCED if ok else NOT,
        f"largest errors {x:.1f} cm (X), {z:.1f} cm (Z) beside 2.7 and 6.8 cm "
        f"(criterion: Z within {low:g}-{high:g} x 6.8 cm); friction without "
        "compensation and the thesis model against the corke-1994 plant set their "
        "size",
    )


def _stationary(run, others) -> Verdict:
    x, z = _cm(run, "tracking_x_max_m"), _cm(run, "tracking_z_max_m")
    ok = max(x, z) < 100 * STATIONARY_MAX_ERROR_M
    return Verdict(
        REPRODUCED if ok else NOT,
        f"largest errors {x:.1f} cm (X), {z:.1f} cm (Z) beside the thesis's 1.5 cm "
        f"jump (criterion: both below {100 * STATIONARY_MAX_ERROR_M:g} cm); stiction "
        "leaves small errors uncorrected"
        + (
            ""
            if ok
            else ", and here the thesis model's gravity against the "
            "corke-1994 plant adds a steady offset"
        ),
    )


def _circular(run, others) -> Verdict:
    s = run.summary
    ex, ez = s.get("tracking_x_mean_m", 0.0), s.get("tracking_z_mean_m", 0.0)
    left, above = ex > CIRCULAR_OFFSET_MIN_M, ez < -CIRCULAR_OFFSET_MIN_M  # error = x0 - x
    return Verdict(
        REPRODUCED if left and above else PARTLY,
        f"the track runs on average {1000 * abs(ex):.1f} mm "
        f"{'left of' if ex > 0 else 'right of'} and {1000 * abs(ez):.1f} mm "
        f"{'above' if ez < 0 else 'below'} the path (thesis: left and above; "
        f"criterion: each by at least {1000 * CIRCULAR_OFFSET_MIN_M:g} mm), RMS "
        f"errors {_cm(run, 'tracking_x_rms_m'):.1f} / "
        f"{_cm(run, 'tracking_z_rms_m'):.1f} cm",
    )


def _velocity(run, others) -> Verdict:
    slow = others.get("linear")
    x, z = _cm(run, "tracking_x_rms_m"), _cm(run, "tracking_z_rms_m")
    if slow is None or slow.summary is None:
        return Verdict(
            PARTLY,
            f"RMS errors {x:.1f} cm (X), {z:.1f} cm (Z) at 4 interpolations; "
            "run 'linear' (19) beside it to compare",
        )
    sx, sz = _cm(slow, "tracking_x_rms_m"), _cm(slow, "tracking_z_rms_m")
    worse = x + z > sx + sz
    return Verdict(
        REPRODUCED if worse else NOT,
        f"RMS errors {x:.1f} / {z:.1f} cm at 4 interpolations against {sx:.1f} / "
        f"{sz:.1f} cm at 19 (criterion: X + Z larger at 4)",
    )


def _check(run, name: str):
    """The run's design check ``name`` (:func:`forcer.organizer.results.design_checks`), or
    None where it does not apply; ``run`` a loaded run or a RunResult."""
    from forcer.organizer.results import design_checks

    config = run.config() if callable(run.config) else run.config
    return next((c for c in design_checks(config, run.summary) if c.name == name), None)


def _not_steady(run) -> str:
    if (run.summary or {}).get("stop") is not None:
        return "no steady state to compare: the run did not reach its end"
    return "no closed form to compare: the run is not a static press"


def _judged(run, name: str, absent: str | None = None) -> Verdict:
    """Reproduced when the run's design check ``name`` passes; ``absent``: the words where
    it does not apply (default: why there is no steady state)."""
    check = _check(run, name)
    if check is None:
        return Verdict(
            NOT,
            _not_steady(run)
            if absent is None or (run.summary or {}).get("stop") is not None
            else absent,
        )
    return Verdict(REPRODUCED if check.passed else NOT, f"{check.text}; {check.criterion}")


def _press(run, others) -> Verdict:
    """The steady press within its tolerance of its law's closed form
    (:func:`forcer.organizer.results.comparison_tolerance`)."""
    return _judged(run, "steady press")


def _six_dof_step(run, others) -> Verdict:
    """Each stepped axis's RMS deviation from the designed response within the step
    response's tolerance (:func:`forcer.organizer.results.comparison_tolerance`)."""
    return _judged(
        run, "step response", "no step response to compare (not a six-dof step in free space)"
    )


# The wall press's three runs: the scenario's wall facing -x, a wall facing -y touching the
# nozzle's side (tip y 0.14909 m + nozzle radius 0.032417 m), and the face horizontal at the tip
WALL_PRESSES = {
    "x": (),
    "y": (
        "plant.scene.centre_x_m=0.665933",
        "plant.scene.centre_y_m=0.181507",
        "plant.scene.normal_azimuth_deg=-90",
        "trajectory.step_W_m=[0, 0.05, 0]",
    ),
    "z": (
        "plant.scene.centre_x_m=0.665933",
        "plant.scene.centre_z_m=-0.77039",
        "plant.scene.normal_elevation_deg=90",
        "trajectory.step_W_m=[0, 0, -0.05]",
    ),
}


WALL_TITLES = {"x": "wall facing -x", "y": "wall facing -y", "z": "horizontal face"}
FORCE_TERM_TITLES = {
    "hogan": "Hogan's law",
    "thesis": "the thesis's printed force term",
    "passive": "the passive law",
}


# The rotational press's two runs: the orientation set point tilted 2 deg about world y (the
# scenario's) and about world x
ROTATIONAL_PRESSES = {"y": (), "x": ("trajectory.rotation_step_W_deg=[2, 0, 0]",)}
# The misalignment test's two runs: the face tilted 4 deg (the scenario's) and 2 deg, placed
# 0.2 mm below the pad's lower edge, the set point 10 cm along -n into it
MISALIGNMENTS = {
    "4deg": (),
    "2deg": (
        "plant.scene.centre_x_m=0.665989",
        "plant.scene.centre_z_m=-0.771985",
        "plant.scene.normal_elevation_deg=88",
        "trajectory.step_W_m=[0.00349, 0, -0.099939]",
    ),
}


def _flat_moment(run, others) -> Verdict:
    """The moment on the face within its tolerance of K_rot theta for the tool's end held
    flat on it (the rotational press; the misalignment test's restoring moment)."""
    return _judged(
        run, "flat moment", "no moment to compare (no orientation error with the tool held flat)"
    )


def _compliance(run, others) -> Verdict:
    s = run.summary
    mean = abs(s.get("F_int_Fz_mean_in_contact_N", 0.0))
    peak = s.get("F_int_Fz_peak_N", 0.0)
    passive = others.get("compliance-passive")
    term = s.get("controller", {}).get("force_term")
    if term == "passive" or passive is None or passive.summary is None:
        why = (
            "the passive law's own run"
            if term == "passive"
            else "no compliance-passive run beside it to compare with"
        )
        return Verdict(
            PARTLY,
            f"mean normal force in contact {mean:.1f} N, peak {peak:.1f} N "
            f"(thesis: about 10 N passive, 2-3 N active); {why}",
        )
    ratio = mean / max(abs(passive.summary.get("F_int_Fz_mean_in_contact_N", 0.0)), 1e-9)
    if term == "thesis":
        return Verdict(
            REPRODUCED if ratio < COMPLIANCE_RATIO_MAX else NOT,
            f"with the printed sign the active {mean:.1f} N is {ratio:.2f} x the "
            f"passive (thesis about 1/3; criterion: below {COMPLIANCE_RATIO_MAX:g} "
            "x); the printed term divides K e by 1 + 2 M / Lambda",
        )
    return Verdict(
        NOT,
        f"with Hogan's law the active {mean:.1f} N is {ratio:.2f} x the "
        "passive; Hogan's law delivers K (x0 - x), so the thesis's lower active "
        "force came from its printed sign",
    )


def _passive(run, others) -> Verdict:
    s = run.summary
    mean = abs(s.get("F_int_Fz_mean_in_contact_N", 0.0))
    tangential = abs(s.get("F_int_Fx_mean_N", 0.0))
    low, high = PASSIVE_FORCE_N
    ok = low < mean < high
    return Verdict(
        REPRODUCED if ok else NOT,
        f"mean normal force in contact {mean:.1f} N, mean tangential "
        f"{tangential:.1f} N (thesis: about 10 N and 4 N; criterion: normal within "
        f"{low:g}-{high:g} N)",
    )


# -- the shipped experiments' headline figures (short; the verdicts above say more) --------
def _press_headline(run, others) -> str:
    c = run.summary.get("contact") or {}
    if c.get("predicted_normal_force_N") is None:
        return f"{c.get('normal_force_mean_N', 0.0):.2f} N"
    return (
        f"{c['normal_force_mean_N']:.2f} N against {c['predicted_normal_force_N']:.2f} N "
        f"({100 * c['relative_difference']:+.1f} %)"
    )


def _moment_headline(run, others) -> str:
    m = (run.summary.get("contact") or {}).get("moment") or {}
    if m.get("relative_difference") is None:
        return "no moment to compare"
    return (
        f"{m['along_expected_mean_Nm']:.3f} N m against {m['expected_size_Nm']:.3f} N m "
        f"({100 * m['relative_difference']:+.1f} %)"
    )


def _step_headline(run, others) -> str:
    step = run.summary.get("step") or {}
    parts = [
        f"{name} {100 * s['rms_deviation_fraction']:.2f} %"
        for name, s in step.items()
        if isinstance(s, dict) and "rms_deviation_fraction" in s
    ]
    return "RMS deviation " + ", ".join(parts) if parts else "no step"


def _compliance_headline(run, others) -> str:
    s = run.summary
    mean = abs(s.get("F_int_Fz_mean_in_contact_N", 0.0))
    passive = others.get("compliance-passive")
    if (
        s.get("controller", {}).get("force_term") == "passive"
        or passive is None
        or passive.summary is None
    ):
        return f"{mean:.1f} N in contact, peak {s.get('F_int_Fz_peak_N', 0.0):.0f} N"
    ratio = mean / max(abs(passive.summary.get("F_int_Fz_mean_in_contact_N", 0.0)), 1e-9)
    return f"{mean:.1f} N in contact, {ratio:.2f} x the passive"


def _passive_headline(run, others) -> str:
    s = run.summary
    return (
        f"{abs(s.get('F_int_Fz_mean_in_contact_N', 0.0)):.1f} N normal, "
        f"{abs(s.get('F_int_Fx_mean_N', 0.0)):.1f} N tangential"
    )


def _largest_errors_headline(run, others) -> str:
    return (
        f"errors up to {_cm(run, 'tracking_x_max_m'):.1f} cm (X), "
        f"{_cm(run, 'tracking_z_max_m'):.1f} cm (Z)"
    )


def _circular_headline(run, others) -> str:
    ex, ez = run.summary.get("tracking_x_mean_m", 0.0), run.summary.get("tracking_z_mean_m", 0.0)
    return (
        f"{100 * abs(ex):.1f} cm {'left of' if ex > 0 else 'right of'} and "
        f"{100 * abs(ez):.1f} cm {'above' if ez < 0 else 'below'} the path"
    )


def _velocity_headline(run, others) -> str:
    text = (
        f"RMS {_cm(run, 'tracking_x_rms_m'):.1f} / {_cm(run, 'tracking_z_rms_m'):.1f} cm "
        "(X / Z) at 4 interpolations"
    )
    slow = others.get("linear")
    if slow is None or slow.summary is None:
        return text
    return (
        text + f", {_cm(slow, 'tracking_x_rms_m'):.1f} / "
        f"{_cm(slow, 'tracking_z_rms_m'):.1f} cm at 19"
    )


# the comparisons' tolerances in words (forcer.organizer.criteria.TOLERANCES)
_PRESS_2DOF, _PRESS_6DOF = (percent(TOLERANCES[("steady press", law)]) for law in (None, "six-dof"))
_MOMENT, _STEP = (percent(TOLERANCES[(name, None)]) for name in ("flat moment", "step response"))


# the modules of the experiments that are more than one closed-loop run (forcer.experiments)
ACCURACY, TIMING = "forcer.experiments.accuracy", "forcer.experiments.timing"
SAMPLE_TIME, VELOCITY_TERM = "forcer.experiments.sample_time", "forcer.experiments.velocity_term"
REFUEL = "forcer.experiments.refuel"
FRICTION_ID = "forcer.experiments.friction"


# forcer sweep refuel: the boom's port pose errors (+-1 cm in each horizontal axis, +-4 deg
# in elevation and azimuth), drawn uniformly per trial, under the six-DOF law (the 2-DOF law
# holds the nozzle in the arm's plane and seats few of these ports)
REFUEL_SWEEP_DRAWS = {
    "task.port_dx_m": (-0.01, 0.01),
    "task.port_dy_m": (-0.01, 0.01),
    "task.elevation_error_deg": (-4.0, 4.0),
    "task.azimuth_error_deg": (-4.0, 4.0),
}
REFUEL_SWEEP_DEFAULTS = {
    "task.law=six-dof": "the six-DOF law, realised by admittance; "
    "--set task.law=two-dof for the 2-DOF law"
}


def _lazy(function: str, module: str) -> Callable:
    """``<module>.<function>``, imported when called (keeps ``forcer list`` fast)."""

    def call(*args, **kwargs):
        import importlib

        return getattr(importlib.import_module(module), function)(*args, **kwargs)

    call.__name__ = function
    return call


# the sign proof's figure, registered by module and function as the experiments are (the
# figures module names runs through this one's run_heading: no import circle)
_press_figure = _lazy("press_comparison_figure", "forcer.organizer.plots")


DEFAULT_REGISTRY = Registry(
    [
        Experiment(
            "force-accuracy",
            "thesis Table 5.2: force-sensing accuracy, ready-pose and "
            "multi-pose calibration, and which defect explains it",
            "Table 5.2: errors up to about 4-6 N and 1.5 N m where joints 4 and 6 moved, "
            "blamed on encoder calibration",
            run=_lazy("force_accuracy", ACCURACY),
            verdict=_lazy("force_accuracy_verdict", ACCURACY),
            demo=(DemoRun(cost_s=0.5),),
            progress_unit="steps",
            takes_overrides=False,
            what="Table 5.2: force-sensing accuracy",
            thesis_figure="errors up to 4-6 N and 1.5 N m",
            headline=_lazy("force_accuracy_headline", ACCURACY),
        ),
        Experiment(
            "timing",
            "thesis Table 5.3 on this machine: the servo cycle piece by piece",
            "Table 5.3: 9.85 ms per servo cycle on the PDP-11/73 (law 7.50, interpolation "
            "0.70, force 1.40, overhead 0.25 ms)",
            run=_lazy("timing", TIMING),
            verdict=_lazy("timing_verdict", TIMING),
            demo=(DemoRun(cost_s=12.0),),
            in_quick_demo=False,
            progress_unit="steps",
            takes_overrides=False,
            what="Table 5.3: the servo cycle's time",
            thesis_figure="9.85 ms per cycle (PDP-11/73)",
            headline=_lazy("timing_headline", TIMING),
        ),
        Experiment(
            "stationary",
            "thesis Table 5.4: the stationary test",
            "tracked well but for a 1.5 cm jump in X (stiction) and a 0.5 cm start-up jump, "
            "left uncorrected (section 5.3.1.1)",
            scenario="stationary",
            verdict=_stationary,
            demo=(DemoRun(),),
            what="Table 5.4: stationary test",
            thesis_figure="a 1.5 cm jump in X, left uncorrected",
            headline=_largest_errors_headline,
        ),
        Experiment(
            "linear",
            "thesis Table 5.5: the linear test in free space",
            "tracking errors up to 2.7 cm in X and 6.8 cm in Z mid-way; stick-slip pauses "
            "(section 5.3.1.2)",
            scenario="linear",
            verdict=_linear,
            demo=(DemoRun(),),
            what="Table 5.5: linear test",
            thesis_figure="errors up to 2.7 cm (X), 6.8 cm (Z)",
            headline=_largest_errors_headline,
        ),
        Experiment(
            "circular",
            "thesis Table 5.6: the circle in free space",
            "oscillates about the path, lags it, and runs displaced slightly left of (-X) "
            "and above (+Z) it; stick-slip stops (section 5.3.1.3)",
            scenario="circular",
            verdict=_circular,
            demo=(DemoRun(),),
            what="Table 5.6: circular test",
            thesis_figure="displaced left of and above the path",
            headline=_circular_headline,
        ),
        Experiment(
            "velocity-effects",
            "thesis Table 5.7: the linear test at 4 interpolations",
            "4 interpolations (faster) against 19: faster motion tracks worse (Table 5.7)",
            scenario="velocity-effects",
            verdict=_velocity,
            demo=(DemoRun(),),
            what="Table 5.7: velocity effects",
            thesis_figure="4 interpolations (faster) track worse than 19",
            headline=_velocity_headline,
        ),
        Experiment(
            "compliance-active",
            "thesis section 5.4.1: active compliance on the stiff "
            "plate along the circle of Table 5.6",
            "active compliance: mean normal force 2-3 N, peaks 13 N, about 1/3 of the "
            "passive (section 5.4)",
            scenario="compliance-active",
            verdict=_compliance,
            demo=(
                DemoRun(title=FORCE_TERM_TITLES["hogan"]),
                DemoRun(
                    "thesis-law", ("controller.force_term=thesis",), FORCE_TERM_TITLES["thesis"]
                ),
            ),
            what="Section 5.4.1: active compliance",
            thesis_figure="2-3 N in contact, about 1/3 of the passive",
            headline=_compliance_headline,
        ),
        Experiment(
            "compliance-passive",
            "thesis section 5.4.2: passive compliance (force terms removed) on the same plate",
            "passive compliance (joint-5 PD only): about 10 N normal, 4 N tangential "
            "(section 5.4.2)",
            scenario="compliance-passive",
            verdict=_passive,
            demo=(DemoRun(),),
            what="Section 5.4.2: passive compliance",
            thesis_figure="about 10 N normal, 4 N tangential",
            headline=_passive_headline,
        ),
        Experiment(
            "compliance-active-within-limits",
            "section 5.4.1 with the plate 6 cm lower, so the JR3 stays within its limits",
            "active compliance within the sensor's limits (section 5.4.1)",
            scenario="compliance-active-within-limits",
            verdict=_compliance,
            what="Section 5.4.1 within the JR3's limits",
            thesis_figure="2-3 N in contact, about 1/3 of the passive",
            headline=_compliance_headline,
        ),
        Experiment(
            "velocity-term",
            "the linear test at 4 and 19 interpolations with and without "
            "the commanded-velocity term, on the stiction plant and a frictionless one",
            "recommendation: add the commanded-velocity term (section 6.2)",
            run=_lazy("velocity_term", VELOCITY_TERM),
            verdict=_lazy("velocity_term_verdict", VELOCITY_TERM),
            demo=(DemoRun(cost_s=4.0),),
            in_quick_demo=False,
            what="Recommendation: the commanded-velocity term",
            thesis_figure="recommended (section 6.2); target: the lag removed",
            headline=_lazy("velocity_term_headline", VELOCITY_TERM),
        ),
        Experiment(
            "sample-time",
            "compliance-active at a 14 and a 7 ms servo (10 ms JR3) and at "
            "1 ms with a 1 ms sensor, and the six-DOF law at 1 ms",
            "recommendation: a shorter sample time (a separate force processor, chapter 6)",
            run=_lazy("sample_time", SAMPLE_TIME),
            verdict=_lazy("sample_time_verdict", SAMPLE_TIME),
            validate=_lazy("sample_time_configs", SAMPLE_TIME),
            demo=(DemoRun(cost_s=7.0),),
            in_quick_demo=False,
            what="Recommendation: a shorter sample time",
            thesis_figure="recommended (chapter 6); target: less force ripple",
            headline=_lazy("sample_time_headline", SAMPLE_TIME),
        ),
        Experiment(
            "friction-id",
            "friction and gravity identified on the corke-1994 stiction "
            "plant: velocity sweeps, breakaway ramps, a quasi-static pose sweep",
            "recommendation: 'a statistical study of the PUMA arm' to re-evaluate Coulomb "
            "and viscous friction and estimate stiction (section 6.2)",
            run=_lazy("friction_id", FRICTION_ID),
            verdict=_lazy("friction_id_verdict", FRICTION_ID),
            demo=(DemoRun(cost_s=20.0),),
            in_quick_demo=False,
            progress_unit="steps",
            takes_overrides=False,
            what="Recommendation: friction identification",
            thesis_figure="recommended (section 6.2); target: within 10 %",
            headline=_lazy("friction_id_headline", FRICTION_ID),
        ),
        Experiment(
            "friction-compensation",
            "stationary, linear and circular tests before and "
            "after compensation with the identified friction (stiction) and gravity, and "
            "with the friction observer",
            "recommendation: compensate the identified friction, stiction included, to "
            "remove the stick-slip and the uncorrected errors (sections 5.3.1, 6.2)",
            run=_lazy("friction_compensation", FRICTION_ID),
            verdict=_lazy("friction_compensation_verdict", FRICTION_ID),
            validate=_lazy("identification_folder", FRICTION_ID),
            # the demo's friction-id run has identified already: its files are used
            demo=(
                DemoRun(
                    overrides=("identification={demo}/friction-id",),
                    cost_s=10.0,
                    needs=("friction-id",),
                ),
            ),
            in_quick_demo=False,
            progress_unit="runs",
            what="Recommendation: friction compensation",
            thesis_figure="recommended (sections 5.3.1, 6.2); target: the stationary "
            "error within 1 mm of the frictionless plant's",
            headline=_lazy("friction_compensation_headline", FRICTION_ID),
        ),
        Experiment(
            "refuel",
            "the refuelling task on the UARRSI mock-up, 2-DOF law (--set "
            "task.law=six-dof: the six-DOF law): approach, contact, slide, insert, push, "
            "latch, disconnect, retract",
            "(not a thesis test; the demonstration section 6.2 proposes) the nozzle seated "
            "in the port, the poppet open and the latch engaged, within the JR3's limits",
            run=_lazy("refuel", REFUEL),
            verdict=_lazy("refuel_verdict", REFUEL),
            validate=_lazy("refuel_setup", REFUEL),
            progress_unit="s simulated",
            demo=(DemoRun(cost_s=2.5),),
            in_quick_demo=False,
            lean_run=True,
            sweep_draws=REFUEL_SWEEP_DRAWS,
            sweep_defaults=REFUEL_SWEEP_DEFAULTS,
            # the six-DOF law over drawn port errors, on a seed its settings were not
            # tuned on (docs/refuel.md)
            demo_sweep=DemoSweep(trials=6, full_trials=50, seed=7, overrides=("task.law=six-dof",)),
            what="The refuelling task",
            thesis_figure="(the project's demonstration) seated, poppet open, latch "
            "engaged, within the JR3's limits",
            headline=_lazy("refuel_headline", REFUEL),
            sweep_headline=_lazy("refuel_sweep_headline", REFUEL),
        ),
        Experiment(
            "refuel-elevation",
            "refuelling success against elevation error 0-4 deg, "
            "the 2-DOF and the six-DOF law side by side (--set trials=N seed=S)",
            "(not a thesis test) the rigid mock-up nozzle enters within about 1.8 deg; "
            "the target: at least 90 % at 0 and 1 deg for the 2-DOF law",
            run=_lazy("refuel_elevation", REFUEL),
            verdict=_lazy("refuel_elevation_verdict", REFUEL),
            validate=_lazy("validate_elevation", REFUEL),
            progress_unit="runs",
            # the demo's table: one trial per angle and law (10 runs); forcer demo --full
            # makes the whole table (ten trials each)
            demo=(
                DemoRun(
                    overrides=("trials=1",),
                    title="one trial per angle and law",
                    full_overrides=("trials=10",),
                    cost_s=24.0,
                ),
            ),
            in_quick_demo=False,
            what="Refuelling against elevation error",
            thesis_figure="(the project's target) the 2-DOF law 90 % at 0 and 1 deg",
            headline=_lazy("refuel_elevation_headline", REFUEL),
        ),
        Experiment(
            "plate-press",
            "the sign proof: a static press on the stiff plate under Hogan's "
            "law, the thesis's printed term and the passive law (not a thesis test)",
            "(not a thesis test) Hogan's law gives K d, the printed term "
            "K d / (1 + 2 M / Lambda), the passive law Lambda M^-1 K d (section 4.4.2 and "
            "eq. 3.20 against Appendix A)",
            scenario="plate-press",
            verdict=_press,
            demo=tuple(
                DemoRun(term, (f"controller.force_term={term}",), title)
                for term, title in FORCE_TERM_TITLES.items()
            ),
            figures=_press_figure,
            what="Sign proof: a static press on the plate",
            thesis_figure="(not a thesis test) each law's closed form, within " + _PRESS_2DOF,
            headline=_press_headline,
        ),
        Experiment(
            "six-dof-press",
            "the six-DOF sign proof along world Z: a frictionless static "
            "press on the stiff plate under the six-DOF law at a non-singular tool-down pose "
            "(not a thesis test)",
            "(not a thesis test; the six-DOF law the thesis recommends, section 6.2) "
            "Hogan's term gives K d, the printed term and the passive law their "
            "six-dimensional closed forms",
            scenario="six-dof-press",
            verdict=_press,
            what="Six-DOF sign proof: a press along Z",
            thesis_figure="(not a thesis test) K d, within " + _PRESS_6DOF,
            headline=_press_headline,
        ),
        Experiment(
            "six-dof-wall-press",
            "the six-DOF sign proof along world X, Y and Z: "
            "frictionless static presses on a stiff flat face (a wall facing -x, one facing "
            "-y, a horizontal face) under the six-DOF law at the non-singular tool-down pose "
            "(not a thesis test)",
            "(not a thesis test; the six-DOF law the thesis recommends, section 6.2) "
            f"Hogan's term presses K d along each axis (within {_PRESS_6DOF})",
            scenario="six-dof-wall-press",
            verdict=_press,
            demo=tuple(
                DemoRun(axis, overrides, WALL_TITLES[axis])
                for axis, overrides in WALL_PRESSES.items()
            ),
            in_quick_demo=False,
            what="Six-DOF sign proof: presses along X, Y and Z",
            thesis_figure="(not a thesis test) K d along each axis, within " + _PRESS_6DOF,
            headline=_press_headline,
        ),
        Experiment(
            "six-dof-rotational-press",
            "the six-DOF rotational sign proof: a flat tool "
            "face held flat on a stiff horizontal face, the orientation set point tilted "
            "2 deg about world y and about x, at the non-singular tool-down pose (not a "
            "thesis test)",
            "(not a thesis test; the six-DOF law the thesis recommends, section 6.2) "
            f"Hogan's term presses the moment K_rot theta on the face (within {_MOMENT})",
            scenario="six-dof-rotational-press",
            verdict=_flat_moment,
            demo=tuple(
                DemoRun(axis, overrides, f"set point tilted 2 deg about world {axis}")
                for axis, overrides in ROTATIONAL_PRESSES.items()
            ),
            in_quick_demo=False,
            what="Six-DOF rotational sign proof",
            thesis_figure="(not a thesis test) the moment K_rot theta, within " + _MOMENT,
            headline=_moment_headline,
        ),
        Experiment(
            "misalignment",
            "the tool's flat end pressed on a flat face tilted 4 and 2 deg "
            "under an untilted orientation set point: the restoring moment against K_rot "
            "times the tilt (not a thesis test)",
            "(not a thesis test; the orientation compliance the refuelling task needs) "
            "the tool seats flat on the face and presses the restoring moment K_rot alpha "
            f"(within {_MOMENT})",
            scenario="misalignment",
            verdict=_flat_moment,
            demo=tuple(
                DemoRun(tilt, overrides, f"face tilted {tilt[:-3]} deg")
                for tilt, overrides in MISALIGNMENTS.items()
            ),
            in_quick_demo=False,
            what="Six-DOF: the tool seats on a tilted face",
            thesis_figure="(not a thesis test) the moment K_rot alpha, within " + _MOMENT,
            headline=_moment_headline,
        ),
        Experiment(
            "six-dof-step",
            "free-space steps in position and in orientation under the "
            "six-DOF law at a 1 ms servo, against the designed second-order response (not "
            "a thesis test)",
            "(not a thesis test; the six-DOF law and the shorter sample time the thesis "
            "recommends, section 6.2) each axis follows M e'' + B e' + K e = 0: RMS "
            f"deviation below {_STEP} of the step",
            scenario="six-dof-step",
            verdict=_six_dof_step,
            demo=(
                DemoRun("position", title="position step"),
                DemoRun(
                    "orientation",
                    ("trajectory.step_W_m=[0, 0, 0]", "trajectory.rotation_step_W_deg=[6, -8, 4]"),
                    "orientation step",
                ),
            ),
            in_quick_demo=False,
            what="Six-DOF steps at a 1 ms servo",
            thesis_figure=f"(not a thesis test) RMS deviation below {_STEP} of the step",
            headline=_step_headline,
        ),
    ]
)
