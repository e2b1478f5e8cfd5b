"""Run a sweep: write each scenario as a complete study (``cases/<index>.toml``) just before it
is submitted, run them on an engine, append each finished scenario's rows to ``runs.csv`` at
once, then write ``summary.json`` and the plots (see ``docs/sweep.md``)."""

from __future__ import annotations

import csv
import io
import json
import os
import shlex
import shutil
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterator
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, OutputError, WdrControlError
from ..output.folders import claim_dir, ensure_subdir, record_files, results_folder, write_text
from ..output.toml_writer import dumps
from ..output.writers import _default as _json_default
from ..output.writers import clean_nan
from ..settings import load_study
from ..settings.sweep_file import SweepSpec
from .engines import ENGINES, LocalPool, default_workers, max_workers, run_dask, run_inline, run_local
from .scenarios import base_document, case_document, scenario_values
from .worker import (
    CRITERIA_COLUMNS,
    CRITERIA_EXTRA_COLUMNS,
    MACHINE_COLUMNS,
    METRIC_COLUMNS,
    REACH_COLUMNS,
    UMBILICAL_COLUMNS,
)

#: test hook: stop (as if by Ctrl-C) after this many scenarios were written
STOP_AFTER_ENV = "WDR_CONTROL_SWEEP_STOP_AFTER"
#: columns read back as text, whatever they hold (a controller may be named ``nan`` or ``007``)
TEXT_COLUMNS = ("controller", "target", "error", "study", "builds")
#: ``os.write`` (a test replaces it to simulate a full disk)
_write = os.write


class WorkerLostError(WdrControlError):
    """A worker process died under a sweep (killed, out of memory); the finished rows are kept."""


def columns(spec: SweepSpec) -> list[str]:
    """The ``runs.csv`` header."""
    cols = ["scenario", "controller", *[v.key for v in spec.vary], *METRIC_COLUMNS, *CRITERIA_COLUMNS]
    cols += ["pass", "lost_control", *REACH_COLUMNS, "error", "study", "builds", "worker", *UMBILICAL_COLUMNS]
    cols += [*CRITERIA_EXTRA_COLUMNS]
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


def _text(s: str) -> Any:
    return None if s == "" else s


def _parsers(spec: SweepSpec | None) -> dict[str, Callable[[str], Any]]:
    """How each column is read back: text columns as text, a varied key as the type it was
    drawn with (a ``choice`` or grid item by its written form), the rest by :func:`parse_cell`."""
    parsers: dict[str, Callable[[str], Any]] = dict.fromkeys(TEXT_COLUMNS, _text)
    for v in spec.vary if spec is not None else ():
        items = v.grid if v.grid is not None else (tuple(v.args) if v.kind == "choice" else None)
        if items is not None:
            by_cell = {}
            for item in items:
                by_cell.setdefault(_cell(item), item)
            parsers[v.key] = lambda s, m=by_cell: m[s] if s in m else parse_cell(s)
    return parsers


def read_runs(
    path: Path,
    cols: list[str] | None = None,
    spec: SweepSpec | None = None,
    bad: list[tuple[int, str]] | None = None,
) -> list[dict[str, Any]]:
    """Rows of a ``runs.csv``, each column read by its type (:func:`_parsers`).  A torn last
    line (no newline: a crash while writing) is ignored; a row with too few or too many
    cells, or (with ``spec``) a scenario or controller that is not the sweep's, is left out
    and reported in ``bad`` as ``(line, why)``."""
    if not path.is_file():
        return []
    text = path.read_text(errors="replace")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    reader = csv.reader(io.StringIO(text))
    try:
        header = next(reader)
    except StopIteration:
        return []
    except csv.Error as exc:
        raise OutputError(f"{path}: line 1: not a CSV header ({exc}); run without --resume to start again") from None
    if cols is not None and header != cols:
        raise OutputError(
            f"{path}: its columns are not this sweep's (written by another sweep file or another "
            "version of wdr-control); "
            "run without --resume to start again, or choose another --out"
        )
    parsers = _parsers(spec)
    names = set(spec_controllers(spec)) if spec is not None else None
    rows = []
    while True:
        try:
            cells = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:
            if bad is not None:
                bad.append((reader.line_num, f"not CSV ({exc})"))
            continue
        line = reader.line_num
        why = None
        if len(cells) != len(header):
            why = f"{len(cells)} cells, the header has {len(header)}"
        else:
            r = {k: parsers.get(k, parse_cell)(v) for k, v in zip(header, cells)}
            if not isinstance(r.get("scenario"), int) or isinstance(r.get("scenario"), bool):
                why = f"scenario {cells[header.index('scenario')]!r} is not a scenario number"
            elif spec is not None and not 0 <= r["scenario"] < spec.n_scenarios:
                why = f"scenario {r['scenario']} is not one of this sweep's 0..{spec.n_scenarios - 1}"
            elif names is not None and r.get("controller") not in names:
                why = f"controller {r.get('controller')!r} is not one of this sweep's"
            elif "pass" in r and not isinstance(r["pass"], bool):
                why = f"pass {cells[header.index('pass')]!r} is not true or false"
        if why is not None:
            if bad is not None:
                bad.append((line, why))
            continue
        rows.append(r)
    return rows


