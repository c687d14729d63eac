"""``forcer demo``: the main job for a new user. It makes every demo run the experiment
registry lists (the thesis's tables and findings of chapter 5, the sign proofs, the six-DOF
law, the recommendations of chapter 6, the refuelling task) and the sweeps some experiments
add (the refuelling task over drawn port errors), then writes the report into ./forcer-demo/
(report.html and report.md).

The runs go to a process pool, one worker per core by default, longest first (each demo run
carries its rough cost on one core), so both cores work until the end. A worker runs one demo
run or one sweep trial at a time, silently; this process prints a line as each finishes and
one progress line for the whole demo. ``full`` makes the longer versions the registry names
(more sweep trials, the full elevation table): the report says which was run.

Ctrl-C or SIGTERM stops the runs under way (their arms stop, their results are saved), skips
the rest, and still writes the report of what ran.
"""

from __future__ import annotations

import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path

from forcer.coordinator.history import write_json_atomic
from forcer.coordinator.safety import StopRequest
from forcer.coordinator.sequence import Stop
from forcer.organizer.outdir import prepare_out_dir
from forcer.organizer.registry import DEFAULT_REGISTRY, Registry
from forcer.organizer.sweep import Trial

__all__ = ["DemoItem", "DemoResult", "demo_plan", "run_demo"]

QUICK_OVERRIDES = ("duration_s=1.0",)
PLAN_FILE = "demo.json"


@dataclass(frozen=True)
class DemoItem:
    """One job of the demo: a demo run of an experiment, or a trial of its demo sweep.

    Attributes:
        experiment: the registry name.
        folder: the run folder, relative to the demo folder (a trial's is inside its
            sweep's folder).
        overrides: ``key=value`` items it runs with ("{demo}": the demo's folder).
        cost_s: its rough wall time on one core (the pool starts the longest first).
        needs: the folders of the jobs it waits for.
        sweep: the sweep folder a trial belongs to ("" for a demo run).
        trial: the trial as its sweep planned it (None for a demo run).
    """

    experiment: str
    folder: str
    overrides: tuple
    cost_s: float
    needs: tuple = ()
    sweep: str = ""
    trial: Trial | None = None


@dataclass
class DemoResult:
    """The report's path, the run folders, and the interruption that cut the demo short (or
    None)."""

    report: Path
    folders: list[Path]
    interrupted: Stop | None


def demo_plan(registry: Registry, quick: bool = False, full: bool = False) -> list[DemoItem]:
    """Every job of the demo in registry order: the demo runs, then the sweeps' trials.
    ``quick``: only the experiments marked for the quick demo, scenario runs cut to 1 s, no
    sweeps; ``full``: the longer versions (each demo run's ``full_overrides``, the sweeps'
    ``full_trials``)."""
    from forcer.organizer.sweep import default_draws, parse_uniform, plan_trials

    plan = []
    for experiment in registry:
        if quick and not experiment.in_quick_demo:
            continue
        for demo_run in experiment.demo:
            folder = experiment.name + (f"-{demo_run.suffix}" if demo_run.suffix else "")
            overrides = [*demo_run.overrides, *(demo_run.full_overrides if full else ())]
            if quick and experiment.scenario is not None:
                overrides += QUICK_OVERRIDES
            plan.append(
                DemoItem(experiment.name, folder, tuple(overrides), demo_run.cost_s, demo_run.needs)
            )
    if quick:
        return plan
    for experiment in registry:
        sweep = experiment.demo_sweep
        if sweep is None:
            continue
        folder = f"sweep-{experiment.name}"
        trials = plan_trials(
            {},
            parse_uniform(default_draws(experiment.name)),
            sweep.full_trials if full else sweep.trials,
            sweep.seed,
            sweep.overrides,
        )
        plan += [
            DemoItem(
                experiment.name,
                f"{folder}/{t.folder}",
                t.overrides,
                sweep.cost_s,
                sweep=folder,
                trial=t,
            )
            for t in trials
        ]
    return plan


def _sweep_trials(plan: list[DemoItem], sweep: str) -> list[Trial]:
    """The trials of the sweep in folder ``sweep``, in plan order."""
    trials = []
    for item in plan:
        if item.sweep == sweep:
            assert item.trial is not None  # a sweep's items are its trials
            trials.append(item.trial)
    return trials


