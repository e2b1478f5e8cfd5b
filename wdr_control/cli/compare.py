"""``wdr-control compare SWEEP --controllers A B ...``: controllers side by side on a held-out sweep."""

from __future__ import annotations

import argparse

from ..output.tables import format_rows
from ..settings.sweep_file import find_sweep, load_sweep
from ..sweep.engines import ENGINES
from ..tuning.compare import LEVEL, format_compare, run_compare
from .common import add_force, add_format, add_quiet, quiet_logger
from .sweep import _int_at_least, format_reach


def add_parser(sub) -> None:
    p = sub.add_parser(
        "compare",
        help="controller files side by side on a (held-out) sweep, with paired IAE ratios",
        description="Run the given controller files on every scenario of a sweep (its base study with its "
        "[[controllers]] replaced by these, judged with the sweep's [criteria]) and print per controller: "
        "passes where the plant allows every criterion, lost control where not forced, IAE p50/p90 (deg s), "
        f"and the paired IAE ratio to the reference (per scenario IAE / IAE of the reference: median and a "
        f"seeded bootstrap {LEVEL * 100:.0f} % interval), what it knew (set-point preview, true state or "
        "measurements, design model) and how it was tuned (the header of a `wdr-control tune` file). "
        "Writes DIR/compare.json, DIR/compare.csv beside the sweep's runs.csv, cases/, summary.json and plots. "
        "Judge a tuned controller on scenarios it was not tuned on: another sweep, or --seed.",
    )
    p.add_argument("sweep", metavar="SWEEP", help="sweep TOML file, or the name of one in ./studies/sweeps/ or shipped")
    p.add_argument(
        "--controllers",
        nargs="+",
        required=True,
        metavar="[NAME=]FILE",
        help="controller files (or shipped names: pid_paper, lqi, cascade_pid, nmpc); NAME= names a row "
        "(default: the file's stem)",
    )
    p.add_argument("--reference", metavar="NAME", help="the controller of the IAE ratios (default: the first)")
    p.add_argument(
        "--seed", type=_int_at_least(0), metavar="N", help="draw the sweep's scenarios with seed N instead of its own"
    )
    p.add_argument("--workers", type=_int_at_least(1), metavar="N", help="worker processes (default: the cores)")
    p.add_argument("--engine", choices=ENGINES, default="local", help="local process pool (default) or Dask")
    p.add_argument("--out", metavar="DIR", help="results folder (default: results/compare-<sweep name>/)")
    p.add_argument(
        "--bootstrap", type=_int_at_least(1), default=2000, metavar="N", help="bootstrap resamples (default 2000)"
    )
    p.add_argument("--bootstrap-seed", type=_int_at_least(0), default=0, metavar="N", help="bootstrap seed (default 0)")
    p.add_argument("--resume", action="store_true", help="keep the finished rows of DIR/runs.csv, run the rest")
    p.add_argument("--no-plots", action="store_true", help="skip the sweep's figures and report.html")
    add_format(p)
    add_quiet(p, "no progress bar on stderr")
    add_force(p)
    p.set_defaults(func=cmd_compare)


def cmd_compare(args: argparse.Namespace) -> int:
    spec = load_sweep(find_sweep(args.sweep))
    if args.seed is not None:
        spec = spec.with_seed(args.seed)
    res = run_compare(
        spec,
        args.controllers,
        reference=args.reference,
        workers=args.workers,
        engine=args.engine,
        out=args.out,
        bootstrap=args.bootstrap,
        bootstrap_seed=args.bootstrap_seed,
        resume=args.resume,
        force=args.force,
        plots=not args.no_plots,
        progress=not (args.no_progress or args.quiet),
        log=quiet_logger(args),
        fmt=args.format,
    )
    print()
    print(
        f"sweep {spec.name} (seed {spec.seed}, {spec.n_scenarios} scenarios); IAE ratio: per scenario, to "
        f"{res.reference}, median with a bootstrap {LEVEL * 100:.0f} % interval ({args.bootstrap} resamples, "
        f"seed {args.bootstrap_seed}); below 1: lower IAE than {res.reference}"
    )
    print(format_rows(format_compare(res.table, res.reference)))
    print(format_reach(res.summary))
    if not args.quiet:
        figures = f", {args.format.upper()} figures, report.html" if not args.no_plots else ""
        print(f"\nresults in {res.out}/ (compare.json, compare.csv, runs.csv, summary.json, cases/{figures})")
    return 0
