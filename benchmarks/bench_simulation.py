"""Benchmark: real-time factor (by CPU time) of the wave-resolved plant with the paper PID in the loop.

600 s at dt 0.05 s (12,000 RK4 steps, PID sampled every 0.5 s) in three seas: the default
study's regular waves, and JONSWAP seas of 25 and 100 components (the same study with Hs
0.2 m, Tp 2.26 s; the irregular-sea plant compiled for that many components).  Figures per
scenario: the first run (incl. any C build, cached afterwards), the CPU time of a whole
``simulate()`` call (loop and recording; ``time.process_time``, robust on a shared machine)
and of the closed loop alone, as real-time factors (simulated s per CPU s).  Targets:
>= 20,000 x in regular waves, >= 3,000 x in the JONSWAP-100 sea.

``--base PATH`` also times another checkout of the package (e.g. ``/work/base``, the code
before a change), in subprocesses with ``PYTHONPATH=PATH``, interleaved with this checkout
round by round, and prints the ratios.

    python benchmarks/bench_simulation.py [--repeats 5] [--rounds 2] [--base PATH] [--note "2 cores, busy"] [--no-json]

The figures are also written to ``benchmarks/results/simulation.json`` (``benchmarks/report.py``
renders it into ``docs/benchmarks.md``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: scenario -> (JONSWAP components or 0 for the default study's regular waves, target x real time)
SCENARIOS = {"default": (0, 20000.0), "default-jonswap-25": (25, None), "default-jonswap-100": (100, 3000.0)}


def study_of(scenario: str):
    from wdr_control.settings import Waves, default_study_path, load_study

    study = load_study(default_study_path())
    n = SCENARIOS[scenario][0]
    if not n:
        return study
    # fmt: off
    sea = Waves(0.2, 8.0, 0.0, spectrum="jonswap", significant_height_m=0.2, peak_period_s=2.26, gamma=3.3,
                components=n, seed=1)
    # fmt: on
    return replace(study, name=scenario, waves=sea)


def measure(scenario: str, repeats: int) -> dict:
    """Run the scenario's PID once (build) and ``repeats`` times; CPU and wall times in s."""
    from wdr_control.simulation import simulate

    study = study_of(scenario)
    spec = next(s for s in study.controllers if s.type == "pid")
    t0 = time.perf_counter()
    simulate(study, spec)
    out = {"first_run_s": time.perf_counter() - t0, "total_cpu": [], "loop_cpu": [], "loop_wall": []}
    for _ in range(repeats):
        c0 = time.process_time()
        r = simulate(study, spec)
        out["total_cpu"].append(time.process_time() - c0)
        out["loop_wall"].append(r.wall_s)
        if getattr(r, "cpu_s", 0.0):  # older checkouts do not time the loop's CPU
            out["loop_cpu"].append(r.cpu_s)
    return out


