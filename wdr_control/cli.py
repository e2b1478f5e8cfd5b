"""Command line: ``wdr-control run|validate|bode|rlocus``.

Angles on the command line, in files and in outputs are degrees clockwise from north;
everything inside is SI and radians.  A user mistake (bad file, bad key) prints one line
naming the file and key and exits with status 2; nothing is left half-written.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from . import __version__
from .tomlcheck import ConfigError


def _progress(label: str, quiet: bool = False):
    state = {"t0": time.perf_counter(), "shown": False}

    def cb(frac: float):
        if quiet:
            return
        if time.perf_counter() - state["t0"] > 2.0 or state["shown"]:
            state["shown"] = True
            print(f"\r  {label}: {frac * 100:5.1f} %", end="" if frac < 1 else "\n", file=sys.stderr, flush=True)

    return cb


def run_study_files(study, out: Path | None, plots: bool, log=print):
    """Run every controller of a study, write results; returns (metrics, out_dir, results)."""
    from .metrics import result_metrics
    from .plotting import plot_study
    from .report import clean_nan, staged_dir, write_csv, write_json
    from .simulation import make_controller, simulate

    if not study.controllers:
        raise ConfigError(study.path, "controllers", "the study has no [[controllers]] to run")
    ctls = [make_controller(spec, study) for spec in study.controllers]  # validate all first
    out = Path(out) if out else Path("results") / study.name
    results = []
    for ctl in ctls:
        log(f"running {ctl.name} ({study.duration_s:g} s, dt {study.dt_s:g} s) ...")
        res = simulate(study, ctl, progress=_progress(ctl.name))
        for msg in res.messages:
            log(f"  {ctl.name}: {msg}")
        results.append(res)
    metrics = clean_nan({"study": study.name, "controllers": {r.controller: result_metrics(r) for r in results}})
    with staged_dir(out) as tmp:
        for r in results:
            write_csv(tmp / f"{r.controller}.csv", r.columns)
        write_json(tmp / "metrics.json", metrics)
        if plots:
            plot_study(results, tmp, study.name)
    return metrics, out, results


def cmd_run(args) -> int:
    from .config import default_study_path, load_study
    from .report import format_table

    path = Path(args.study) if args.study else default_study_path()
    study = load_study(path)
    log = (lambda *a: print(*a, file=sys.stderr)) if args.json else print
    metrics, out, _ = run_study_files(study, args.out, not args.no_plots, log=log)
    if args.json:
        print(json.dumps(metrics, indent=2))
    else:
        print()
        print(format_table(metrics))
        print(f"\nresults written to {out}/ (metrics.json, one CSV per controller"
              f"{', PNG plots' if not args.no_plots else ''})")
    return 0


def cmd_validate(args) -> int:
    from .validation import run_validation

    return run_validation(out=Path(args.out) if args.out else Path("results") / "validation",
                          as_json=args.json, plots=not args.no_plots)


def add_output_options(p: argparse.ArgumentParser, out_help: str, json_help: str, plots_help: str) -> None:
    """The --out DIR / --json / --no-plots options every command shares."""
    p.add_argument("--out", metavar="DIR", help=out_help)
    p.add_argument("--json", action="store_true", help=json_help)
    p.add_argument("--no-plots", action="store_true", help=plots_help)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="wdr-control",
        description="Heading-control design toolkit for wave driven robots (model of Li et al. 2019). "
                    "Angles are degrees clockwise from north at this interface; SI units elsewhere.")
    p.add_argument("--version", action="version", version=f"wdr-control {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    r = sub.add_parser("run", help="run a study's controllers in closed loop (default: studies/default.toml)",
                       description="Run every [[controllers]] entry of a study on the wave-resolved plant; "
                                   "print a metrics table; write DIR/metrics.json, DIR/<controller>.csv "
                                   "(rows every 0.1 s) and PNG plots.")
    r.add_argument("study", nargs="?", help="study TOML file (default: studies/default.toml, the paper scenario)")
    add_output_options(r, "results folder (default: results/<study name>/)",
                       "print metrics.json alone on stdout (progress on stderr)", "skip the PNG plots")
    r.set_defaults(func=cmd_run)
    v = sub.add_parser("validate", help="reproduce the paper's Section 4 and compare (exit 1 if out of tolerance)",
                       description="Run the paper's cases (studies/paper_*.toml), print "
                                   "'quantity | paper | model | tolerance | ok', write figures like Figs. 4-12.")
    add_output_options(v, "figures folder (default: results/validation/)",
                       "print the validation JSON alone on stdout", "skip the figures")
    v.set_defaults(func=cmd_validate)
    try:
        from .analysis.commands import add_parsers
    except ImportError:
        pass
    else:
        add_parsers(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        args = parser.parse_args(["run"] + (argv or []))
    try:
        return int(args.func(args) or 0)
    except ConfigError as exc:
        print(f"wdr-control: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("wdr-control: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
