"""The ``forcer`` command (thin: parse, call the library, print).

Exit codes: 0 success, 2 bad input (the message names what is wrong and what is allowed).
"""

from __future__ import annotations

import argparse
import sys

from forcer import __version__
from forcer.errors import ConfigError, ForcerError

SUBCOMMANDS = {
    "demo": "the main job: the thesis's experiments in simulation and the report "
            "(./forcer-demo/report.html, about a minute)",
    "report": "an HTML and Markdown report from saved run folders",
    "model": "summarise a PUMA 560 parameter set beside the thesis's figures",
    "accuracy": "the force-sensing accuracy test of thesis Table 5.2, and what explains it",
    "run": "run a scenario (a TOML file or a shipped chapter-5 name) and save its results",
    "list": "list the shipped scenarios",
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
    report = sub.add_parser("report", help=SUBCOMMANDS["report"])
    report.add_argument("folders", nargs="+", help="run folders written by 'forcer run'")
    report.add_argument("--out", default="report", help="output folder (default report)")
    model = sub.add_parser("model", help=SUBCOMMANDS["model"])
    source = model.add_mutually_exclusive_group()
    source.add_argument("--preset", default="thesis",
                        help="shipped parameter set (default: thesis; see --list)")
    source.add_argument("--file", help="your own parameter file (TOML, same format)")
    model.add_argument("--payload", default="thesis",
                       help="payload preset or TOML file, or 'none' for the bare arm "
                            "(default: thesis)")
    model.add_argument("--list", action="store_true",
                       help="list the shipped parameter sets and payloads")
    accuracy = sub.add_parser("accuracy", help=SUBCOMMANDS["accuracy"])
    accuracy.add_argument("--calibration", choices=["ready-pose", "multi-pose", "both"],
                          default="both", help="calibration before the test poses (default both)")
    accuracy.add_argument("--offsets-deg", type=float, nargs=3, default=[2.0, 0.0, -2.0],
                          metavar=("J4", "J5", "J6"),
                          help="encoder reading errors of joints 4-6 (default 2 0 -2)")
    accuracy.add_argument("--drift", type=float, nargs=6, default=[0.0] * 6,
                          metavar="F", help="bias drift after calibration, Fx..Mz (N, N m)")
    accuracy.add_argument("--samples", type=int, default=100,
                          help="samples averaged per reading (default 100)")
    accuracy.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    accuracy.add_argument("--study", action="store_true",
                          help="also run the defect study: which error gives the thesis's 4-6 N")
    sub.add_parser("list", help=SUBCOMMANDS["list"])
    run = sub.add_parser("run", help=SUBCOMMANDS["run"])
    run.add_argument("scenario", help="a run file (TOML) or a shipped scenario "
                                      "(see 'forcer list')")
    run.add_argument("--out", default=None, help="output folder (default out/NAME)")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override a key, e.g. --set controller.M_kg=20 (repeatable)")
    return parser


def _run(args) -> str:
    from pathlib import Path

    from forcer.organizer.experiments import EXPERIMENTS, run_experiment
    from forcer.organizer.runner import run
    from forcer.organizer.scenario import load_run_config

    if args.scenario in EXPERIMENTS:
        out = Path(args.out) if args.out else Path("out") / args.scenario
        print(f"running the {args.scenario} experiment -> {out}", flush=True)
        run_experiment(args.scenario, out, args.set)
        return (out / "table.md").read_text() + f"\nwrote {out}/summary.json, table.md"
    config = load_run_config(args.scenario, args.set)
    out = Path(args.out) if args.out else Path("out") / config.name
    print(f"running {config.name}: {config.duration_s} s at a {config.servo_period_us} us servo "
          f"-> {out}", flush=True)
    result = run(config, out)
    from forcer.organizer.plots import write_figures

    figures = write_figures(out)
    s = result.summary
    lines = [f"{'stopped: ' + result.stop_reason if result.stop_reason else 'ran to the end'}"
             f" after {s['simulated_s']:.2f} s simulated ({s['timing']['wall_s']:.1f} s wall)"]
    for key in ("F_int_Fx_mean_N", "F_int_Fz_mean_N", "F_int_Fz_peak_N", "tracking_x_rms_m",
                "tracking_z_rms_m", "contact_fraction"):
        if key in s:
            lines.append(f"  {key} = {s[key]:.4g}")
    lines.append(f"wrote {out}/summary.json, history.csv, history.npz, events.json, "
                 + ", ".join(p.name for p in figures))
    return "\n".join(lines)


def _accuracy(args) -> str:
    import numpy as np

    from forcer.errors import ConfigError
    from forcer.sensing.accuracy import ErrorSources, defect_study, force_accuracy_experiment

    if args.samples < 1:
        raise ConfigError(f"--samples must be at least 1, got {args.samples}")
    sources = ErrorSources(encoder_offsets_deg=np.concatenate([np.zeros(3), args.offsets_deg]),
                           bias_drift=np.array(args.drift), samples_per_reading=args.samples)
    methods = ["ready-pose", "multi-pose"] if args.calibration == "both" else [args.calibration]
    parts = []
    for method in methods:
        result = force_accuracy_experiment(sources=sources, calibration=method, seed=args.seed)
        parts.append(result.table())
        if method == "multi-pose":
            parts.append("encoder corrections found (deg, joints 4-6, to add to the readings; "
                         f"the reading errors were {args.offsets_deg}), per run: "
                         + "; ".join(np.array2string(o, precision=3)
                                     for o in result.estimated_offsets_deg))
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


def _demo(args) -> str:
    from forcer.organizer.demo import run_demo

    print(f"forcer {__version__} demo: the thesis's experiments in simulation -> {args.out}/",
          flush=True)
    report = run_demo(args.out, quick=args.quick, echo=print)
    return f"open {report} in a browser (figures are embedded)"


def _report(args) -> str:
    from forcer.organizer.report import write_report

    try:
        html_path, md_path = write_report(args.folders, args.out)
    except FileNotFoundError as exc:
        raise ConfigError(str(exc)) from None
    return f"wrote {html_path} and {md_path}"


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``forcer`` console script."""
    args = _parser().parse_args(argv)
    try:
        if args.command is None:
            print(_overview())
        elif args.command == "demo":
            print(_demo(args))
        elif args.command == "report":
            print(_report(args))
        elif args.command == "model":
            if args.list:
                from forcer.model import available_payloads, available_presets

                print("parameter sets: " + ", ".join(available_presets()))
                print("payloads: " + ", ".join(available_payloads()) + ", none")
            else:
                from forcer.organizer.model_report import model_summary

                print(model_summary(_build_arm(args.preset, args.file, args.payload)))
        elif args.command == "accuracy":
            print(_accuracy(args))
        elif args.command == "run":
            print(_run(args))
        elif args.command == "list":
            from forcer.organizer.experiments import EXPERIMENTS
            from forcer.organizer.scenario import builtin_scenarios, scenario_description

            print("scenarios (forcer run NAME):")
            for name in builtin_scenarios():
                print(f"  {name:20s} {scenario_description(name)}")
            print("experiments (forcer run NAME):")
            for name, (_, text) in EXPERIMENTS.items():
                print(f"  {name:20s} {text}")
    except ForcerError as exc:
        print(f"forcer: error: {exc}", file=sys.stderr)
        return 2
    return 0
