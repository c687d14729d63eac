"""The ``forcer`` command (thin: parse, call the library, print).

Exit codes: 0 success, 2 bad input (the message names what is wrong and what is allowed).
"""

from __future__ import annotations

import argparse
import sys

from forcer import __version__

SUBCOMMANDS = {
    "demo": "the main job: the thesis's experiments in simulation and the report "
    "(./forcer-demo/report.html, about a minute on 2 cores)",
    "report": "an HTML and Markdown report from saved run folders",
    "model": "summarise a PUMA 560 parameter set beside the thesis's figures",
    "accuracy": "the force-sensing accuracy test of thesis Table 5.2, and what explains it",
    "run": "run an experiment (see 'forcer list') or a scenario file and save its results",
    "sweep": "many runs of an experiment over a grid or random draws of its keys, in parallel",
    "list": "list the experiments",
    "export": "a saved run's history as MCAP (opens in Foxglove), CSV or npz",
    "keys": "every key of a run file and of a refuel run's task (docs/configuration.md)",
}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="forcer",
        description="Compliant-motion control environment for the PUMA 560 "
        "(the 1988 impedance-control thesis, rebuilt).",
    )
    parser.add_argument("--version", action="version", version=f"forcer {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    demo = sub.add_parser("demo", help=SUBCOMMANDS["demo"])
    demo.add_argument("--out", default="forcer-demo", help="output folder (default forcer-demo)")
    demo.add_argument("--quick", action="store_true", help="short runs (a smoke test)")
    demo.add_argument(
        "--full",
        action="store_true",
        help="the longer versions: the refuelling sweep's 50 trials, the whole "
        "elevation table (the report says which ran)",
    )
    demo.add_argument(
        "--workers", type=int, default=None, help="parallel runs (default: the machine's cores)"
    )
    demo.add_argument(
        "--overwrite", action="store_true", help="replace an earlier demo in that folder"
    )
    report = sub.add_parser("report", help=SUBCOMMANDS["report"])
    report.add_argument("folders", nargs="+", help="run folders written by 'forcer run'")
    report.add_argument("--out", default="report", help="output folder (default report)")
    report.add_argument(
        "--overwrite", action="store_true", help="replace an earlier report in that folder"
    )
    model = sub.add_parser("model", help=SUBCOMMANDS["model"])
    source = model.add_mutually_exclusive_group()
    source.add_argument(
        "--preset", default="thesis", help="shipped parameter set (default: thesis; see --list)"
    )
    source.add_argument("--file", help="your own parameter file (TOML, same format)")
    model.add_argument(
        "--payload",
        default="thesis",
        help="payload preset or TOML file, or 'none' for the bare arm (default: thesis)",
    )
    model.add_argument(
        "--list", action="store_true", help="list the shipped parameter sets and payloads"
    )
    model.add_argument(
        "--face-loop",
        action="store_true",
        help="the force loop of a flat tool face held flat at the six-DOF "
        "pose, for several M_rot (the rotational press's design check)",
    )
    accuracy = sub.add_parser("accuracy", help=SUBCOMMANDS["accuracy"])
    accuracy.add_argument(
        "--calibration",
        choices=["ready-pose", "multi-pose", "both"],
        default="both",
        help="calibration before the test poses (default both)",
    )
    accuracy.add_argument(
        "--offsets-deg",
        type=float,
        nargs=3,
        default=[2.0, 0.0, -2.0],
        metavar=("J4", "J5", "J6"),
        help="encoder reading errors of joints 4-6 (default 2 0 -2)",
    )
    accuracy.add_argument(
        "--drift",
        type=float,
        nargs=6,
        default=[0.0] * 6,
        metavar="F",
        help="bias drift after calibration, Fx..Mz (N, N m)",
    )
    accuracy.add_argument(
        "--samples", type=int, default=100, help="samples averaged per reading (default 100)"
    )
    accuracy.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    accuracy.add_argument(
        "--study",
        action="store_true",
        help="also run the defect study: which error gives the thesis's 4-6 N",
    )
    sub.add_parser("list", help=SUBCOMMANDS["list"])
    sub.add_parser("keys", help=SUBCOMMANDS["keys"])
    export = sub.add_parser("export", help=SUBCOMMANDS["export"])
    export.add_argument("folder", help="a run folder written by 'forcer run'")
    export.add_argument(
        "--mcap",
        action="store_true",
        help="as MCAP (FOLDER/run.mcap): one topic per channel group, JSON "
        "messages with schemas; opens in Foxglove",
    )
    export.add_argument(
        "--csv",
        action="store_true",
        help="as CSV (FOLDER/history.csv): column names, units, a row a cycle",
    )
    export.add_argument(
        "--npz", action="store_true", help="as npz (FOLDER/history.npz): one array per channel"
    )
    export.add_argument(
        "--out", default=None, help="the file to write (one format only; default in FOLDER)"
    )
    export.add_argument(
        "--every", type=int, default=1, help="MCAP: keep every n-th servo tick (default 1: all)"
    )
    run = sub.add_parser("run", help=SUBCOMMANDS["run"])
    run.add_argument(
        "scenario", help="an experiment name (see 'forcer list') or a scenario file (TOML)"
    )
    run.add_argument(
        "--out",
        default=None,
        help="output folder (default out/NAME); it must be new or empty, unless --overwrite",
    )
    run.add_argument(
        "--overwrite",
        action="store_true",
        help="clear the output folder first (only one Forcer wrote)",
    )
    run.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a key, e.g. --set controller.M_kg=20 (repeatable)",
    )
    sweep = sub.add_parser("sweep", help=SUBCOMMANDS["sweep"])
    sweep.add_argument(
        "scenario", help="an experiment name (see 'forcer list') or a scenario file (TOML)"
    )
    sweep.add_argument(
        "--trials",
        type=int,
        default=1,
        help="runs of every grid combination, each with its own seed and draws (default 1)",
    )
    sweep.add_argument(
        "--seed",
        type=int,
        default=0,
        help="the sweep's seed; each trial's seed is drawn from it (default 0)",
    )
    sweep.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="run every value of a key, e.g. --grid controller.K_N_per_m=100,"
        "300,1000 (repeatable: every combination)",
    )
    sweep.add_argument(
        "--uniform",
        action="append",
        default=[],
        metavar="KEY=LO,HI",
        help="draw a key uniformly in [LO, HI) for every trial (repeatable)",
    )
    sweep.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a key in every trial (repeatable)",
    )
    sweep.add_argument(
        "--executor",
        choices=["local", "serial", "ray"],
        default="local",
        help="local: a process pool (default); serial: one after another in "
        'this process; ray: Ray (pip install "forcer[ray]")',
    )
    sweep.add_argument(
        "--workers", type=int, default=None, help="parallel trials (default: the machine's cores)"
    )
    sweep.add_argument(
        "--address",
        default=None,
        help="with --executor ray: a running Ray cluster (default: start one here)",
    )
    sweep.add_argument("--out", default=None, help="output folder (default out/sweep-NAME)")
    sweep.add_argument(
        "--overwrite",
        action="store_true",
        help="clear the output folder first (only one Forcer wrote)",
    )
    return parser


