"""``wdr-control compare``: several controller files on one (held-out) sweep.

The controllers run through the sweep's own runner (:func:`~wdr_control.sweep.run_sweep`: the
sweep's base study with its ``[[controllers]]`` replaced by the given files, so every
controller meets the same scenarios, judged with the same ``[criteria]``); the table is the
sweep summary's per-controller figures plus the **paired IAE ratio** to a reference
controller: per scenario ``IAE_c / IAE_ref`` (the scenarios where both runs have an IAE),
its median and a seeded bootstrap interval of that median (scenarios resampled with
replacement).  A ratio below 1 is a lower IAE than the reference's.  Each row also says what
the controller knew (set-point preview, true state or measurements, design model) and how it
was tuned (the header of a file written by ``wdr-control tune``; "as shipped" otherwise).
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..output.folders import record_files, results_folder, write_text
from ..output.report import Section, Table
from ..output.toml_writer import dumps
from ..settings import ControllerSpec, load_study, resolve_named_file
from ..settings.sweep_file import SweepSpec
from ..sweep import run_sweep
from ..sweep.run import iae_of
from ..sweep.scenarios import base_document
from .tuned_file import tuned_note

#: the bootstrap interval's coverage
LEVEL = 0.90
#: what each controller type knows of the vehicle's dynamics (its design model), in words
DESIGN_MODEL = {
    "pid": "none",
    "cascade_pid": "none",
    "open-loop": "none",
    "lqi": "linearised {model}",
    "nmpc": "{model} (wave-averaged, nonlinear)",
    "python": "plug-in: see its docstring",
}


@dataclass(frozen=True)
class Ratio:
    """Median paired ratio and its bootstrap interval (``None`` when no scenario pairs)."""

    n: int
    median: float | None
    low: float | None
    high: float | None


def paired_ratios(iae: dict[int, float | None], ref: dict[int, float | None]) -> np.ndarray:
    """``IAE_c / IAE_ref`` per scenario (scenario order) where both are finite and the reference's is > 0."""
    keys = sorted(k for k in iae if k in ref)
    out = [
        iae[k] / ref[k]
        for k in keys
        if iae[k] is not None and ref[k] is not None and np.isfinite(iae[k]) and np.isfinite(ref[k]) and ref[k] > 0
    ]
    return np.asarray(out, float)


def bootstrap_median(ratios: np.ndarray, n: int = 2000, seed: int = 0, level: float = LEVEL) -> Ratio:
    """Median of ``ratios`` and the ``level`` percentile interval of its bootstrap distribution
    (``n`` resamples of the scenarios with replacement, ``numpy.random.default_rng(seed)``)."""
    r = np.asarray(ratios, float)
    if len(r) == 0:
        return Ratio(0, None, None, None)
    rng = np.random.default_rng(seed)
    meds = np.median(r[rng.integers(0, len(r), size=(n, len(r)))], axis=1)
    tail = (1.0 - level) / 2 * 100
    lo, hi = np.percentile(meds, [tail, 100 - tail])
    return Ratio(len(r), float(np.median(r)), float(lo), float(hi))


def parse_entry(text: str) -> tuple[str, Path]:
    """``NAME=FILE`` or ``FILE`` (a path or a shipped name; the name is then the file's stem)."""
    name, sep, ref = text.partition("=")
    if not sep:
        name, ref = "", text
    path = resolve_named_file(ref, "controllers", None, "--controllers")
    return (name or path.stem), path


def knowledge(cs: ControllerSpec, model_name: str, preview_s: float) -> dict[str, str]:
    """What a controller knew: set-point preview, state, design model (in words)."""
    state = "true state (oracle)" if cs.settings.get("estimator") == "oracle" else "measurements"
    model = cs.model.name if cs.model is not None else model_name
    design = DESIGN_MODEL.get(cs.type, "unknown type").format(model=model)
    return {"preview": f"{preview_s:g} s" if preview_s else "none", "state": state, "design_model": design}


