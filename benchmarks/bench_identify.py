"""Benchmark: ``wdr-control identify`` on a 600-s log with 4 parameters (target: < 1 min on 2
cores).

The log: the default sea (regular waves H 0.2 m, length 8 m) with a 0.1 m/s current across,
the plant perturbed (``[plant.scale]`` 1.2, 0.8, 1.15, 0.9 on the four keys), the rudder of a
``wdr-control design-trial`` sequence, and the README's sensor noise added to the headings and
yaw rates.  Timed: :func:`wdr_control.identification.identify` (building the CasADi functions,
the initial guess, the Gauss-Newton passes and the covariance), by wall clock and by CPU time
(``time.process_time``; the machine may be shared, so the CPU time is the robust figure).

    python benchmarks/bench_identify.py [--repeats 1] [--threads 1]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from identify_recovery import BASE, KEYS, cli, noisy_log, with_scale  # noqa: E402

FACTORS = dict(zip(KEYS, (1.2, 0.8, 1.15, 0.9)))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()
    from wdr_control.identification import FitOptions, identify, parse_keys
    from wdr_control.settings import load_study
    from wdr_control.settings.log_file import read_log

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "base.toml").write_text(BASE.replace("400.0", "600.0"))
        args = ["design-trial", "--study", str(d / "base.toml"), "--duration-s", "600", "--out", str(d / "dt")]
        cli(*args, *[x for k in KEYS for x in ("--fit", k)])
        st = with_scale(d / "dt" / "trial.toml", d / "perturbed.toml", FACTORS)
        cli("run", str(st), "--out", str(d / "run"), "--no-plots", "--quiet")
        log = read_log(noisy_log(d / "run" / "trial.csv", d / "log.csv", 7))
        study = load_study(st)
        params = parse_keys(KEYS, study.model)
        for _ in range(a.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            res = identify([log], study, params, FitOptions(threads=a.threads))
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            print(f"identify, 600-s log ({len(log.t)} rows), 4 parameters: {wall:.1f} s wall, {cpu:.1f} s CPU, "
                  f"{res.iterations} iterations, converged {res.converged}")  # fmt: skip
        for p, v, s in zip(params, res.values, res.std_errors):
            truth = p.nominal * FACTORS[p.key]
            print(f"  {p.key}: fitted {v:.4g} +- {s:.2g}, truth {truth:.4g} ({100 * (v / truth - 1):+.1f} %)")

    return 0 if np.isfinite(wall) else 1


if __name__ == "__main__":
    raise SystemExit(main())