def _run_job(item: DemoItem, out: str) -> dict:
    """Run one job into its folder under ``out`` (in a pool worker or in this process) and
    return what the demo's lines need: stop, simulated seconds, wall time; a trial returns its
    sweep outcome. Forcer's own errors become a stop, never a dead demo."""
    from forcer.errors import ForcerError
    from forcer.organizer.results import load_run
    from forcer.organizer.runner import run_experiment
    from forcer.organizer.sweep import run_guarded

    folder = str(Path(out) / item.folder)
    overrides = [o.replace("{demo}", str(Path(out).resolve())) for o in item.overrides]
    wall = time.perf_counter()
    if item.sweep:
        outcome = run_guarded(item.experiment, overrides, folder, keep_history=False)
        return {"stop": outcome["stop"], "outcome": outcome, "wall_s": time.perf_counter() - wall}
    try:
        saved = run_experiment(DEFAULT_REGISTRY.get(item.experiment), folder, overrides)
    except ForcerError as exc:
        return {
            "stop": {"kind": "error", "reason": f"{type(exc).__name__}: {exc}", "signal": None},
            "wall_s": time.perf_counter() - wall,
        }
    except KeyboardInterrupt:  # an experiment that saved what ran, then passed it on
        stop = (load_run(folder).stop if Path(folder, "summary.json").is_file() else None) or {
            "kind": "interrupted",
            "reason": "interrupted",
            "signal": None,
        }
        return {"stop": stop, "wall_s": time.perf_counter() - wall}
    simulated = (saved.summary or {}).get("simulated_s") if saved.kind == "scenario" else None
    return {"stop": saved.stop, "simulated_s": simulated, "wall_s": time.perf_counter() - wall}


def _note(item: DemoItem, result: dict) -> str:
    """The line printed when a job finishes."""
    stop = result["stop"]
    parts = []
    if result.get("simulated_s") is not None:
        parts.append(f"{result['simulated_s']:.1f} s simulated")
    if item.sweep:
        numbers = result["outcome"]["numbers"]
        if "success" in numbers:
            parts.append("success" if numbers["success"] else "failure")
    if stop is not None:
        parts.append(
            stop["reason"] if stop["kind"] == "interrupted" else f"stopped: {stop['reason']}"
        )
    parts.append(f"{result['wall_s']:.1f} s wall")
    return f"{item.folder}: " + ", ".join(parts)


def _worker_start(pids) -> None:
    """A pool worker's initializer: tell the demo its pid (so a stop can reach it), and keep
    a Ctrl-C or SIGTERM that arrives between runs for the next run (runner.note_interrupts)."""
    from forcer.organizer.runner import note_interrupts

    pids.put(os.getpid())
    note_interrupts()


def _execute(plan: list[DemoItem], out: Path, workers: int, outer: StopRequest):
    """Yield (item, result) as jobs finish. At most ``workers`` jobs run at once; a free
    worker takes the longest job whose needs have finished (whatever their outcome: a job
    whose need failed says why itself). Once ``outer`` asks for a stop, no job starts and the
    running ones are asked to stop (SIGTERM to each worker: its run stops at the next servo
    cycle and is saved; a terminal's Ctrl-C has reached the workers already, and a second stop
    request changes nothing)."""
    waiting = sorted(plan, key=lambda item: -item.cost_s)
    finished: set[str] = set()

    def next_job():
        for item in waiting:
            if all(n in finished for n in item.needs):
                waiting.remove(item)
                return item
        return None

    if workers <= 1:
        while outer.reason is None and (item := next_job()) is not None:
            result = _run_job(item, str(out))
            finished.add(item.folder)
            yield item, result
        return
    from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait

    from forcer.organizer.runner import pool_context

    context = pool_context()
    pids = context.SimpleQueue()
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=context, initializer=_worker_start, initargs=(pids,)
    ) as pool:
        running: dict[Future, DemoItem] = {}
        while True:
            while (
                outer.reason is None and len(running) < workers and (item := next_job()) is not None
            ):
                running[pool.submit(_run_job, item, str(out))] = item
            if not running:
                return
            done, _ = wait(running, timeout=0.2, return_when=FIRST_COMPLETED)
            for future in done:
                item = running.pop(future)
                finished.add(item.folder)
                yield item, future.result()
            if outer.reason is not None and waiting:
                waiting.clear()
                while not pids.empty():
                    try:
                        os.kill(pids.get(), signal.SIGTERM)
                    except ProcessLookupError:
                        pass


