"""The NMPC's QP data (``CondensedRTI.linearise``: the condensed Hessian, gradient and state
update of one Gauss-Newton step) on the default study, this checkout against another one.

    python benchmarks/bench_qp_data.py --base /work/base [--duration 120] [--repeats 3] [--no-cold]

1. A closed loop of ``--duration`` s of the default study (this checkout) records every
   solve's guess and parameters ``(w, p)``.
2. Each checkout (a subprocess with ``PYTHONPATH`` set to it; warm compile cache) builds the
   NMPC and replays the recorded points: CPU time (``time.process_time``) per
   ``linearise()`` and per ``solve(w, p, 1)`` (linearise + DAQP), ``--repeats`` times,
   the checkouts interleaved (old, new, old, new, ...).
3. When valgrind is installed: instructions per call of the QP-data function (callgrind,
   collecting only inside CasADi's buffer call, averaged over 10 calls at recorded points),
   repeatable on a busy machine.
4. Unless ``--no-cold``: the QP data of every RK4 step count the NMPC builds, compiled in an
   empty cache folder (wall seconds of each fresh build and in all).
5. The largest relative difference of (H, g, X0, S) new against old at the recorded points.

Prints a table and the ratios new/old, and writes ``benchmarks/results/qp_data.json``
(format: ``benchmarks/report.py``).  Target (issue 22): <= 8 M instructions per call.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

_SETUP = r"""
import json, sys, time, dataclasses
import numpy as np
from wdr_control.settings import ControllerSpec, find_study, load_study
from wdr_control.simulation import make_controller, simulate
study = load_study(find_study("default"))
spec = next(s for s in study.controllers if s.type == "nmpc")
def nmpc(**over):
    s = ControllerSpec(spec.name, spec.type, {**spec.settings, **over}, spec.source, spec.cls, spec.model)
    return make_controller(s, study)
"""

RECORD = (
    _SETUP
    + r"""
study = dataclasses.replace(study, duration_s=float(sys.argv[2]))
ctl = nmpc()
rec = []
solve = ctl.qp_solver.solve
def recording(w, p, iters):
    rec.append((w.copy(), p.copy()))
    return solve(w, p, iters)
ctl.qp_solver.solve = recording
simulate(study, ctl)
np.savez(sys.argv[1], w=np.array([r[0] for r in rec]), p=np.array([r[1] for r in rec]))
"""
)

TIME = (
    _SETUP
    + r"""
pts = np.load(sys.argv[1])
W, P = pts["w"], pts["p"]
qp = nmpc().qp_solver
open(sys.argv[2], "w").write(qp.qp_data.serialize())
lin, sol, outs = [], [], []
for w, p in zip(W, P):
    t0 = time.process_time()
    qp.linearise(w, p)
    lin.append((time.process_time() - t0) * 1e3)
    outs.append([qp._H.copy(), qp._g.copy(), qp._X0.copy(), qp._S.copy()])
    t0 = time.process_time()
    qp.solve(w, p, 1)
    sol.append((time.process_time() - t0) * 1e3)
np.savez(sys.argv[3], **{k: np.array([o[i] for o in outs]) for i, k in enumerate(("H", "g", "X0", "S"))})
print(json.dumps({"linearise_ms": lin, "solve_ms": sol}))
"""
)

COUNT = r"""
import sys
import casadi as ca
import numpy as np
f = ca.Function.deserialize(open(sys.argv[1]).read())
pts = np.load(sys.argv[2])
args = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
outs = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
buf, ev = f.buffer()
for i, a in enumerate(args):
    buf.set_arg(i, memoryview(a))
for i, o in enumerate(outs):
    buf.set_res(i, memoryview(o))
for i in range(int(sys.argv[3])):
    args[0][:] = pts["w"][i % len(pts["w"])]
    args[1][:] = pts["p"][i % len(pts["p"])]
    ev()
"""

COLD = (
    _SETUP
    + r"""
from wdr_control.controllers.nmpc.condensed import CondensedRTI
from wdr_control.numerics import compile_cache
ctl = nmpc(compile=False)
t0 = time.perf_counter()
with compile_cache.recording_builds() as log:
    for n, (ms, _) in ctl._predictions.items():
        CondensedRTI(ms, ctl.levenberg, True, ctl.qp_solver_name)
