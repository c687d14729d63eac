"""Many runs of one experiment: every combination of a grid of keys, each repeated over
trials with random draws of other keys, run in parallel (``forcer sweep``).

Plan first, run after: the trials, their overrides and their seeds are drawn in this process
from the sweep's seed (``numpy.random.SeedSequence(seed).spawn``), and every trial's config is
checked before any folder exists. A trial's result therefore depends on its index and the
sweep seed only, not on the executor, the number of workers or the order trials finish in.

Executors: "serial" (in this process), "local" (a process pool, default) and "ray"
(``pip install "forcer[ray]"``; a local Ray instance, or a cluster at ``address``). Each trial
is a run folder (``trial-0000`` ...) read back through :mod:`forcer.organizer.results`; the
sweep folder holds ``sweep.json`` (the plan and each trial's outcome), a table of the trials
and histograms of their headline numbers, so ``forcer report`` shows it as an experiment.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from forcer.errors import ConfigError, ForcerError, SetError

__all__ = [
    "EXECUTORS",
    "Trial",
    "default_draws",
    "default_overrides",
    "execute_trials",
    "finish_sweep",
    "histogram_key",
    "parse_grid",
    "parse_uniform",
    "plan_trials",
    "run_guarded",
    "run_sweep",
    "run_trial",
    "start_sweep",
]

EXECUTORS = ("local", "serial", "ray")
MAX_TRIALS = 10_000
# the headline numbers a sweep tabulates and draws, where the trials' summaries have them
# (closed-loop runs; the refuelling task)
_HISTOGRAM_KEYS = (
    "tracking_x_rms_m",
    "tracking_z_rms_m",
    "F_int_Fz_peak_N",
    "contact.normal_force_mean_N",
    "criteria.peak_interface_force_N",
    "criteria.peak_sensor_wrench.Mx_Nm",
    "criteria.peak_sensor_wrench.My_Nm",
    "phase_time_s.INSERT",
    "phase_time_s.PUSH",
)


@dataclass(frozen=True)
class Trial:
    """One run of the sweep: its index, seed, overrides (grid values, draws, the seed) and
    folder name."""

    index: int
    seed: int
    overrides: tuple
    folder: str


def _split_values(text: str) -> list[str]:
    """``a,b,[1, 2],c`` -> ["a", "b", "[1, 2]", "c"]: commas inside brackets or quotes stay."""
    values, depth, quote, start = [], 0, None, 0
    for i, ch in enumerate(text):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            values.append(text[start:i].strip())
            start = i + 1
    values.append(text[start:].strip())
    return values


def _key_value(item: str, option: str) -> tuple[str, str]:
    key, sep, text = item.partition("=")
    if not sep or not key.strip() or not text.strip():
        raise ConfigError(f"{option} {item!r}: expected key.path=values")
    return key.strip(), text


def parse_grid(items) -> dict[str, list[str]]:
    """``--grid key=v1,v2,...`` items -> {key: [values]} (values in TOML syntax)."""
    grid = {}
    for item in items:
        key, text = _key_value(item, "--grid")
        values = _split_values(text)
        if any(not v for v in values):
            raise ConfigError(
                f"--grid {item!r}: an empty value; allowed: values separated by "
                "commas, e.g. controller.K_N_per_m=100,300,1000"
            )
        if key in grid:
            raise ConfigError(f"--grid {key} is given twice")
        grid[key] = values
    return grid


def parse_uniform(items) -> dict[str, tuple[float, float]]:
    """``--uniform key=lo,hi`` items -> {key: (lo, hi)}, finite numbers with lo < hi."""
    uniform = {}
    for item in items:
        key, text = _key_value(item, "--uniform")
        parts = _split_values(text)
        try:
            low, high = (float(p) for p in parts)
        except ValueError:
            raise ConfigError(f"--uniform {item!r}: expected key=lo,hi with two numbers") from None
        if not (math.isfinite(low) and math.isfinite(high) and low < high):
            raise ConfigError(f"--uniform {item!r}: lo and hi must be finite with lo < hi")
        uniform[key] = (low, high)
    return uniform


def plan_trials(
    grid: dict, uniform: dict, trials: int, seed: int, base_overrides=()
) -> list[Trial]:
    """Every grid combination ``trials`` times; each trial draws its uniform keys from its own
    seed and runs with ``seed`` set to it."""
    if not 1 <= trials <= MAX_TRIALS:
        raise ConfigError(f"--trials {trials}: allowed 1..{MAX_TRIALS}")
    if not 0 <= seed < 2**32:
        raise ConfigError(f"--seed {seed}: allowed 0..{2**32 - 1}")
    overlap = set(grid) & set(uniform)
    if overlap:
        raise ConfigError(f"{sorted(overlap)[0]} is both a --grid and a --uniform key")
    combos = list(itertools.product(*grid.values()))
    total = len(combos) * trials
    if total > MAX_TRIALS:
        raise ConfigError(f"the sweep has {total} trials; allowed: at most {MAX_TRIALS}")
    children = np.random.SeedSequence(seed).spawn(total)
    planned = []
    for index, (combo, child) in enumerate(
        zip((c for c in combos for _ in range(trials)), children)
    ):
        rng = np.random.default_rng(child)
        trial_seed = int(child.generate_state(1)[0] % 2**31)
        draws = [f"{key}={rng.uniform(low, high)!r}" for key, (low, high) in uniform.items()]
        overrides = (
            *base_overrides,
            *(f"{k}={v}" for k, v in zip(grid, combo)),
            *draws,
            f"seed={trial_seed}",
        )
        planned.append(Trial(index, trial_seed, overrides, f"trial-{index:04d}"))
    return planned


def _experiment(name: str):
    """The registry entry, or a scenario file of the user's own."""
    from forcer.organizer.registry import DEFAULT_REGISTRY

    return DEFAULT_REGISTRY.resolve(name)


