"""Run a sweep: write every scenario as a complete study (``cases/<index>.toml``), run them on
an engine, append each finished scenario's rows to ``runs.csv`` at once, then write
``summary.json`` and the plots (see ``docs/sweep.md``)."""

from __future__ import annotations

import csv
import io
import os
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, OutputError
from ..output.folders import check_out_dir, claim_dir, record_files
from ..output.toml_writer import dumps
from ..output.writers import clean_nan, write_json
from ..settings import load_study
from ..settings.sweep_file import SweepSpec
from .engines import ENGINES, default_workers, run_dask, run_inline, run_local
from .scenarios import base_document, case_document, scenario_values
from .worker import CRITERIA_COLUMNS, MACHINE_COLUMNS, METRIC_COLUMNS, REACH_COLUMNS

#: test hook: stop (as if by Ctrl-C) after this many scenarios were written
STOP_AFTER_ENV = "WDR_CONTROL_SWEEP_STOP_AFTER"


def columns(spec: SweepSpec) -> list[str]:
    """The ``runs.csv`` header."""
    cols = ["scenario", "controller", *[v.key for v in spec.vary], *METRIC_COLUMNS, *CRITERIA_COLUMNS]
    cols += ["pass", "lost_control", *REACH_COLUMNS, "error", "study", "builds", "worker"]
    return cols


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if np.isfinite(v) else ""
    return str(v)


def parse_cell(s: str) -> Any:
    """A ``runs.csv`` cell back to a Python value ('' -> None, true/false -> bool, numbers)."""
    if s == "":
        return None
    if s in ("true", "false"):
        return s == "true"
    try:
        return int(s)
    except ValueError:
        pass
    try:
        return float(s)
    except ValueError:
        return s


def read_runs(path: Path, cols: list[str] | None = None) -> list[dict[str, Any]]:
    """Rows of a ``runs.csv`` (typed); a torn last line (no newline: a crash while writing) is
    ignored."""
    if not path.is_file():
        return []
    text = path.read_text()
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    reader = csv.DictReader(io.StringIO(text))
    if cols is not None and reader.fieldnames is not None and list(reader.fieldnames) != cols:
        raise OutputError(
            f"{path}: its columns are not this sweep's (written by another sweep file or another "
            "version of wdr-control); "
            "run without --resume to start again, or choose another --out"
        )
    return [{k: parse_cell(v) for k, v in r.items()} for r in reader]


def _csv_text(rows: list[dict[str, Any]], cols: list[str], header: bool = False) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if header:
        w.writerow(cols)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in cols])
    return buf.getvalue()


def _append(path: Path, text: str) -> None:
    """One write of whole lines with O_APPEND, then fsync: a scenario's rows land together."""
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
    try:
        data = text.encode()
        while data:
            n = os.write(fd, data)
            data = data[n:]
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(text)
    os.replace(tmp, path)


@dataclass
class SweepResult:
    summary: dict
    out: Path
    rows: list[dict[str, Any]]
    ran: int  #: scenarios run by this call (resume: the ones left)


def prepare_cases(spec: SweepSpec, out: Path, indices: list[int]) -> dict[int, Path]:
    """Write ``cases/<index>.toml`` for each index (atomically) and check each by reading it
    as a study; a bad drawn value is reported against the sweep file's ``[vary]`` key."""
    base = base_document(spec)
    (out / "cases").mkdir(exist_ok=True)
    paths = {}
    for i in indices:
        doc, vals = case_document(spec, base, i)
        path = out / "cases" / f"{i}.toml"
        header = (
            f"Scenario {i} of sweep {spec.name!r} ({spec.path}), seed {spec.seed}.\n"
            f"A complete study: `wdr-control run {path}` reproduces its rows of runs.csv."
        )
        _write_atomic(path, dumps(doc, header))
        try:
            load_study(path)
        except ConfigError as exc:
            for k, v in vals.items():
                if exc.key and (exc.key.strip('"').split(".")[-1] == k.split(".")[-1] or k in exc.key):
                    raise ConfigError(spec.path, f'vary."{k}"', f"scenario {i}: {v!r}: {exc.message}") from None
            raise
        paths[i] = path
    return paths


