"""The NMPC's whole sample (estimator + rules + solve) and its solve, this checkout against
another one, interleaved in one run (A, B, A, B, ...), by CPU time and by instruction count,
as ratios.

    git worktree add /tmp/old <commit>
    python benchmarks/compare_revisions.py --base /tmp/old [--repeats 3] [--duration 300]
    python benchmarks/compare_revisions.py --base /tmp/old --instructions   # + valgrind counts

Each repeat runs the default study's NMPC closed loop in a fresh subprocess of each checkout
(``PYTHONPATH`` set to it; the compile cache is shared and warmed first) and records per
sample the CPU time (``time.process_time``, ms) of

* the whole sample (``NMPC.step``: sensor gate, estimator, rules, solve),
* the estimator's step (``NMPC.estimator.step``),
* the solve (``CondensedRTI.solve``: linearisations and QPs),

and the ``solve_ms`` column the run writes (wall clock).  ``rules and rest`` is the whole
sample less the estimator and the solve.

With ``--instructions`` (valgrind on the PATH) two more runs of each checkout, ``--ic-duration``
simulated seconds, go under ``valgrind --tool=callgrind`` with collection only inside one call:
the whole sample in the first, the solve in the second (the call is entered through the C
library's ``qsort`` with a ctypes callback, and callgrind collects only inside ``qsort_r``).
Their totals per call are the instructions of a sample and of a solve; the difference per
sample is the estimator, the rules and the rest.  Instruction counts do not depend on what
else the machine runs (CPU times do).

Prints medians and p99 and the ratio new/old of each, and writes
``benchmarks/results/compare_revisions.json`` (format: ``benchmarks/report.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import site
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

CHILD = r"""
import ctypes, json, sys, time, dataclasses
import numpy as np
from wdr_control.settings import find_study, load_study
from wdr_control.simulation import make_controller, simulate
from wdr_control.controllers.nmpc import condensed
import wdr_control

mode = sys.argv[2]  # "cpu", or what to count under callgrind: "sample" or "solve"
libc = ctypes.CDLL(None)
CMP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)
_two = (ctypes.c_int * 2)(0, 1)
_size = ctypes.sizeof(ctypes.c_int)


def through(fn):
    # fn called from inside qsort (callgrind collects only there): one compare of two items
    def run(*args):
        out = []

        def cb(a, b):
            out.append(fn(*args))
            return 0

        libc.qsort(_two, 2, _size, CMP(cb))
        return out[0]

    return run


acc = {"est": 0.0, "solve": 0.0}


def part(fn, key):
    # a part of the sample: its CPU time summed per sample
    if mode == key:
        return through(fn)

    def run(*args):
        t0 = time.process_time()
        out = fn(*args)
        acc[key] += (time.process_time() - t0) * 1e3
        return out

    return run


study = load_study(find_study("default"))
study = dataclasses.replace(study, duration_s=float(sys.argv[1]))
spec = next(s for s in study.controllers if s.type == "nmpc")
ctl = make_controller(spec, study)
sample, est, solve = [], [], []
counts = {"est": 0, "solve": 0, "step": 0}
_step = ctl.step


def whole(meas, sp):
    acc["est"] = acc["solve"] = 0.0
    t0 = time.process_time()
    out = _step(meas, sp)
    sample.append((time.process_time() - t0) * 1e3)
    est.append(acc["est"])
    solve.append(acc["solve"])
    return out


def counted(fn, key):
    def run(*args):
        counts[key] += 1
        return fn(*args)

    return run


ctl.step = counted(through(_step) if mode == "sample" else whole, "step")
ctl.estimator.step = counted(part(ctl.estimator.step, "est"), "est")
_solve = counted(part(condensed.CondensedRTI.solve, "solve"), "solve")
condensed.CondensedRTI.solve = lambda self, w, p, iters: _solve(self, w, p, iters)
res = simulate(study, ctl)
wall = res.columns["solve_ms"]
wall = wall[np.isfinite(wall)]
rules = (np.array(sample) - np.array(est) - np.array(solve)).tolist()
print(json.dumps({"package": wdr_control.__file__, "solve_ms": wall.tolist(), "sample_cpu_ms": sample[1:],
                  "estimator_cpu_ms": est[1:],
                  "solve_cpu_ms": solve[1:], "rules_cpu_ms": rules[1:], "samples": counts["step"],
                  "estimator_calls": counts["est"], "solve_calls": counts["solve"]}))
