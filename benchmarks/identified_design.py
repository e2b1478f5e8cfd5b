"""Does an NMPC designed on an identified model beat the one designed on the nominal model?

1. A perturbed vehicle: the four keys of ``identify_recovery.py`` scaled by factors drawn
   uniformly in [0.7, 1.3] (``--seed``), or given with ``--scale KEY=FACTOR``.
2. ``wdr-control design-trial`` for those keys on the identification base study (regular waves
   H 0.2 m, length 8 m; a 0.1 m/s current across; the README's sensor noise), run on the
   perturbed wave-resolved plant (``wdr-control run``), the README's sensor noise added to the
   logged headings and yaw rates (seeded), and ``wdr-control identify`` on that one log: the
   fitted model file.
3. A sweep around that plant (``--samples`` x 3 set points, default 30 scenarios of 300 s): the
   robustness sweep's seas, currents, sensor noise and criteria, with the plant fixed at the
   perturbed vehicle (``[plant.scale]`` in the base study, not varied).  Two controllers, the
   shipped NMPC with the nominal design model and the same NMPC file with ``model =`` the
   identified file; both see measurements only.
4. Prints, per controller: pass where reachable, lost control not forced, IAE p50/p90, and the
   paired IAE ratio identified / nominal (median and a bootstrap 90 % interval); writes
   ``DIR/identified_design.json``.

    python benchmarks/identified_design.py [--seed 3] [--samples 10] [--workers 2] [--out DIR]

Takes ~3 min of CPU (the trial, the fit, 60 closed-loop runs).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from identify_recovery import BASE, KEYS, cli, identify, trial_log, with_scale  # noqa: E402

SWEEP = """
name = "identified-design"
base = "{base}"
controllers = ["nmpc-nominal", "nmpc-identified"]
samples = {samples}
seed = {seed}

[fixed]
"duration_s" = 300.0

[vary]
"waves.height_m" = {{ uniform = [0.1, 0.3] }}
"waves.length_m" = {{ uniform = [4.0, 25.0] }}
"waves.direction_deg" = {{ uniform = [0.0, 360.0] }}
"current.speed_mps" = {{ uniform = [0.0, 0.3] }}
"current.direction_deg" = {{ uniform = [0.0, 360.0] }}
"current.acts_on" = {{ choice = ["float", "both"] }}
"sensors.heading_std_deg" = {{ uniform = [0.0, 1.5] }}
"sensors.yaw_rate_std_deg_s" = {{ uniform = [0.0, 0.6] }}
"sensors.gps_velocity_std_mps" = {{ uniform = [0.0, 0.06] }}
"sensors.seed" = {{ integers = [0, 1000000] }}
"setpoint.heading_deg" = [30.0, 90.0, 180.0]