def run_sweep(
    spec: SweepSpec,
    out: str | Path | None = None,
    workers: int | None = None,
    engine: str = "local",
    scheduler: str | None = None,
    resume: bool = False,
    plots: bool = True,
    log: Callable[[str], None] = print,
    progress: bool = True,
) -> SweepResult:
    """Run (or resume) a sweep and write its folder.

    Parameters
    ----------
    spec : SweepSpec
    out : path, optional
        Results folder (default ``results/<sweep name>``), same safety rules as ``run``.
    workers : int, optional
        Processes (default: the cores of this machine); ``1`` with ``engine="local"`` runs in
        this process.
    engine : "local" or "dask"
    scheduler : str, optional
        Dask scheduler address (``tcp://host:8786``); without it a LocalCluster of ``workers``.
    resume : bool
        Keep the rows of ``runs.csv`` and run only the scenarios missing there.
    plots : bool
    log : callable
    progress : bool
        A progress bar with ETA on stderr (tqdm).

    Raises
    ------
    KeyboardInterrupt
        After Ctrl-C, once the finished rows are safe in ``runs.csv``.
    """
    if engine not in ENGINES:
        raise ConfigError(None, None, f"unknown engine {engine!r} (expected one of {', '.join(ENGINES)})")
    workers = workers or default_workers()
    out = check_out_dir(out if out else Path("results") / spec.name)
    cols = columns(spec)
    runs = out / "runs.csv"
    meta = out / "sweep.json"
    controllers = [c["name"] for c in base_document(spec)["controllers"]]
    if not controllers:
        raise ConfigError(spec.base_path, "controllers", "the base study has no [[controllers]] to run")
    done: set[int] = set()
    if resume and runs.is_file():
        old = _fingerprint(meta)
        if old is not None and old != spec.fingerprint():
            raise OutputError(
                f"{out}: was written by a different sweep file or base study; run without --resume to start again"
            )
        rows = read_runs(runs, cols)
        have: dict[int, set] = {}
        for r in rows:
            have.setdefault(r["scenario"], set()).add(r["controller"])
        done = {i for i, names in have.items() if set(controllers) <= names}
        keep = [r for r in rows if r["scenario"] in done]
        # no row twice: drop partial scenarios and duplicates before appending more
        seen, unique = set(), []
        for r in keep:
            k = (r["scenario"], r["controller"])
            if k not in seen:
                seen.add(k)
                unique.append(r)
        out = claim_dir(out)
        _write_atomic(runs, _csv_text(unique, cols, header=True))
    else:
        out = claim_dir(out)
        _write_atomic(runs, _csv_text([], cols, header=True))
    todo = [i for i in range(spec.n_scenarios) if i not in done]
    record_files(out, ["runs.csv", "sweep.json"] + [f"cases/{i}.toml" for i in range(spec.n_scenarios)])
    write_json(meta, {"sweep": spec.path, "fingerprint": spec.fingerprint(), "scenarios": spec.n_scenarios})
    cases = prepare_cases(spec, out, list(range(spec.n_scenarios)))
    jobs = [(i, cases[i]) for i in todo]
    log(
        f"sweep {spec.name}: {spec.n_scenarios} scenarios x {len(controllers)} controllers "
        f"({len(done)} done, {len(jobs)} to run) on {engine}"
        f"{'' if engine == 'dask' and scheduler else f' with {workers} worker(s)'}"
    )
    stop_after = int(os.environ.get(STOP_AFTER_ENV, "0") or 0)
    t0 = time.perf_counter()
    if engine == "dask":
        stream = run_dask(jobs, workers, scheduler)
    elif workers == 1:
        stream = run_inline(jobs)
    else:
        stream = run_local(jobs, workers)
    bar = _bar(len(jobs), spec.name, progress)
    ran = 0
    try:
        for index, rows in stream:
            for r in rows:
                r["scenario"] = index
                r["study"] = f"cases/{index}.toml"
            vals = scenario_values(spec, index)
            for r in rows:
                r.update(vals)
            _append(runs, _csv_text(rows, cols))
            ran += 1
            bar.update(1)
            if stop_after and ran >= stop_after and ran < len(jobs):
                raise KeyboardInterrupt
    except KeyboardInterrupt:
        bar.close()
        stream.close()
        log(f"sweep {spec.name}: interrupted; {len(done) + ran} of {spec.n_scenarios} scenarios kept in {runs}")
        log(f"continue with: wdr-control sweep {spec.path} --out {out} --resume")
        raise
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    rows = read_runs(runs, cols)
    summary = summarise(spec, rows, controllers, load_study(cases[0]).criteria)
    summary.update(engine=engine, workers=workers if not scheduler else None, wall_s=wall, ran=ran)
    names = ["summary.json"]
    if plots:
        from ..output.sweep_plots import plot_sweep

        names += [p.name for p in plot_sweep(rows, spec, controllers, influential_keys(rows, spec), out)]
    record_files(out, names)
    write_json(out / "summary.json", clean_nan(summary))
    return SweepResult(summary, out, rows, ran)


def _fingerprint(meta: Path) -> str | None:
    import json

    try:
        return json.loads(meta.read_text())["fingerprint"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def _bar(total: int, name: str, show: bool):
    if not show or total == 0:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=f"sweep {name}", unit="scenario", file=sys.stderr, dynamic_ncols=True)


def iae_of(row: dict[str, Any]) -> float | None:
    """IAE (deg s) of the controlled heading of a row (None if the run diverged)."""
    body = row.get("target") or "float"
    return row.get(f"{body}.iae_deg_s")


