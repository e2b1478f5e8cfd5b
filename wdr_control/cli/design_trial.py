"""``wdr-control design-trial --study S --fit KEY ...``: a rudder sequence that makes the chosen
parameters identifiable, with their predicted standard errors (docs/identification.md)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from ..errors import ConfigError
from ..identification.keys import parse_keys
from ..identification.trial_design import design
from ..output.folders import results_folder, staged_dir
from ..output.tables import format_rows
from ..output.toml_writer import dumps
from ..output.writers import write_json
from ..runner import default_out
from ..settings import find_study, load_study
from ..settings.toml_reader import read_toml
from .common import STUDY_HELP, add_command, quiet_logger


def add_parser(sub) -> None:
    r = add_command(
        sub,
        "design-trial",
        cmd_design_trial,
        help="design a rudder sequence (multi-level PRBS) exciting the chosen parameters; predict standard errors",
        description="Generate a rudder sequence within the model's limits (a lead-in at 0, then steps of +-A and "
        "+-A/2 of alternating sign held for 1, 2 or 4 minimum switching times; the switching time giving the "
        "smallest largest relative standard error is kept) and predict the standard errors that 'wdr-control "
        "identify' would give from the Fisher information of the nominal wave-averaged model with the study's "
        "sensor noise. Writes DIR/trial.toml, a study with one open-loop controller (run it at sea, or with "
        "'wdr-control run' in simulation), and DIR/trial_design.json. Degrees at this interface.",
        outputs=(
            "results folder (default: results/design-trial-<study name>/)",
            "print trial_design.json alone on stdout",
            "(no figure is drawn)",
        ),  # fmt: skip
        study=False,
    )
    r.add_argument("--study", required=True, help=STUDY_HELP.replace(" (default: 'default', the paper scenario)", ""))
    r.add_argument("--fit", action="append", required=True, metavar="KEY", help="a model-file key to fit (repeat)")
    r.add_argument("--duration-s", type=float, default=600.0, metavar="T", help="trial length (s, default 600)")
    r.add_argument("--amplitude-deg", type=float, default=None, metavar="A",
                   help="largest rudder angle (deg; default 2/3 of the model's limit)")  # fmt: skip
    r.add_argument("--seed", type=int, default=1, help="seed of the sequence's hold times (default 1)")


def cmd_design_trial(args: argparse.Namespace) -> int:
    path = find_study(args.study)
    study = load_study(path)
    params = parse_keys(args.fit, study.model)
    lim = math.degrees(study.model.rudder_max)
    if args.amplitude_deg is not None and not 0 < args.amplitude_deg <= lim:
        raise ConfigError(
            None, "--amplitude-deg", f"{args.amplitude_deg:g}: expected 0 < A <= the model's limit {lim:g} deg"
        )
    if not args.duration_s >= 60.0:
        raise ConfigError(None, "--duration-s", f"{args.duration_s:g}: expected a trial of at least 60 s")
    say = quiet_logger(args)
    amp = None if args.amplitude_deg is None else math.radians(args.amplitude_deg)
    d = design(study, params, args.duration_s, amp, args.seed)
    report = {
        "study": study.name,
        "duration_s": args.duration_s,
        "amplitude_deg": math.degrees(d.amplitude),
        "switch_s": d.switch_s,
        "rudder_deg": [[t, math.degrees(v)] for t, v in d.schedule],
        "predicted": [
            {
                "key": p.key,
                "nominal": p.file_value(p.nominal),
                "std_error": p.file_value(se) if p.degrees else se,
                "relative_std_error": rel,
            }
            for p, se, rel in zip(params, d.std_errors, d.relative)
        ],  # fmt: skip
        "candidates": d.candidates,
    }
    data = read_toml(path)
    data["model"] = str(Path(study.model.path).resolve())
    if isinstance(data.get("plant"), dict) and "model" in data["plant"]:
        data["plant"]["model"] = str(Path(study.plant_model.path).resolve())
    data.pop("setpoint", None)
    data["name"] = f"{study.name}_trial"
    data["duration_s"] = float(args.duration_s)
    data["controllers"] = [{"name": "trial", "type": "open-loop", "rudder_deg": report["rudder_deg"]}]
    header = [
        f"Identification trial designed by wdr-control design-trial on {study.name} for {', '.join(args.fit)}:",
        f"multi-level PRBS, amplitude {math.degrees(d.amplitude):.3g} deg, minimum switching time {d.switch_s:g} s.",
        "Predicted standard errors (nominal model, the study's sensor noise, no wave-frequency motion):",
        *[f"  {r['key']}: {r['relative_std_error']:.2%}" for r in report["predicted"]],
    ]
    out = args.out or default_out(f"design-trial-{study.name}")
    with results_folder(out, "design-trial", args.force) as folder, staged_dir(folder) as tmp:
        (tmp / "trial.toml").write_text(dumps(data, header="\n".join(header)))
        write_json(tmp / "trial_design.json", report)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    rows = [("parameter", "nominal", "predicted std error", "relative")]
    rows += [
        (r["key"], f"{r['nominal']:.5g}", f"{r['std_error']:.3g}", f"{r['relative_std_error']:.2%}")
        for r in report["predicted"]
    ]
    print(format_rows(rows))
    say(f"trial study written to {folder}/trial.toml (run it: wdr-control run {folder}/trial.toml)")
    return 0
