"""The ``report.html`` of a sweep: the summary table, pass rate and IAE by set-point change,
and the sweep's figures in one file."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .figures import FigureSet
from .report import Section, Table, write_report
from .sweep_plots import step_bins, verdict
from .tables import describe_criteria, sweep_rows


def step_rows(rows, controllers, steps) -> list[tuple[str, ...]]:
    """Per set-point change group and controller: runs, passed, lost control, IAE p50/p90
    (deg s); the first row is the header."""
    out = [("set-point change", "controller", "runs", "passed", "lost control", "IAE p50 deg s", "IAE p90 deg s")]
    bins = step_bins(steps) if steps else [("all", {r["scenario"] for r in rows})]
    for label, members in bins:
        for name in controllers:
            rs = [r for r in rows if r["controller"] == name and r["scenario"] in members]
            iae = [r.get(f"{r.get('target') or 'float'}.iae_deg_s") for r in rs]
            iae = np.array([v for v in iae if v is not None], float)
            p50, p90 = (f"{np.percentile(iae, q):.0f}" for q in (50, 90)) if len(iae) else ("-", "-")
            passed = sum(verdict(r) == "pass" for r in rs)
            lost = sum(verdict(r) == "lost control" for r in rs)
            out.append((label, name, str(len(rs)), str(passed), str(lost), p50, p90))
    return out


def write_sweep_report(
    folder: Path,
    spec,
    summary: dict,
    rows,
    controllers,
    steps,
    criteria,
    figures: FigureSet | None,
    lead: list[Section] = (),
    title: str | None = None,
):
    """``folder/report.html`` of a sweep (``figures`` kept with ``embed``; None: no figures);
    ``lead``: sections before the sweep's own (``wdr-control compare``'s table), ``title``
    instead of "wdr-control sweep: <name>"."""
    notes = [f"{summary.get('scenarios', '-')} scenarios, seed {spec.seed}; criteria: {describe_criteria(criteria)}"]
    reach = summary.get("reach") or {}
    if reach:
        notes.append(
            "constant-rudder reach (the same for every controller): "
            f"{len(reach.get('settling_unreachable', []))} scenario(s) cannot settle in time, "
            f"{len(reach.get('overshoot_unreachable', []))} overshoot whatever the rudder, "
            f"{len(reach.get('lost_control_forced', []))} lose control for any controller"
        )
    tables = [
        Table.of_rows("Per controller (pass where reachable: where the plant allows settling)", sweep_rows(summary)),
        Table.of_rows("By set-point change: a 30° and a 180° step are not pooled", step_rows(rows, controllers, steps)),
    ]
    sections = [*lead, Section("Summary", tables=tables, notes=notes)]
    if figures is not None and figures.saved:
        sections.append(Section("Figures", figures=list(figures.saved)))
    return write_report(folder, title or f"wdr-control sweep: {spec.name}", sections, [f"sweep file {spec.path}"])