def spec_controllers(spec: SweepSpec) -> list[str]:
    return [c["name"] for c in base_document(spec)["controllers"]]


def _csv_text(rows: list[dict[str, Any]], cols: list[str], header: bool = False) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if header:
        w.writerow(cols)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in cols])
    return buf.getvalue()


def _append(path: Path, text: str) -> None:
    """One write of whole lines with O_APPEND, then fsync: a scenario's rows land together.
    Never through a link; a write that fails (a full disk) is cut back, so no partial row is
    left."""
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o666)
    try:
        size = os.fstat(fd).st_size
        try:
            data = text.encode()
            while data:
                n = _write(fd, data)
                data = data[n:]
            os.fsync(fd)
        except OSError:
            os.ftruncate(fd, size)
            raise
    finally:
        os.close(fd)


@dataclass
class SweepResult:
    summary: dict
    out: Path
    rows: list[dict[str, Any]]
    ran: int  #: scenarios run by this call (resume: the ones left)


def prepare_case(spec: SweepSpec, base: dict[str, Any], out: Path, i: int) -> Path:
    """Write ``cases/<i>.toml`` (atomically, never through a link) and check it by reading it
    as a study; a bad drawn value is reported against the sweep file's ``[vary]`` key."""
    doc, vals = case_document(spec, base, i)
    path = out / "cases" / f"{i}.toml"
    header = (
        f"Scenario {i} of sweep {spec.name!r} ({spec.path}), seed {spec.seed}.\n"
        f"A complete study: `wdr-control run {path}` reproduces its rows of runs.csv."
    )
    ensure_subdir(out, "cases")
    write_text(out, f"cases/{i}.toml", dumps(doc, header))
    try:
        load_study(path)
    except ConfigError as exc:
        for k, v in vals.items():
            if exc.key and (exc.key.strip('"').split(".")[-1] == k.split(".")[-1] or k in exc.key):
                raise ConfigError(spec.path, f'vary."{k}"', f"scenario {i}: {v!r}: {exc.message}") from None
        raise
    return path


def prepare_cases(spec: SweepSpec, out: Path, indices: list[int]) -> dict[int, Path]:
    """:func:`prepare_case` for each index."""
    base = base_document(spec)
    return {i: prepare_case(spec, base, out, i) for i in indices}


def check_workers(workers: int) -> int:
    """``workers`` if it is 1 .. :func:`~wdr_control.sweep.engines.max_workers`."""
    top = max_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= top:
        raise ConfigError(
            None,
            "--workers",
            f"{workers!r}: expected 1 to {top} worker processes (4 per core of this machine, at most 256)",
        )
    return workers


def worker_count(workers: int | None) -> int:
    """The processes a sweep runs on: ``workers`` (checked, :func:`check_workers`), by default
    this machine's cores (at most :func:`~wdr_control.sweep.engines.max_workers`)."""
    return check_workers(workers if workers is not None else min(default_workers(), max_workers()))


