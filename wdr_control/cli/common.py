"""What every command shares: output options, the progress line, logging to the right stream."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable

from ..output.figures import FORMATS

STUDY_HELP = (
    "study TOML file, or the name of a study in ./studies/ or shipped with the package "
    "(default: 'default', the paper scenario)"
)


def add_command(
    sub,
    name: str,
    func: Callable[[argparse.Namespace], int],
    help: str,
    description: str,
    outputs: tuple[str, str, str],
    study: bool = True,
) -> argparse.ArgumentParser:
    """A sub-command with the options every command shares: an optional STUDY argument and
    ``--out DIR`` / ``--json`` / ``--no-plots`` (their help texts in ``outputs``)."""
    p = sub.add_parser(name, help=help, description=description)
    if study:
        p.add_argument("study", nargs="?", help=STUDY_HELP)
    out_help, json_help, plots_help = outputs
    p.add_argument("--out", metavar="DIR", help=out_help)
    p.add_argument("--json", action="store_true", help=json_help)
    p.add_argument("--no-plots", action="store_true", help=plots_help)
    add_force(p)
    p.set_defaults(func=func)
    return p


def add_force(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--force",
        action="store_true",
        help="write into a results folder that holds another command's results (e.g. a sweep's); "
        "its files are kept, only same-named files are replaced",
    )


def logger(as_json: bool) -> Callable[..., None]:
    """print to stdout, or to stderr when stdout carries JSON."""
    if as_json:
        return lambda *a: print(*a, file=sys.stderr)
    return print


def progress(label: str, quiet: bool = False) -> Callable[[float], None]:
    """A progress callback ``f(fraction)`` on stderr, shown once the run has taken 2 s: one
    updating line (``\r``) on a terminal, otherwise (a log file, a CI job) one line per 10 %.

    The wall clock only decides whether the line is shown, never anything simulated."""
    state = {"t0": time.perf_counter(), "shown": False, "tenth": 0}
    tty = _isatty(sys.stderr)

    def cb(frac: float) -> None:
        if quiet:
            return
        if not (state["shown"] or time.perf_counter() - state["t0"] > 2.0):
            return
        state["shown"] = True
        if tty:
            print(f"\r  {label}: {frac * 100:5.1f} %", end="" if frac < 1 else "\n", file=sys.stderr, flush=True)
            return
        tenth = int(frac * 10 + 1e-9)
        if tenth > state["tenth"]:
            state["tenth"] = tenth
            print(f"  {label}: {tenth * 10:3d} %", file=sys.stderr, flush=True)

    return cb


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # a replaced or closed stream
        return False


def add_quiet(p: argparse.ArgumentParser, progress_help: str) -> None:
    """``--no-progress`` (no progress line on stderr) and ``--quiet`` (no progress and no
    informational lines; tables, verdicts, warnings and errors are still printed)."""
    p.add_argument("--no-progress", action="store_true", help=progress_help)
    p.add_argument(
        "--quiet",
        "-q",
        action="store_true",
        help="no progress and no informational lines (which controller runs, where results went); the "
        "table, verdicts, warnings and errors are still printed",
    )


#: what ``--quiet`` still prints of a command's log: how to continue an interrupted command
KEPT_WHEN_QUIET = ("interrupted", "continue with:")


def quiet_logger(args: argparse.Namespace) -> Callable[..., None]:
    """:func:`logger` of the command; under ``--quiet`` only the lines that say how to continue
    an interrupted command (:data:`KEPT_WHEN_QUIET`) get through."""
    log = logger(bool(getattr(args, "json", False)))
    if not getattr(args, "quiet", False):
        return log

    def quiet(*a) -> None:
        text = " ".join(map(str, a))
        if any(k in text for k in KEPT_WHEN_QUIET):
            log(*a)

    return quiet


def add_format(p: argparse.ArgumentParser) -> None:
    """``--format png|pdf|svg``: the figures' format (PNG raster, PDF and SVG vector)."""
    p.add_argument(
        "--format",
        choices=FORMATS,
        default=FORMATS[0],
        help="format of the figures: png (raster, default), pdf or svg (vector); report.html embeds them",
    )
