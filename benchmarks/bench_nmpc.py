"""Benchmark of the NMPC solvers on one recorded closed-loop trajectory, as ratios.

    python benchmarks/bench_nmpc.py            # warm cache (builds once if needed)
    python benchmarks/bench_nmpc.py --cold     # also time fresh C builds in an empty cache folder
    python benchmarks/bench_nmpc.py --note "2 cores, busy with other work"   # recorded in the JSON

1. The default study's NMPC (``solver = "rti"``: condensed RTI + DAQP) runs in closed loop;
   every solve's warm start and parameters are recorded.
2. Each solver replays the same recorded problems (same warm start, same parameters, same
   SQP iterations): the project's ``rti`` and the CasADi alternative ``rti-qrqp`` (the sparse
   multiple-shooting QP by ``qrqp``); do-mpc when it is installed (``pip install do-mpc``,
   the optional ``bench`` extra; ``benchmarks/dompc_ocp.py`` writes the same OCP for it, solved
   as a full NLP by IPOPT, on every ``--dompc-every``-th problem) -- skipped otherwise.
3. Prints median / p99 / max solve time (ms) of each, the ratio to ``rti-qrqp``, the largest
   difference of the first planned rudder to ``rti``, and the cold build time, and writes them
   to ``benchmarks/results/nmpc.json`` (``--no-json``: print only); ``benchmarks/report.py``
   renders that file into ``docs/benchmarks.md``.

Targets (2-core machine, default study): median <= 2 ms, p99 <= 8 ms, cold build <= 20 s.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import tempfile
import time

import numpy as np


def _spec(study, **over):
    from wdr_control.settings import ControllerSpec

    spec = next(s for s in study.controllers if s.type == "nmpc")
    return ControllerSpec(spec.name, spec.type, {**spec.settings, **over}, spec.source, spec.cls, spec.model)


def record(study):
    """Closed loop with the project's solver; (controller, [(w0, p, iters)], SimResult)."""
    from wdr_control.simulation import make_controller, simulate

    ctl = make_controller(_spec(study), study)
    rec = []
    solve = ctl.qp_solver.solve

    def recording(w, p, iters):
        rec.append((w.copy(), p.copy(), iters))
        return solve(w, p, iters)

    ctl.qp_solver.solve = recording
    res = simulate(study, ctl)
    ctl.qp_solver.solve = solve
    return ctl, rec, res


def replay(solver, ms, rec) -> tuple[np.ndarray, np.ndarray]:
    """Solve times (ms) and first planned rudder (rad) of each recorded problem."""
    times, first = [], []
    for w0, p, iters in rec:
        t0 = time.perf_counter()
        w, ok, _ = solver.solve(w0, p, iters)
        times.append((time.perf_counter() - t0) * 1e3)
        first.append(ms.rudder_plan(w)[0] if ok else np.nan)
    return np.array(times), np.array(first)


