"""Set-up and rule costs of the NMPC, this checkout against another, interleaved, as ratios.

    python benchmarks/bench_setup.py --base /work/base [--scenarios 6] [--repeats 1]

Three measures, each in a fresh subprocess of each checkout (``PYTHONPATH`` set to it; the
compile cache is shared and warmed first), CPU time (``time.process_time``):

* set-up: the default study's NMPC built three times in one process, each time in another
  sea (wave height x1, x1.2, x0.8: what a sweep worker does per scenario): the first build
  pays for everything, the later ones show what the in-process memo leaves
  (``controllers/nmpc/memo.py``);
* rules: one progress-check roll-out (``ProgressCheck.predicted``, 20 periods) and one turn
  check (``TurnDirection.rollouts``, two 200-period roll-outs), 50 calls each, median and p95;
* sweep: the first ``--scenarios`` scenarios of ``studies/sweeps/robustness.toml`` (three
  controllers each, 300 s) run one after the other in one process by the sweep's worker
  (:func:`wdr_control.sweep.worker.run_case`): CPU per scenario and per NMPC set-up, and
  whether every non-timing column of the rows is equal in both checkouts.

Prints the figures and their ratio new/old and writes ``benchmarks/results/setup.json``
(format: ``benchmarks/report.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

SETUP = r"""
import dataclasses, json, time
from wdr_control.settings import Waves, find_study, load_study
from wdr_control.simulation import make_controller
study = load_study(find_study("default"))
spec = next(s for s in study.controllers if s.type == "nmpc")
out = []
for scale in (1.0, 1.2, 0.8):
    w = study.waves
    st = dataclasses.replace(study, waves=dataclasses.replace(w, height_m=w.height_m * scale))
    t0 = time.process_time()
    make_controller(spec, st)
    out.append(time.process_time() - t0)
print(json.dumps({"setup_cpu_s": out}))
"""

RULES = r"""
import json, time
import numpy as np
from wdr_control.controllers.nmpc.progress_check import Snapshot
from wdr_control.estimation.disturbances import Disturbances
from wdr_control.settings import find_study, load_study
from wdr_control.simulation import make_controller
study = load_study(find_study("default"))
ctl = make_controller(next(s for s in study.controllers if s.type == "nmpc"), study)
inputs = Disturbances(np.array([0.1, 0.0]), np.zeros(2), 0.5).inputs(ctl.pred.env_nominal)
x = np.zeros(10)
x[4] = 0.4
check = ctl.rules.progress.check
for k in range(check.steps + 1):
    check.push(Snapshot(x, 0.01 * k, inputs))
    check.sent(0.02 * k)
def timed(f, n=50):
    ts = []
    for _ in range(n):
        t0 = time.process_time()
        f()
        ts.append((time.process_time() - t0) * 1e3)
    return ts
progress = timed(check.predicted)
turn = timed(lambda: ctl.rules.turn.rollouts.rollouts(x, 0.0, 2.5, 0.5, inputs))
print(json.dumps({"progress_ms": progress, "turn_ms": turn,
                  "progress_value": check.predicted(),
                  "turn_value": repr(ctl.rules.turn.rollouts.rollouts(x, 0.0, 2.5, 0.5, inputs))}))
"""

SWEEP = r"""
import json, sys, time
from pathlib import Path
import wdr_control.sweep.worker as worker
from wdr_control.sweep.worker import MACHINE_COLUMNS, run_case
setups = []
make = worker.make_controller
def timed_make(spec, study, allow_plugins=True):
    t0 = time.process_time()
    ctl = make(spec, study, allow_plugins)
    setups.append((spec.type, time.process_time() - t0))
    return ctl
worker.make_controller = timed_make
cpu, rows = [], []
for path in sys.argv[1:]:
    t0 = time.process_time()
    rows += [{k: v for k, v in r.items() if k not in MACHINE_COLUMNS} for r in run_case(Path(path))]
    cpu.append(time.process_time() - t0)
print(json.dumps({"scenario_cpu_s": cpu, "nmpc_setup_cpu_s": [s for t, s in setups if t == "nmpc"],
                  "rows": rows}, default=repr))
