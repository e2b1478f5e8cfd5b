"""Two sweeps' ``runs.csv`` side by side: is the behaviour the same?

    python benchmarks/compare_sweeps.py OLD/runs.csv NEW/runs.csv [--rtol 0.005] [--json NAME]

For every (scenario, controller) row found in both files it compares every column that is
not a machine column (``wdr_control.sweep.worker.MACHINE_COLUMNS``: timings, builds, the
worker): how many cells are identical as text, whether the verdict (``pass``,
``lost_control``) is the same, and the largest relative difference of each metric column
(``float.*``, ``glider.*``, ``rudder.*``; relative to ``max(|old|, 1)``, so a metric near zero
is compared on an absolute scale of its unit).  Rows whose verdict differs or whose metrics
differ by more than ``--rtol`` are listed by name.  Exit status 1 when any verdict differs.

With ``--json NAME`` the summary goes to ``benchmarks/results/NAME.json`` (format:
``benchmarks/report.py``).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
VERDICT = ("pass", "lost_control")
METRIC_PREFIXES = ("float.", "glider.", "rudder.")


def _rows(path: Path) -> tuple[dict[tuple[str, str], dict[str, str]], list[str]]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{path}: no rows")
    return {(r["scenario"], r["controller"]): r for r in rows}, list(rows[0])


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def compare(old_path: Path, new_path: Path, rtol: float) -> dict:
    from wdr_control.sweep.worker import MACHINE_COLUMNS

    old, old_cols = _rows(old_path)
    new, new_cols = _rows(new_path)
    keys = sorted(set(old) & set(new), key=lambda k: (int(k[0]) if k[0].isdigit() else k[0], k[1]))
    columns = [c for c in old_cols if c in new_cols and c not in MACHINE_COLUMNS]
    metrics = [c for c in columns if c.startswith(METRIC_PREFIXES)]
    cells = same = 0
    verdicts_differ, beyond = [], []
    worst: dict[str, float] = dict.fromkeys(metrics, 0.0)
    identical_rows = 0
    for k in keys:
        a, b = old[k], new[k]
        row_same = True
        for c in columns:
            cells += 1
            if a[c] == b[c]:
                same += 1
            else:
                row_same = False
        identical_rows += row_same
        if any(a[v] != b[v] for v in VERDICT):
            verdicts_differ.append({"scenario": k[0], "controller": k[1], **{v: f"{a[v]} -> {b[v]}" for v in VERDICT}})
        row_worst, row_col = 0.0, ""
        for c in metrics:
            x, y = _float(a[c]), _float(b[c])
            if math.isnan(x) and math.isnan(y):
                continue
            d = abs(x - y) / max(abs(x), 1.0) if not (math.isnan(x) or math.isnan(y)) else math.inf
            worst[c] = max(worst[c], d)
            if d > row_worst:
                row_worst, row_col = d, c
        if row_worst > rtol:
            beyond.append({"scenario": k[0], "controller": k[1], "column": row_col, "rel_diff": row_worst})
    return {
        "rows": len(keys),
        "rows_only_in_one": len(set(old) ^ set(new)),
        "columns": len(columns),
        "cells": cells,
        "identical_cells": same,
        "identical_rows": identical_rows,
        "verdicts_differ": verdicts_differ,
        "beyond_rtol": beyond,
        "worst_rel_diff": worst,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path, help="runs.csv of the old code")
    ap.add_argument("new", type=Path, help="runs.csv of the new code")
    ap.add_argument("--rtol", type=float, default=0.005, help="relative metric difference to list (default 0.005)")
    ap.add_argument("--json", default="", help="write benchmarks/results/<JSON>.json")
    args = ap.parse_args(argv)
    s = compare(args.old, args.new, args.rtol)
    print(
        f"{s['rows']} rows in both ({s['rows_only_in_one']} in one only), {s['columns']} non-machine columns: "
        f"{s['identical_cells']} of {s['cells']} cells identical, {s['identical_rows']} rows identical"
    )
    print(f"verdict (pass, lost_control) differs in {len(s['verdicts_differ'])} rows")
    for r in s["verdicts_differ"]:
        print(f"  scenario {r['scenario']} {r['controller']}: pass {r['pass']}, lost_control {r['lost_control']}")
    print(f"metrics beyond {args.rtol:g} relative in {len(s['beyond_rtol'])} rows")
    for r in s["beyond_rtol"]:
        print(f"  scenario {r['scenario']} {r['controller']}: {r['column']} {r['rel_diff']:.3g}")
    top = sorted(s["worst_rel_diff"].items(), key=lambda kv: -kv[1])[:6]
    print("largest relative differences: " + ", ".join(f"{c} {d:.2g}" for c, d in top))
    if args.json:
        sys.path.insert(0, str(HERE))
        from report import column, figure, write_result

        rows = [
            {"scenario": r["scenario"], "controller": r["controller"], "column": r["column"], "rel_diff": r["rel_diff"]}
            for r in s["beyond_rtol"]
        ]
        write_result(
            args.json,
            "Two sweeps side by side (benchmarks/compare_sweeps.py)",
            f"python benchmarks/compare_sweeps.py OLD NEW --rtol {args.rtol:g} --json {args.json}",
            [
                {
                    "title": f"rows whose metrics differ by more than {args.rtol:g}",
                    "columns": [
                        column("scenario", "scenario"),
                        column("controller", "controller"),
                        column("column", "metric"),
                        column("rel_diff", "relative difference"),
                    ],
                    "rows": rows,
                }
            ],
            [
                figure("rows compared", s["rows"]),
                figure("identical cells (non-machine)", f"{s['identical_cells']} of {s['cells']}"),
                figure("rows with a different verdict", len(s["verdicts_differ"])),
                figure(f"rows beyond {args.rtol:g} relative", len(s["beyond_rtol"])),
            ],
            settings={"old": str(args.old), "new": str(args.new), "rtol": args.rtol},
        )
    return 1 if s["verdicts_differ"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
