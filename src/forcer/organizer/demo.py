"""``forcer demo``: the main job for a new user. It makes every demo run the experiment
registry lists (the sign proof on the plate under three force terms, the compliance pair of
section 5.4, the tracking tests of chapter 5, the force-accuracy, timing and sample-time
experiments), then writes the report into ./forcer-demo/ (report.html and report.md).

Ctrl-C or SIGTERM stops the run under way (the arm stops, its results are saved), skips the
rest, and still writes the report of what ran.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from forcer.coordinator.safety import StopRequest
from forcer.coordinator.sequence import Stop
from forcer.organizer.outdir import prepare_out_dir
from forcer.organizer.registry import DEFAULT_REGISTRY, Registry

__all__ = ["DemoResult", "demo_plan", "run_demo"]

QUICK_OVERRIDES = ("duration_s=1.0",)


@dataclass
class DemoResult:
    """The report's path, the run folders, and the interruption that cut the demo short (or
    None)."""

    report: Path
    folders: list[Path]
    interrupted: Stop | None


def demo_plan(registry: Registry, quick: bool) -> list[tuple]:
    """(experiment, folder name, overrides) of every demo run, in registry order."""
    plan = []
    for experiment in registry:
        if quick and not experiment.in_quick_demo:
            continue
        for demo_run in experiment.demo:
            folder = experiment.name + (f"-{demo_run.suffix}" if demo_run.suffix else "")
            overrides = list(demo_run.overrides)
            if quick and experiment.scenario is not None:
                overrides += QUICK_OVERRIDES
            plan.append((experiment, folder, overrides))
    return plan


def run_demo(out_dir: str | Path = "forcer-demo", quick: bool = False, echo=print,
             registry: Registry = DEFAULT_REGISTRY, overwrite: bool = False,
             progress=None) -> DemoResult:
    """Run everything into ``out_dir`` and write the report.

    Args:
        out_dir: the demo's folder (new, empty, or an earlier Forcer output with
            ``overwrite``).
        quick: short runs, no timing or sample-time (a smoke test).
        echo: where the step lines go.
        registry: the experiments.
        overwrite: clear an earlier demo first.
        progress: ``progress(label, total, unit)`` -> a context manager with
            ``update(done, total=None)`` (the CLI's progress line); default silent.
    """
    from forcer.organizer.report import write_report
    from forcer.organizer.runner import handle_signals, run_experiment

    out = prepare_out_dir(out_dir, overwrite)
    start = time.perf_counter()
    plan = demo_plan(registry, quick)
    folders, interrupted = [], None
    outer = StopRequest()              # Ctrl-C between runs, or during an experiment
    with handle_signals(outer):
        for i, (experiment, name, overrides) in enumerate(plan, start=1):
            folder = out / name
            echo(f"[{i}/{len(plan)}] {name} ...", flush=True)
            saved = run_experiment(experiment, folder, overrides, progress)
            stop = saved.stop
            if saved.kind == "scenario":
                note = f"      {saved.summary['simulated_s']:.1f} s simulated"
                if stop is not None:
                    note += (f", {stop['reason']}" if stop["kind"] == "interrupted"
                             else f", stopped: {stop['reason']}")
                echo(note)
            if stop is not None and stop["kind"] == "interrupted":
                interrupted = Stop("interrupted", stop["reason"], stop.get("signal"))
            folders.append(folder)
            if interrupted is None and outer.reason is not None:
                interrupted = Stop("interrupted", f"interrupted by {outer.reason}", outer.signal)
            if interrupted is not None:
                echo(f"      {interrupted.reason}: the remaining {len(plan) - i} runs skipped")
                break
    html_path, md_path = write_report(folders, out, registry)
    echo(f"done in {time.perf_counter() - start:.0f} s: {html_path} and {md_path}")
    return DemoResult(html_path, folders, interrupted)
