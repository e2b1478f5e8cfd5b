"""Benchmark of the NMPC: solve time per step, build time, full default-study wall time.

    python benchmarks/bench_nmpc.py            # warm cache (builds once if needed)
    python benchmarks/bench_nmpc.py --cold     # also time a fresh C build in an empty cache folder

Targets (2-core machine, default horizon, after the first build): median <= 20 ms,
p95 <= 40 ms, max <= 500 ms and < Ts; full default study (all controllers, 600 s each) < 60 s.
Prints each figure with its ratio to the target.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cold", action="store_true", help="time a fresh build in an empty cache folder")
    ap.add_argument("--study", default="default", help="study file or name (default: the shipped 'default')")
    a = ap.parse_args(argv)
    if a.cold:
        os.environ["WDR_CONTROL_CACHE"] = tempfile.mkdtemp(prefix="wdr-bench-")
    from wdr_control.settings import find_study, load_study
    from wdr_control.simulation import make_controller, simulate

    study = load_study(find_study(a.study))
    spec = next(s for s in study.controllers if s.type == "nmpc")
    t0 = time.perf_counter()
    ctl = make_controller(spec, study)
    setup = time.perf_counter() - t0
    print(
        f"NMPC setup {setup:.2f} s (fresh C build {ctl.build_s:.1f} s"
        f"{'' if a.cold else '; 0 means every artefact came from the cache'})"
    )
    t0 = time.perf_counter()
    ctl2 = make_controller(spec, study)
    print(f"NMPC setup, second time (warm cache): {time.perf_counter() - t0:.2f} s")
    res = simulate(study, ctl2)
    s = res.solver
    Ts = ctl2.period_s * 1e3
    print(
        f"solve time per step over {s['solves']} steps (N = {ctl2.N}, Ts = {ctl2.period_s:g} s, "
        f"solver {ctl2.solver}, {s['failures']} failures):"
    )
    for key, target in (("median_ms", 20.0), ("p95_ms", 40.0), ("max_ms", min(500.0, Ts))):
        print(f"  {key:10s} {s[key]:8.2f} ms   target {target:6.0f} ms   ratio {s[key] / target:5.2f}")
    t0 = time.perf_counter()
    walls = {}
    for sp in study.controllers:
        r = simulate(study, sp)
        walls[sp.name] = r.wall_s
    total = time.perf_counter() - t0
    print(
        f"full study '{study.name}' ({len(study.controllers)} controllers x {study.duration_s:g} s): "
        f"{total:.1f} s wall   target 60 s   ratio {total / 60:.2f}"
    )
    for n, w in walls.items():
        print(f"  {n:12s} {w:6.2f} s loop")
    ok = s["median_ms"] <= 20 and s["p95_ms"] <= 40 and s["max_ms"] <= min(500, Ts) and total < 60
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
