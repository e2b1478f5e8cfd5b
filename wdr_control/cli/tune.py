"""``wdr-control tune CONTROLLER --sweep TRAIN``: tune a controller file's ``[tune]`` keys."""

from __future__ import annotations

import argparse

from ..settings.sweep_file import find_sweep, load_sweep
from ..sweep.engines import ENGINES
from ..tuning.tune import run_tune
from .common import add_force
from .sweep import _int_at_least


def add_parser(sub) -> None:
    p = sub.add_parser(
        "tune",
        help="tune a controller file's [tune] settings on a training sweep (Optuna TPE)",
        description="Search the settings a controller file lists in its [tune] table (key = { min, max, log }, "
        "in the setting's own unit) on a training sweep: each trial runs the candidate on every scenario and is "
        "scored lexicographically with the sweep's [criteria]: lost control where not forced (fewer), then passes "
        "where reachable (more), then the median IAE (deg s, lower) -- one number, docs/tuning.md. Trials run one "
        "after the other (Optuna TPE seeded with --seed; the same seed gives the same tuned file); --workers "
        "runs a trial's scenarios in parallel. Writes DIR/<controller>.toml (the original file with the tuned "
        "values and a header saying how), DIR/trials.csv, DIR/convergence.png, DIR/tune.json and the Optuna "
        "journal DIR/optuna.log (--resume continues from it). Progress on stderr. Needs the 'tune' extra: "
        "pip install 'wdr-control[tune]'.",
    )
    p.add_argument("controller", metavar="CONTROLLER", help="controller file with a [tune] table, or a shipped name")
    p.add_argument("--sweep", required=True, metavar="TRAIN", help="training sweep file (or a name in studies/sweeps/)")
    p.add_argument("--trials", type=_int_at_least(1), default=50, metavar="N", help="completed trials (default 50)")
    p.add_argument(
        "--workers",
        type=_int_at_least(1),
        default=1,
        metavar="N",
        help="worker processes for a trial's scenarios (default 1: in this process)",
    )
    p.add_argument("--engine", choices=ENGINES, default="local", help="local process pool (default) or Dask")
    p.add_argument("--seed", type=_int_at_least(0), default=0, metavar="N", help="sampler seed (default 0)")
    p.add_argument("--out", metavar="DIR", help="results folder (default: results/tune-<controller>-<sweep>/)")
    p.add_argument("--resume", action="store_true", help="continue the search in DIR (its journal optuna.log)")
    p.add_argument("--no-plots", action="store_true", help="skip convergence.png")
    add_force(p)
    p.set_defaults(func=cmd_tune)


def cmd_tune(args: argparse.Namespace) -> int:
    spec = load_sweep(find_sweep(args.sweep))
    res = run_tune(
        args.controller,
        spec,
        trials=args.trials,
        workers=args.workers,
        engine=args.engine,
        seed=args.seed,
        out=args.out,
        resume=args.resume,
        force=args.force,
        plots=not args.no_plots,
    )
    b, s = res.best, res.best["score"]
    print(f"best of {res.trials} trials: trial {b['number']}, score {s['score']:.4f} ({_parts(s)})")
    for k, v in b["values"].items():
        print(f"  {k} = {v}")
    if res.start is not None:
        print(
            f"the file's own values (trial 0): score {res.start['score']['score']:.4f} ({_parts(res.start['score'])})"
        )
    files = "trials.csv" + (", convergence.png" if not args.no_plots else "")
    print(f"{res.ran} trials run in {res.wall_s:.0f} s wall, {res.cpu_s:.0f} s CPU (this process and its workers)")
    print(f"results in {res.out}/ ({res.tuned_file.name}, {files})")
    return 0


def _parts(s: dict) -> str:
    iae = "-" if s["iae_p50_deg_s"] is None else f"{s['iae_p50_deg_s']:.1f}"
    return f"lost control not forced {s['lost']}, passed {s['passed']} of {s['judged']}, IAE p50 {iae} deg s"
