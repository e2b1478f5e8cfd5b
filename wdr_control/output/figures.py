"""Saving figures: one format per command (``--format png|pdf|svg``), reproducible files, and
the copy a report embeds.

PNG is raster (110 dpi); PDF and SVG are vector.  The files carry no creation date, so the
same run writes the same bytes.  A :class:`FigureSet` also keeps each figure as a ``data:``
URI for the self-contained HTML report (:mod:`wdr_control.output.report`): the SVG itself,
or a PNG when the files are PNG or PDF (a browser does not show a PDF in ``<img>``).
"""

from __future__ import annotations

import base64
import io
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

#: the formats ``--format`` accepts (the first is the default)
FORMATS = ("png", "pdf", "svg")
#: dots per inch of raster figures
DPI = 110
#: no creation date or tool version in the files: the same figure, the same bytes
_METADATA = {"png": {"Software": None}, "pdf": {"CreationDate": None, "Producer": None}, "svg": {"Date": None}}

matplotlib.rcParams["svg.hashsalt"] = "wdr-control"  # stable element ids in SVG files
matplotlib.rcParams["svg.fonttype"] = "path"  # text as outlines: the same look without the fonts
matplotlib.rcParams["pdf.fonttype"] = 42  # TrueType in PDF (editable text, no Type 3 fonts)


def check_format(fmt: str) -> str:
    """``fmt`` if it is one of :data:`FORMATS` (``ValueError`` naming them otherwise)."""
    if fmt not in FORMATS:
        raise ValueError(f"figure format {fmt!r}: expected one of {', '.join(FORMATS)}")
    return fmt


def save_figure(fig, path: Path) -> Path:
    """Lay out, write (the format is the file's suffix) and close a figure; returns ``path``."""
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    fig.tight_layout()
    fig.savefig(path, dpi=DPI, metadata=_METADATA.get(fmt), bbox_inches="tight")
    plt.close(fig)
    return path


@dataclass
class SavedFigure:
    path: Path
    caption: str
    #: ``data:`` URI of the figure for an HTML ``<img>`` (empty when not kept)
    uri: str = ""


@dataclass
class FigureSet:
    """The figures one command writes into ``out``, in ``fmt``; with ``embed`` each one is also
    kept as a ``data:`` URI for the HTML report."""

    out: Path
    fmt: str = "png"
    embed: bool = False
    saved: list[SavedFigure] = field(default_factory=list)

    def __post_init__(self):
        self.out = Path(self.out)
        check_format(self.fmt)

    def save(self, fig, stem: str, caption: str = "") -> Path:
        """Write ``fig`` as ``out/<stem>.<fmt>`` (closing it); returns the path."""
        path = self.out / f"{stem}.{self.fmt}"
        uri = ""
        if self.embed and self.fmt == "pdf":  # the report shows a PNG of a PDF figure
            fig.tight_layout()
            uri = _uri(_render(fig, "png"), "png")
        save_figure(fig, path)
        if self.embed and not uri:
            uri = _uri(path.read_bytes(), self.fmt)
        self.saved.append(SavedFigure(path, caption, uri))
        return path

    @property
    def paths(self) -> list[Path]:
        return [s.path for s in self.saved]


def _render(fig, fmt: str) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=DPI, metadata=_METADATA.get(fmt), bbox_inches="tight")
    return buf.getvalue()


def _uri(data: bytes, fmt: str) -> str:
    mime = {"png": "image/png", "svg": "image/svg+xml"}[fmt]
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"
