"""``wdr-control bode`` and ``wdr-control rlocus`` (added to the CLI by :func:`add_parsers`)."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from ..tomlcheck import ConfigError
from .loops import PAPER_PID, PIDGains


_OUTPUT_HELP = ("folder for the PNGs (default: results/analysis/)", "print the analysis JSON alone on stdout",
                "skip the PNGs")


def add_parsers(sub) -> None:
    from ..cli import add_output_options

    b = sub.add_parser("bode", help="linear analysis: Bode plots of the float lag, margins (JSON)",
                       description="Trim and linearise the wave-averaged model for the study's waves/current, "
                                   "plot rudder->psi_G, rudder->psi_F, psi_G->psi_F (phase unwrapped), the "
                                   "equivalent delay, and the loop transfer functions with their margins.")
    b.add_argument("study", nargs="?", help="study TOML (default: studies/default.toml, the paper case)")
    add_output_options(b, *_OUTPUT_HELP)
    b.set_defaults(func=cmd_bode)
    r = sub.add_parser("rlocus", help="linear analysis: root loci of the PID on the float and the glider heading",
                       description="Root locus over the proportional gain (ki, kd fixed) for the float and the "
                                   "glider loop, the paper's gain and the stability limit marked.")
    r.add_argument("study", nargs="?", help="study TOML (default: studies/default.toml, the paper case)")
    r.add_argument("--controller", metavar="NAME", help="PID entry of the study whose gains to use (default: paper PID)")
    add_output_options(r, *_OUTPUT_HELP)
    r.set_defaults(func=cmd_rlocus)


def _study(path):
    from ..config import default_study_path, load_study
    return load_study(path if path else default_study_path())


def _gains(study, name: str | None) -> PIDGains:
    if name is None:
        return PAPER_PID
    for spec in study.controllers:
        if spec.name == name:
            if spec.type != "pid":
                raise ConfigError(study.path, "controllers", f"controller {name!r} is of type {spec.type!r}; "
                                                             "the root locus needs a 'pid' controller")
            s = spec.settings
            # the PID's gains are deg/deg etc., which are the same numbers in SI (linear law)
            return PIDGains(float(s.get("kp", PAPER_PID.kp)), float(s.get("ki", PAPER_PID.ki)),
                            float(s.get("kd", PAPER_PID.kd)), float(s.get("period_s", PAPER_PID.period_s)))
    names = ", ".join(c.name for c in study.controllers) or "none"
    raise ConfigError(study.path, "controllers", f"no controller named {name!r} (the study has: {names})")


def _run(args, gains, which):
    from .report import analyse, scenario_env
    from .trim import TrimError
    study = _study(args.study)
    P, env, heading = scenario_env(study)
    try:
        A = analyse(P, env, heading, gains)
    except TrimError as exc:
        print(f"wdr-control: error: {exc}", file=sys.stderr)
        return 1
    data = A.as_dict()
    data["study"] = study.name
    files = []
    if not args.no_plots:
        from . import plots
        out = Path(args.out) if args.out else Path("results") / "analysis"
        out.mkdir(parents=True, exist_ok=True)
        if which == "bode":
            files.append(plots.bode_figure(A, out / "bode_float_lag.png", _time_domain_lag(study)))
            files.append(plots.loop_bode_figure(A, out / "bode_loops.png"))
        else:
            files.append(plots.rlocus_figure(A, out / "rlocus_pid.png"))
        data["figures"] = [str(f) for f in files]
    if args.json:
        print(json.dumps(_finite(data), indent=2))
    else:
        t, lag, m = data["trim"], data["float_lag"], data["margins"]
        print(f"trim: u = {t['speed_mps']:.3f} m/s, pitch {t['pitch_deg']:.2f} deg, rudder {t['rudder_deg']:.2f} deg, "
              f"psi_G - psi_F {t['heading_difference_deg']:.2f} deg")
        print(f"float lag: low-frequency delay {lag['delay_s']:.2f} s, phase at 0.05 rad/s "
              f"{lag['phase_deg_at_0p05_rad_s']:.1f} deg")
        for k, v in m.items():
            gm = (f"GM {_f(v['gm_db'])} dB at {_f(v['wpc_rad_s'], 3)} rad/s" if v["gm_db"] is not None
                  else "GM infinite (no phase crossover)")
            print(f"{k}: PM {_f(v['pm_deg'])} deg at {_f(v['wgc_rad_s'], 3)} rad/s, {gm}, "
                  f"{'stable' if v['stable'] else 'UNSTABLE'}")
        for k, v in data["stable_kp_range"].items():
            lo = "0" if v["kp_min"] is None else _f(v["kp_min"], 4)
            hi = "infinity" if v["kp_max"] is None else _f(v["kp_max"], 3)
            print(f"{k}: closed loop stable for kp in ({lo}, {hi}), ki and kd fixed")
        for f in files:
            print(f"wrote {f}")
    return 0


def _time_domain_lag(study) -> float | None:
    """Float lag measured on the nonlinear model (the validation's steering case, with the
    study's vehicle), for comparison on the Bode figure."""
    from dataclasses import replace

    from ..config import load_study
    from ..tomlcheck import project_root
    from ..validation import steering_of

    path = project_root() / "studies" / "paper_steering.toml"
    if not path.is_file():
        return None
    st = load_study(path)
    if study is not None:
        st = replace(st, model=study.model)
    return steering_of(st)[0]["float_lag_s"]


def _f(v, nd=1):
    return "n/a" if v is None else f"{v:.{nd}f}"


def _finite(o):
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    return o


def cmd_bode(args) -> int:
    return _run(args, PAPER_PID, "bode")


def cmd_rlocus(args) -> int:
    study = _study(args.study)
    return _run(args, _gains(study, args.controller), "rlocus")
