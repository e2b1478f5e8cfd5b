"""``wdr-control identify LOG.csv [LOG2.csv ...] --study S --fit KEY ...``: fit model
parameters to logged runs (docs/identification.md)."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from ..identification.fit import FitOptions, identify
from ..identification.keys import parse_keys
from ..identification.report import format_parameters, validate, write_outputs
from ..output.folders import results_folder
from ..runner import default_out
from ..settings import find_study, load_study
from ..settings.log_file import MAX_GAP_FACTOR, parse_mapping, read_log
from .common import STUDY_HELP, add_command, add_quiet, quiet_logger


def add_parser(sub) -> None:
    r = add_command(
        sub,
        "identify",
        cmd_identify,
        help="fit model parameters (dotted model-file keys) to logged runs by multiple-shooting least squares",
        description="Fit the chosen parameters of the study's design model (its wave-averaged variant, the NMPC's "
        "prediction model) and, per log, the initial state and a constant current to the logged headings, yaw "
        "rates and speed (docs/logs.md), by multiple-shooting least squares with a Gauss-Newton method. Prints "
        "the parameters with standard errors and 95 % intervals, flags parameters the logs do not excite or "
        "cannot separate; writes the fitted model file (usable as model = ...), REPORT/fit_report.json, "
        "REPORT/fit_series_<k>.csv and REPORT/fit.png. Degrees at this interface, SI inside.",
        outputs=(
            "the fitted model file (default: REPORT/model.toml)",
            "print fit_report.json alone on stdout (progress on stderr)",
            "skip the figure",
        ),
        study=False,
    )
    next(a for a in r._actions if a.dest == "out").metavar = "FILE"
    r.add_argument("logs", nargs="+", metavar="LOG.csv", help="logged runs (docs/logs.md)")
    r.add_argument("--study", required=True, help=STUDY_HELP.replace(" (default: 'default', the paper scenario)", ""))
    r.add_argument("--fit", action="append", required=True, metavar="KEY",
                   help="a model-file key to fit, e.g. rudder.lift_slope_per_rad (repeat; docs/identification.md "
                   "lists them, with thrust.table_n a factor on the thrust table, rudder.zero_offset_deg an offset "
                   "of the logged rudder)")  # fmt: skip
    r.add_argument("--report", metavar="DIR", help="the report folder (default: results/identify-<first log name>/)")
    r.add_argument(
        "--validate", metavar="LOG", help="a held-out log: replayed on the plant with the nominal and fitted models"
    )
    r.add_argument(
        "--columns",
        metavar="MAP",
        default="",
        help="log columns of other names, CHANNEL_UNIT=COLUMN,... (docs/logs.md)",
    )
    r.add_argument("--max-gap-factor", type=float, default=MAX_GAP_FACTOR, metavar="N",
                   help=f"a time step longer than N median steps is a gap (default {MAX_GAP_FACTOR:g})")  # fmt: skip
    r.add_argument(
        "--step-s",
        type=float,
        default=FitOptions.step_s,
        metavar="S",
        help=f"RK4 step of the fit (s, default {FitOptions.step_s:g})",
    )
    r.add_argument(
        "--interval-s",
        type=float,
        default=FitOptions.interval_s,
        metavar="S",
        help=f"shooting interval (s, default {FitOptions.interval_s:g})",
    )
    r.add_argument("--current", choices=("fit", "study"), default="fit",
                   help="fit a constant current per log (default) or take the study's")  # fmt: skip
    r.add_argument("--threads", type=int, default=1, metavar="N", help="threads evaluating the intervals (default 1)")
    add_quiet(r, "no iteration lines on stderr")


def cmd_identify(args: argparse.Namespace) -> int:
    from ..errors import ConfigError

    if not args.step_s > 0 or not args.interval_s >= args.step_s:
        raise ConfigError(None, "--step-s/--interval-s", "expected 0 < step <= interval (s)")
    mapping = parse_mapping(args.columns)
    logs = [read_log(p, mapping, args.max_gap_factor) for p in args.logs]
    held = read_log(args.validate, mapping, args.max_gap_factor) if args.validate else None
    study = load_study(find_study(args.study))
    params = parse_keys(args.fit, study.model)
    say = quiet_logger(args)
    opts = FitOptions(step_s=args.step_s, interval_s=args.interval_s, fit_current=args.current == "fit",
                      threads=max(1, args.threads))  # fmt: skip
    out = args.report or default_out(f"identify-{Path(args.logs[0]).stem}")
    with results_folder(out, "identify", args.force) as folder:
        say(f"identifying {', '.join(args.fit)} from {len(logs)} log(s) on {study.name} ...")
        t0, c0 = time.perf_counter(), time.process_time()
        res = identify(logs, study, params, opts, progress=None if args.quiet else _stderr)
        timing = {"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0}
        validation = validate(held, study, res) if held is not None else None
        model_out = Path(args.out) if args.out else Path(folder) / "model.toml"
        rep = write_outputs(res, study, list(args.logs), Path(folder), model_out, timing, validation, not args.no_plots)
    if args.json:
        print(json.dumps(rep, indent=2))
        return 0
    for w in res.warnings:
        print(f"warning: {w}")
    print(format_parameters(res))
    for lg, c in zip(args.logs, res.currents):
        print(f"current fitted on {Path(lg).name}: north {c[0]:.3f} m/s, east {c[1]:.3f} m/s")
    if validation:
        n, f = validation["nominal"], validation["fitted"]
        print(f"held-out {validation['log']}: RMS float heading error over {validation['window_s']:g}-s windows "
              f"(mean of windows) nominal {n['mean_window_psi_float_rms_deg']:.3g} deg, fitted "
              f"{f['mean_window_psi_float_rms_deg']:.3g} deg")  # fmt: skip
    say(
        f"fitted model written to {model_out}; report in {folder}/ "
        f"({timing['wall_s']:.1f} s wall, {timing['cpu_s']:.1f} s CPU)"
    )
    return 0


def _stderr(msg: str) -> None:
    import sys

    print(msg, file=sys.stderr)