def _sweep(args) -> tuple[str, int]:
    from pathlib import Path

    from forcer.errors import ConfigError
    from forcer.organizer import sweep
    from forcer.organizer.outdir import check_out_dir, prepare_out_dir
    from forcer.organizer.progress import Progress
    from forcer.organizer.tables import Table

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers {args.workers}: allowed at least 1")
    grid, uniform = sweep.parse_grid(args.grid), sweep.parse_uniform(args.uniform)
    draws = [] if grid or uniform else sweep.default_draws(args.scenario)
    if draws:
        uniform = sweep.parse_uniform(draws)
    given = {
        **{key: f"--grid {key}={','.join(values)}" for key, values in grid.items()},
        **{key: f"--uniform {key}={low:g},{high:g}" for key, (low, high) in uniform.items()},
        **{item.partition("=")[0].strip(): f"--set {item}" for item in args.set},
    }
    defaults, notes = sweep.default_overrides(args.scenario, given)
    planned = sweep.plan_trials(grid, uniform, args.trials, args.seed, (*defaults, *args.set))
    name = Path(args.scenario).stem
    out = check_out_dir(
        Path(args.out) if args.out else Path("out") / f"sweep-{name}", args.overwrite
    )
    sweep.check_trials(args.scenario, planned, given)  # every config before any folder
    prepare_out_dir(out, args.overwrite)
    print(
        f"sweeping {args.scenario}: {len(planned)} trials on the {args.executor} executor -> {out}",
        flush=True,
    )
    if draws:
        print(
            f"no --grid or --uniform given: {args.scenario}'s own draws, "
            + " ".join(f"--uniform {d}" for d in draws),
            flush=True,
        )
    for note in notes:
        print(note, flush=True)
    with Progress(len(planned), f"sweep {name}", unit="trials", what="") as line:
        record = sweep.run_sweep(
            args.scenario,
            out,
            planned,
            args.executor,
            args.workers,
            args.address,
            progress=lambda done, total: line.update(done),
            notes=notes,
        )
        line.finish(record["wall_s"])
    from forcer.organizer.results import load_run

    saved = load_run(out)
    text = "\n\n".join(Table.from_dict(t).to_markdown() for t in saved.tables)
    return (
        text
        + f"\nwrote {out}/sweep.json, summary.json, tables.json"
        + "".join(f", {p.name}" for p in saved.figures)
        + f" and a folder per trial ({record['wall_s']:.1f} s wall)"
    ), 0


