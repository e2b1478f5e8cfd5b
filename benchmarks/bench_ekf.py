"""The NMPC's estimator (``CurrentEKF``) on the default study, this checkout against another one.

    python benchmarks/bench_ekf.py --base /work/base [--repeats 3] [--no-callgrind] [--no-cold]

Every measurement runs in a subprocess of each checkout (``PYTHONPATH`` set to it, one shared
warm compile cache); old and new alternate.

1. Closed loop: the default study's NMPC in each checkout; every call of its EKF (``reset``,
   ``step``, ``scale_disturbance_walks``, ``reset_model_errors``) is recorded with its inputs
   and the filter's state and covariance after it, with the CPU time of each ``step`` inside
   the loop (the NMPC's solver between two steps evicts the caches).  The runs' heading and
   command traces are compared (max difference: round-off of the rewritten arithmetic,
   grown through the closed loop).
2. Replay: the old checkout's recorded calls are replayed on a filter built alone
   (``--repeats`` times per checkout, interleaved): CPU time of ``step`` (median, p99) and the
   largest difference of ``z`` and ``P`` to the recording.
3. Instructions (``valgrind --tool=callgrind``, repeatable under load): a replay of 10 +
   ``--callgrind-steps`` steps less one of 10 gives the instructions of a whole ``step``
   (Python and numpy included); the compiled EKF functions' inclusive counts, those per call.
4. Cold build: the filter built in an empty cache folder: per function the build's seconds
   and the compiler's CPU seconds (the figure that a busy machine does not inflate).

Prints the figures and the ratios new / old, writes ``benchmarks/results/ekf.json``
(format: ``benchmarks/report.py``).  Targets (issue 22): step median <= 0.25 ms CPU, the
prediction's cold build <= 3 s, results equal to the old filter to round-off.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
STUDY = ROOT / "studies" / "default.toml"
#: closed-loop trace columns compared between the checkouts
TRACES = ("psi_float_deg", "psi_glider_deg", "rudder_cmd_deg", "rudder_deg")


# --- children (run with PYTHONPATH set to one checkout) ------------------------------------


def _meas_row(m) -> list[float]:
    return [m.t_s, m.psi_float, m.psi_glider, m.r_float, m.r_glider, m.float_vn, m.float_ve, m.rudder]


def child_record(out: str) -> None:
    """Closed loop of the default study's NMPC, its EKF calls recorded into ``out`` (npz)."""
    import dataclasses
    import time

    from wdr_control.settings import load_study
    from wdr_control.simulation import make_controller, simulate

    study = load_study(STUDY)
    spec = next(s for s in study.controllers if s.type == "nmpc")
    ctl = make_controller(spec, study)
    ekf = ctl.estimator
    rec: dict[str, list] = {k: [] for k in ("kind", "arg", "invalid", "meas", "x_true", "env", "z", "P", "cpu")}

    def log(kind, meas, arg, invalid, cpu=0.0):
        rec["kind"].append(kind)
        rec["arg"].append(float(arg))
        rec["invalid"].append(",".join(invalid))
        rec["meas"].append(_meas_row(meas) if meas is not None else [np.nan] * 8)
        rec["x_true"].append(np.asarray(meas.x_true, float) if meas is not None else np.full(12, np.nan))
        rec["env"].append(np.asarray(meas.env, float) if meas is not None else np.full(len(ekf.env), np.nan))
        rec["z"].append(ekf.z.copy())
        rec["P"].append(ekf.P.copy())
        rec["cpu"].append(cpu)

    step, reset, scale, rme = ekf.step, ekf.reset, ekf.scale_disturbance_walks, ekf.reset_model_errors

    def rec_step(meas, cmd_prev, invalid=()):
        t0 = time.process_time()
        est = step(meas, cmd_prev, invalid)
        log("step", meas, cmd_prev, invalid, time.process_time() - t0)
        return est

    def rec_reset(meas, keep_noise=False, invalid=()):
        reset(meas, keep_noise, invalid)
        log("reset", meas, keep_noise, invalid)

    def rec_scale(s):
        scale(s)
        log("scale", None, s, ())

    def rec_rme():
        rme()
        log("rme", None, 0.0, ())

    ekf.step, ekf.reset, ekf.scale_disturbance_walks, ekf.reset_model_errors = rec_step, rec_reset, rec_scale, rec_rme
    res = simulate(study, ctl)
    setup = {
        "settings": dataclasses.asdict(ctl.ekf),
        "period_s": ctl.period_s,
        "substeps": ctl.ekf_substeps,
        "current_on_glider": ctl.current_on_glider,
    }
    np.savez(
        out,
        setup=json.dumps(setup),
        **{k: np.asarray(v) for k, v in rec.items()},
        **{f"trace_{c}": np.asarray(res.columns[c], float) for c in TRACES},
    )