def run_trial(name: str, overrides, folder: str, keep_history: bool = True) -> dict:
    """Run one trial into ``folder`` and return its outcome (what sweep.json keeps): the stop,
    the verdict and the summary's numbers. The function every executor calls. Without
    ``keep_history`` the trial's history is removed once it is judged (the folder keeps its
    config, summary and the rest; see :func:`forcer.organizer.results.drop_history`)."""
    from forcer.organizer.registry import judge
    from forcer.organizer.results import drop_history
    from forcer.organizer.runner import run_experiment

    experiment = _experiment(name)
    wall = time.perf_counter()
    saved = run_experiment(experiment, folder, list(overrides), figures=False)
    verdict = judge(experiment, saved, {})
    if not keep_history:
        drop_history(folder)
    summary = saved.summary or {}
    return {
        "stop": saved.stop,
        "verdict": verdict.status,
        "verdict_text": verdict.text,
        "numbers": _numbers(summary),
        "abort": summary.get("abort"),
        "wall_s": time.perf_counter() - wall,
    }


def _numbers(summary: dict, prefix: str = "") -> dict:
    """The summary's finite numbers and flags (1 or 0), nested keys joined by dots (timing
    left out)."""
    numbers = {}
    for key, value in summary.items():
        if key == "timing":
            continue
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            numbers.update(_numbers(value, name + "."))
        elif isinstance(value, (int, float)) and math.isfinite(value):
            numbers[name] = float(value)
    return numbers


def default_draws(name: str) -> list[str]:
    """The experiment's own ``--uniform`` items (its ``sweep_draws``; none for most)."""
    return [f"{key}={low!r},{high!r}" for key, (low, high) in _experiment(name).sweep_draws.items()]


def default_overrides(name: str, given: dict) -> tuple[list[str], list[str]]:
    """The experiment's sweep defaults (its ``sweep_defaults``) whose keys are not in
    ``given`` ({key: the --set, --grid or --uniform that gives it}), and a line on each
    default: the one every trial runs with, or what replaces it."""
    defaults, notes = [], []
    for item, meaning in _experiment(name).sweep_defaults.items():
        key = item.partition("=")[0]
        if key in given:
            notes.append(f"{given[key]}, in place of {name}'s sweep default {item}")
        else:
            defaults.append(item)
            notes.append(f"every trial: {item} ({name}'s sweep default): {meaning}")
    return defaults, notes