def summarise(spec: SweepSpec, rows: list[dict[str, Any]], controllers: list[str], criteria=None) -> dict:
    """``summary.json``: per controller runs, pass rate, lost control, IAE percentiles, the 5
    worst scenarios (each pointing to its case file)."""
    per: dict[str, Any] = {}
    for name in controllers:
        rs = [r for r in rows if r["controller"] == name]
        iae = np.array([v for v in (iae_of(r) for r in rs) if v is not None], float)

        def pct(q, iae=iae):
            return float(np.percentile(iae, q)) if len(iae) else None

        ranked = sorted(rs, key=lambda r: (-(iae_of(r) if iae_of(r) is not None else np.inf), r["scenario"]))
        worst = [
            {
                "scenario": r["scenario"],
                "study": r["study"],
                "iae_deg_s": iae_of(r),
                "pass": r["pass"],
                "lost_control": r["lost_control"],
                **({"error": r["error"]} if r.get("error") else {}),
                "values": {v.key: r.get(v.key) for v in spec.vary},
            }
            for r in ranked[:5]
        ]
        n = len(rs)
        # the plant allows every criterion: settling reachable, overshoot not forced
        reachable = [
            r for r in rs if r.get("reach.settling_unreachable") is False and not r.get("reach.overshoot_unreachable")
        ]
        not_forced = [r for r in rs if r.get("reach.lost_control_forced") is False]
        per[name] = {
            "runs": n,
            "preview_s": max((r.get("preview_s") or 0.0 for r in rs), default=0.0),
            "passed": sum(bool(r["pass"]) for r in rs),
            "pass_rate": sum(bool(r["pass"]) for r in rs) / n if n else None,
            "lost_control": sum(bool(r["lost_control"]) for r in rs),
            "lost_control_rate": sum(bool(r["lost_control"]) for r in rs) / n if n else None,
            "errors": sum(bool(r.get("error")) for r in rs),
            "criteria_met": {c: sum(bool(r.get(c)) for r in rs) for c in CRITERIA_COLUMNS},
            # judged by the same criteria, counted over the scenarios the plant allows
            "reachable_runs": len(reachable),
            "passed_where_reachable": sum(bool(r["pass"]) for r in reachable),
            "lost_control_not_forced": sum(bool(r["lost_control"]) for r in not_forced),
            "iae_deg_s": {"p50": pct(50), "p90": pct(90), "max": pct(100)},
            "worst": worst,
        }
    first_rows = list({r["scenario"]: r for r in rows}.values())  # a scenario's rows share its builds
    builds = Counter(b for r in first_rows for b in (r.get("builds") or "").split())
    per_worker = Counter((r.get("worker"), b) for r in first_rows for b in (r.get("builds") or "").split())
    return {
        "sweep": spec.name,
        "file": spec.path,
        "base": spec.base_path,
        "scenarios": spec.n_scenarios,
        "samples": spec.samples,
        "seed": spec.seed,
        "finished": len({r["scenario"] for r in rows}),
        "criteria": None if criteria is None else {k: getattr(criteria, k) for k in criteria.__dataclass_fields__},
        "controllers": per,
        "reach": {
            "settling_unreachable": sorted(r["scenario"] for r in first_rows if r.get("reach.settling_unreachable")),
            "lost_control_forced": sorted(r["scenario"] for r in first_rows if r.get("reach.lost_control_forced")),
            "overshoot_unreachable": sorted(r["scenario"] for r in first_rows if r.get("reach.overshoot_unreachable")),
            "not_assessed": sorted(r["scenario"] for r in first_rows if r.get("reach.settling_unreachable") is None),
        },
        "fresh_builds": dict(builds),
        "max_builds_per_worker_and_artefact": max(per_worker.values()) if per_worker else 0,
        "machine_columns": list(MACHINE_COLUMNS),
    }


def influential_keys(rows: list[dict[str, Any]], spec: SweepSpec, n: int = 2) -> list[str]:
    """The varied keys that best separate good from bad runs: per controller, the spread (std)
    over quintile bins (or categories) of a key of the failure rate and of the mean IAE rank
    (0..1), summed over the controllers."""
    scores = dict.fromkeys((v.key for v in spec.vary), 0.0)
    for name in {r["controller"] for r in rows}:
        rs = [r for r in rows if r["controller"] == name]
        fail = np.array([0.0 if r["pass"] else 1.0 for r in rs])
        iae = np.array([np.inf if iae_of(r) is None else iae_of(r) for r in rs])
        rank = np.argsort(np.argsort(iae)) / max(1, len(rs) - 1)
        for v in spec.vary:
            vals = [r.get(v.key) for r in rs]
            if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in vals) and len(set(vals)) > 5:
                x = np.array(vals, float)
                edges = np.quantile(x, np.linspace(0, 1, 6))
                bins = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, 4)
            else:
                cats = {c: i for i, c in enumerate(sorted({str(x) for x in vals}))}
                bins = np.array([cats[str(x)] for x in vals])
            groups = np.unique(bins)
            if len(groups) > 1:
                scores[v.key] += float(np.std([fail[bins == b].mean() for b in groups]))
                scores[v.key] += float(np.std([rank[bins == b].mean() for b in groups]))
    return sorted(scores, key=lambda k: -scores[k])[:n]