def replay_dompc(ctl, rec, u_ref) -> tuple[np.ndarray, np.ndarray]:
    """The same recorded problems solved by do-mpc (full NLP, IPOPT); its set-up time printed.
    Returns solve times (ms), first planned rudder (rad) and ``u_ref`` (the project's first
    rudder on the same problems, for the difference column)."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import warnings

    warnings.filterwarnings("ignore", category=UserWarning, module="do_mpc")  # optional do-mpc features
    warnings.filterwarnings("ignore", category=FutureWarning)  # do-mpc's use of CasADi's numpy mode
    from dompc_ocp import DoMpcOCP

    t0 = time.perf_counter()
    ocp = DoMpcOCP(ctl)
    print(f"do-mpc setup {time.perf_counter() - t0:.1f} s; replaying {len(rec)} problems")
    times, first = [], []
    for _w0, p, _iters in rec:
        t0 = time.perf_counter()
        first.append(ocp.solve(p))
        times.append((time.perf_counter() - t0) * 1e3)
    return np.array(times), np.array(first), np.asarray(u_ref)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cold", action="store_true", help="time fresh builds in an empty cache folder")
    ap.add_argument("--study", default="default", help="study file or name (default: the shipped 'default')")
    ap.add_argument("--dompc-every", type=int, default=10, help="replay every n-th problem with do-mpc (default 10)")
    ap.add_argument("--note", default="", help="how busy the machine was (written into the JSON)")
    ap.add_argument("--no-json", action="store_true", help="print only; do not write benchmarks/results/nmpc.json")
    a = ap.parse_args(argv)
    if a.cold:
        os.environ["WDR_CONTROL_CACHE"] = tempfile.mkdtemp(prefix="wdr-bench-")
    from wdr_control.settings import find_study, load_study
    from wdr_control.simulation import make_controller

    study = load_study(find_study(a.study))
    t0 = time.perf_counter()
    ctl, rec, res = record(study)
    setup = time.perf_counter() - t0
    print(
        f"NMPC (rti) setup + closed loop {setup:.1f} s; fresh C build {ctl.build_s:.1f} s "
        f"({'cold cache' if a.cold else '0 means every artefact came from the cache'}); "
        f"{len(rec)} solves recorded, {res.solver['failures']} failures"
    )
    rows = {}
    t_rti, u_rti = replay(ctl.qp_solver, ctl.ms, rec[1:])
    rows["rti (condensed + daqp)"] = t_rti, u_rti, u_rti
    t0 = time.perf_counter()
    # the replay uses the recorded problems' RK4 step count only: build just that one
    alt = make_controller(_spec(study, solver="rti-qrqp", max_substeps=ctl.substeps), study)
    qrqp_setup = time.perf_counter() - t0
    print(f"rti-qrqp setup {qrqp_setup:.1f} s (fresh C build {alt.build_s:.1f} s)")
    rows["rti-qrqp (sparse, qrqp)"] = (*replay(alt.qp_solver, alt.ms, rec[1:]), u_rti)
    if importlib.util.find_spec("do_mpc") is None:
        print('do-mpc: not installed (pip install ".[bench]"), skipped')
    else:
        rows[f"do-mpc + IPOPT (every {a.dompc_every}th)"] = replay_dompc(
            ctl, rec[1:][:: a.dompc_every], u_rti[:: a.dompc_every]
        )
    ref = np.median(rows["rti-qrqp (sparse, qrqp)"][0])
    print(f"\nsolve time per step over {len(rec) - 1} recorded problems (N = {ctl.N}, Ts = {ctl.period_s:g} s):")
    print(f"  {'solver':28s} {'median':>8s} {'p99':>8s} {'max':>8s}  ratio(median) to rti-qrqp  max |u0 - u0_rti| deg")
    table = []
    for name, (t, u, u_ref) in rows.items():
        du = np.degrees(np.nanmax(np.abs(u - u_ref)))
        print(
            f"  {name:28s} {np.median(t):8.2f} {np.percentile(t, 99):8.2f} {np.max(t):8.2f}  "
            f"{np.median(t) / ref:24.2f}  {du:10.2e}"
        )
        table.append(
            {
                "solver": name,
                "problems": len(t),
                "median_ms": float(np.median(t)),
                "p99_ms": float(np.percentile(t, 99)),
                "max_ms": float(np.max(t)),
                "ratio": float(np.median(t) / ref),
                "du0_deg": None if t is t_rti else float(du),
            }
        )
    med, p99 = np.median(t_rti), np.percentile(t_rti, 99)
    print(f"\ntargets: median {med:.2f} / 2 ms (ratio {med / 2:.2f}), p99 {p99:.2f} / 8 ms (ratio {p99 / 8:.2f})")
    if a.cold:
        b = ctl.build_s
        print(f"cold build of the rti NMPC (EKF + condensed QP data): {b:.1f} s / 20 s (ratio {b / 20:.2f})")
    ok = med <= 2 and p99 <= 8 and (not a.cold or ctl.build_s <= 20)
    print("PASS" if ok else "FAIL")
    if not a.no_json:
        path = _write_json(a, ctl, res, rec, table, (setup, qrqp_setup, alt.build_s), med, p99)
        print(f"wrote {path}")
    return 0 if ok else 1


def _write_json(a, ctl, res, rec, table, setups, med, p99):
    """``benchmarks/results/nmpc.json`` (format: ``benchmarks/report.py``)."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from report import column, figure, write_result

    figures = [
        figure("rti median solve", med, "ms", "<= 2 ms"),
        figure("rti p99 solve", p99, "ms", "<= 8 ms"),
        figure("closed loop: NMPC step median (default study)", res.solver["median_ms"], "ms"),
        figure("closed loop: NMPC step p95", res.solver["p95_ms"], "ms"),
        figure("closed loop: failed samples", res.solver["failures"], "samples"),
        figure("rti NMPC set-up + closed loop (600 s)", setups[0], "s"),
        figure("rti-qrqp NMPC set-up", setups[1], "s"),
    ]
    if a.cold:
        figures.append(figure("cold build of the rti NMPC (EKF + condensed QP data)", ctl.build_s, "s", "<= 20 s"))
        figures.append(figure("cold build of the rti-qrqp NMPC", setups[2], "s"))
    else:
        figures.append(figure("fresh C build (warm cache: 0 when every artefact was cached)", ctl.build_s, "s"))
    columns = [
        column("solver", "solver"),
        column("problems", "problems"),
        column("median_ms", "median", "ms"),
        column("p99_ms", "p99", "ms"),
        column("max_ms", "max", "ms"),
        column("ratio", "ratio (median) to rti-qrqp"),
        column("du0_deg", "max |u0 − u0_rti|", "deg"),
    ]
    return write_result(
        "nmpc",
        "NMPC solvers on one recorded closed-loop trajectory (benchmarks/bench_nmpc.py)",
        "python benchmarks/bench_nmpc.py" + (" --cold" if a.cold else ""),
        [{"title": f"solve time per sample over {len(rec) - 1} recorded problems", "columns": columns, "rows": table}],
        figures,
        settings={
            "study": a.study,
            "horizon_steps": ctl.N,
            "period_s": ctl.period_s,
            "rk4_substeps": ctl.substeps,
            "cache": "cold (empty folder)" if a.cold else "warm",
            "do-mpc": f"every {a.dompc_every}th problem" if importlib.util.find_spec("do_mpc") else "not installed",
        },
        note=a.note,
    )


if __name__ == "__main__":
    sys.exit(main())
