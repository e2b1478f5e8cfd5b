"""The ``wdr-control`` entry point: one sub-command per module of this package."""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import signal
import sys

from .. import __version__, interrupts
from ..errors import WdrControlError
from ..output import folders
from . import analysis, compare, design_trial, identify, replay, run, sweep, tune, validate

#: exit status after SIGTERM (128 + 15, as a shell reports a process killed by it); Ctrl-C: 130
EXIT_SIGTERM = 143
_terminated = False


def _on_sigterm(signum, frame) -> None:
    """SIGTERM is handled like Ctrl-C (finished sweep rows kept, nothing half-written, the
    resume hint printed), then the exit status is 143."""
    global _terminated
    _terminated = True
    if callable(signal.getsignal(signal.SIGINT)):
        os.kill(os.getpid(), signal.SIGINT)  # through the interrupt handler: it is also recorded
    else:
        raise KeyboardInterrupt


def _interrupted() -> int:
    global _terminated
    was, _terminated = _terminated, False
    print(f"wdr-control: {'terminated' if was else 'interrupted'}", file=sys.stderr)
    return EXIT_SIGTERM if was else 130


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
    replay.add_parser(sub)
    tune.add_parser(sub)
    compare.add_parser(sub)
    identify.add_parser(sub)
    design_trial.add_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` (default: ``sys.argv[1:]``), run the command, return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):  # usage, not a run into the working folder
        parser.print_usage(sys.stderr)
        print("wdr-control: error: a command is required (e.g. 'wdr-control run'; --help lists them)", file=sys.stderr)
        return 2
    interrupts.install()
    old_term = None
    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        with contextlib.suppress(ValueError):  # not the main thread
            old_term = signal.signal(signal.SIGTERM, _on_sigterm)
    folders.use_command(args.command, bool(getattr(args, "force", False)))
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        interrupts.take()
        return _interrupted()
    except Exception as exc:
        if interrupts.take():  # an error raised by the interrupt (e.g. CasADi's RuntimeError)
            return _interrupted()
        if isinstance(exc, WdrControlError):
            print(f"wdr-control: error: {exc}", file=sys.stderr)
            return 2
        if isinstance(exc, OSError) and exc.errno is not None:
            # the machine, not the input: a full disk, a vanished folder, no permission
            where = f"{exc.filename}: " if exc.filename else ""
            full = exc.errno in (errno.ENOSPC, errno.EDQUOT)
            hint = " (the disk is full; nothing half-written is left)" if full else ""
            print(f"wdr-control: error: {where}{exc.strerror or exc}{hint}", file=sys.stderr)
            return 2
        raise
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
        folders.use_command("run")
