"""Hostile-file fuzz at a nightly size: the checks of ``tests/test_hostile_property.py`` (mutated
study, model, controller and sweep files) on many more generated files, counted instead of
stopping at the first failure.

    python benchmarks/fuzz_hostile.py                 # 2,500 files of each kind (10,000)
    python benchmarks/fuzz_hostile.py --examples 500 --kinds model sweep

Reports, per kind: files generated, accepted, refused (one error naming file and key), failures
(a traceback, an error of the wrong kind, a message without file or key, a leftover folder) and
hangs (an example over ``HANG_S``), and the slowest example.  Exit status 1 if any failure or
hang.  Each kind is a fresh random draw (``--seed`` makes it repeatable).
"""

from __future__ import annotations

import argparse
import sys
import time
import traceback
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hypothesis import HealthCheck, given, seed, settings  # noqa: E402

from tests.test_hostile_property import CHECKS, HANG_S, HangError, run_one, strategy  # noqa: E402


def fuzz(kind: str, n: int, rng_seed: int | None) -> dict:
    """``n`` hostile files of one kind; counts by outcome and the first few failures."""
    counts: Counter = Counter()
    failures: list[str] = []  # one example of each kind of failure
    groups: Counter = Counter()  # failures by exception and the line that raised it
    slowest = [0.0]

    @settings(
        max_examples=n,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(data=strategy(kind))
    def one(data: bytes) -> None:
        t0 = time.perf_counter()
        try:
            outcome, _ = run_one(kind, data)
            counts[outcome] += 1
        except HangError:
            counts["hang"] += 1
            failures.append(f"hang: {data[:300]!r}")
        except BaseException as exc:  # a failure of the property, counted, not raised
            if isinstance(exc, KeyboardInterrupt):
                raise
            counts["failure"] += 1
            frame = traceback.extract_tb(exc.__traceback__)[-1]
            where = f"{type(exc).__name__} at {Path(frame.filename).name}:{frame.lineno}"
            if where not in groups:
                failures.append(f"{where}: {exc}\n    {data[:400]!r}")
            groups[where] += 1
        slowest[0] = max(slowest[0], time.perf_counter() - t0)

    if rng_seed is not None:
        one = seed(rng_seed)(one)
    t0 = time.perf_counter()
    one()
    return {
        "counts": counts,
        "failures": failures,
        "groups": groups,
        "slowest_s": slowest[0],
        "wall_s": time.perf_counter() - t0,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--examples", type=int, default=2500, help="files per kind (default 2500)")
    ap.add_argument("--kinds", nargs="+", choices=sorted(CHECKS), default=list(CHECKS))
    ap.add_argument("--seed", type=int, default=None, help="random seed (default: a fresh draw)")
    args = ap.parse_args(argv)
    total: Counter = Counter()
    bad = 0
    head = (
        ("files", 6),
        ("accepted", 9),
        ("refused", 8),
        ("failures", 9),
        ("hangs", 6),
        ("slowest s", 10),
        ("wall s", 7),
    )
    print(f"{'kind':<11} " + " ".join(f"{h:>{w}}" for h, w in head))
    for kind in args.kinds:
        r = fuzz(kind, args.examples, args.seed)
        c = r["counts"]
        n = sum(c.values())
        total.update(c)
        bad += c["failure"] + c["hang"]
        print(
            f"{kind:<11} {n:>6} {c['accepted']:>9} {c['refused']:>8} {c['failure']:>9} {c['hang']:>6} "
            f"{r['slowest_s']:>10.2f} {r['wall_s']:>7.1f}",
            flush=True,
        )
        for k, f in zip(r["groups"].values(), r["failures"]):
            print(f"  {k} x {f}")
    n = sum(total.values())
    print(
        f"{'all':<11} {n:>6} {total['accepted']:>9} {total['refused']:>8} {total['failure']:>9} {total['hang']:>6}"
        f"   (a hang is an example over {HANG_S:g} s)"
    )
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
