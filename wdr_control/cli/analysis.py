"""``wdr-control bode`` and ``wdr-control rlocus``: the linear analysis of a study."""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace

from ..analysis import analyse_study
from ..errors import TrimError
from ..output import analysis_plots as plots
from ..output.folders import results_folder, staged_dir
from ..output.writers import clean_nan
from ..runner import default_out
from ..settings import find_study, load_study, refuse_plugins, shipped_file
from ..validation import steering_of
from .common import add_command, logger

_OUTPUT_HELP = (
    "folder for the PNGs (default: results/analysis/)",
    "print the analysis JSON alone on stdout",
    "skip the PNGs",
)


def add_parsers(sub) -> None:
    b = add_command(
        sub,
        "bode",
        cmd_bode,
        help="linear analysis: Bode plots of the float lag, margins (JSON)",
        description="Trim and linearise the wave-averaged model for the study's waves/current, "
        "plot rudder->psi_G, rudder->psi_F, psi_G->psi_F (phase unwrapped, degrees; frequency in rad/s), "
        "the equivalent delay (s), and the loop transfer functions of the study's PID and LQI with "
        "their margins.",
        outputs=_OUTPUT_HELP,
    )
    r = add_command(
        sub,
        "rlocus",
        cmd_rlocus,
        help="linear analysis: root loci of the PID on the float and the glider heading",
        description="Root locus over the proportional gain (ki, kd fixed) for the float and the "
        "glider loop, the study's gain and the stability limit marked.",
        outputs=_OUTPUT_HELP,
    )
    for p in (b, r):
        p.add_argument(
            "--no-plugins",
            action="store_true",
            help='refuse a study with type = "python" controllers (a study file can otherwise run the Python code '
            "it names)",
        )
    r.add_argument(
        "--controller",
        metavar="NAME",
        help="PID entry of the study whose gains to use (default: its first PID, else the shipped pid_paper; "
        "the command names the one it analyses)",
    )


def _time_domain_lag(study) -> float:
    """Float lag measured on the nonlinear model (the validation's steering case, with the
    study's vehicle), for comparison on the Bode figure."""
    st = replace(
        load_study(shipped_file("studies", "paper_steering")), model=study.model, plant_model=study.plant_model
    )
    return steering_of(st)[0]["float_lag_s"]


def _run(args: argparse.Namespace, which: str, pid_name: str | None = None) -> int:
    study = load_study(find_study(args.study))
    if args.no_plugins:
        refuse_plugins(study)
    if args.no_plots:
        return _analyse(args, which, study, None, pid_name)
    # bode and rlocus share results/analysis/: each keeps the other's figures
    with results_folder(args.out or default_out("analysis"), which, args.force) as out:
        return _analyse(args, which, study, out, pid_name)


def _analyse(args: argparse.Namespace, which: str, study, out, pid_name: str | None) -> int:
    try:
        A = analyse_study(study, pid=pid_name)
    except TrimError as exc:
        print(f"wdr-control: error: {exc}", file=sys.stderr)
        return 1
    data = A.as_dict()
    data["study"] = study.name
    data["controllers_analysed"] = analysed = _analysed(study, A, which)
    log = logger(args.json)
    for kind, c in analysed.items():
        if c["shipped_fallback"]:
            log(
                f"analysing {kind.upper()} {c['name']!r} from {c['source']}: the study has no {kind} controller, "
                f"so the shipped {c['name']} is analysed (name one in the study to analyse your own)"
            )
        else:
            log(f"analysing {kind.upper()} {c['name']!r} of the study, settings from {c['source']}")
    if out is not None:
        with staged_dir(out) as tmp:
            names = []
            if which == "bode":
                names.append(plots.bode_figure(A, tmp / "bode_float_lag.png", _time_domain_lag(study)).name)
                names.append(plots.loop_bode_figure(A, tmp / "bode_loops.png").name)
            else:
                names.append(plots.rlocus_figure(A, tmp / "rlocus_pid.png").name)
        data["figures"] = [str(out) + "/" + n for n in names]
    if args.json:
        print(json.dumps(clean_nan(data), indent=2))
        return 0
    t, lag, m = data["trim"], data["float_lag"], data["margins"]
    print(
        f"trim: u = {t['speed_mps']:.3f} m/s, pitch {t['pitch_deg']:.2f} deg, rudder {t['rudder_deg']:.2f} deg, "
        f"psi_G - psi_F {t['heading_difference_deg']:.2f} deg"
    )
    print(
        f"float lag: low-frequency delay {lag['delay_s']:.2f} s, phase at 0.05 rad/s "
        f"{lag['phase_deg_at_0p05_rad_s']:.1f} deg"
    )
    for k, v in m.items():
        gm = (
            f"GM {_f(v['gm_db'])} dB at {_f(v['wpc_rad_s'], 3)} rad/s"
            if v["gm_db"] is not None
            else "GM infinite (no phase crossover)"
        )
        print(
            f"{k}: PM {_f(v['pm_deg'])} deg at {_f(v['wgc_rad_s'], 3)} rad/s, {gm}, "
            f"{'stable' if v['stable'] else 'UNSTABLE'}"
        )
    pc = data["closed_loop_pole_count"]
    print(
        f"closed-loop poles: PID on the glider {pc['pid_glider']}, PID on the float {pc['pid_float']} "
        f"(linearised plant: {data['plant_states']} states); trim rudder {t['rudder_deg']:.2f} deg "
        "holds the course in the study's current"
    )
    for k, v in data["stable_kp_range"].items():
        lo = "0" if v["kp_min"] is None else _f(v["kp_min"], 4)
        hi = "infinity" if v["kp_max"] is None else _f(v["kp_max"], 3)
        print(f"{k}: closed loop stable for kp in ({lo}, {hi}), ki and kd fixed")
    for f in data.get("figures", []):
        print(f"wrote {f}")
    return 0


def _analysed(study, A, which: str) -> dict:
    """Which controllers the analysis used: ``{kind: {name, source, shipped_fallback}}`` (``bode``:
    the PID and the LQI; ``rlocus``: the PID); ``shipped_fallback`` when the study has no entry of
    that kind and the shipped file was analysed instead."""
    out = {}
    for kind, ctl in (("pid", A.pid), ("lqi", A.lqi)) if which == "bode" else (("pid", A.pid),):
        own = any(s.name == ctl.name and s.type == kind for s in study.controllers)
        out[kind] = {"name": ctl.name, "source": str(ctl.context.source), "shipped_fallback": not own}
    return out


def _f(v, nd=1):
    return "n/a" if v is None or not math.isfinite(v) else f"{v:.{nd}f}"


def cmd_bode(args: argparse.Namespace) -> int:
    return _run(args, "bode")


def cmd_rlocus(args: argparse.Namespace) -> int:
    return _run(args, "rlocus", args.controller)