def resume_command(
    spec: SweepSpec,
    out: Path,
    workers: int | None = None,
    engine: str = "local",
    scheduler: str | None = None,
    options: tuple[str, ...] = (),
) -> str:
    """The command line that resumes this sweep into ``out`` (with ``--seed`` when the sweep
    was drawn with another seed than its file's, and ``options``, e.g. ``--no-plugins``)."""
    argv = ["wdr-control", "sweep", str(spec.path), "--out", str(out)]
    if spec.name.endswith(f"-seed{spec.seed}") and spec.raw.get("seed") == spec.seed:
        argv += ["--seed", str(spec.seed)]
    if engine != "local":
        argv += ["--engine", engine]
    if scheduler:
        argv += ["--scheduler", scheduler]
    if workers is not None:
        argv += ["--workers", str(workers)]
    return shlex.join([*argv, *options, "--resume"])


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
    force: bool = False,
    dashboard: bool = False,
    resume_options: tuple[str, ...] = (),
    allow_plugins: bool = True,
    fmt: str = "png",
    report_lead: Callable[[dict, list[dict[str, Any]]], tuple[str, list]] | None = None,
    reach: dict[int, dict] | None = None,
    pool: LocalPool | None = None,
) -> SweepResult:
    """Run (or resume) a sweep and write its folder.

    Parameters
    ----------
    spec : SweepSpec
    out : path, optional
        Results folder (default ``results/<sweep name>``), same safety rules as ``run``; it is
        locked while the sweep runs (a second sweep into it stops at once, naming the first).
    workers : int, optional
        Processes (default: the cores of this machine; at most 4 per core, and 256); ``1``
        with ``engine="local"`` runs in this process.
    engine : "local" or "dask"
    scheduler : str, optional
        Dask scheduler address (``tls://host:8786``); without it a TLS-secured LocalCluster of
        ``workers``.  Results are unpickled from it: give only a cluster you control.
    resume : bool
        Keep the rows of ``runs.csv`` and run only the scenarios missing there.
    plots : bool
    log : callable
    progress : bool
        A progress bar with ETA on stderr (tqdm).
    force : bool
        Write into a folder that holds another command's results (they are kept).
    allow_plugins : bool
        False: every worker refuses ``type = "python"`` controllers too (``--no-plugins``;
        the command checks the base study before any work).
    dashboard : bool
        The local Dask cluster serves its dashboard on 127.0.0.1:8787.
    resume_options : tuple of str
        Options the printed resume command repeats (e.g. ``("--no-plugins",)``).
    fmt : "png", "pdf" or "svg"
        Format of the figures (``report.html`` embeds them).
    report_lead : callable, optional
        ``(summary, rows) -> (title, sections)`` put before the report's own (``compare``).
    reach : dict, optional
        The scenarios' constant-rudder reach by index, when known from an earlier sweep of the
        same scenarios (:func:`known_reach`; ``tune`` passes its first trial's): not computed
        again.  It depends on the scenario only, so the rows are the same either way.
    pool : LocalPool, optional
        With ``engine="local"`` and more than one worker: run on these processes (kept by the
        caller across sweeps, :class:`~.engines.LocalPool`) instead of a pool of this sweep's own.

    Raises
    ------
    KeyboardInterrupt
        After Ctrl-C (or SIGTERM), once the finished rows are safe in ``runs.csv``.
    WorkerLostError
        A worker process died; the finished rows are safe in ``runs.csv``.
    """
    if engine not in ENGINES:
        raise ConfigError(None, None, f"unknown engine {engine!r} (expected one of {', '.join(ENGINES)})")
    given_workers = workers
    workers = worker_count(workers)
    controllers = spec_controllers(spec)
    if not controllers:
        raise ConfigError(spec.base_path, "controllers", "the base study has no [[controllers]] to run")
    where = _Engine(engine, workers, given_workers, scheduler, dashboard, allow_plugins, reach, pool)
    with results_folder(out if out else Path("results") / spec.name, "sweep", force) as held:
        plot_opts = (plots, fmt, report_lead)
        return _run_sweep(spec, held, where, resume, plot_opts, log, progress, controllers, resume_options)


