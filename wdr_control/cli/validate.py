"""``wdr-control validate``: the paper's Sec. 4, table and figures."""

from __future__ import annotations

import argparse
import json

from ..output.folders import check_out_dir, staged_dir
from ..output.run_report import write_validation_report
from ..output.tables import format_rows
from ..output.validation_plots import plot_validation
from ..output.writers import clean_nan, write_json
from ..runner import default_out
from ..validation import run_validation
from .common import add_command, add_format, logger


def add_parser(sub) -> None:
    p = add_command(
        sub,
        "validate",
        cmd_validate,
        help="reproduce the paper's Section 4 and compare (exit 1 if out of tolerance)",
        description="Run the paper's cases (the shipped studies/paper_*.toml), print "
        "'quantity | paper | model | tolerance | ok', write figures like Figs. 4-12 (the paper's values and "
        "accepted bands drawn), validation.json and report.html (table and figures in one file).",
        outputs=(
            "figures folder (default: results/validation/)",
            "print the validation JSON alone on stdout",
            "skip the figures and report.html",
        ),
        study=False,
    )
    add_format(p)


def cmd_validate(args: argparse.Namespace) -> int:
    log = logger(args.json)
    out = check_out_dir(args.out or default_out("validation"))  # refuse a bad folder before the work
    val = run_validation(log=log)
    report = clean_nan(val.report)
    with staged_dir(out) as tmp:
        write_json(tmp / "validation.json", report)
        if not args.no_plots:  # the figures and report.html
            r = val.runs
            figs = plot_validation(
                tmp, r["longitudinal"], r["longitudinal_study"], r["steering"], r["pid"], val.checks, args.format, True
            )
            log(f"figures written to {out}/ ({', '.join(f.name for f in figs.paths)})")
            write_validation_report(tmp, val.checks, val.ok, figs)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        rows = [("quantity", "paper", "model", "tolerance", "ok", "role")] + [c.row() for c in val.checks]
        print(format_rows(rows, sep=" | ", rule="-+-"))
        print(f"\n{'all quantities within tolerance' if val.ok else 'SOME QUANTITIES OUT OF TOLERANCE'}")
    return 0 if val.ok else 1
