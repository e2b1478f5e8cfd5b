"""Synthetic identification trials: does ``wdr-control identify`` recover a perturbed vehicle?

1. ``wdr-control design-trial`` on a base study (regular waves H 0.2 m, length 8 m; a 0.1 m/s
   current across; the README's sensor noise) for the fitted keys.
2. The unperturbed plant runs the trial (``wdr-control run``); the toolkit's CSV logs the true
   signals, so the README's sensor noise (heading 0.5 deg, yaw rate 0.2 deg/s) is added here,
   seeded.  Identifying on it measures the *systematic* difference between the wave-averaged
   model that is fitted and the wave-resolved plant that made the log (the "bias").
3. ``--n`` perturbations: every fitted key scaled by a factor drawn uniformly in [0.7, 1.3]
   (``[plant.scale]``), the trial run and identified.  The truth is the scaled coefficient;
   errors are quoted raw and after removing the unperturbed bias (truth x (1 + bias)).
   Pass: |error| <= max(5 %, 2 standard errors) for each excited parameter.  ``--plant averaged``
   makes the logs with the wave-averaged model itself (the control experiment: the method alone,
   no model mismatch).
4. Held-out: on the first perturbed plant, a second trial (another sequence seed) is replayed
   with the nominal and the fitted models (``--validate``): RMS float heading error over 60-s
   windows for both.

    python benchmarks/identify_recovery.py [--n 10] [--duration-s 400] [--out DIR] [--seed 1]

Prints a table and writes ``DIR/recovery.json``.  Takes ~1 min of CPU per trial.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

KEYS = [
    "rudder.lift_slope_per_rad",
    "hydro.glider.yaw_linear_nmsprad",
    "vehicle.yaw_inertia_float_kgm2",
    "hydro.float.yaw_linear_nmsprad",
]
BASE = """
name = "ident_base"
model = "ocean_rambler"
duration_s = 400.0
dt_s = 0.05
[waves]
height_m = 0.2
length_m = 8.0
direction_deg = 0.0
[current]
speed_mps = 0.1
direction_deg = 90.0
acts_on = "float"
[initial]
speed_mps = 0.3
[sensors]
heading_std_deg = 0.5
yaw_rate_std_deg_s = 0.2
[[controllers]]
name = "pid"
config = "pid_paper"
"""
NOISE = {"psi_float_deg": 0.5, "psi_glider_deg": 0.5, "r_float_deg_s": 0.2, "r_glider_deg_s": 0.2}


def cli(*args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "wdr_control.cli", *args]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise SystemExit(f"failed: {' '.join(cmd)}\n{res.stderr}")
    return res


def with_scale(trial: Path, out: Path, factors: dict[str, float]) -> Path:
    text = trial.read_text()
    if factors:
        text += "\n[plant.scale]\n" + "".join(f'"{k}" = {v!r}\n' for k, v in factors.items())
    out.write_text(text)
    return out


def noisy_log(src: Path, dst: Path, seed: int) -> Path:
    """The run CSV with the README's sensor noise added to headings and yaw rates."""
    rng = np.random.default_rng(seed)
    with open(src) as f:
        rows = list(csv.reader(f))
    head, data = rows[0], np.array(rows[1:], dtype=float)
    for col, sd in NOISE.items():
        if col in head:
            data[:, head.index(col)] += sd * rng.standard_normal(len(data))
    with open(dst, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(head)
        w.writerows(data.tolist())
    return dst


def trial_log(study: Path, folder: Path, seed: int, plant: str = "resolved") -> Path:
    if plant == "resolved":
        cli("run", str(study), "--out", str(folder), "--no-plots", "--quiet", "--force")
    else:  # the control experiment: the log made by the wave-averaged model itself (set in code only)
        from wdr_control.runner import run_study
        from wdr_control.settings import load_study

        run_study(dataclasses.replace(load_study(study), plant_variant=plant), folder, plots=False, log=lambda s: None)
    return noisy_log(folder / "trial.csv", folder / "trial_noisy.csv", seed)


def identify(log: Path, study: Path, folder: Path, validate: Path | None = None) -> dict:
    args = ["identify", str(log), "--study", str(study), "--report", str(folder), "--quiet", "--json", "--force"]
    args += [a for k in KEYS for a in ("--fit", k)]
    if validate:
        args += ["--validate", str(validate)]
    return json.loads(cli(*args).stdout)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10)
    ap.add_argument("--duration-s", type=float, default=400.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="results/identify-recovery")
    ap.add_argument("--plant", choices=("resolved", "averaged"), default="resolved",
                    help="the plant making the logs (averaged: a control experiment of the method alone)")  # fmt: skip
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    base = out / "base.toml"
    base.write_text(BASE.replace("400.0", repr(a.duration_s)))
    dt_args = ["design-trial", "--study", str(base), "--duration-s", str(a.duration_s), "--force", "--json"]
    dt_args += [x for k in KEYS for x in ("--fit", k)]
    design = json.loads(cli(*dt_args, "--out", str(out / "design")).stdout)
    cli(*dt_args, "--out", str(out / "design2"), "--seed", "2")
    trial, trial2 = out / "design" / "trial.toml", out / "design2" / "trial.toml"
    pred = ", ".join(f"{p['key']} {p['relative_std_error']:.2%}" for p in design["predicted"])
    print(f"trial: switching {design['switch_s']:g} s, amplitude {design['amplitude_deg']:.3g} deg; "
          f"predicted relative standard errors {pred}")  # fmt: skip

    t0 = time.perf_counter()
    nominal = {p["key"]: p["nominal"] for p in design["predicted"]}
    s0 = with_scale(trial, out / "unperturbed.toml", {})
    rep0 = identify(trial_log(s0, out / "run-0", 100, a.plant), s0, out / "fit-0")
    bias = {
        p["key"]: (p["fitted"] / nominal[p["key"]] - 1) if p["fitted"] is not None else 0.0 for p in rep0["parameters"]
    }
    print("unperturbed plant (systematic averaged-vs-resolved difference): "
          + ", ".join(f"{k} {100 * v:+.1f} %" for k, v in bias.items()))  # fmt: skip

    rng = np.random.default_rng(a.seed)
    rows, held = [], None
    for i in range(1, a.n + 1):
        factors = {k: float(rng.uniform(0.7, 1.3)) for k in KEYS}
        st = with_scale(trial, out / f"perturbed-{i}.toml", factors)
        log = trial_log(st, out / f"run-{i}", 100 + i, a.plant)
        val = None
        if i == 1:  # a different trial on the same perturbed plant, held out
            st2 = with_scale(trial2, out / "perturbed-1-heldout.toml", factors)
            val = trial_log(st2, out / "run-1-heldout", 999, a.plant)
        rep = identify(log, st, out / f"fit-{i}", val)
        if val is not None:
            held = rep["validation"]
        for p in rep["parameters"]:
            k, truth = p["key"], nominal[p["key"]] * factors[p["key"]]
            row = {"trial": i, "key": k, "factor": factors[k], "truth": truth, "status": p["status"]}
            if p["fitted"] is not None:
                err = p["fitted"] / truth - 1
                err_b = p["fitted"] / (truth * (1 + bias[k])) - 1
                rel_se = p["std_error"] / truth
                lim = max(0.05, 2 * rel_se)
                row.update(fitted=p["fitted"], std_error=p["std_error"], error=err, error_bias_removed=err_b,
                           ok_raw=abs(err) <= lim, ok_bias_removed=abs(err_b) <= lim)  # fmt: skip
            rows.append(row)
        cells = [
            f"{r['key'].split('.')[-1]} x{r['factor']:.2f} err {100 * r.get('error', math.nan):+.1f} % "
            f"(bias removed {100 * r.get('error_bias_removed', math.nan):+.1f} %)"
            for r in rows
            if r["trial"] == i
        ]
        print(f"trial {i}: " + ", ".join(cells), flush=True)
    wall = time.perf_counter() - t0
    summary = {"plant": a.plant, "keys": KEYS, "duration_s": a.duration_s, "n": a.n, "bias": bias, "rows": rows,
               "heldout": held, "design": design, "wall_s": wall, "unperturbed": rep0["parameters"]}  # fmt: skip
    print(
        "\nkey                                 pass raw  pass bias-removed  median |err| raw  median |err| bias-removed"
    )
    for k in KEYS:
        rk = [r for r in rows if r["key"] == k and "error" in r]
        if rk:
            n_raw, n_b = sum(r["ok_raw"] for r in rk), sum(r["ok_bias_removed"] for r in rk)
            med = 100 * np.median([abs(r["error"]) for r in rk])
            med_b = 100 * np.median([abs(r["error_bias_removed"]) for r in rk])
            print(f"{k:34s}  {n_raw:2d}/{len(rk):<5d}  {n_b:2d}/{len(rk):<14d}  {med:5.1f} %          {med_b:5.1f} %")
    if held:
        nom, fit = (held[k]["mean_window_psi_float_rms_deg"] for k in ("nominal", "fitted"))
        print(f"held-out trial: RMS float heading error over 60-s windows (mean of windows) nominal {nom:.2f} deg, "
              f"fitted {fit:.2f} deg")  # fmt: skip
    (out / "recovery.json").write_text(json.dumps(summary, indent=1, default=float))
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    raise SystemExit(main())