def _progress(label: str, total: float, unit: str = "s simulated"):
    """A progress reporter on stderr (``unit``: what ``total`` counts)."""
    from forcer.organizer.progress import Progress

    unit, _, what = unit.partition(" ")
    return Progress(total, label, unit=unit, what=what)


def _run_lines(saved) -> list[str]:
    """A closed-loop run's numbers: its headline metrics where no check covers them
    (:func:`forcer.organizer.metrics.headline_keys`, named, in their units), then each design
    check that applies with its criterion and verdict
    (:func:`forcer.organizer.results.design_checks`)."""
    from forcer.organizer.metrics import describe, flatten, headline_keys
    from forcer.organizer.results import comparison_applies, design_checks

    summary, config = saved.summary, saved.config()
    checks = design_checks(config, summary)
    checked = tuple(
        prefix
        for prefix, name in (("contact.", "steady press"), ("step.", "step response"))
        if any(c.name == name for c in checks)
    )
    flat = flatten(summary)
    lines = []
    for key in headline_keys(saved, flat):
        if key != "simulated_s" and not key.startswith(checked):
            metric = describe(key)
            value = metric.shown(flat[key])
            lines.append(
                f"  {metric.name} = {value:.4g}" + (f" {metric.unit}" if metric.unit else "")
            )
    if summary.get("stop") is not None and comparison_applies("steady press", config):
        lines.append(
            "  no steady press to compare with its closed form: the run stopped before its end"
        )
    return lines + [f"  check {c.line()}" for c in checks]


