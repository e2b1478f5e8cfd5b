"""Physics tables of the plant (issue 23): the measurements of :mod:`wdr_control.physics_checks`
printed as markdown, with each acceptance criterion's measured value.

1. straight-running speed vs wave height (lambda 8 m, following seas, rudder 0, from rest);
2. speed vs wave length (H 0.2 m);
3. mean thrust in head vs following seas at lambda 4 m (H 0.2 and 0.3 m);
4. drift with the thrust switched off vs the surface Stokes drift (regular and JONSWAP seas);
5. umbilical: minimum tension and slack fraction of every run above and of steeper seas
   (incl. JONSWAP Hs 0.5 m);
6. yaw rate of the wave-averaged design model vs the plant after a +-20 deg rudder step, waves
   at 0..180 deg to the initial heading.

    python benchmarks/physics_tables.py [--vehicle models/ocean_rambler.toml] [--duration 300]
        [--drift-duration 3600] [--quick] [--no-json]

The figures are also written to ``benchmarks/results/physics_tables.json`` (the format of
``benchmarks/report.py``, so ``report.py`` renders them into ``docs/benchmarks.md`` too);
``--no-json`` skips that.  Runs take about a minute on one core (the first run compiles the
plants: about 30 s more per irregular-sea plant).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from report import column, figure, render_figures, render_table, write_result  # noqa: E402

from wdr_control import physics_checks as pc  # noqa: E402

C = column
#: length (s) of the straight runs with ``--quick``
QUICK_S = 120.0
#: length (s) of the drift runs with ``--quick``
QUICK_DRIFT_S = 900.0
UMBILICAL = [C("min_tension_n", "min tension", "N"), C("slack_fraction", "slack fraction")]
STRAIGHT = [
    C("speed_mps", "float speed", "m/s"),
    C("thrust_n", "thrust", "N"),
    C("heading_drift_deg", "heading drift", "deg"),
    *UMBILICAL,
]
#: table key -> (title, columns)
TABLES = {
    "speed_vs_height": (
        "1. Straight-running speed vs wave height (lambda 8 m, following seas, rudder 0; mean over the last half)",
        [C("height_m", "H", "m"), *STRAIGHT],
    ),
    "speed_vs_length": (
        "2. Straight-running speed vs wave length (H 0.2 m, following seas, rudder 0)",
        [C("length_m", "lambda", "m"), *STRAIGHT],
    ),
    "thrust_head_vs_following": (
        "3. Mean thrust, head vs following seas (lambda 4 m, rudder 0)",
        [
            C("height_m", "H", "m"),
            C("thrust_following_n", "thrust following", "N"),
            C("thrust_head_n", "thrust head", "N"),
            C("ratio", "head / following"),
            C("speed_following_mps", "speed following", "m/s"),
            C("speed_head_mps", "speed head", "m/s"),
        ],
    ),
    "drift_without_thrust": (
        "4. Drift without thrust (rudder 0, heading = wave direction; LS slope of the float position after 300 s)",
        [
            C("sea", "sea"),
            C("drift_along_mps", "drift along waves", "m/s"),
            C("drift_across_mps", "drift across", "m/s"),
            C("stokes_env_mps", "Stokes drift (env)", "m/s"),
            C("ratio_env", "drift / Stokes (env)"),
            C("stokes_spectral_mps", "Stokes, whole spectrum", "m/s"),
            C("stokes_band_mps", "Stokes, synthesis band", "m/s"),
            C("ratio_spectral", "drift / Stokes (spectrum)"),
            C("max_abs_thrust_n", "max abs thrust", "N"),
            *UMBILICAL,
        ],
    ),
    "umbilical": (
        "5. Umbilical in steeper seas (rudder 0, heading 0, from rest)",
        [C("sea", "sea"), C("speed_mps", "float speed", "m/s"), C("thrust_n", "thrust", "N"), *UMBILICAL],
    ),
    "umbilical_all_runs": (
        "5b. Umbilical: every run of tables 1-4",
        [C("table", "table"), C("run", "run"), *UMBILICAL],
    ),
    "yaw_rate_averaged_vs_plant": (
        "6. Float yaw rate after a rudder step, wave-averaged model vs plant (H 0.2 m, lambda 8 m; from the "
        "averaged trim speed, rudder 0 until the step; mean of r_float over {window})",
        [
            C("wave_dir_deg", "waves toward, rel. to heading", "deg"),
            C("rudder_deg", "rudder", "deg"),
            C("plant_deg_s", "plant", "deg/s"),
            C("averaged_deg_s", "averaged", "deg/s"),
            C("rel_error", "averaged / plant - 1"),
            C("plant_heading_at_step_deg", "plant heading at step", "deg"),
            C("averaged_heading_at_step_deg", "averaged heading at step", "deg"),
            C("plant_turned_deg", "plant turned in window", "deg"),
            C("plant_speed_mps", "plant speed", "m/s"),
            C("averaged_speed_mps", "averaged speed", "m/s"),
        ],
    ),
}


def measure(vehicle: str | None, duration_s: float, drift_s: float, quick: bool) -> dict[str, dict]:
    """Every table's result (:mod:`wdr_control.physics_checks`); ``quick``: the criteria's own
    grid points only (H 0.1/0.2/0.4/0.5 m; lambda 6/8/25 m; H 0.2 m head/following; waves
    at 0 and 180 deg)."""
    kw = {"duration_s": duration_s, "vehicle": vehicle}
    drift_kw = {"duration_s": drift_s, "vehicle": vehicle}
    grids = {}
    if quick:
        grids = {
            "speed_vs_height": {"heights_m": (0.1, 0.2, 0.4, 0.5)},
            "speed_vs_length": {"lengths_m": (6.0, 8.0, 25.0)},
            "thrust_head_vs_following": {"heights_m": (0.2,)},
            "yaw_rate_averaged_vs_plant": {"wave_dirs_deg": (0.0, 180.0)},
        }
    out = {}
    for name, fn in (
        ("speed_vs_height", pc.speed_vs_height),
        ("speed_vs_length", pc.speed_vs_length),
        ("thrust_head_vs_following", pc.thrust_head_vs_following),
        ("drift_without_thrust", pc.drift_without_thrust),
        ("umbilical", pc.umbilical),
    ):
        t0 = time.perf_counter()
        out[name] = fn(**(drift_kw if name == "drift_without_thrust" else kw), **grids.get(name, {}))
        print(f"measured {name} in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    out["umbilical_all_runs"] = {"rows": pc.umbilical_summary({k: v for k, v in out.items() if k != "umbilical"})}
    t0 = time.perf_counter()
    out["yaw_rate_averaged_vs_plant"] = pc.yaw_rate_averaged_vs_plant(
        vehicle=vehicle, **grids.get("yaw_rate_averaged_vs_plant", {})
    )
    print(f"measured yaw_rate_averaged_vs_plant in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return out


def tables_and_figures(results: dict[str, dict]) -> tuple[list[dict], list[dict]]:
    """The result as ``report.py`` tables (title, columns, rows) and figures (one per criterion)."""
    tables, figures = [], []
    for name, (title, cols) in TABLES.items():
        if "window_s" in results[name]:
            title = title.format(window="{:g}..{:g} s".format(*results[name]["window_s"]))
        tables.append({"title": title, "columns": cols, "rows": results[name]["rows"]})
        crit = results[name].get("criterion")
        if crit is not None:
            met = {True: "met", False: "NOT met", None: "not measured"}[crit["met"]]
            target = f"{crit['op']} {crit['limit']:.4g} ({met})"
            figures.append(figure(f"{title.split('.')[0]}. {crit['name']}", crit["value"], target=target))
    return tables, figures


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", help="model file (default: the shipped ocean_rambler)")
    ap.add_argument(
        "--duration", type=float, help=f"length of the straight runs, s (default {pc.DURATION_S:g}; mean: last half)"
    )
    ap.add_argument(
        "--drift-duration",
        type=float,
        help=f"length of the drift runs, s (default {pc.DRIFT_DURATION_S:g}; drift measured after "
        f"{pc.DRIFT_SETTLE_S:g} s)",
    )
    ap.add_argument("--quick", action="store_true", help=f"the criteria's grid points only, {QUICK_S:g} s runs")
    ap.add_argument("--no-json", action="store_true", help="print only")
    ap.add_argument(
        "--orbital-table",
        action="store_true",
        help="only measure the wave-averaged model's [hydro] averaged_orbital_ratio_table on the plant "
        "and print it as a model-file line",
    )
    a = ap.parse_args(argv)
    if a.orbital_table:
        rows = pc.orbital_ratio_table(a.vehicle)
        cells = ", ".join(f"[{lam:g}, {w:.3f}, {g:.3f}]" for lam, w, g in rows)
        print(f"averaged_orbital_ratio_table = [{cells}]")
        return 0
    duration = a.duration or (QUICK_S if a.quick else pc.DURATION_S)
    drift = a.drift_duration or (QUICK_DRIFT_S if a.quick else pc.DRIFT_DURATION_S)
    results = measure(a.vehicle, duration, drift, a.quick)
    tables, figures = tables_and_figures(results)
    lines = [f"vehicle: {a.vehicle or 'ocean_rambler (shipped)'}; straight runs {duration:g} s, drift runs {drift:g} s"]
    lines.append("")
    for t in tables:
        lines += render_table(t)
    lines += ["**Acceptance criteria (issue 23)**", ""] + render_figures(figures)
    print("\n".join(lines))
    if not a.no_json:
        cmd = "python benchmarks/physics_tables.py"
        cmd += f" --vehicle {a.vehicle}" if a.vehicle else ""
        cmd += f" --duration {a.duration:g}" if a.duration else ""
        cmd += f" --drift-duration {a.drift_duration:g}" if a.drift_duration else ""
        cmd += " --quick" if a.quick else ""
        path = write_result(
            "physics_tables",
            "Physics tables of the plant (benchmarks/physics_tables.py, issue 23)",
            cmd,
            tables,
            figures,
            settings={"vehicle": a.vehicle or "ocean_rambler", "duration_s": duration, "drift_duration_s": drift},
        )
        print(f"wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
