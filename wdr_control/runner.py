"""Run one study: every ``[[controllers]]`` entry on the wave-resolved plant, metrics, and the
results folder (``metrics.json``, one CSV per controller, figures, ``report.html``)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from .errors import ConfigError
from .metrics import judge, result_lost_control, result_metrics
from .output.folders import check_out_dir, staged_dir
from .output.plots import plot_study
from .output.run_report import write_run_report
from .output.writers import clean_nan, write_csv, write_json
from .settings import Study
from .simulation import SimResult, make_controller, simulate


def default_out(name: str) -> Path:
    """Default results folder of a study or command: ``results/<name>`` in the working folder."""
    return Path("results") / name


def _entry(res: SimResult, study: Study) -> dict:
    """metrics.json entry of one run, with its verdict against the study's ``[criteria]``
    (closed-loop controllers only)."""
    entry = result_metrics(res, study)
    if res.target is not None:
        entry["criteria"] = judge(entry, study.criteria, result_lost_control(res, study.criteria))
    return entry


def run_study(
    study: Study,
    out: str | Path | None = None,
    plots: bool = True,
    log: Callable[[str], None] = print,
    progress: Callable[[str], Callable[[float], None] | None] | None = None,
    allow_plugins: bool = True,
    fmt: str = "png",
) -> tuple[dict, Path, list[SimResult]]:
    """Run every controller of a study and write its results folder.

    Parameters
    ----------
    study : Study
    out : path, optional
        Results folder (default ``results/<study name>``); written atomically at the end.
    plots : bool
        Write the figures and ``report.html``.
    log : callable
        Receives one line of text per event.
    progress : callable, optional
        ``progress(controller_name)`` returns a callback ``f(fraction)`` (or None).
    allow_plugins : bool
        False refuses ``type = "python"`` controllers (they run code from the study).
    fmt : "png", "pdf" or "svg"
        Format of the figures (the HTML report ``report.html`` embeds them).

    Returns
    -------
    (metrics, out, results)
        ``metrics`` as written to ``metrics.json``; the folder; one SimResult per controller.
    """
    if not study.controllers:
        raise ConfigError(study.path, "controllers", "the study has no [[controllers]] to run")
    ctls = [make_controller(spec, study, allow_plugins) for spec in study.controllers]  # check all before running
    out = check_out_dir(out if out else default_out(study.name))  # a bad folder fails before any work
    results = []
    for ctl in ctls:
        log(f"running {ctl.name} ({study.duration_s:g} s, dt {study.dt_s:g} s) ...")
        res = simulate(study, ctl, progress=progress(ctl.name) if progress else None)
        for msg in res.messages:
            log(f"  {msg}" if msg.startswith(f"{ctl.name}:") else f"  {ctl.name}: {msg}")
        results.append(res)
    metrics = clean_nan({"study": study.name, "controllers": {r.controller: _entry(r, study) for r in results}})
    with staged_dir(out) as tmp:
        for r in results:
            write_csv(tmp / f"{r.controller}.csv", r.columns)
        write_json(tmp / "metrics.json", metrics)
        periods = {c.name: float(c.period_s) for c in ctls}
        if plots:  # the report goes with the figures (--no-plots: neither)
            figs = plot_study(results, tmp, study.name, study, metrics, periods, fmt, embed=True)
            write_run_report(tmp, study, metrics, figs)
    return metrics, out, results
