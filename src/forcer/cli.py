"""The ``forcer`` command (thin: parse, call the library, print).

Exit codes: 0 success, 2 bad input (the message names what is wrong and what is allowed).
"""

from __future__ import annotations

import argparse
import sys

from forcer import __version__
from forcer.errors import ForcerError

SUBCOMMANDS = {
    "demo": "the main job (for now: a tour of the model; the compliance demo comes with the "
            "organizer)",
    "model": "summarise a PUMA 560 parameter set beside the thesis's figures",
}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="forcer",
        description="Compliant-motion control environment for the PUMA 560 "
                    "(the 1988 impedance-control thesis, rebuilt).",
    )
    parser.add_argument("--version", action="version", version=f"forcer {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.add_parser("demo", help=SUBCOMMANDS["demo"])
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
    return parser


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


def _demo() -> str:
    from forcer.organizer.model_report import model_summary

    return "\n".join([
        f"forcer {__version__} demo",
        "",
        "Built so far: the PUMA 560 model (FGL kinematics, Pinocchio dynamics, the thesis's",
        "links 2-3 closed forms, friction and motors). The experiments of thesis chapter 5",
        "and the refuelling demonstration arrive with the coordinator and organizer.",
        "",
        model_summary(_build_arm("thesis", None, "thesis")),
        "",
        "next: 'forcer model --list', 'forcer model --preset corke-1994'",
    ])


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``forcer`` console script."""
    args = _parser().parse_args(argv)
    try:
        if args.command is None:
            print(_overview())
        elif args.command == "demo":
            print(_demo())
        elif args.command == "model":
            if args.list:
                from forcer.model import available_payloads, available_presets

                print("parameter sets: " + ", ".join(available_presets()))
                print("payloads: " + ", ".join(available_payloads()) + ", none")
            else:
                from forcer.organizer.model_report import model_summary

                print(model_summary(_build_arm(args.preset, args.file, args.payload)))
    except ForcerError as exc:
        print(f"forcer: error: {exc}", file=sys.stderr)
        return 2
    return 0
