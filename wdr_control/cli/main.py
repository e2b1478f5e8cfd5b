"""The ``wdr-control`` entry point: one sub-command per module of this package."""

from __future__ import annotations

import argparse
import sys

from .. import __version__, interrupts
from ..errors import ConfigError, OutputError, SimulationError
from . import analysis, run, sweep, validate


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="wdr-control",
        description="Heading-control design toolkit for wave driven robots (model of Li et al. 2019). "
        "Angles are degrees clockwise from north at this interface; SI units elsewhere.",
    )
    p.add_argument("--version", action="version", version=f"wdr-control {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    run.add_parser(sub)
    validate.add_parser(sub)
    analysis.add_parsers(sub)
    sweep.add_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` (default: ``sys.argv[1:]``), run the command, return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        args = parser.parse_args(["run", *(argv if argv is not None else sys.argv[1:])])
    interrupts.install()
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        interrupts.take()
        print("wdr-control: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if interrupts.take():  # an error raised by the interrupt (e.g. CasADi's RuntimeError)
            print("wdr-control: interrupted", file=sys.stderr)
            return 130
        if isinstance(exc, (ConfigError, OutputError, SimulationError)):
            print(f"wdr-control: error: {exc}", file=sys.stderr)
            return 2
        raise