"""

MEASURES = (
    ("sample_cpu_ms", "whole sample (CPU)"),
    ("estimator_cpu_ms", "estimator (CPU)"),
    ("solve_cpu_ms", "solve (CPU)"),
    ("rules_cpu_ms", "rules and rest (CPU)"),
    ("solve_ms", "solve (wall, the run's solve_ms)"),
)


def _run(tree: Path, duration: float, mode: str = "cpu", out_file: Path | None = None) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    cmd = [sys.executable, "-c", CHILD, str(duration), mode]
    if mode != "cpu":
        # valgrind runs the interpreter binary itself, which does not find this venv: its
        # site-packages go on the path
        py = os.path.realpath(sys.executable)
        env["PYTHONPATH"] = os.pathsep.join([str(tree), *site.getsitepackages()])
        cmd = [
            "valgrind",
            "--tool=callgrind",
            f"--callgrind-out-file={out_file}",
            "--collect-atstart=no",
            "--toggle-collect=qsort_r",
            py,
            *cmd[1:],
        ]
    # in the checkout's folder: ``python -c`` puts the working folder before PYTHONPATH
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=tree)
    if out.returncode:
        raise SystemExit(f"{tree}: the {mode} run failed:\n{out.stderr[-3000:]}")
    data = json.loads(out.stdout.strip().splitlines()[-1])
    if not Path(data["package"]).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(f"the child for {tree} imported {data['package']}")
    if mode != "cpu":
        m = re.search(r"Collected : (\d+)", out.stderr)
        data["instructions"] = int(m.group(1)) if m else float("nan")
    return data


def instructions(trees: dict[str, Path], duration: float) -> dict[str, dict[str, float]]:
    """Instructions per call of the whole sample and of the solve, per checkout (two callgrind
    runs each: the sample counted, then the solve)."""
    out: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, tree in trees.items():
            sample = _run(tree, duration, "sample", Path(tmp) / f"{name}.sample.callgrind")
            solve = _run(tree, duration, "solve", Path(tmp) / f"{name}.solve.callgrind")
            per = {
                "sample_instr": sample["instructions"] / sample["samples"],
                "solve_instr": solve["instructions"] / max(solve["solve_calls"], 1),
            }
            per["rest_instr"] = per["sample_instr"] - solve["instructions"] / solve["samples"]
            out[name] = per
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, type=Path, help="checkout of the code to compare with (old)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=300.0, help="simulated seconds per run")
    ap.add_argument("--instructions", action="store_true", help="also count instructions under valgrind")
    ap.add_argument("--ic-duration", type=float, default=60.0, help="simulated seconds of the valgrind run")
    ap.add_argument("--note", default="", help="how busy the machine was (written into the JSON)")
    args = ap.parse_args(argv)
    if args.instructions and not shutil.which("valgrind"):
        ap.error("--instructions needs valgrind on the PATH")
    trees = {"old": args.base.resolve(), "new": ROOT}
    for tree in trees.values():  # warm the cache (a build would distort the first repeat)
        _run(tree, 5.0)
    data = {k: {key: [] for key, _ in MEASURES} for k in trees}
    for _ in range(args.repeats):
        for name, tree in trees.items():
            run = _run(tree, args.duration)
            for key, _ in MEASURES:
                data[name][key] += run[key]
    rows, figures = [], []
    sys.path.insert(0, str(HERE))
    from report import column, figure, old_new_columns, write_result

    for key, label in MEASURES:
        stats = {k: (float(np.median(v[key])), float(np.percentile(v[key], 99))) for k, v in data.items()}
        ratio = stats["new"][0] / stats["old"][0]
        rows.append(
            {
                "measure": label,
                "old_median": stats["old"][0],
                "old_p99": stats["old"][1],
                "new_median": stats["new"][0],
                "new_p99": stats["new"][1],
                "ratio": ratio,
            }
        )
        figures.append(figure(f"{label}: median new / old", ratio))
        print(
            f"{label:34s} old median {stats['old'][0]:.3f} ms p99 {stats['old'][1]:.3f} | "
            f"new median {stats['new'][0]:.3f} ms p99 {stats['new'][1]:.3f} | ratio {ratio:.3f}"
        )
    columns = old_new_columns("per sample")
    tables = [{"title": "default study, interleaved runs (CPU time)", "columns": columns, "rows": rows}]
    if args.instructions:
        ic = instructions(trees, args.ic_duration)
        ic_rows = []
        for key, label in (
            ("sample_instr", "whole sample"),
            ("solve_instr", "solve"),
            ("rest_instr", "estimator, rules and rest"),
        ):
            old, new = ic["old"][key], ic["new"][key]
            ratio = new / old if old else float("nan")
            ic_rows.append({"measure": label, "old": old / 1e6, "new": new / 1e6, "ratio": ratio})
            figures.append(figure(f"{label}: instructions new / old", ratio))
            print(f"{label:34s} old {old / 1e6:.2f} M instr | new {new / 1e6:.2f} M instr | ratio {ratio:.3f}")
        ic_cols = [
            column("measure", "per call"),
            column("old", "old", "M instructions"),
            column("new", "new", "M instructions"),
            column("ratio", "new / old"),
        ]
        tables.append(
            {"title": f"instructions (callgrind, {args.ic_duration:g} s)", "columns": ic_cols, "rows": ic_rows}
        )
    command = (
        f"python benchmarks/compare_revisions.py --base <old> --repeats {args.repeats} --duration {args.duration:g}"
    )
    if args.instructions:
        command += f" --instructions --ic-duration {args.ic_duration:g}"
    path = write_result(
        "compare_revisions",
        "NMPC whole sample, estimator and solve, this checkout against another (benchmarks/compare_revisions.py)",
        command,
        tables,
        figures,
        settings={"base": str(args.base), "repeats": args.repeats, "duration_s": args.duration},
        note=args.note,
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