[criteria]
settling_time_s = 90.0
overshoot_deg = 3.0
steady_error_deg = 0.5
oscillation_pp_deg = 2.0
max_failure_fraction = 0.01
"""

STUDY = """
name = "around-the-perturbed-plant"
model = "ocean_rambler"
duration_s = 300.0
dt_s = 0.05
[waves]
height_m = 0.2
length_m = 8.0
direction_deg = 0.0
[current]
speed_mps = 0.1
direction_deg = 90.0
acts_on = "float"
[setpoint]
target = "float"
heading_deg = 30.0
[sensors]
heading_std_deg = 0.5
yaw_rate_std_deg_s = 0.2
[plant.scale]
{scale}
[[controllers]]
name = "nmpc-nominal"
config = "nmpc"
[[controllers]]
name = "nmpc-identified"
config = "nmpc"
model = "{model}"
"""


def _factors(a) -> dict[str, float]:
    if a.scale:
        out = {}
        for item in a.scale:
            key, _, value = item.partition("=")
            if key not in KEYS:
                raise SystemExit(f"--scale {item}: the key must be one of {', '.join(KEYS)}")
            out[key] = float(value)
        return out
    rng = np.random.default_rng(a.seed)
    return {k: float(rng.uniform(0.7, 1.3)) for k in KEYS}


def _summary(rows: list[dict], name: str) -> dict:
    mine = [r for r in rows if r["controller"] == name]
    reach = [
        r for r in mine if r.get("reach.settling_unreachable") is False and not r.get("reach.overshoot_unreachable")
    ]
    iae = [r["float.iae_deg_s"] for r in mine if r.get("float.iae_deg_s") is not None]
    return {
        "passed_where_reachable": sum(bool(r["pass"]) for r in reach),
        "reachable": len(reach),
        "lost_not_forced": sum(bool(r["lost_control"]) for r in mine if r.get("reach.lost_control_forced") is False),
        "iae_p50_deg_s": float(np.percentile(iae, 50)),
        "iae_p90_deg_s": float(np.percentile(iae, 90)),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=3, help="seed of the perturbation draw and the sweep")
    ap.add_argument("--scale", nargs="+", metavar="KEY=FACTOR", help="the perturbation instead of a draw")
    ap.add_argument("--samples", type=int, default=10, help="draws per set point (3 set points)")
    ap.add_argument("--duration-s", type=float, default=400.0, help="length of the identification trial (s)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/identified-design")
    a = ap.parse_args()
    out = Path(a.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    factors = _factors(a)
    print("perturbed plant: " + ", ".join(f"{k} x{v:.3f}" for k, v in factors.items()), flush=True)
    t0 = time.perf_counter()

    base = out / "ident_base.toml"
    base.write_text(BASE.replace("400.0", repr(a.duration_s)))
    dt_args = ["design-trial", "--study", str(base), "--duration-s", str(a.duration_s), "--force", "--json"]
    dt_args += [x for k in KEYS for x in ("--fit", k)]
    cli(*dt_args, "--out", str(out / "design"))
    st = with_scale(out / "design" / "trial.toml", out / "perturbed-trial.toml", factors)
    log = trial_log(st, out / "trial-run", 100 + a.seed)
    rep = identify(log, st, out / "fit")
    model = out / "fit" / "model.toml"
    fitted = {p["key"]: p for p in rep["parameters"]}
    nominal = {k: fitted[k]["nominal"] for k in KEYS}
    for k in KEYS:
        p, truth = fitted[k], nominal[k] * factors[k]
        err = "not fitted" if p["fitted"] is None else f"{100 * (p['fitted'] / truth - 1):+.1f} % of the truth"
        print(f"  {k}: truth {truth:.4g}, fitted {p['fitted']!r:.8} ({err}; {p['status']})")

    scale = "".join(f'"{k}" = {v!r}\n' for k, v in factors.items())
    (out / "around.toml").write_text(STUDY.format(scale=scale, model=model))
    (out / "sweep.toml").write_text(SWEEP.format(base=out / "around.toml", samples=a.samples, seed=a.seed))
    sweep_args = ["--out", str(out / "sweep"), "--workers", str(a.workers), "--quiet", "--force"]
    cli("sweep", str(out / "sweep.toml"), *sweep_args)

    from wdr_control.sweep.run import read_runs
    from wdr_control.tuning.compare import bootstrap_median, paired_ratios

    rows = read_runs(out / "sweep" / "runs.csv")
    by = {name: _summary(rows, name) for name in ("nmpc-nominal", "nmpc-identified")}
    iae = {
        name: {r["scenario"]: r.get("float.iae_deg_s") for r in rows if r["controller"] == name}
        for name in ("nmpc-nominal", "nmpc-identified")
    }
    ratio = bootstrap_median(paired_ratios(iae["nmpc-identified"], iae["nmpc-nominal"]))
    wall = time.perf_counter() - t0
    print(f"\nsweep around the perturbed plant: {len(rows) // 2} scenarios (seed {a.seed})")
    print("controller        pass where reachable  lost not forced  IAE p50 / p90 deg s")
    for name, s in by.items():
        print(
            f"{name:16s}  {s['passed_where_reachable']:3d} of {s['reachable']:<14d}  {s['lost_not_forced']:<15d}  "
            f"{s['iae_p50_deg_s']:.0f} / {s['iae_p90_deg_s']:.0f}"
        )
    print(
        f"paired IAE ratio identified / nominal: median {ratio.median:.3f} [{ratio.low:.3f}, {ratio.high:.3f}] (90 %)"
    )
    print(f"wall {wall:.0f} s")
    result = {
        "factors": factors,
        "fit": rep["parameters"],
        "sweep_seed": a.seed,
        "scenarios": len(rows) // 2,
        "controllers": by,
        "iae_ratio_identified_to_nominal": {"median": ratio.median, "low": ratio.low, "high": ratio.high},
        "wall_s": wall,
    }
    (out / "identified_design.json").write_text(json.dumps(result, indent=2) + "\n")
    print(f"results in {out}/identified_design.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