def _standalone_ekf(rec, compile: bool = True):
    """The recorded filter, built alone (no NMPC)."""
    from wdr_control.estimation import CurrentEKF, EKFSettings, PredictionModel
    from wdr_control.settings import load_study
    from wdr_control.simulation import study_envs

    setup = json.loads(str(rec["setup"]))
    study = load_study(STUDY)
    spec = next(s for s in study.controllers if s.type == "nmpc")
    design = spec.model or study.model
    _, env_nom = study_envs(study, design)
    pred = PredictionModel(design, env_nom, current_on_glider=setup["current_on_glider"])
    return CurrentEKF(pred, setup["period_s"], EKFSettings(**setup["settings"]), setup["substeps"], compile=compile)


def _replay(ekf, rec, steps: int | None = None, compare: bool = True):
    """Replay the recorded calls (the first ``steps`` steps); (step CPU ms, max rel diff of
    ``z`` (to ``max(|z|, 1e-3)``) and of ``P`` (to ``max |P|``) to the recording)."""
    import time

    from wdr_control.plant.sensors import Measurement

    cpu, dz, dP, n, started = [], 0.0, 0.0, 0, False
    for i, kind in enumerate(rec["kind"]):
        m = rec["meas"][i]
        meas = Measurement(*m[:7], m[7], rec["x_true"][i], rec["env"][i]) if kind in ("step", "reset") else None
        invalid = tuple(c for c in str(rec["invalid"][i]).split(",") if c)
        if kind == "step":
            if steps is not None and n >= steps:
                break
            n += 1
            t0 = time.process_time()
            ekf.step(meas, float(rec["arg"][i]), invalid)
            cpu.append((time.process_time() - t0) * 1e3)
        elif kind == "reset":
            ekf.reset(meas, bool(rec["arg"][i]), invalid)
            started = True  # compared from here on (a second pass starts from the first's end)
        elif kind == "scale":
            ekf.scale_disturbance_walks(float(rec["arg"][i]))
        else:
            ekf.reset_model_errors()
        if not (started and compare):
            continue
        z, P = rec["z"][i], rec["P"][i]
        dz = max(dz, float(np.max(np.abs(ekf.z - z) / np.maximum(np.abs(z), 1e-3))))
        dP = max(dP, float(np.max(np.abs(ekf.P - P)) / np.max(np.abs(P))))
    return cpu, dz, dP


def child_replay(recording: str, passes: str) -> None:
    rec = dict(np.load(recording))  # arrays, not a lazy zip
    ekf = _standalone_ekf(rec)
    cpu, dz, dP = [], 0.0, 0.0
    for _ in range(int(passes)):
        c, dz, dP = _replay(ekf, rec)
        cpu += c
    print(json.dumps({"step_cpu_ms": cpu, "max_rel_z": dz, "max_rel_P": dP}))


def child_callgrind(recording: str, steps: str) -> None:
    rec = dict(np.load(recording))  # arrays, not a lazy zip
    _replay(_standalone_ekf(rec), rec, int(steps), compare=False)


def child_cold() -> None:
    """Build the filter in the (empty) cache folder of ``$WDR_CONTROL_CACHE``; per function
    the build's wall seconds and the compiler's CPU seconds (``RUSAGE_CHILDREN``: robust on a
    busy machine)."""
    import resource

    from wdr_control.estimation import ekf

    rec = dict(np.load(os.environ["BENCH_EKF_RECORDING"]))
    compile_function, builds = ekf.compile_function, []

    def timed(fn, **kw):
        import time

        t0, c0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
        out = compile_function(fn, **kw)
        c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)
        builds.append((fn.name(), time.perf_counter() - t0, cpu))
        return out

    ekf.compile_function = timed  # both checkouts' filters call it by this name
    _standalone_ekf(rec)
    print(json.dumps({"builds": builds}))


# --- parent ----------------------------------------------------------------------------------