def check_trials(name: str, planned: list[Trial], given: dict | None = None) -> None:
    """Every trial's overrides, checked before any folder exists (ConfigError). ``given``
    ({key: the --grid or --uniform that gives it}): a value refused is said to be that
    option's, not a --set's."""
    from forcer.organizer.scenario import load_run_config

    experiment = _experiment(name)
    for trial in planned:
        try:
            if experiment.scenario is not None:
                load_run_config(experiment.scenario, list(trial.overrides))
            else:
                experiment.check_overrides(trial.overrides)
        except SetError as exc:
            option = (given or {}).get(exc.item.partition("=")[0].strip(), "")
            if not option.startswith(("--grid", "--uniform")):
                raise
            raise ConfigError(f"{option}: {exc.reason}") from None


def start_sweep(name: str, out: Path, planned: list[Trial], executor: str, notes=()) -> dict:
    """Make the sweep folder ``out`` and write its plan (``sweep.json``); return the record
    that :func:`finish_sweep` completes. ``executor``: what runs the trials, in words;
    ``notes``: lines for the table's notes (what every trial runs with, e.g.
    :func:`default_overrides`'s)."""
    from forcer.coordinator.history import write_json_atomic

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    record = {
        "kind": "experiment",
        "name": f"sweep {name}",
        "experiment": name,
        "executor": executor,
        "notes": list(notes),
        "trials": [asdict(t) for t in planned],
    }
    write_json_atomic(out / "sweep.json", record)
    return record


def finish_sweep(out: Path, record: dict, outcomes: dict, wall_s: float) -> None:
    """Write each trial's outcome ({trial index: outcome}; a trial without one did not
    finish) into ``sweep.json``, and the sweep's summary, table and histograms."""
    from forcer.coordinator.history import write_json_atomic

    for t in record["trials"]:
        t["outcome"] = outcomes.get(t["index"])
    record["wall_s"] = wall_s
    record["complete"] = len(outcomes) == len(record["trials"])
    write_json_atomic(Path(out) / "sweep.json", record)
    _write_results(Path(out), record)


def run_sweep(
    name: str,
    out: Path,
    planned: list[Trial],
    executor: str = "local",
    workers: int | None = None,
    address: str | None = None,
    progress=None,
    notes=(),
    keep_histories: bool = True,
) -> dict:
    """Run the planned trials of experiment ``name`` into ``out`` (an empty or new folder,
    see :func:`forcer.organizer.outdir.prepare_out_dir`) and write the sweep's results.
    ``progress(done, total)`` is called as trials finish; ``notes``: see
    :func:`start_sweep`; ``keep_histories``: each trial keeps its history (else only its
    outcome, config and summary). Returns the sweep record, its ``wall_s`` the sweep's wall
    time (the table's note gives it too)."""
    if executor not in EXECUTORS:
        raise ConfigError(f"executor {executor!r}; allowed: {', '.join(EXECUTORS)}")
    record = start_sweep(name, out, planned, executor, notes)
    outcomes: dict[int, dict] = {}
    wall = time.perf_counter()
    try:
        execute_trials(
            name, out, planned, executor, workers, address, progress, outcomes, keep_histories
        )
    finally:
        finish_sweep(out, record, outcomes, time.perf_counter() - wall)
    return record


def execute_trials(
    name: str,
    out: Path,
    planned: list[Trial],
    executor: str = "local",
    workers: int | None = None,
    address: str | None = None,
    progress=None,
    outcomes: dict | None = None,
    keep_histories: bool = True,
) -> dict:
    """Run the planned trials of experiment ``name`` into their folders under ``out`` on the
    executor and return {trial index: outcome} (``outcomes``, filled as trials finish, so a
    caller keeps what finished if the run is interrupted). ``progress(done, total)``;
    ``keep_histories``: see :func:`run_trial`."""
    outcomes = {} if outcomes is None else outcomes
    jobs = [
        (t.index, (name, t.overrides, str(Path(out) / t.folder), keep_histories)) for t in planned
    ]
    for index, outcome in _execute(jobs, executor, workers, address):
        outcomes[index] = outcome
        if progress is not None:
            progress(len(outcomes), len(planned))
    return outcomes