def _run(args, registry) -> tuple[str, int]:
    from pathlib import Path

    from forcer.organizer.outdir import check_out_dir
    from forcer.organizer.registry import judge
    from forcer.organizer.runner import run_experiment
    from forcer.organizer.tables import Table

    experiment = registry.resolve(args.scenario)
    out = check_out_dir(
        Path(args.out) if args.out else Path("out") / experiment.name, args.overwrite
    )

    def announced(label, total, unit="s simulated"):  # once the input has been checked
        print(f"running {label} -> {out}", flush=True)
        return _progress(label, total, unit)

    saved = run_experiment(experiment, out, args.set, announced, args.overwrite)
    s, stop = saved.summary, saved.stop
    code = _exit_code(stop)
    # the experiment's verdict, in the report's words, ends the output
    verdict = (
        [f"verdict: {judge(experiment, saved, {}).line()}"]
        if experiment.verdict is not None
        else []
    )
    if stop is not None and stop["kind"] == "interrupted":
        after = f" after {s['simulated_s']:.2f} s simulated" if saved.kind == "scenario" else ""
        return f"{stop['reason']}{after}; what ran is saved in {out}: {_listing(out)}", code
    if saved.kind == "experiment":
        text = "\n\n".join(Table.from_dict(t).to_markdown() for t in saved.tables)
        return "\n".join([text, f"wrote {out}/summary.json, tables.json", *verdict]), code
    head = "ran to the end" if stop is None else f"stopped: {stop['reason']}"
    parts = s.get("sequence_s") or {}
    split = (
        ": " + ", ".join(f"{name.replace('_', ' ')} {v:.2f} s" for name, v in parts.items())
        if len(parts) > 1
        else ""
    )
    lines = [
        f"{head} after {s['simulated_s']:.2f} s simulated{split} "
        f"({s['timing']['wall_s']:.1f} s wall)"
    ]
    lines += _run_lines(saved)
    lines.append(
        f"wrote {out}/summary.json, config.json, history.f64 (forcer export "
        f"{out} --csv for CSV), events.json, "
        + ", ".join(
            (["fault_report.json"] if saved.fault_report is not None else [])
            + [p.name for p in saved.figures]
        )
    )
    return "\n".join(lines + verdict), code


def _listing(out) -> str:
    """A folder's files and subfolders, in one line (what an interrupted run left)."""
    from pathlib import Path

    names = sorted(
        p.name + ("/" if p.is_dir() else "")
        for p in Path(out).iterdir()
        if not p.name.startswith(".")
    )
    return ", ".join(names) or "nothing"


def _exit_code(stop: dict | None) -> int:
    """0, or 130 / 143 when Ctrl-C / SIGTERM interrupted the run (128 + the signal)."""
    if stop is not None and stop["kind"] == "interrupted" and stop.get("signal"):
        return 128 + stop["signal"]
    return 0


def _accuracy(args) -> str:
    import numpy as np

    from forcer.errors import ConfigError
    from forcer.sensing.accuracy import ErrorSources, defect_study, force_accuracy_experiment

    if args.samples < 1:
        raise ConfigError(f"--samples must be at least 1, got {args.samples}")
    sources = ErrorSources(
        encoder_offsets_deg=np.concatenate([np.zeros(3), args.offsets_deg]),
        bias_drift=np.array(args.drift),
        samples_per_reading=args.samples,
    )
    methods = ["ready-pose", "multi-pose"] if args.calibration == "both" else [args.calibration]
    parts = []
    for method in methods:
        result = force_accuracy_experiment(sources=sources, calibration=method, seed=args.seed)
        parts.append(result.table())
        if method == "multi-pose":
            parts.append(
                "encoder corrections found (deg, joints 4-6, to add to the readings; "
                f"the reading errors were {args.offsets_deg}), per run: "
                + "; ".join(np.array2string(o, precision=3) for o in result.estimated_offsets_deg)
            )
    if args.study:
        parts.append(defect_study(seed=args.seed).table())
    return "\n\n".join(parts)


def _overview() -> str:
    lines = [f"forcer {__version__}", "", "commands:"]
    lines += [f"  {name:8s} {text}" for name, text in SUBCOMMANDS.items()]
    lines += ["", "run 'forcer COMMAND --help' for a command's options"]
    return "\n".join(lines)