@dataclass(frozen=True)
class _Engine:
    """Where a sweep's scenarios run (:func:`run_sweep`'s engine options, checked)."""

    name: str
    workers: int
    given_workers: int | None
    scheduler: str | None
    dashboard: bool
    allow_plugins: bool
    #: the scenarios' constant-rudder reach when known (:func:`known_reach`), by index
    reach: dict[int, dict] | None = None
    #: processes kept across sweeps by the caller (local engine, more than one worker)
    pool: LocalPool | None = None

    def stream(self, jobs: Iterator[tuple[int, Path]]) -> Iterator[tuple[int, list[dict]]]:
        """``(index, rows)`` of each scenario as it finishes."""
        if self.name == "dask":
            return run_dask(jobs, self.workers, self.scheduler, self.dashboard, self.allow_plugins, self.reach)
        if self.workers == 1:
            return run_inline(jobs, self.allow_plugins, self.reach)
        return run_local(jobs, self.workers, self.allow_plugins, self.reach, self.pool)


def _run_sweep(spec, out, where: _Engine, resume, plots, log, progress, controllers, options) -> SweepResult:
    engine, workers, scheduler = where.name, where.workers, where.scheduler
    cols = columns(spec)
    runs = out / "runs.csv"
    meta = out / "sweep.json"
    done: set[int] = set()
    out = claim_dir(out)
    if resume and runs.is_file():
        old = _fingerprint(meta)
        if old is not None and old != spec.fingerprint():
            raise OutputError(
                f"{out}: was written by a different sweep file or base study; run without --resume to start again"
            )
        bad: list[tuple[int, str]] = []
        rows = read_runs(runs, cols, spec, bad)
        for line, why in bad:
            print(
                f"wdr-control: warning: {runs}: line {line}: {why}; row dropped, its scenario runs again",
                file=sys.stderr,
            )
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
        write_text(out, "runs.csv", _csv_text(unique, cols, header=True))
    else:
        write_text(out, "runs.csv", _csv_text([], cols, header=True))
    todo = [i for i in range(spec.n_scenarios) if i not in done]
    record_files(out, ["runs.csv", "sweep.json"] + [f"cases/{i}.toml" for i in range(spec.n_scenarios)])
    write_text(
        out, "sweep.json", _json({"sweep": spec.path, "fingerprint": spec.fingerprint(), "scenarios": spec.n_scenarios})
    )
    base = base_document(spec)
    ensure_subdir(out, "cases")
    if todo:  # the first case is checked before the engine starts: a bad [vary] value fails at once
        first = prepare_case(spec, base, out, todo[0])

    def jobs() -> Iterator[tuple[int, Path]]:
        for n, i in enumerate(todo):  # each case file is written just before its scenario is submitted
            yield i, first if n == 0 else prepare_case(spec, base, out, i)

    log(
        f"sweep {spec.name}: {spec.n_scenarios} scenarios x {len(controllers)} controllers "
        f"({len(done)} done, {len(todo)} to run) on {engine}"
        f"{'' if engine == 'dask' and scheduler else f' with {workers} worker(s)'}"
    )
    hint = resume_command(spec, out, where.given_workers, engine, scheduler, options)
    stop_after = int(os.environ.get(STOP_AFTER_ENV, "0") or 0)
    t0 = time.perf_counter()
    bar = _bar(len(todo), spec.name, progress)
    ran = 0
    stream = None
    try:
        stream = where.stream(jobs())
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
            if stop_after and ran >= stop_after and ran < len(todo):
                raise KeyboardInterrupt
    except KeyboardInterrupt:
        bar.close()
        if stream is not None:
            stream.close()
        log(f"sweep {spec.name}: interrupted; {len(done) + ran} of {spec.n_scenarios} scenarios kept in {runs}")
        log(f"continue with: {hint}")
        raise
    except BrokenProcessPool:
        bar.close()
        stream.close()
        log(f"continue with: {hint}")
        raise WorkerLostError(
            f"sweep {spec.name}: a worker process died (killed, or out of memory); "
            f"{len(done) + ran} of {spec.n_scenarios} scenarios kept in {runs}; continue with: {hint}"
        ) from None
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    rows = read_runs(runs, cols, spec)
    criteria_case = out / "cases" / "0.toml"
    if not criteria_case.is_file():
        criteria_case = prepare_case(spec, base, out, 0)
    criteria = load_study(criteria_case).criteria
    summary = summarise(spec, rows, controllers, criteria)
    summary.update(engine=engine, workers=workers if not scheduler else None, wall_s=wall, ran=ran)
    names = ["summary.json"]
    if plots[0]:  # the figures and report.html
        names += _plots(rows, spec, controllers, out, plots[1], clean_nan(summary), criteria, plots[2])
    record_files(out, names)
    write_text(out, "summary.json", _json(clean_nan(summary)))
    return SweepResult(summary, out, rows, ran)


