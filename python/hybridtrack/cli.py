"""The ``hybridtrack`` command line: a thin layer over the library.

Each subcommand lives in its own module under ``hybridtrack/_cli`` with two functions,
``add_parser(subparsers)`` and ``run(args) -> int``; this file only collects them.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .errors import HybridTrackError

#: Subcommands in the order ``--help`` lists them; a module that is missing is skipped.
SUBCOMMANDS = ("demo", "synth", "train", "calibrate", "check_calibration", "track", "live", "evaluate", "export", "batch")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hybridtrack",
        description="Markerless multi-view 3D human motion tracking: a body model fitted to the visual hull.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f"hybridtrack._cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"hybridtrack._cli.{name}":
                continue
            raise
        p = module.add_parser(sub)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except HybridTrackError as exc:
        print(f"hybridtrack {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"hybridtrack {args.command}: interrupted; finished frames were kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