def _build_arm(preset: str, file: str | None, payload: str):
    from forcer.model import Puma560

    payload_arg = None if payload.lower() == "none" else payload
    if file is not None:
        return Puma560.from_file(file, payload=payload_arg)
    return Puma560.from_preset(preset, payload=payload_arg)


def _quiet_when_closed(*args, **kwargs) -> None:
    """print, falling silent once the reader has gone (``forcer demo | head``): the demo
    goes on and writes its report; its lines are only progress."""
    if _STDOUT_CLOSED[0]:
        return
    try:
        print(*args, **kwargs)
    except BrokenPipeError:
        import os

        _STDOUT_CLOSED[0] = True
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


_STDOUT_CLOSED = [False]


def _demo(args, registry) -> tuple[str, int]:
    from forcer.errors import ConfigError
    from forcer.organizer.demo import run_demo
    from forcer.organizer.outdir import check_out_dir

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers {args.workers}: allowed at least 1")
    if args.quick and args.full:
        raise ConfigError("--quick and --full: give one of them")
    out = check_out_dir(args.out, args.overwrite)
    _quiet_when_closed(
        f"forcer {__version__} demo: the thesis's experiments in simulation -> {out}/", flush=True
    )
    result = run_demo(
        out,
        quick=args.quick,
        echo=_quiet_when_closed,
        registry=registry,
        overwrite=args.overwrite,
        progress=_progress,
        full=args.full,
        workers=args.workers,
    )
    if result.interrupted is not None:
        return (
            f"{result.interrupted.reason}; the report of what ran: {result.report}",
            _exit_code(result.interrupted.as_dict()),
        )
    return f"open {result.report} in a browser (figures are embedded)", 0


def _report(args, registry) -> tuple[str, int]:
    from forcer.organizer.outdir import check_out_dir, prepare_out_dir
    from forcer.organizer.report import write_report

    check_out_dir(args.out, args.overwrite)
    from forcer.organizer.results import load_run

    for folder in args.folders:  # refuse before the output folder is touched
        load_run(folder)
    prepare_out_dir(args.out, args.overwrite)
    html_path, md_path = write_report(args.folders, args.out, registry)
    return f"wrote {html_path} and {md_path}", 0


def _export(args) -> str:
    from pathlib import Path

    from forcer.errors import ConfigError
    from forcer.organizer.export import FORMATS, TOPICS, export_csv, export_mcap, export_npz
    from forcer.organizer.results import load_run

    formats = [f for f in FORMATS if getattr(args, f)]
    if not formats:
        raise ConfigError("forcer export: give at least one of --mcap, --csv, --npz")
    if args.out is not None and len(formats) > 1:
        raise ConfigError(
            f"--out names one file; {len(formats)} formats asked "
            f"({', '.join('--' + f for f in formats)}): export one at a time"
        )
    run = load_run(args.folder)
    if run.history is None:
        raise ConfigError(f"forcer export: {args.folder} has no history to export")
    rows = run.history.rows
    writers = {
        "mcap": lambda path: export_mcap(run, path, args.every),
        "csv": lambda path: export_csv(run, path),
        "npz": lambda path: export_npz(run, path),
    }
    note = " (the history is truncated: the run was killed)" if run.truncated else ""
    lines = []
    for f in formats:
        path = writers[f](Path(args.out) if args.out else Path(args.folder) / FORMATS[f])
        if f == "mcap":
            lines.append(
                f"wrote {path}: {len(range(0, rows, args.every))} ticks "
                f"on {', '.join(TOPICS)} and /events{note}"
            )
        else:
            lines.append(f"wrote {path}: {rows} servo cycles{note}")
    return "\n".join(lines)