"""


def _run(tree: Path, code: str, *args: str) -> dict:
    """``code`` in a subprocess on the package of ``tree`` (run in that folder: ``python -c``
    puts the working folder first on the path)."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    code = f"import wdr_control; assert wdr_control.__file__.startswith({str(tree) + os.sep!r})\n" + code
    out = subprocess.run(
        [sys.executable, "-c", code, *args], env=env, cwd=tree, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def _cases(n: int, folder: Path) -> list[str]:
    """The first ``n`` scenarios of the robustness sweep as case files (written by this checkout)."""
    from wdr_control.settings.sweep_file import find_sweep, load_sweep
    from wdr_control.sweep.run import prepare_cases

    spec = load_sweep(find_sweep("robustness"))
    return [str(p) for p in prepare_cases(spec, folder, list(range(n))).values()]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, type=Path, help="checkout of the code to compare with (old)")
    ap.add_argument("--scenarios", type=int, default=6, help="robustness-sweep scenarios of the sweep measure")
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    trees = {"old": args.base.resolve(), "new": ROOT}
    for tree in trees.values():  # warm the cache (a build would distort the first measure)
        _run(tree, SETUP)
    data: dict[str, dict[str, list]] = {k: {} for k in trees}
    with tempfile.TemporaryDirectory() as tmp:
        cases = _cases(args.scenarios, Path(tmp))
        for _ in range(args.repeats):
            for name, tree in trees.items():
                for code, extra in ((SETUP, ()), (RULES, ()), (SWEEP, cases)):
                    for key, values in _run(tree, code, *extra).items():
                        data[name].setdefault(key, []).append(values)
    rows, figures = [], []
    sys.path.insert(0, str(HERE))
    from report import column, figure, write_result

    def add(measure: str, old: float, new: float, unit: str) -> None:
        rows.append({"measure": measure, "old": old, "new": new, "unit": unit, "ratio": new / old})
        print(f"{measure:44s} old {old:9.3f} {unit:3s} new {new:9.3f} {unit:3s} ratio {new / old:.3f}")

    def first(name, key):
        return np.array(data[name][key][0] if args.repeats == 1 else np.mean(data[name][key], axis=0))

    for i, label in enumerate(("first NMPC set-up (CPU)", "second NMPC set-up, another sea", "third NMPC set-up")):
        add(label, float(first("old", "setup_cpu_s")[i]), float(first("new", "setup_cpu_s")[i]), "s")
    for key, label in (("progress_ms", "progress-check roll-out"), ("turn_ms", "turn check (2 roll-outs)")):
        o, n = (np.concatenate(data[k][key]) for k in ("old", "new"))
        add(f"{label}, median", float(np.median(o)), float(np.median(n)), "ms")
        add(f"{label}, p95", float(np.percentile(o, 95)), float(np.percentile(n, 95)), "ms")
    for key, label in (("scenario_cpu_s", "sweep: CPU per scenario"), ("nmpc_setup_cpu_s", "sweep: NMPC set-up")):
        o, n = (np.concatenate(data[k][key]) for k in ("old", "new"))
        add(f"{label}, mean of {args.scenarios}", float(np.mean(o)), float(np.mean(n)), "s")
        if key == "nmpc_setup_cpu_s":
            add(f"{label}, mean of scenarios 2..{args.scenarios}", float(np.mean(o[1:])), float(np.mean(n[1:])), "s")
    o_sum, n_sum = (sum(np.sum(v) for v in data[k]["scenario_cpu_s"]) for k in ("old", "new"))
    add(f"sweep: CPU of {args.scenarios} scenarios", float(o_sum), float(n_sum), "s")
    same_rows = data["old"]["rows"] == data["new"]["rows"]
    same_rules = (data["old"]["progress_value"], data["old"]["turn_value"]) == (
        data["new"]["progress_value"],
        data["new"]["turn_value"],
    )
    print(f"sweep rows (every non-timing column) equal: {same_rows}; rule roll-out results equal: {same_rules}")
    figures.append(figure("second NMPC set-up: new / old", rows[1]["ratio"]))
    figures.append(figure("turn check median: new / old", rows[5]["ratio"]))
    figures.append(figure("sweep CPU: new / old", rows[-1]["ratio"]))
    figures.append(figure("sweep rows equal", 1.0 if same_rows else 0.0))
    columns = [
        column("measure", "measure"),
        column("old", "old"),
        column("new", "new"),
        column("unit", "unit"),
        column("ratio", "new / old"),
    ]
    path = write_result(
        "setup",
        "NMPC set-up (per-process memo) and rule roll-outs (compiled), this checkout against another "
        "(benchmarks/bench_setup.py)",
        f"python benchmarks/bench_setup.py --base <old> --scenarios {args.scenarios} --repeats {args.repeats}",
        [{"title": "CPU time, interleaved subprocesses", "columns": columns, "rows": rows}],
        figures,
        settings={"base": str(args.base), "scenarios": args.scenarios, "repeats": args.repeats},
    )
    print(f"wrote {path}")
    return 0 if same_rows and same_rules else 1


if __name__ == "__main__":
    raise SystemExit(main())