def run_demo(
    out_dir: str | Path = "forcer-demo",
    quick: bool = False,
    echo=print,
    registry: Registry = DEFAULT_REGISTRY,
    overwrite: bool = False,
    progress=None,
    full: bool = False,
    workers: int | None = None,
) -> DemoResult:
    """Run everything into ``out_dir`` and write the report.

    Args:
        out_dir: the demo's folder (new, empty, or an earlier Forcer output with
            ``overwrite``).
        quick: short runs, no long experiments, no sweeps (a smoke test).
        echo: where the step lines go.
        registry: the experiments; a registry other than the shipped one runs in this
            process (pool workers look experiments up in the shipped registry).
        overwrite: clear an earlier demo first.
        progress: ``progress(label, total, unit)`` -> a context manager with
            ``update(done, total=None)`` (the CLI's progress line); default silent.
        full: the longer versions (see :func:`demo_plan`).
        workers: parallel jobs (default: the machine's cores).
    """
    from forcer.organizer.report import write_report
    from forcer.organizer.runner import handle_signals
    from forcer.organizer.sweep import finish_sweep, start_sweep

    out = prepare_out_dir(out_dir, overwrite)
    start = time.perf_counter()
    plan = demo_plan(registry, quick, full)
    workers = workers or os.cpu_count() or 1
    if registry is not DEFAULT_REGISTRY:
        workers = 1
    echo(
        f"{len(plan)} jobs on {workers} worker{'s' if workers > 1 else ''}"
        + (" (the full versions)" if full else ""),
        flush=True,
    )
    write_json_atomic(
        out / PLAN_FILE,
        {"full": full, "quick": quick, "workers": workers, "jobs": [item.folder for item in plan]},
    )
    sweeps = {}
    for item in plan:
        if item.sweep and item.sweep not in sweeps:
            sweeps[item.sweep] = start_sweep(
                item.experiment,
                out / item.sweep,
                _sweep_trials(plan, item.sweep),
                "the demo's pool",
            )
    outcomes: dict[str, dict] = {name: {} for name in sweeps}
    interrupted, finished = None, 0
    outer = StopRequest()  # Ctrl-C or SIGTERM: stop the runs, skip the rest
    # progress in the jobs' estimated work (their cost_s), so long jobs count for more
    silent = progress or (lambda label, total, unit: _Silent())
    work, done_work = sum(item.cost_s for item in plan), 0.0
    with handle_signals(outer), silent("demo", work, "s of work (estimated)") as line:
        for item, result in _execute(plan, out, workers, outer):
            finished += 1
            done_work += item.cost_s
            echo(f"[{finished}/{len(plan)}] {_note(item, result)}", flush=True)
            line.update(done_work)
            stop = result["stop"]
            if item.sweep:
                outcomes[item.sweep][item.trial.index] = result["outcome"]
            if stop is not None and stop["kind"] == "interrupted" and interrupted is None:
                interrupted = Stop("interrupted", stop["reason"], stop.get("signal"))
        if outer.reason is not None:  # the demo's own signal names the interruption
            interrupted = Stop("interrupted", f"interrupted by {outer.reason}", outer.signal)
        if interrupted is not None:
            line.close(
                f"{interrupted.reason}: {len(plan) - finished} of {len(plan)} jobs did not run"
            )
    for name, record in sweeps.items():
        finish_sweep(out / name, record, outcomes[name], time.perf_counter() - start)
    ran = {item.folder.split("/")[0] for item in plan if (out / item.folder).is_dir()}
    folders = [
        out / name
        for name in dict.fromkeys(item.folder.split("/")[0] for item in plan)
        if name in ran
    ]
    if interrupted is not None:
        echo(
            f"{interrupted.reason}: {len(plan) - finished} of {len(plan)} jobs did not run; "
            "the report shows what ran",
            flush=True,
        )
    html_path, md_path = write_report(folders, out, registry, _about(plan, quick, full))
    size_mb = sum(p.stat().st_size for p in out.rglob("*") if p.is_file()) / 1e6
    echo(
        f"done in {time.perf_counter() - start:.0f} s, {size_mb:.0f} MB in {out}: {html_path} "
        f"and {md_path}"
    )
    return DemoResult(html_path, folders, interrupted)


def _about(plan: list[DemoItem], quick: bool, full: bool) -> str:
    """The report's line on which version of the demo ran."""
    if quick:
        return "Made by forcer demo --quick: short runs, a smoke test, not the results."
    trials: dict[str, int] = {}
    for item in plan:
        if item.sweep:
            trials[item.sweep] = trials.get(item.sweep, 0) + 1
    sweeps = "".join(f"; {name}: {n} trials" for name, n in trials.items())
    if full:
        return f"Made by forcer demo --full, the longer versions{sweeps}."
    return (
        f"Made by forcer demo{sweeps}; forcer demo --full runs the longer versions (more "
        "sweep trials, the whole elevation table)."
    )


class _Silent:
    """The progress line when no one asked for one."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, done, total=None):
        pass

    def close(self, final_note=None, wall_s=None):
        pass