@dataclass
class CompareResult:
    out: Path
    table: list[dict[str, Any]]
    summary: dict
    reference: str


def run_compare(
    spec: SweepSpec,
    controllers: list[str],
    reference: str | None = None,
    workers: int | None = None,
    engine: str = "local",
    out: str | Path | None = None,
    bootstrap: int = 2000,
    bootstrap_seed: int = 0,
    resume: bool = False,
    force: bool = False,
    plots: bool = True,
    progress: bool = True,
    log: Callable[[str], None] = print,
    fmt: str = "png",
) -> CompareResult:
    """Run ``controllers`` (``NAME=FILE`` or ``FILE`` each) on the sweep ``spec`` and write
    ``compare.json`` and ``compare.csv`` beside the sweep's own files (``runs.csv``, ``cases/``,
    ``summary.json``, plots) in ``out`` (default ``results/compare-<sweep>``).

    Raises
    ------
    ConfigError
        A controller file not found, a name given twice, a reference that is not one of them.
    """
    entries = [parse_entry(c) for c in controllers]
    names = [n for n, _ in entries]
    if not entries:
        raise ConfigError(None, "--controllers", "give at least one controller file")
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise ConfigError(None, "--controllers", f"two controllers are named {dup!r}: name them NAME=FILE")
    ref = reference or names[0]
    if ref not in names:
        raise ConfigError(None, "--reference", f"{ref!r} is not one of the controllers ({', '.join(names)})")
    if isinstance(bootstrap, bool) or not isinstance(bootstrap, int) or bootstrap < 1:
        raise ConfigError(None, "--bootstrap", f"expected a positive number of resamples, got {bootstrap!r}")
    out = Path(out) if out else Path("results") / f"compare-{spec.name}"
    with results_folder(out, "compare", force) as held:
        base = base_document(replace(spec, controllers=None))
        base["controllers"] = [{"name": n, "config": str(p)} for n, p in entries]
        record_files(held, ["compare-base.toml", "compare.json", "compare.csv"])
        note = f"the base study of sweep {spec.name!r} with the compared controllers"
        write_text(held, "compare-base.toml", dumps(base, note))
        cspec = replace(spec, base_path=str(held / "compare-base.toml"), controllers=None)

        def table_of(summary: dict, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
            study = load_study(held / "cases" / "0.toml")
            specs = {c.name: c for c in study.controllers}
            table = compare_table(summary, rows, names, ref, bootstrap, bootstrap_seed)
            for row, (name, path) in zip(table, entries):
                row["knew"] = knowledge(specs[name], study.model.name, row.pop("preview_s"))
                row["file"] = str(path)
                row["tuned"] = tuned_note(path) or "as shipped"
            return table

        def lead(summary: dict, rows: list[dict[str, Any]]) -> tuple[str, list[Section]]:
            caption = (
                f"Compared on {spec.name} (seed {spec.seed}): the paired IAE ratio to {ref} per scenario, "
                f"median and a bootstrap {LEVEL:.0%} interval ({bootstrap} resamples, seed {bootstrap_seed})"
            )
            table = Table.of_rows(caption, format_compare(table_of(summary, rows), ref))
            notes = [f"controller files: {', '.join(f'{n} = {p}' for n, p in entries)}"]
            return f"wdr-control compare: {spec.name}", [Section("Compare", tables=[table], notes=notes)]

        res = run_sweep(
            cspec,
            held,
            workers=workers,
            engine=engine,
            resume=resume,
            plots=plots,
            log=log,
            progress=progress,
            report_lead=lead,
            fmt=fmt,
        )
        table = table_of(res.summary, res.rows)
        doc = {
            "sweep": spec.name,
            "file": spec.path,
            "seed": spec.seed,
            "scenarios": spec.n_scenarios,
            "reference": ref,
            "bootstrap": {"resamples": bootstrap, "seed": bootstrap_seed, "level": LEVEL},
            "criteria": res.summary.get("criteria"),
            "controllers": table,
        }
        write_text(held, "compare.json", json.dumps(doc, indent=2, allow_nan=False) + "\n")
        write_text(held, "compare.csv", compare_csv(table))
    return CompareResult(held, table, res.summary, ref)


def compare_table(
    summary: dict, rows: list[dict[str, Any]], names: list[str], ref: str, bootstrap: int = 2000, seed: int = 0
) -> list[dict[str, Any]]:
    """One entry per controller: pass where reachable, lost not forced, IAE p50/p90 (deg s), the
    paired IAE ratio to ``ref`` (:class:`Ratio` as a dict)."""
    iae = {n: {r["scenario"]: iae_of(r) for r in rows if r["controller"] == n} for n in names}
    reach = summary.get("reach") or {}
    assessed = len(reach.get("not_assessed", [])) < summary.get("scenarios", 0)
    table = []
    for n in names:
        c = summary["controllers"][n]
        ratio = bootstrap_median(paired_ratios(iae[n], iae[ref]), bootstrap, seed)
        table.append(
            {
                "controller": n,
                "runs": c["runs"],
                "passed_where_reachable": c["passed_where_reachable"] if assessed else None,
                "reachable_runs": c["reachable_runs"] if assessed else None,
                "lost_control_not_forced": c["lost_control_not_forced"] if assessed else None,
                "passed": c["passed"],
                "lost_control": c["lost_control"],
                "iae_p50_deg_s": c["iae_deg_s"]["p50"],
                "iae_p90_deg_s": c["iae_deg_s"]["p90"],
                "iae_ratio": {"n": ratio.n, "median": ratio.median, "low": ratio.low, "high": ratio.high},
                "preview_s": c.get("preview_s") or 0.0,
            }
        )
    return table


CSV_COLUMNS = (
    "controller",
    "runs",
    "passed_where_reachable",
    "reachable_runs",
    "lost_control_not_forced",
    "iae_p50_deg_s",
    "iae_p90_deg_s",
    "iae_ratio_median",
    "iae_ratio_low",
    "iae_ratio_high",
    "iae_ratio_pairs",
    "preview",
    "state",
    "design_model",
    "tuned",
    "file",
)


def _flat(row: dict[str, Any]) -> dict[str, Any]:
    r = row["iae_ratio"]
    return {
        **row,
        **row.get("knew", {}),
        "iae_ratio_median": r["median"],
        "iae_ratio_low": r["low"],
        "iae_ratio_high": r["high"],
        "iae_ratio_pairs": r["n"],
    }


def compare_csv(table: list[dict[str, Any]]) -> str:
    """``compare.csv``: one row per controller (:data:`CSV_COLUMNS`; empty: not assessed)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for row in table:
        f = _flat(row)
        w.writerow(["" if f.get(c) is None else f.get(c) for c in CSV_COLUMNS])
    return buf.getvalue()


def format_compare(table: list[dict[str, Any]], ref: str) -> list[tuple[str, ...]]:
    """The printed table's rows (a header first)."""

    def f(v, p=0):
        return "-" if v is None else f"{v:.{p}f}"

    head = ("controller", "pass where reachable", "lost not forced", "IAE p50 deg s", "IAE p90 deg s")
    rows = [head + (f"IAE / IAE[{ref}] median [90 % CI]", "knew: preview; state; design model", "tuned")]
    for r in table:
        q, k = r["iae_ratio"], r.get("knew", {})
        pw = "-" if r["passed_where_reachable"] is None else f"{r['passed_where_reachable']} of {r['reachable_runs']}"
        ratio = "-" if q["median"] is None else f"{q['median']:.3f} [{q['low']:.3f}, {q['high']:.3f}] (n {q['n']})"
        rows.append(
            (
                r["controller"],
                pw,
                f(r["lost_control_not_forced"]),
                f(r["iae_p50_deg_s"]),
                f(r["iae_p90_deg_s"]),
                ratio,
                f"{k.get('preview', '-')}; {k.get('state', '-')}; {k.get('design_model', '-')}",
                r.get("tuned", "-"),
            )
        )
    return rows
