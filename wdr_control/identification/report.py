"""What ``wdr-control identify`` writes: the fitted model file (the study's model file with the
fitted values replaced, a header saying how it was identified), ``fit_report.json``, the
series of every log (logged and fitted on the shooting grid), a figure, the parameter table;
and the validation on a held-out log (nominal and fitted models replayed on the plant).
Degrees at this interface (names ``_deg``), SI inside."""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

import numpy as np

from ..output.folders import staged_dir
from ..output.tables import format_rows
from ..output.toml_writer import dumps
from ..output.writers import clean_nan, write_csv, write_json
from ..settings.log_file import TrialLog
from ..settings.study import Study
from ..settings.toml_reader import read_toml
from .figures import plot_fit
from .fit import CORR_LIMIT, NOT_EXCITED_REL, REL_SE_LIMIT, FitResult
from .keys import OFFSET_KEY, THRUST_KEY
from .replay import replay
from .shooting import fitted_params

_ANGLE = {"psi_float", "psi_glider", "r_float", "r_glider"}


def fitted_model(result: FitResult, P):
    """(the fitted vehicle ``ModelParams``, the rudder zero offset rad)."""
    z = [(v - p.nominal) / p.scale for p, v in zip(result.params, result.values)]
    return fitted_params(P, result.params, z)


def model_file_text(result: FitResult, study: Study, logs: list[str]) -> str:
    """The study's model file with the fitted values replaced, its header saying how."""
    src = Path(study.model.path)
    data = read_toml(src)
    lines = [
        f"Identified by wdr-control identify from {', '.join(logs)}",
        f"on the study {study.name}: the wave-averaged model (the NMPC's design model) fitted by multiple-shooting",
        f"least squares to the logged {', '.join(sorted(result.sigma))}; started from {src}.",
        "Fitted (value +- standard error; the other values are the original file's, its comments are not kept):",
    ]
    for p, v, se, f in zip(result.params, result.values, result.std_errors, result.fitted):
        if not f:
            lines.append(f"  {p.key}: not excited by the logs, kept at {p.file_value(v):.6g}")
            continue
        sev = math.degrees(se) if p.degrees else se
        lines.append(f"  {p.key} = {p.file_value(v):.6g} +- {sev:.3g}")
        if p.key == OFFSET_KEY:
            lines.append(
                "    (no model-file key: add it to the logged rudder angle, i.e. recalibrate the rudder sensor)"
            )
            continue
        if p.key == THRUST_KEY:
            data["thrust"]["table_n"] = [[float(x) * float(v) for x in row] for row in data["thrust"]["table_n"]]
            continue
        node = data
        *path, leaf = p.key.split(".")
        for part in path:
            node = node.setdefault(part, {})
        node[leaf] = float(p.file_value(v))
    for w in result.warnings:
        lines.append(f"warning: {w}")
    data["name"] = f"{data.get('name', src.stem)}_identified"
    return dumps(data, header="\n".join(lines))


def parameter_rows(result: FitResult) -> list[dict]:
    """One row per parameter: nominal, fitted, standard error, 95 % interval (file units)."""
    rows = []
    for i, p in enumerate(result.params):
        conv = math.degrees if p.degrees else float
        v, se = result.values[i], result.std_errors[i]
        rows.append(
            {
                "key": p.key,
                "nominal": conv(p.nominal),
                "fitted": conv(v) if result.fitted[i] else None,
                "std_error": conv(se) if result.fitted[i] else None,
                "ci95_low": conv(v - 1.96 * se) if result.fitted[i] else None,
                "ci95_high": conv(v + 1.96 * se) if result.fitted[i] else None,
                "conditional_std_error": conv(result.conditional_se[i]),
                "status": "not excited (held at nominal)" if not result.fitted[i] else (
                    "cannot separate" if p.key in result.flags()["cannot_separate"] else "ok"),
            }
        )  # fmt: skip
    return rows


def format_parameters(result: FitResult) -> str:
    """The printed parameter table with 95 % confidence intervals."""
    head = ("parameter", "nominal", "fitted", "std error", "95 % interval", "status")
    rows = [head]
    for r in parameter_rows(result):
        if r["fitted"] is None:
            rows.append((r["key"], f"{r['nominal']:.5g}", "-", "-", "-", r["status"]))
        else:
            ci = f"[{r['ci95_low']:.5g}, {r['ci95_high']:.5g}]"
            rel = r["std_error"] / abs(r["fitted"]) if r["fitted"] else math.nan
            rows.append(
                (
                    r["key"],
                    f"{r['nominal']:.5g}",
                    f"{r['fitted']:.5g}",
                    f"{r['std_error']:.3g} ({rel:.1%})",
                    ci,
                    r["status"],
                )
            )
    return format_rows(rows)


