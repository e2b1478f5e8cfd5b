"""``wdr-control replay LOG.csv --study S``: does the model describe my vehicle?"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..identification.replay import RUDDER_MODES, WINDOW_S, replay, write_replay
from ..output.folders import results_folder
from ..output.replay_plots import FORMATS
from ..output.tables import format_rows
from ..runner import default_out
from ..settings import find_study, load_study
from ..settings.log_file import MAX_GAP_FACTOR, parse_mapping, read_log
from .common import STUDY_HELP, add_command, add_quiet, progress, quiet_logger


def add_parser(sub) -> None:
    r = add_command(
        sub,
        "replay",
        cmd_replay,
        help="drive the study's plant with a logged rudder; compare predicted and logged headings and speed",
        description="Read a logged run (CSV, units in the column names: docs/logs.md; the toolkit's own run "
        "CSVs are logs), drive the study's wave-resolved plant ([plant] vehicle, sea, current) with the logged "
        "rudder as the actuator's command from the logged initial state, and print the RMS and largest "
        "heading (deg) and speed (m/s) errors over the run and per window; write DIR/replay.json, "
        "DIR/replay.csv (one row per window), DIR/replay_series.csv and a figure.",
        outputs=(
            "results folder (default: results/replay-<log name>/)",
            "print replay.json alone on stdout (progress on stderr)",
            "skip the figure",
        ),
        study=False,
    )
    r.add_argument("log", metavar="LOG.csv", help="the logged run (docs/logs.md)")
    r.add_argument("--study", required=True, help=STUDY_HELP.replace(" (default: 'default', the paper scenario)", ""))
    r.add_argument(
        "--window-s",
        type=float,
        default=WINDOW_S,
        metavar="S",
        help=f"window of the error table (s, default {WINDOW_S:g})",
    )
    r.add_argument("--format", choices=FORMATS, default="png", help="figure format (default png)")
    r.add_argument(
        "--rudder",
        choices=RUDDER_MODES,
        default="hold",
        help="hold: over each logged interval the actuator moves toward the angle logged at its end, within its "
        "rate limit (default; exact for the toolkit's own logs); linear: the logged angle interpolated at each "
        "plant step is the command",
    )
    r.add_argument(
        "--columns",
        metavar="MAP",
        default="",
        help="log columns of other names, CHANNEL_UNIT=COLUMN,... (e.g. t_s=Time,psi_float_deg=hdg; docs/logs.md)",
    )
    r.add_argument(
        "--max-gap-factor",
        type=float,
        default=MAX_GAP_FACTOR,
        metavar="N",
        help=f"a time step longer than N median steps is a gap, an error (default {MAX_GAP_FACTOR:g})",
    )
    add_quiet(r, "no progress line on stderr")


def cmd_replay(args: argparse.Namespace) -> int:
    log_data = read_log(args.log, parse_mapping(args.columns), args.max_gap_factor)
    study = load_study(find_study(args.study))
    say = quiet_logger(args)
    out = args.out or default_out(f"replay-{Path(args.log).stem}")
    with results_folder(out, "replay", args.force) as folder:
        say(f"replaying {args.log} ({log_data.duration_s:g} s, {len(log_data.t)} rows) on {study.name} ...")
        res = replay(
            log_data, study, args.rudder, args.window_s, progress=progress("replay", args.quiet or args.no_progress)
        )
        write_replay(res, folder, not args.no_plots, args.format)
    summary = res.summary()
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    for w in res.warnings:
        print(f"warning: {w}")
    print(format_table(summary))
    say(
        f"\nresults written to {folder}/ (replay.json, replay.csv, replay_series.csv{', figure' * (not args.no_plots)})"
    )
    return 0


def format_table(summary: dict) -> str:
    """The error table: one row per window and one for the whole run (RMS / largest)."""
    sigs = summary["signals"]
    unit = {s: ("m/s", "mps") if s == "speed" else ("deg", "deg") for s in sigs}
    head = ("window (s)", *(f"{s} rms/max ({unit[s][0]})" for s in sigs))

    def cells(row):
        return tuple(f"{row[f'{s}_rms_{unit[s][1]}']:.3g} / {row[f'{s}_max_{unit[s][1]}']:.3g}" for s in sigs)

    rows = [head]
    rows += [(f"{w['t_start_s']:g}-{w['t_end_s']:g}", *cells(w)) for w in summary["windows"]]
    rows.append(("whole run", *cells(summary["overall"])))
    speed = f"; speed compared: {summary['speed_compared']}" if summary["speed_compared"] else ""
    return f"replay on {summary['study']} (rudder: {summary['rudder_mode']}{speed})\n" + format_rows(rows)