def _execute(jobs, executor: str, workers: int | None, address: str | None):
    """Yield (trial index, outcome) as trials finish."""
    if executor == "serial":
        for index, args in jobs:
            yield index, run_guarded(*args)
        return
    if executor == "local":
        import os
        from concurrent.futures import ProcessPoolExecutor, as_completed

        from forcer.organizer.runner import note_interrupts, noted_signal, pool_context

        n = workers or os.cpu_count() or 1
        with ProcessPoolExecutor(
            max_workers=n, mp_context=pool_context(), initializer=note_interrupts
        ) as pool:
            futures = {pool.submit(run_guarded, *args): index for index, args in jobs}
            seen = set()
            try:
                for future in as_completed(futures):
                    seen.add(future)
                    yield futures[future], future.result()
                    if noted_signal() is not None:  # this process is a pool worker
                        raise KeyboardInterrupt  # told to stop: no more trials
            except BaseException as exc:
                # Ctrl-C (or an error): no new trials; the running ones finish and are kept
                pool.shutdown(wait=True, cancel_futures=True)
                if not isinstance(exc, GeneratorExit):
                    for future, index in futures.items():
                        if (
                            future not in seen
                            and future.done()
                            and not future.cancelled()
                            and future.exception() is None
                        ):
                            yield index, future.result()
                raise
        return
    try:
        import ray
    except ImportError:
        raise ConfigError('the ray executor needs Ray: pip install "forcer[ray]"') from None
    started = not ray.is_initialized()
    if started:
        options = {"address": address} if address else {"num_cpus": workers or None}
        ray.init(include_dashboard=False, log_to_driver=False, **options)
    try:
        remote = ray.remote(run_guarded)
        pending = {remote.remote(*args): index for index, args in jobs}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                yield pending.pop(ref), ray.get(ref)
    finally:
        if started:
            ray.shutdown()


def run_guarded(name, overrides, folder, keep_history: bool = True) -> dict:
    """run_trial, with Forcer's own errors turned into a failed outcome (not a dead sweep)."""
    try:
        return run_trial(name, overrides, folder, keep_history)
    except ForcerError as exc:
        return {
            "stop": {"kind": "error", "reason": f"{type(exc).__name__}: {exc}", "signal": None},
            "verdict": "error",
            "verdict_text": str(exc),
            "numbers": {},
            "wall_s": 0.0,
        }