def _list(registry) -> str:
    from forcer.organizer.scenario import builtin_scenarios

    lines = ["experiments (forcer run NAME; the thesis finding each reproduces is in the report):"]
    lines += [f"  {e.name:32s} {e.summary}" for e in registry]
    others = [n for n in builtin_scenarios() if n not in registry]
    if others:
        lines += ["other scenario files (forcer run NAME):"] + [f"  {n}" for n in others]
    lines.append("or: forcer run FILE.toml (your own scenario; forcer keys lists the keys)")
    return "\n".join(lines)


def _dispatch(args, registry) -> tuple[str, int]:
    if args.command is None:
        return _overview(), 0
    if args.command == "demo":
        return _demo(args, registry)
    if args.command == "report":
        return _report(args, registry)
    if args.command == "model":
        if args.list:
            from forcer.model import available_payloads, available_presets

            return (
                "parameter sets: "
                + ", ".join(available_presets())
                + "\npayloads: "
                + ", ".join(available_payloads())
                + ", none"
            ), 0
        from forcer.organizer.model_report import face_force_loop_table, model_summary

        arm = _build_arm(args.preset, args.file, args.payload)
        return (face_force_loop_table(arm) if args.face_loop else model_summary(arm)), 0
    if args.command == "accuracy":
        return _accuracy(args), 0
    if args.command == "run":
        return _run(args, registry)
    if args.command == "export":
        return _export(args), 0
    if args.command == "sweep":
        return _sweep(args)
    if args.command == "keys":
        return configuration_reference(), 0
    return _list(registry), 0


def configuration_reference() -> str:
    """docs/configuration.md: every key of a run file and of a refuel run's ``task.`` items,
    with unit, default and allowed values, printed from the schema."""
    from forcer.config import keys_table
    from forcer.experiments.refuel import RefuelKeys
    from forcer.organizer.scenario import RunConfig
    from forcer.task.settings import RefuelSettings

    return "\n".join(
        [
            "# Configuration keys",
            "",
            "Printed from the schema by `forcer keys` (forcer.organizer.scenario.RunConfig, "
            "forcer.task.settings.RefuelSettings); a test keeps this file in step with it.",
            "",
            "## A run file",
            "",
            "A run file is TOML; its tables are the key paths' parts (`[controller.six_dof]`). "
            "Each key may be given with `--set key.path=value` (a TOML value; a bare word is a "
            "string). "
            "Keys left out take their default; `-`: absent unless given.",
            "",
            keys_table(RunConfig),
            "## A refuel run's task",
            "",
            "`forcer run refuel` and the refuel experiments take these as `--set task.<key>=value` "
            "(docs/refuel.md describes the phases).",
            "",
            keys_table(RefuelKeys, "task."),
            keys_table(RefuelSettings, "task."),
        ]
    )


def main(argv: list[str] | None = None, registry=None) -> int:
    """Entry point of the ``forcer`` console script. ``registry``: the experiments to offer
    (default: the shipped ones)."""
    import os

    from forcer.errors import ForcerError

    if registry is None:
        from forcer.organizer.registry import DEFAULT_REGISTRY as registry
    args = _parser().parse_args(argv)
    previous = _terminate_cleanly()
    try:
        text, code = _dispatch(args, registry)
        print(text, flush=True)
        return code
    except ForcerError as exc:
        print(f"forcer: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("forcer: interrupted (Ctrl-C)", file=sys.stderr)
        return 130
    except _Terminated:
        print("forcer: terminated (SIGTERM)", file=sys.stderr)
        return 143
    except BrokenPipeError:
        # the reader went away (forcer list | head -1): end quietly, and keep Python from
        # complaining about the closed stdout at exit
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    finally:
        if previous is not None:
            import signal

            signal.signal(signal.SIGTERM, previous)


class _Terminated(BaseException):
    """SIGTERM outside a run (a run turns it into a clean stop of its own)."""


def _terminate_cleanly():
    """SIGTERM ends the command with one line and exit 143 (main thread only); returns the
    previous handler."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum, frame):
        raise _Terminated

    return signal.signal(signal.SIGTERM, handler)
