"""What every command shares: output options, the progress line, logging to the right stream."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable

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
    """A progress callback ``f(fraction)`` that writes one updating line on stderr (after 2 s)."""
    state = {"t0": time.perf_counter(), "shown": False}

    def cb(frac: float) -> None:
        if quiet:
            return
        if time.perf_counter() - state["t0"] > 2.0 or state["shown"]:
            state["shown"] = True
            print(f"\r  {label}: {frac * 100:5.1f} %", end="" if frac < 1 else "\n", file=sys.stderr, flush=True)

    return cb
