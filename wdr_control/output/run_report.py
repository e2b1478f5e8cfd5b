"""The ``report.html`` of a study run (``wdr-control run``) and of a validation
(``wdr-control validate``): their tables and figures in one file."""

from __future__ import annotations

import math
from pathlib import Path

from .figures import FigureSet
from .report import Section, Table, write_report
from .tables import describe_criteria, metrics_rows, verdict_rows


def study_rows(study) -> list[tuple[str, str]]:
    """What the study sets: (quantity, value with its unit), after a header row."""
    deg = math.degrees
    rows = [("quantity", "value"), ("study file", str(study.path)), ("duration", f"{study.duration_s:g} s")]
    rows.append(("plant time step", f"{study.dt_s:g} s"))
    w = study.waves
    if w is not None:
        rows.append(
            (
                "waves",
                f"{w.spectrum}, height {w.height_m:g} m, length {w.length_m:g} m, toward {deg(w.direction_rad):.0f}°",
            )
        )
    c = study.current
    if c is not None:
        rows.append(("current", f"{c.speed_mps:g} m/s toward {deg(c.direction_rad):.0f}°, on the {c.acts_on}"))
    sp = study.setpoint
    if sp is not None:
        sched = ", ".join(f"{deg(h):.0f}° from {t:g} s" for t, h in sp.schedule)
        rows.append(("set point", f"{sp.target} heading: {sched}"))
    rows.append(("rudder limit (plant)", f"±{deg(study.plant_model.rudder_max):.0f}°"))
    rows.append(("criteria", describe_criteria(study.criteria)))
    return rows


def write_run_report(folder: Path, study, metrics: dict, figures: FigureSet | None) -> Path:
    """``folder/report.html`` of one study run: the study, the metrics table, the verdicts and
    the figures (``figures`` kept with ``embed``; None: a report without figures)."""
    tables = [
        Table.of_rows("Study", study_rows(study)),
        Table.of_rows("Metrics per controller and body (angles in degrees, times in seconds)", metrics_rows(metrics)),
        Table.of_rows("Verdict per controller against the criteria", verdict_rows(metrics), verdict_column=1),
    ]
    sections = [Section("Results", tables=tables)]
    if figures is not None and figures.saved:
        sections.append(Section("Figures", figures=list(figures.saved)))
    return write_report(folder, f"wdr-control run: {study.name}", sections, [f"study {study.path}"])


def write_validation_report(folder: Path, checks, ok: bool, figures: FigureSet | None) -> Path:
    """``folder/report.html`` of ``wdr-control validate``: the paper-vs-model table and the figures."""
    rows = [("quantity", "paper", "model", "tolerance", "ok", "role")] + [c.row() for c in checks]
    verdict = "all quantities within tolerance" if ok else "SOME QUANTITIES OUT OF TOLERANCE"
    sections = [
        Section(
            "Paper (Li et al. 2019, Sec. 4) against the model",
            tables=[Table.of_rows(f"Validation: {verdict}", rows, verdict_column=4)],
        )
    ]
    if figures is not None and figures.saved:
        sections.append(
            Section("Figures (paper value: dark red line; accepted band: green)", figures=list(figures.saved))
        )
    return write_report(folder, "wdr-control validate", sections)