def run_worker(scenario: str, repeats: int, path: Path) -> dict:
    """:func:`measure` in a subprocess importing the package from ``path``."""
    env = dict(os.environ, PYTHONPATH=str(path))
    cmd = [sys.executable, __file__, "--worker", scenario, "--repeats", str(repeats)]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if done.returncode:
        raise SystemExit(f"worker for {scenario} in {path} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def summary(scenario: str, code: str, runs: list[dict]) -> dict:
    dur = study_of(scenario).duration_s
    total = [x for r in runs for x in r["total_cpu"]]
    loop = [x for r in runs for x in r["loop_cpu"]]
    wall = [x for r in runs for x in r["loop_wall"]]
    target = SCENARIOS[scenario][1]
    rtf = dur / statistics.median(total)
    return {
        "scenario": scenario,
        "code": code,
        "first_run_s": max(r["first_run_s"] for r in runs),
        "total_cpu_ms": statistics.median(total) * 1e3,
        "rtf_cpu": rtf,
        "rtf_cpu_best": dur / min(total),
        "loop_cpu_ms": statistics.median(loop) * 1e3 if loop else None,
        "rtf_loop_cpu": dur / statistics.median(loop) if loop else None,
        "rtf_loop_wall": dur / statistics.median(wall),
        "target_rtf": target,
        "met": "" if target is None else ("yes" if rtf >= target else "no"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per round and checkout")
    ap.add_argument("--rounds", type=int, default=2, help="alternations of this checkout and --base")
    ap.add_argument("--base", type=Path, help="another checkout to compare with (PYTHONPATH of its runs)")
    ap.add_argument("--scenarios", nargs="+", choices=list(SCENARIOS), default=list(SCENARIOS))
    ap.add_argument("--note", default="", help="how busy the machine was (written into the JSON)")
    ap.add_argument("--no-json", action="store_true", help="print only; do not write the JSON")
    ap.add_argument("--worker", choices=list(SCENARIOS), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(measure(args.worker, args.repeats)))
        return
    rows, ratios = [], []
    for scen in args.scenarios:
        runs: dict[str, list[dict]] = {"this": [], "base": []}
        for k in range(args.rounds if args.base else 1):
            order = ["this", "base"] if k % 2 == 0 else ["base", "this"]
            for code in order if args.base else ["this"]:
                runs[code].append(run_worker(scen, args.repeats, ROOT if code == "this" else args.base))
        new = summary(scen, "this checkout", runs["this"])
        rows.append(new)
        _print(new)
        if args.base:
            old = summary(scen, str(args.base), runs["base"])
            rows.append(old)
            _print(old)
            ratio = old["total_cpu_ms"] / new["total_cpu_ms"]
            ratios.append((scen, ratio))
            print(
                f"  {scen}: CPU per run {old['total_cpu_ms']:.1f} -> {new['total_cpu_ms']:.1f} ms, "
                f"{ratio:.2f} x faster\n"
            )
    if not args.no_json:
        print(f"wrote {_write_json(args, rows, ratios)}")


def _print(r: dict) -> None:
    loop = f", loop alone {r['rtf_loop_cpu']:,.0f} x" if r["rtf_loop_cpu"] else ""
    target = f" (target {r['target_rtf']:,.0f} x: {'met' if r['met'] == 'yes' else 'NOT met'})" if r["met"] else ""
    print(
        f"{r['scenario']} [{r['code']}]: first run {r['first_run_s']:.2f} s; CPU per 600-s run "
        f"{r['total_cpu_ms']:.1f} ms -> {r['rtf_cpu']:,.0f} x real time (best {r['rtf_cpu_best']:,.0f} x){loop}; "
        f"loop wall {r['rtf_loop_wall']:,.0f} x"
        f"{target}"
    )


def _write_json(args, rows: list[dict], ratios: list[tuple[str, float]]):
    """``benchmarks/results/simulation.json`` (format: ``benchmarks/report.py``)."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from report import column, figure, write_result

    columns = [
        column("scenario", "scenario"),
        column("code", "code"),
        column("first_run_s", "first run (incl. any build)", "s"),
        column("total_cpu_ms", "CPU per run, median", "ms"),
        column("rtf_cpu", "real-time factor (CPU)"),
        column("rtf_cpu_best", "best"),
        column("loop_cpu_ms", "closed loop alone, CPU", "ms"),
        column("rtf_loop_cpu", "real-time factor, loop alone (CPU)"),
        column("rtf_loop_wall", "real-time factor, loop alone (wall)"),
        column("target_rtf", "target"),
        column("met", "met"),
    ]
    figures = [figure(f"{r['scenario']}: real-time factor (CPU, whole run)", r["rtf_cpu"], "x real time",
                      f">= {r['target_rtf']:,.0f}" if r["target_rtf"] else "")
               for r in rows if r["code"] == "this checkout"]  # fmt: skip
    figures += [figure(f"{s}: speed-up over {args.base}", v, "x") for s, v in ratios]
    return write_result(
        "simulation",
        "Wave-resolved plant with the paper PID in the loop (benchmarks/bench_simulation.py)",
        "python benchmarks/bench_simulation.py"
        + f" --repeats {args.repeats}"
        + (f" --rounds {args.rounds} --base {args.base}" if args.base else ""),
        [{"title": "600-s closed loops (12,000 plant steps), medians over all runs", "columns": columns, "rows": rows}],
        figures,
        settings={
            "repeats": args.repeats,
            "rounds": args.rounds,
            "controller": "pid-paper",
            "base": str(args.base or ""),
        },
        note=args.note,
    )


if __name__ == "__main__":
    main()
