"""Solve and sample times of the NMPC on the default study, this checkout against another one,
interleaved in one run (A, B, A, B, ...), as ratios.

    git worktree add /tmp/old <commit>
    python benchmarks/compare_revisions.py --base /tmp/old [--repeats 3] [--duration 300]

Each repeat runs the default study's NMPC closed loop in a fresh subprocess of each checkout
(``PYTHONPATH`` set to it; the compile cache is shared and warmed first), recording the
NMPC's ``solve_ms`` per sample and the CPU time of the whole closed loop per sample (estimator,
rules and solve).  Prints the medians and p99 of both and their ratio new/old, and writes
``benchmarks/results/compare_revisions.json`` (format: ``benchmarks/report.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

CHILD = r"""
import json, sys, time, dataclasses
import numpy as np
from wdr_control.settings import find_study, load_study
from wdr_control.simulation import make_controller, simulate
study = load_study(find_study("default"))
study = dataclasses.replace(study, duration_s=float(sys.argv[1]))
spec = next(s for s in study.controllers if s.type == "nmpc")
ctl = make_controller(spec, study)
step = ctl.step
cpu = []
def timed(meas, sp):
    t0 = time.process_time()
    out = step(meas, sp)
    cpu.append((time.process_time() - t0) * 1e3)
    return out
ctl.step = timed
res = simulate(study, ctl)
solve = res.columns["solve_ms"]
solve = solve[np.isfinite(solve)]
print(json.dumps({"solve_ms": solve.tolist(), "sample_cpu_ms": cpu[1:]}))
"""


def _run(tree: Path, duration: float) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(duration)], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, type=Path, help="checkout of the code to compare with (old)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=300.0, help="simulated seconds per run")
    args = ap.parse_args(argv)
    trees = {"old": args.base.resolve(), "new": ROOT}
    for tree in trees.values():  # warm the cache (a build would distort the first repeat)
        _run(tree, 5.0)
    data = {k: {"solve_ms": [], "sample_cpu_ms": []} for k in trees}
    for _ in range(args.repeats):
        for name, tree in trees.items():
            for key, values in _run(tree, args.duration).items():
                data[name][key] += values
    rows, figures = [], []
    sys.path.insert(0, str(HERE))
    from report import column, figure, write_result

    for key in ("solve_ms", "sample_cpu_ms"):
        stats = {k: (float(np.median(v[key])), float(np.percentile(v[key], 99))) for k, v in data.items()}
        ratio = stats["new"][0] / stats["old"][0]
        rows.append(
            {
                "measure": key,
                "old_median": stats["old"][0],
                "old_p99": stats["old"][1],
                "new_median": stats["new"][0],
                "new_p99": stats["new"][1],
                "ratio": ratio,
            }
        )
        figures.append(figure(f"{key}: median new / old", ratio))
        print(
            f"{key:14s} old median {stats['old'][0]:.2f} ms p99 {stats['old'][1]:.2f} ms | "
            f"new median {stats['new'][0]:.2f} ms p99 {stats['new'][1]:.2f} ms | ratio {ratio:.3f}"
        )
    columns = [
        column("measure", "per sample"),
        column("old_median", "old, median", "ms"),
        column("old_p99", "old, p99", "ms"),
        column("new_median", "new, median", "ms"),
        column("new_p99", "new, p99", "ms"),
        column("ratio", "median new / old"),
    ]
    path = write_result(
        "compare_revisions",
        "NMPC solve and whole-sample time, this checkout against another (benchmarks/compare_revisions.py)",
        f"python benchmarks/compare_revisions.py --base <old> --repeats {args.repeats} --duration {args.duration:g}",
        [{"title": "default study, interleaved runs", "columns": columns, "rows": rows}],
        figures,
        settings={"base": str(args.base), "repeats": args.repeats, "duration_s": args.duration},
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
