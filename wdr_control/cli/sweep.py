"""``wdr-control sweep SWEEP``: a robustness sweep of a base study's controllers."""

from __future__ import annotations

import argparse
import json

from ..output.tables import format_rows, sweep_rows
from ..settings.sweep_file import find_sweep, load_sweep, refuse_plugins
from ..sweep import run_sweep
from ..sweep.engines import ENGINES, default_workers, max_workers
from .common import add_force, add_format, add_quiet, quiet_logger


def add_parser(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="robustness sweep: Monte Carlo over sea state, current, noise, set point, plant mismatch",
        description="Draw the scenarios of a sweep file (a base study, [vary] keys as grids or distributions: "
        "uniform, normal, choice, integers; samples; seed), run the base study's controllers on each, judge "
        "them against [criteria] (settling time s, overshoot deg, steady error deg, oscillation p-p deg, solver "
        "failure fraction) and write DIR/runs.csv (one row per scenario x controller, appended as each "
        "scenario finishes), DIR/cases/<scenario>.toml (complete studies: `wdr-control run` reproduces a row), "
        "DIR/summary.json, figures (--format) and DIR/report.html; print pass rate, lost control and IAE (deg s) "
        "p50/p90 per controller, and "
        "the scenarios no controller can settle or keep in control (constant-rudder reach on the true plant). "
        "Ctrl-C exits 130 (SIGTERM: 143) and keeps the finished rows; --resume runs the rest.",
    )
    p.add_argument("sweep", metavar="SWEEP", help="sweep TOML file, or the name of one in ./studies/sweeps/ or shipped")
    p.add_argument("--out", metavar="DIR", help="results folder (default: results/<sweep name>/)")
    p.add_argument(
        "--workers",
        metavar="N",
        type=_int_at_least(1),  # the upper bound is checked by run_sweep (one line naming --workers)
        help=f"worker processes (default: the number of cores, here {default_workers()}; at most 4 per core "
        f"and 256, here {max_workers()}); 1 runs in this process",
    )
    p.add_argument(
        "--engine", choices=ENGINES, default="local", help="local process pool (default) or Dask distributed"
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask scheduler to submit to (tls://host:8786); results are unpickled from it, so give only a "
        "cluster you control; without it --engine dask starts a LocalCluster of N worker processes that only "
        "this process can reach (TLS with a temporary certificate)",
    )
    p.add_argument(
        "--dashboard",
        action="store_true",
        help="serve the local Dask cluster's dashboard on http://127.0.0.1:8787 (default: none)",
    )
    p.add_argument(
        "--resume", action="store_true", help="keep the rows in DIR/runs.csv and run only the missing scenarios"
    )
    p.add_argument(
        "--seed",
        metavar="N",
        type=_int_at_least(0),
        help="draw the scenarios with seed N instead of the file's: a fresh set from the same distributions, "
        "e.g. to check a design on scenarios it was not tuned on (default results folder: "
        "results/<sweep name>-seed<N>/)",
    )
    p.add_argument("--json", action="store_true", help="print summary.json alone on stdout (progress on stderr)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures and report.html")
    add_format(p)
    add_quiet(p, "no progress bar on stderr")
    p.add_argument(
        "--no-plugins",
        action="store_true",
        help='refuse a base study with type = "python" controllers (a study file can otherwise run the Python '
        "code it names), before any scenario is written or run",
    )
    add_force(p)
    p.set_defaults(func=cmd_sweep)


def _int_at_least(low: int):
    """An argparse type: an integer >= ``low`` (a usage error, exit 2, otherwise)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text[:40]!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be >= {low}, got {value}")
        return value

    return parse


def cmd_sweep(args: argparse.Namespace) -> int:
    spec = load_sweep(find_sweep(args.sweep))
    if args.no_plugins:
        refuse_plugins(spec)
    if args.seed is not None:
        spec = spec.with_seed(args.seed)
    if args.scheduler and args.engine != "dask":
        args.engine = "dask"
    log = quiet_logger(args)
    res = run_sweep(
        spec,
        args.out,
        workers=args.workers,
        engine=args.engine,
        scheduler=args.scheduler,
        resume=args.resume,
        plots=not args.no_plots,
        log=log,
        progress=not (args.no_progress or args.quiet),
        force=args.force,
        dashboard=args.dashboard,
        resume_options=("--no-plugins",) if args.no_plugins else (),
        allow_plugins=not args.no_plugins,
        fmt=args.format,
    )
    if args.json:
        print(json.dumps(res.summary, indent=2))
        return 0
    print()
    print(format_table(res.summary))
    print(format_reach(res.summary))
    if args.quiet:
        return 0
    print(
        f"\n{res.summary['finished']} scenarios in {res.summary['wall_s']:.0f} s; results in {res.out}/ "
        "(runs.csv, summary.json, cases/"
        + (f", {args.format.upper()} figures, report.html" if not args.no_plots else "")
        + ")"
    )
    return 0


def format_reach(summary: dict) -> str:
    """The scenarios the plant decides for every controller (constant-rudder reach)."""
    r = summary.get("reach") or {}
    unreach, forced = r.get("settling_unreachable", []), r.get("lost_control_forced", [])
    past = r.get("overshoot_unreachable", [])
    lines = [
        f"\nconstant-rudder reach (true plant, rudder held at 1/4..1/1 of its limit either way from t = 0; "
        "an estimate, the same for every controller): "
        f"{len(unreach)} scenario(s) cannot settle within settling_time_s for any controller"
        + (f" ({', '.join(map(str, unreach))})" if unreach else ""),
        f"  {len(past)} go past the set point by more than overshoot_deg even with full rudder away from it"
        + (f" ({', '.join(map(str, past))})" if past else ""),
        f"  and {len(forced)} lose control for any controller"
        + (f" ({', '.join(map(str, forced))})" if forced else ""),
        "  ('pass where reachable' counts the scenarios where neither settling nor overshoot is out of reach)",
    ]
    if r.get("not_assessed"):
        lines.append(f"  not assessed (set-point schedules, diverging roll-outs): {len(r['not_assessed'])} scenario(s)")
    return "\n".join(lines)


def format_table(summary: dict) -> str:
    """Per controller: runs, pass rate (all runs, and where the plant allows settling), lost
    control (all, and where the plant does not force it), IAE p50/p90/max (deg s)."""
    return format_rows(sweep_rows(summary))