def _json(obj) -> str:
    """The text :func:`~wdr_control.output.writers.write_json` writes."""
    return json.dumps(obj, indent=2, allow_nan=False, default=_json_default) + "\n"


def _plots(rows, spec, controllers, out: Path, fmt: str, summary, criteria, lead=None) -> list[str]:
    """The figures (in ``fmt``) and ``report.html``, drawn into a
    private folder inside ``out`` and moved in (never written through a link at their names);
    ``lead(summary, rows)`` gives the report's title and sections put before the sweep's own."""
    from ..output.sweep_plots import plot_sweep, setpoint_steps
    from ..output.sweep_report import write_sweep_report

    tmp = Path(tempfile.mkdtemp(prefix=".plots-", dir=out))
    try:
        steps = setpoint_steps(out / "cases", [r["scenario"] for r in rows])
        figs = plot_sweep(rows, spec, controllers, influential_keys(rows, spec), tmp, fmt, embed=True, steps=steps)
        title, first = lead(summary, rows) if lead else (None, [])
        report = write_sweep_report(tmp, spec, summary, rows, controllers, steps, criteria, figs, first, title)
        names = [p.name for p in figs.paths] + [report.name]
        for n in names:
            os.replace(tmp / n, out / n)
        return names
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def known_reach(rows: list[dict[str, Any]]) -> dict[int, dict]:
    """The constant-rudder reach of each scenario of a sweep's rows (:data:`REACH_COLUMNS`
    without their prefix), for :func:`run_sweep`'s ``reach``."""
    return {r["scenario"]: {c.partition(".")[2]: r.get(c) for c in REACH_COLUMNS} for r in rows}


def _fingerprint(meta: Path) -> str | None:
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


#: the rudder-activity criteria's ``runs.csv`` columns
ACTIVITY_COLUMNS = tuple(c for c in CRITERIA_EXTRA_COLUMNS if c.startswith("ok."))
#: summary.json figures quoted as percentiles per controller: (key, runs.csv column; ``{body}``:
#: the controlled body)
SPREAD_FIGURES = (
    ("rudder_travel_deg_per_min", "rudder.travel_deg_per_min"),
    ("rate_limited_fraction", "rudder.rate_limited_fraction"),
    ("steady_rudder_travel_deg_per_min", "rudder.steady_travel_deg_per_min"),
    ("steady_rate_limited_fraction", "rudder.steady_rate_limited_fraction"),
    ("wave_yaw_pp_deg", "{body}.wave_yaw_pp_deg"),
)


def _target_value(row: dict[str, Any], col: str) -> Any:
    """A row's ``col``, ``{body}`` standing for its controlled body."""
    return row.get(col.format(body=row.get("target") or "float"))


def _percentiles(values: list[Any]) -> dict[str, float | None]:
    """p50, p90, max of the numbers among ``values`` (None: none)."""
    x = np.array([v for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)], float)
    x = x[np.isfinite(x)]
    return {q: float(np.percentile(x, p)) if len(x) else None for q, p in (("p50", 50), ("p90", 90), ("max", 100))}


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
            "criteria_met": {c: sum(bool(r.get(c)) for r in rs) for c in CRITERIA_COLUMNS + ACTIVITY_COLUMNS},
            # judged by the same criteria, counted over the scenarios the plant allows
            "reachable_runs": len(reachable),
            "passed_where_reachable": sum(bool(r["pass"]) for r in reachable),
            "lost_control_not_forced": sum(bool(r["lost_control"]) for r in not_forced),
            "iae_deg_s": {"p50": pct(50), "p90": pct(90), "max": pct(100)},
            "worst": worst,
            # the rudder's activity and the controlled heading's wave-frequency yaw (percentiles over the runs)
            **{key: _percentiles([_target_value(r, col) for r in rs]) for key, col in SPREAD_FIGURES},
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
