"""Benchmark: real-time factor of the wave-resolved plant with the paper PID in the loop.

600 s at dt 0.05 s (12,000 RK4 steps, PID sampled every 0.5 s).  Prints the build time
(first run, C compilation, cached afterwards), and the median / best real-time factor over
repeats of the closed loop alone and including recording.  Targets: >= 5,000 x real time in
the default study's regular waves, >= 2,000 x in a JONSWAP sea of 100 components (the same
study with Hs 0.2 m, Tp 2.26 s; the irregular-sea plant compiled for 100 components).

    python benchmarks/bench_simulation.py [--repeats 7] [--note "2 cores, busy"] [--no-json]

The figures are also written to ``benchmarks/results/simulation.json`` (``benchmarks/report.py``
renders it into ``docs/benchmarks.md``).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from dataclasses import replace

from wdr_control.numerics.compile_cache import LAST_BUILD_S
from wdr_control.settings import Waves, default_study_path, load_study
from wdr_control.simulation import simulate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--note", default="", help="how busy the machine was (written into the JSON)")
    ap.add_argument(
        "--no-json", action="store_true", help="print only; do not write benchmarks/results/simulation.json"
    )
    args = ap.parse_args()
    study = load_study(default_study_path())
    rows = [bench(study, args.repeats, 5000)]
    # fmt: off
    sea = Waves(0.2, 8.0, 0.0, spectrum="jonswap", significant_height_m=0.2, peak_period_s=2.26, gamma=3.3,
                components=100, seed=1)
    # fmt: on
    rows.append(bench(replace(study, name="default-jonswap-100", waves=sea), args.repeats, 2000))
    if not args.no_json:
        print(f"wrote {_write_json(args, rows)}")


def _write_json(args, rows: list[dict]):
    """``benchmarks/results/simulation.json`` (format: ``benchmarks/report.py``)."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from report import column, figure, write_result

    columns = [
        column("scenario", "scenario"),
        column("duration_s", "simulated", "s"),
        column("dt_s", "dt", "s"),
        column("first_run_s", "first run (incl. any build)", "s"),
        column("loop_median_ms", "closed loop, median", "ms"),
        column("rtf_loop", "real-time factor, loop"),
        column("rtf_loop_best", "best"),
        column("total_median_ms", "incl. recording, median", "ms"),
        column("rtf_total", "real-time factor, incl. recording"),
        column("target_rtf", "target"),
        column("met", "met"),
    ]
    figures = [figure(f"{r['scenario']}: real-time factor incl. recording", r["rtf_total"], "x real time",
                      f">= {r['target_rtf']:,.0f}") for r in rows]  # fmt: skip
    return write_result(
        "simulation",
        "Wave-resolved plant with the paper PID in the loop (benchmarks/bench_simulation.py)",
        f"python benchmarks/bench_simulation.py --repeats {args.repeats}",
        [{"title": f"600-s closed loops, median of {args.repeats} repeats", "columns": columns, "rows": rows}],
        figures,
        settings={"repeats": args.repeats, "controller": "pid-paper"},
        note=args.note,
    )


def bench(study, repeats: int, target: float) -> dict:
    """Time the study's PID run ``repeats`` times, print the real-time factors and return them."""
    spec = next(s for s in study.controllers if s.type == "pid")
    t0 = time.perf_counter()
    simulate(study, spec)
    first = time.perf_counter() - t0
    loop, total = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = simulate(study, spec)
        total.append(time.perf_counter() - t0)
        loop.append(r.wall_s)
    dur = study.duration_s
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"python {platform.python_version()}"
    )
    print(f"scenario: {study.name}, {dur:g} s, dt {study.dt_s:g} s, controller {spec.name}")
    print(
        f"first run (incl. build if not cached): {first:.2f} s; fresh builds this process: "
        f"{ {k: round(v, 2) for k, v in LAST_BUILD_S.items()} or 'none (cache warm)' }"
    )
    print(
        f"closed loop only : median {statistics.median(loop) * 1e3:.1f} ms -> "
        f"{dur / statistics.median(loop):,.0f} x real time (best {dur / min(loop):,.0f} x)"
    )
    print(
        f"incl. recording  : median {statistics.median(total) * 1e3:.1f} ms -> "
        f"{dur / statistics.median(total):,.0f} x real time (best {dur / min(total):,.0f} x)"
    )
    rtf = dur / statistics.median(total)
    print(f"target >= {target:,.0f} x real time: {'met' if rtf >= target else 'NOT met'}\n")
    return {
        "scenario": study.name,
        "duration_s": dur,
        "dt_s": study.dt_s,
        "first_run_s": first,
        "loop_median_ms": statistics.median(loop) * 1e3,
        "rtf_loop": dur / statistics.median(loop),
        "rtf_loop_best": dur / min(loop),
        "total_median_ms": statistics.median(total) * 1e3,
        "rtf_total": rtf,
        "target_rtf": target,
        "met": "yes" if rtf >= target else "no",
    }


if __name__ == "__main__":
    main()
