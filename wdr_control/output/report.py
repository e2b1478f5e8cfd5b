"""``report.html``: one self-contained file per run, sweep or validation — its tables and its
figures (embedded as ``data:`` URIs), no network, no external style sheet or script — so a
result can be shared as one file.  Rendered with Jinja2 from ``templates/report.html.j2``
(package data)."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from .. import __version__
from .figures import SavedFigure

#: the report's file name in a results folder
REPORT = "report.html"
_NUMBER = re.compile(r"^[-+]?\d[\d.,]*(\s?%|/[\d.]+)?$")


@dataclass
class Table:
    """A table of the report: caption, header and rows of text cells.  ``verdict_column``
    (index) colours each row by its cell there (``pass`` green, ``FAIL`` red)."""

    caption: str
    header: tuple[str, ...]
    rows: list[tuple[str, ...]]
    verdict_column: int | None = None

    def row_class(self, row) -> str:
        if self.verdict_column is None:
            return ""
        v = str(row[self.verdict_column]).lower()
        return "pass" if v in ("pass", "ok") else "fail" if v in ("fail", "failed") else ""

    @staticmethod
    def is_number(cell) -> bool:
        return bool(_NUMBER.match(str(cell)))

    @classmethod
    def of_rows(cls, caption: str, rows, verdict_column: int | None = None) -> Table:
        """From rows whose first one is the header (as :func:`~wdr_control.output.tables.format_rows` takes)."""
        rows = [tuple(str(c) for c in r) for r in rows]
        return cls(caption, rows[0], rows[1:], verdict_column)


@dataclass
class Section:
    heading: str
    tables: list[Table] = field(default_factory=list)
    figures: list[SavedFigure] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def render_report(title: str, sections: list[Section], meta: list[str] = ()) -> str:
    """The HTML text of a report (figures must carry their ``uri``: a FigureSet with ``embed``)."""
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("wdr_control.output", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
    )
    missing = [f.path.name for s in sections for f in s.figures if not f.uri]
    if missing:
        raise ValueError(f"figures not kept for the report (FigureSet(embed=True)): {', '.join(missing)}")
    return env.get_template("report.html.j2").render(
        title=title, sections=sections, meta=list(meta), version=__version__
    )


def write_report(folder: Path, title: str, sections: list[Section], meta: list[str] = ()) -> Path:
    """Write ``folder/report.html``; returns its path."""
    path = Path(folder) / REPORT
    path.write_text(render_report(title, sections, meta), encoding="utf-8")
    return path
