"""``wdr-control run [STUDY]``."""

from __future__ import annotations

import argparse
import json
import sys

from ..output.folders import results_folder
from ..output.tables import format_table
from ..runner import default_out, run_study
from ..settings import find_study, load_study
from .common import add_command, logger, progress


def add_parser(sub) -> None:
    r = add_command(
        sub,
        "run",
        cmd_run,
        help="run a study's controllers in closed loop (default: the shipped 'default' study)",
        description="Run every [[controllers]] entry of a study on the wave-resolved plant; "
        "print a metrics table; write DIR/metrics.json, DIR/<controller>.csv "
        "(rows every record_dt_s, default 0.1 s; angles in degrees) and PNG plots.",
        outputs=(
            "results folder (default: results/<study name>/)",
            "print metrics.json alone on stdout (progress on stderr)",
            "skip the PNG plots",
        ),
    )
    r.add_argument(
        "--no-plugins",
        action="store_true",
        help='refuse type = "python" controllers (a study file can otherwise run the Python code it names)',
    )


def cmd_run(args: argparse.Namespace) -> int:
    study = load_study(find_study(args.study))
    log = logger(args.json)
    with results_folder(args.out or default_out(study.name), "run", args.force) as out:  # locked while it runs
        metrics, out, _ = run_study(
            study, out, not args.no_plots, log=log, progress=progress, allow_plugins=not args.no_plugins
        )
    if args.json:
        print(json.dumps(metrics, indent=2))
    else:
        print()
        print(format_table(metrics))
        for name, m in metrics["controllers"].items():
            for w in m["warnings"]:
                print(f"{'FAILED' if m['failed'] else 'warning'}: {name}: {w}")
        print(
            f"\nresults written to {out}/ (metrics.json, one CSV per controller"
            f"{', PNG plots' if not args.no_plots else ''})"
        )
    failed = [n for n, m in metrics["controllers"].items() if m["failed"]]
    if failed:
        print(f"wdr-control: controller(s) failed: {', '.join(failed)} (see warnings in metrics.json)", file=sys.stderr)
        return 1
    return 0