def _write_results(out: Path, record: dict) -> None:
    """summary.json, tables.json and the histograms of the trials that ran. The table has a
    column per swept key (the overrides that differ between trials; those every trial has
    are in a note and the summary's ``common_overrides``) and per headline number, each
    named by :func:`forcer.organizer.metrics.describe`."""
    from forcer.organizer.metrics import describe
    from forcer.organizer.runner import write_experiment
    from forcer.organizer.tables import Table, format_cell

    done = [t for t in record["trials"] if t["outcome"] is not None]
    keys = [k for k in _HISTOGRAM_KEYS if any(k in t["outcome"]["numbers"] for t in done)]
    successes = [
        t["outcome"]["numbers"]["success"] for t in done if "success" in t["outcome"]["numbers"]
    ]
    settings = [
        dict(o.split("=", 1) for o in t["overrides"] if not o.startswith("seed="))
        for t in record["trials"]
    ]
    common = (
        [f"{k}={v}" for k, v in settings[0].items() if all(s.get(k) == v for s in settings)]
        if settings
        else []
    )
    swept = [
        k
        for k in dict.fromkeys(k for s in settings for k in s)
        if f"{k}={settings[0].get(k)}" not in common
    ]
    flag = [describe("success").name, "failure (phase: reason)"] if successes else []
    table = Table(
        f"Sweep of {record['experiment']}: {len(done)} of {len(record['trials'])} trials",
        [
            "trial",
            *(describe(k).label for k in swept),
            "stop",
            *([] if flag else ["verdict"]),
            *flag,
            *(describe(k).label for k in keys),
        ],
    )
    for t, setting in zip(record["trials"], settings):
        o = t["outcome"]
        if o is None:
            continue
        abort = o.get("abort") or {}
        failure = (
            "-"
            if o["numbers"].get("success")
            else (f"{abort['phase']}: {abort['reason']}" if abort else o["verdict_text"])
        )
        table.add(
            t["folder"],
            *(_shown(k, setting.get(k)) for k in swept),
            o["stop"]["reason"] if o["stop"] else "-",
            *([] if flag else [o["verdict"]]),
            *(["yes" if o["numbers"].get("success") else "no", failure] if flag else []),
            *(_shown(k, o["numbers"].get(k)) for k in keys),
        )
    stopped = sum(1 for t in done if t["outcome"]["stop"] is not None)
    table.notes += record.get("notes", [])
    defaults = {d.partition("=")[0] for d in _experiment(record["experiment"]).sweep_defaults}
    shared = [c.split("=", 1) for c in common if c.split("=", 1)[0] not in defaults]
    if shared:
        table.notes.append(
            "every trial: "
            + ", ".join(f"{describe(k).label} = {format_cell(_shown(k, v))}" for k, v in shared)
        )
    table.notes.append(
        f"{stopped} of {len(done)} trials ended on a stop; executor "
        f"{record['executor']}, {record['wall_s']:.1f} s wall; each trial's "
        "run is in its folder"
    )
    summary = {
        "name": record["name"],
        "experiment": record["experiment"],
        "trials": len(record["trials"]),
        "done": len(done),
        "stopped": stopped,
        "wall_s": record["wall_s"],
        "common_overrides": common,
        "swept": {k: _range(s.get(k) for s in settings) for k in swept},
        "verdicts": {
            v: sum(1 for t in done if t["outcome"]["verdict"] == v)
            for v in sorted({t["outcome"]["verdict"] for t in done})
        },
    }
    if successes:
        summary["success_rate"] = sum(successes) / len(successes)
        table.notes.append(
            f"success in {sum(successes):.0f} of {len(successes)} trials "
            f"({100 * summary['success_rate']:.0f} %)"
        )
        phases: dict[str, int] = {}
        for t in done:
            if not t["outcome"]["numbers"].get("success"):
                phase = (t["outcome"].get("abort") or {}).get("phase", "no abort")
                phases[phase] = phases.get(phase, 0) + 1
        summary["failures_by_phase"] = phases
        if phases:
            table.notes.append(
                "failures by phase: " + ", ".join(f"{p} {n}" for p, n in sorted(phases.items()))
            )
    write_experiment(out, summary, [table])
    _histograms(out, done, keys)


def _number(text):
    """An override's value as a number, or None."""
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def _range(values) -> list | None:
    """[least, largest] of the values that are numbers (a swept key's span), or None."""
    numbers = [n for n in map(_number, values) if n is not None]
    return [min(numbers), max(numbers)] if numbers else None


def _shown(key: str, value):
    """A table cell: a number (or an override's numeric value) in the key's shown unit, to 4
    significant digits; text as it is; "-" for none."""
    if value is None:
        return "-"
    number = value if isinstance(value, (int, float)) else _number(value)
    if number is None:
        return value
    from forcer.organizer.metrics import describe

    return float(f"{describe(key).shown(number):.4g}")


def _histogram_name(key: str) -> str:
    return f"sweep_{key.replace('.', '_')}.png"


def histogram_key(file_name: str) -> str | None:
    """The summary key a sweep's histogram file draws (None for another file)."""
    return next((k for k in _HISTOGRAM_KEYS if _histogram_name(k) == file_name), None)


def _histograms(out: Path, done: list, keys: list) -> None:
    """One PNG per headline number: its distribution over the trials, named and in the unit
    of the catalogue."""
    if not done or not keys:
        return
    from forcer.organizer.metrics import describe
    from forcer.organizer.plots import write_histogram

    for key in keys:
        metric = describe(key)
        values = [
            metric.shown(t["outcome"]["numbers"][key])
            for t in done
            if key in t["outcome"]["numbers"]
        ]
        write_histogram(
            values,
            metric.label,
            f"{metric.name} over {len(values)} trials",
            out / _histogram_name(key),
        )
