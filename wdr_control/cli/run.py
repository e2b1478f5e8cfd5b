"""``wdr-control run [STUDY]``."""

from __future__ import annotations

import argparse
import json
import sys

from ..output.folders import results_folder
from ..output.tables import describe_criteria, format_table, format_verdicts
from ..runner import default_out, run_study
from ..settings import Criteria, find_study, load_study
from .common import add_command, add_format, add_quiet, progress, quiet_logger


def add_parser(sub) -> None:
    r = add_command(
        sub,
        "run",
        cmd_run,
        help="run a study's controllers in closed loop (default: the shipped 'default' study)",
        description="Run every [[controllers]] entry of a study on the wave-resolved plant; "
        "print a metrics table and each controller's verdict against the study's [criteria] (else the "
        f"defaults, those of the shipped sweep: {describe_criteria(Criteria()).replace('%', '%%')}; a run "
        "ending less than 100 s after its last set-point change is not judged on the steady state); write "
        "DIR/metrics.json, "
        "DIR/<controller>.csv (rows every record_dt_s, default 0.1 s; angles in degrees), figures (--format) and "
        "DIR/report.html (tables and figures in one self-contained file).",
        outputs=(
            "results folder (default: results/<study name>/)",
            "print metrics.json alone on stdout (progress on stderr)",
            "skip the figures and report.html",
        ),
    )
    r.add_argument(
        "--no-plugins",
        action="store_true",
        help='refuse type = "python" controllers (a study file can otherwise run the Python code it names)',
    )
    r.add_argument(
        "--check",
        action="store_true",
        help="exit with status 1 when a closed-loop controller fails a criterion or could not be judged on "
        "one (e.g. for a CI job); open-loop entries are not judged",
    )
    add_quiet(r, "no progress line on stderr")
    add_format(r)


def cmd_run(args: argparse.Namespace) -> int:
    study = load_study(find_study(args.study))
    log = quiet_logger(args)
    quiet = args.quiet or args.no_progress
    with results_folder(args.out or default_out(study.name), "run", args.force) as out:  # locked while it runs
        metrics, out, _ = run_study(
            study,
            out,
            not args.no_plots,
            log=log,
            progress=lambda name: progress(name, quiet),
            allow_plugins=not args.no_plugins,
            fmt=args.format,
        )
    if args.json:
        print(json.dumps(metrics, indent=2))
    else:
        print()
        print(format_table(metrics))
        for name, m in metrics["controllers"].items():
            for w in m["warnings"]:
                print(f"{'FAILED' if m['failed'] else 'warning'}: {name}: {w}")
        which = "the defaults" if study.criteria == Criteria() else "the study's [criteria]"
        print(f"\ncriteria ({which}): {describe_criteria(study.criteria)}")
        print(format_verdicts(metrics))
        if not args.quiet:
            print(
                f"\nresults written to {out}/ (metrics.json, one CSV per controller"
                f"{f', {args.format.upper()} figures, report.html' if not args.no_plots else ''})"
            )
    failed = [n for n, m in metrics["controllers"].items() if m["failed"]]
    if failed:
        print(f"wdr-control: controller(s) failed: {', '.join(failed)} (see warnings in metrics.json)", file=sys.stderr)
        return 1
    if args.check:
        judged = {n: m["criteria"] for n, m in metrics["controllers"].items() if m.get("criteria")}
        missed = [n for n, v in judged.items() if not v["pass"]]
        if missed:
            print(f"wdr-control: --check: criteria not met by {', '.join(missed)}", file=sys.stderr)
            return 1
    return 0