def summary(result: FitResult, study: Study, logs: list[str], timing: dict, validation: dict | None) -> dict:
    """What ``fit_report.json`` holds."""
    keys = [p.key for p in result.params]
    return {
        "study": study.name,
        "model": study.model.path,
        "fitted_model": "averaged",
        "logs": logs,
        "parameters": parameter_rows(result),
        "correlation": {"keys": keys, "matrix": result.correlation.tolist()},
        "flags": result.flags(),
        "limits": {
            "correlation": CORR_LIMIT,
            "relative_std_error": REL_SE_LIMIT,
            "not_excited_relative": NOT_EXCITED_REL,
        },
        "currents_mps": [{"log": lg, "north": c[0], "east": c[1]} for lg, c in zip(logs, result.currents)],
        "initial_states": [
            dict(zip(("psi_float_deg", "psi_glider_deg"), np.degrees(x[[4, 5]]).tolist()))
            for x in result.initial_states
        ],
        "sigma": {ch: _unit(ch, v) for ch, v in result.sigma.items()},
        "residual_rms": {ch: _unit(ch, v) for ch, v in result.residual_rms.items()},
        "residual_variance": result.residual_variance,
        "iterations": result.iterations,
        "converged": result.converged,
        "timing": timing,
        "validation": validation,
        "warnings": result.warnings,
    }


def _unit(ch: str, v: float) -> dict:
    return (
        {"value": math.degrees(v), "unit": "deg" if ch.startswith("psi") else "deg/s"}
        if ch in _ANGLE
        else {"value": v, "unit": "m/s"}
    )


def series(result: FitResult, j: int) -> dict[str, np.ndarray]:
    """Logged and fitted channels of log j on the shooting grid (deg, deg/s, m/s)."""
    dat, yp = result.data[j], result.predicted[j]
    cols = {"t_s": dat.t, "rudder_deg": np.degrees(dat.rudder[::2][: len(dat.t)])}
    for i, ch in enumerate(dat.channels):
        conv, unit = (np.degrees, "deg" if ch.startswith("psi") else "deg_s") if ch in _ANGLE else (np.asarray, "mps")
        cols[f"{ch}_logged_{unit}"] = conv(dat.y[:, i])
        cols[f"{ch}_fitted_{unit}"] = conv(yp[:, i])
    return cols


def validate(log: TrialLog, study: Study, result: FitResult, window_s: float = 60.0) -> dict:
    """Replay a held-out log on the study's wave-resolved plant with the nominal model and with
    the fitted one (its rudder zero offset added to the logged rudder); RMS heading errors over
    the run and per window (deg)."""
    P_fit, offset = fitted_model(result, study.model)
    nominal = replay(log, dataclasses.replace(study, plant_model=study.model), window_s=window_s)
    shifted = dataclasses.replace(log, rudder=log.rudder + float(offset))
    fitted = replay(shifted, dataclasses.replace(study, plant_model=P_fit), window_s=window_s)
    out = {"log": log.path, "window_s": window_s}
    for name, r in (("nominal", nominal), ("fitted", fitted)):
        tab = r.window_table()
        out[name] = {
            "psi_float_rms_deg": r.overall()["psi_float_rms_deg"],
            "windows_psi_float_rms_deg": tab["psi_float_rms_deg"].tolist(),
            "mean_window_psi_float_rms_deg": float(np.mean(tab["psi_float_rms_deg"])),
        }
    return out


def write_outputs(result: FitResult, study: Study, logs: list[str], folder: Path, model_out: Path,
                  timing: dict, validation: dict | None, plots: bool = True) -> dict:  # fmt: skip
    """Write, staged (nothing half-written), in ``folder``: fit_report.json, fit_series_<k>.csv
    per log and the figure fit.png; then the fitted model file ``model_out`` (through a
    temporary file).  Returns the report."""
    rep = summary(result, study, logs, timing, validation)
    rep["model_file"] = str(model_out)
    text = model_file_text(result, study, logs)
    with staged_dir(folder) as tmp:
        write_json(tmp / "fit_report.json", clean_nan(rep))
        for j in range(len(result.data)):
            write_csv(tmp / f"fit_series_{j + 1}.csv", series(result, j))
        if plots:
            plot_fit([series(result, j) for j in range(len(result.data))], logs, tmp / "fit.png")
    model_out.parent.mkdir(parents=True, exist_ok=True)
    part = model_out.with_name(f".{model_out.name}.part")
    part.write_text(text)
    os.replace(part, model_out)
    return rep