def _child(tree: Path, *args, env=None, wrapper=()) -> str:
    environ = {**os.environ, "PYTHONPATH": str(tree), **(env or {})}
    cmd = [*wrapper, sys.executable, str(Path(__file__).resolve()), "--child", *map(str, args)]
    out = subprocess.run(cmd, env=environ, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{out.stderr[-3000:]}")
    return out.stdout


def _last_json(text: str) -> dict:
    return json.loads(text.strip().splitlines()[-1])


#: the entry points of the compiled EKF functions, old and new
ENTRIES = ("ekf_predict", "ekf_meas", "ekf_innovation", "ekf_update")


def _instructions(tree: Path, recording: Path, steps: int, out: Path) -> tuple[int, dict[str, int]]:
    """Callgrind of the replay's first ``steps`` steps (after the set-up and the reset):
    (total instructions, inclusive instructions of each of :data:`ENTRIES` called)."""
    wrapper = ("valgrind", "--tool=callgrind", f"--callgrind-out-file={out}")
    env = {"PYTHONHASHSEED": "0", "OPENBLAS_NUM_THREADS": "1"}  # no spinning BLAS threads
    _child(tree, "callgrind", recording, steps, env=env, wrapper=wrapper)
    text = subprocess.run(
        ["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(out)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    total = int(re.search(r"([\d,]+) \(100.0%\)\s+PROGRAM TOTALS", text).group(1).replace(",", ""))
    inclusive = {}
    for line in text.splitlines():
        m = re.match(r"\s*([\d,]+)\s.*?:(\w+) \[", line)
        if m and m.group(2) in ENTRIES:
            inclusive[m.group(2)] = int(m.group(1).replace(",", ""))
    return total, inclusive


def _callgrind(tree: Path, recording: Path, steps: int, work: Path, warm: int = 10) -> tuple[float, dict[str, float]]:
    """Instructions per step: of the whole ``CurrentEKF.step`` (Python and numpy included: a
    replay of ``warm + steps`` steps less one of ``warm``, so first-call costs cancel) and in
    each compiled function (one call per step each)."""
    total0, inc0 = _instructions(tree, recording, warm, work / f"callgrind.{tree.name}.0.out")
    total, inc = _instructions(tree, recording, warm + steps, work / f"callgrind.{tree.name}.out")
    return (total - total0) / steps, {k: (v - inc0.get(k, 0)) / steps for k, v in inc.items()}


def _stats(v) -> tuple[float, float]:
    return float(np.median(v)), float(np.percentile(v, 99))


def main(argv=None) -> int:
    if argv is None and len(sys.argv) > 1 and sys.argv[1] == "--child":
        {"record": child_record, "replay": child_replay, "callgrind": child_callgrind, "cold": child_cold}[sys.argv[2]](
            *sys.argv[3:]
        )
        return 0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, type=Path, help="checkout of the code to compare with (old)")
    ap.add_argument("--repeats", type=int, default=3, help="interleaved replays per checkout")
    ap.add_argument("--passes", type=int, default=2, help="replays of the whole recording per child")
    ap.add_argument("--callgrind-steps", type=int, default=50)
    ap.add_argument("--no-callgrind", action="store_true")
    ap.add_argument("--no-cold", action="store_true")
    ap.add_argument("--note", default="", help="recorded in the JSON (e.g. how busy the machine was)")
    args = ap.parse_args(argv)
    trees = {"old": args.base.resolve(), "new": ROOT}
    work = Path(tempfile.mkdtemp(prefix="bench-ekf-"))
    try:
        return _main(args, trees, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _main(args, trees: dict[str, Path], work: Path) -> int:
    sys.path.insert(0, str(HERE))
    from report import column, figure, old_new_columns, write_result

    recs = {k: work / f"{k}.npz" for k in trees}
    for k, tree in trees.items():  # also warms the cache
        _child(tree, "record", recs[k])
    loops = {k: np.load(p) for k, p in recs.items()}
    trace_diff = {c: float(np.nanmax(np.abs(loops["new"][f"trace_{c}"] - loops["old"][f"trace_{c}"]))) for c in TRACES}
    in_loop = {k: 1e3 * np.asarray(v["cpu"])[np.asarray(v["kind"]) == "step"] for k, v in loops.items()}
    print("closed loop, max difference new - old: " + ", ".join(f"{c} {d:.2e}" for c, d in trace_diff.items()))

    replay = {k: [] for k in trees}
    diffs = {}
    for _ in range(args.repeats):
        for k, tree in trees.items():
            r = _last_json(_child(tree, "replay", recs["old"], args.passes))
            replay[k] += r["step_cpu_ms"]
            diffs[k] = (r["max_rel_z"], r["max_rel_P"])
    print(f"replay of the old loop, max rel diff to it: new z {diffs['new'][0]:.2e}, P {diffs['new'][1]:.2e}")

    rows = []
    for label, data in (("step in the closed loop", in_loop), ("step, replayed", replay)):
        (om, op), (nm, np99) = _stats(data["old"]), _stats(data["new"])
        rows.append(
            {"measure": label, "old_median": om, "old_p99": op, "new_median": nm, "new_p99": np99, "ratio": nm / om}
        )
        print(
            f"{label:24s} old median {om:.3f} ms p99 {op:.3f} | new median {nm:.3f} ms p99 {np99:.3f} | {nm / om:.3f}"
        )
    step_cols = old_new_columns("CurrentEKF.step, CPU")
    tables = [{"title": "CurrentEKF.step on the default study", "columns": step_cols, "rows": rows}]
    figures = [
        figure("step median (replay), new", rows[1]["new_median"], "ms", "<= 0.25 ms"),
        figure("step median (replay): new / old", rows[1]["ratio"]),
        figure("replay: max rel diff of z to the old filter", diffs["new"][0]),
        figure("replay: max rel diff of P to the old filter", diffs["new"][1]),
        *(figure(f"closed loop: max |new - old| of {c}", d, "deg") for c, d in trace_diff.items()),
    ]

    if not args.no_callgrind and shutil.which("valgrind"):
        ir, per_step = {}, {}
        for k, tree in trees.items():
            per_step[k], ir[k] = _callgrind(tree, recs["old"], args.callgrind_steps, work)
        ir_rows = [{"checkout": k, "function": "CurrentEKF.step (all)", "instructions": per_step[k]} for k in trees]
        ir_rows += [{"checkout": k, "function": f, "instructions": v} for k in trees for f, v in sorted(ir[k].items())]
        for r in ir_rows:
            print(f"instructions per step: {r['checkout']:3s} {r['function']:22s} {r['instructions']:12,.0f}")
        compiled = {k: sum(v.values()) for k, v in ir.items()}
        tables.append(
            {
                "title": f"instructions per step (callgrind, {args.callgrind_steps} replayed steps)",
                "columns": [
                    column("checkout", "checkout"),
                    column("function", "step / compiled function"),
                    column("instructions", "instructions per step"),
                ],
                "rows": ir_rows,
            }
        )
        figures += [
            figure("instructions per step, old", per_step["old"]),
            figure("instructions per step, new", per_step["new"]),
            figure("instructions per step: new / old", per_step["new"] / per_step["old"]),
            figure("instructions per prediction: new / old", ir["new"]["ekf_predict"] / ir["old"]["ekf_predict"]),
            figure("instructions per step in compiled code: new / old", compiled["new"] / compiled["old"]),
        ]

    if not args.no_cold:
        builds = {}
        for k, tree in trees.items():
            cache = Path(tempfile.mkdtemp(prefix="ekf-cold-", dir=work))
            out = _child(tree, "cold", env={"WDR_CONTROL_CACHE": str(cache), "BENCH_EKF_RECORDING": str(recs["old"])})
            builds[k] = _last_json(out)["builds"]
        cold_rows = [{"checkout": k, "function": n, "wall_s": w, "cpu_s": c} for k in trees for n, w, c in builds[k]]
        for r in cold_rows:
            print(
                f"cold build: {r['checkout']:3s} {r['function']:18s} {r['wall_s']:6.1f} s, gcc CPU {r['cpu_s']:6.1f} s"
            )
        tables.append(
            {
                "title": "cold build of the filter's functions (empty cache folder)",
                "columns": [
                    column("checkout", "checkout"),
                    column("function", "function"),
                    column("wall_s", "build", "s"),
                    column("cpu_s", "gcc CPU", "s"),
                ],
                "rows": cold_rows,
            }
        )
        pred_cpu = {k: sum(c for n, _, c in builds[k] if n == "ekf_predict") for k in trees}
        figures += [
            figure("cold build of the prediction (gcc CPU), old", pred_cpu["old"], "s"),
            figure("cold build of the prediction (gcc CPU), new", pred_cpu["new"], "s", "<= 3 s"),
            figure("cold build of the filter (gcc CPU), new", sum(c for _, _, c in builds["new"]), "s"),
        ]

    path = write_result(
        "ekf",
        "The NMPC's estimator, this checkout against another (benchmarks/bench_ekf.py)",
        f"python benchmarks/bench_ekf.py --base <old> --repeats {args.repeats} --passes {args.passes}",
        tables,
        figures,
        settings={"base": str(args.base), "repeats": args.repeats, "passes": args.passes, "study": "default"},
        note=args.note,
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