wall = time.perf_counter() - t0
print(json.dumps({"counts": list(ctl._predictions), "builds": log.builds, "wall_s": wall}))
"""
)

CALLS = 10


def _env(tree: Path, cache: str | None = None) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    if cache:
        env["WDR_CONTROL_CACHE"] = cache
    return env


def _child(tree: Path, script: str, *args, cache: str | None = None) -> str:
    out = subprocess.run(
        [sys.executable, "-c", script, *map(str, args)],
        env=_env(tree, cache),
        cwd=tree,  # "-c" puts the working folder first on sys.path
        capture_output=True,
        text=True,
    )
    if out.returncode:
        raise RuntimeError(f"{tree}: child failed\n{out.stderr[-2000:]}")
    return out.stdout.strip().splitlines()[-1] if out.stdout.strip() else ""


def instructions(tree: Path, fn_file: Path, points: Path) -> float | None:
    """Instructions per call of the serialized QP-data function (callgrind, collecting only
    inside CasADi's buffer call); None without valgrind."""
    if shutil.which("valgrind") is None:
        return None
    out = subprocess.run(
        [
            "valgrind",
            "--tool=callgrind",
            "--callgrind-out-file=/dev/null",
            "--toggle-collect=casadi::FunctionBuffer::_eval()",
            sys.executable,
            "-c",
            COUNT,
            str(fn_file),
            str(points),
            str(CALLS),
        ],
        env=_env(tree),
        cwd=tree,
        capture_output=True,
        text=True,
        check=True,
    )
    line = next(ln for ln in out.stderr.splitlines() if "Collected" in ln)
    return int(line.split()[-1].replace(",", "")) / CALLS


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, type=Path, help="checkout of the code to compare with (old)")
    ap.add_argument("--duration", type=float, default=120.0, help="simulated seconds of the recording")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-cold", action="store_true", help="skip the builds in an empty cache")
    args = ap.parse_args(argv)
    trees = {"old": args.base.resolve(), "new": ROOT}
    tmp = Path(tempfile.mkdtemp(prefix="bench-qp-data-"))
    try:
        points = tmp / "points.npz"
        _child(ROOT, RECORD, points, args.duration)
        npts = len(np.load(points)["w"])
        print(f"recorded {npts} solves ({args.duration:g} s closed loop)")
        lin = {k: [] for k in trees}
        sol = {k: [] for k in trees}
        for _ in range(args.repeats):
            for name, tree in trees.items():
                d = json.loads(_child(tree, TIME, points, tmp / f"{name}.fn", tmp / f"{name}.npz"))
                lin[name] += d["linearise_ms"]
                sol[name] += d["solve_ms"]
        old, new = np.load(tmp / "old.npz"), np.load(tmp / "new.npz")
        rel = {k: float(np.max(np.abs(new[k] - old[k]) / np.max(np.abs(old[k]), axis=1, keepdims=True))) for k in old}
        ins = {k: instructions(t, tmp / f"{k}.fn", points) for k, t in trees.items()}
        cold = {}
        if not args.no_cold:
            for name, tree in trees.items():
                cache = tmp / f"cache-{name}"
                cache.mkdir(mode=0o700)
                cold[name] = json.loads(_child(tree, COLD, cache=str(cache)))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    rows = []
    for measure, data, unit in (("linearise", lin, "ms"), ("solve (1 SQP step)", sol, "ms")):
        o, n = float(np.median(data["old"])), float(np.median(data["new"]))
        rows.append({"measure": f"{measure} CPU median", "unit": unit, "old": o, "new": n, "ratio": n / o})
    if ins["old"] is not None:
        rows.append({"measure": "instructions per call", "unit": "M", "old": ins["old"] / 1e6, "new": ins["new"] / 1e6})
        rows[-1]["ratio"] = rows[-1]["new"] / rows[-1]["old"]
    for name, c in cold.items():
        print(f"cold {name}: counts {c['counts']}, {len(c['builds'])} builds, {c['wall_s']:.1f} s wall")
        for fn, s in c["builds"]:
            print(f"    {fn:32s} {s:6.1f} s")
    if cold:
        o, n = cold["old"]["wall_s"], cold["new"]["wall_s"]
        rows.append({"measure": "cold build of every step count", "unit": "s", "old": o, "new": n, "ratio": n / o})
    for r in rows:
        u = r["unit"]
        print(f"{r['measure']:32s} old {r['old']:8.3f} {u:2s} new {r['new']:8.3f} {u:2s} ratio {r['ratio']:.3f}")
    print("max relative difference new vs old (per point, of the largest entry):")
    print("    " + ", ".join(f"{k} {v:.1e}" for k, v in rel.items()))
    sys.path.insert(0, str(HERE))
    from report import column, figure, write_result

    columns = [
        column("measure", "measure"),
        column("unit", "unit"),
        column("old", "old"),
        column("new", "new"),
        column("ratio", "new / old"),
    ]
    figures = [figure(f"{r['measure']}: new / old", r["ratio"]) for r in rows]
    if ins["new"] is not None:
        figures.append(figure("instructions per QP-data call (new)", ins["new"] / 1e6, "M", "<= 8"))
    figures += [figure(f"max relative difference of {k}, new vs old", v) for k, v in rel.items()]
    path = write_result(
        "qp_data",
        "The NMPC's QP data (linearise) on the default study, this checkout against another "
        "(benchmarks/bench_qp_data.py)",
        f"python benchmarks/bench_qp_data.py --base <old> --duration {args.duration:g} --repeats {args.repeats}",
        [{"title": f"default study, {npts} recorded solves, interleaved", "columns": columns, "rows": rows}],
        figures,
        settings={"base": str(args.base), "duration_s": args.duration, "repeats": args.repeats, "cold": cold},
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
