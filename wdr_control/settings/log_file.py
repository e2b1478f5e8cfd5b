"""Logged runs (sea trials, or the toolkit's own run CSVs): a CSV with the unit in every column
name, read into a :class:`TrialLog` of numpy arrays in SI units and radians (``docs/logs.md``).

A column is recognised by its name, ``<channel>_<unit>`` (``psi_float_deg``, ``r_glider_rad_s``,
``t_s``); a column of another name is mapped onto a channel with ``columns`` (``{"psi_float_deg":
"hdg"}``: the log's column ``hdg`` holds the float heading in degrees).  Columns of no channel
are ignored.  Every mistake is one :class:`~wdr_control.errors.ConfigError` naming the file, the
column and the 1-based data row (and its line in the file).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError

#: unit suffix -> factor to SI (radians for angles), per kind of quantity
UNITS: dict[str, dict[str, float]] = {
    "time": {"s": 1.0, "ms": 1e-3},
    "angle": {"deg": math.pi / 180.0, "rad": 1.0},
    "rate": {"deg_s": math.pi / 180.0, "rad_s": 1.0},
    "speed": {"mps": 1.0, "kn": 1852.0 / 3600.0},
    "length": {"m": 1.0, "km": 1000.0},
}


@dataclass(frozen=True)
class Channel:
    """One logged quantity: its name (the :class:`TrialLog` attribute), kind of unit, what it is
    (for messages), whether it is an angle to unwrap, and other accepted names (aliases)."""

    name: str
    kind: str
    what: str
    unwrap: bool = False
    aliases: tuple[str, ...] = ()


#: the channels of a log, required ones first (:data:`REQUIRED`)
CHANNELS: tuple[Channel, ...] = (
    Channel("t", "time", "time"),
    Channel("psi_float", "angle", "float heading (clockwise from north)", unwrap=True),
    Channel("rudder", "angle", "rudder angle (the actuator's position)"),
    Channel("psi_glider", "angle", "glider heading", unwrap=True),
    Channel("r_float", "rate", "float yaw rate"),
    Channel("r_glider", "rate", "glider yaw rate"),
    Channel("u_float", "speed", "float surge speed"),
    Channel("u_glider", "speed", "glider surge speed"),
    Channel("north", "length", "vehicle (CG) position north"),
    Channel("east", "length", "vehicle (CG) position east"),
    Channel("float_north", "length", "float (GPS) position north"),
    Channel("float_east", "length", "float (GPS) position east"),
    Channel("float_v_north", "speed", "float (GPS) velocity over ground, north"),
    Channel("float_v_east", "speed", "float (GPS) velocity over ground, east"),
    Channel("wave_elevation", "length", "wave elevation at the float"),
    Channel("wave_height", "length", "observed significant wave height"),
    Channel("wave_period", "time", "observed wave (peak) period"),
    Channel("wave_direction", "angle", "observed wave direction (travelling toward)"),
    Channel("current_north", "speed", "observed current, north", aliases=("current_north_true",)),
    Channel("current_east", "speed", "observed current, east", aliases=("current_east_true",)),
)
REQUIRED = ("t", "psi_float", "rudder")
_BY_NAME = {c.name: c for c in CHANNELS}

#: default largest time step, as a multiple of the log's median step, before it is a gap
MAX_GAP_FACTOR = 5.0


@dataclass(frozen=True)
class TrialLog:
    """A logged run in SI units and radians (headings unwrapped: continuous, clockwise from
    north).  ``t`` (s) is the log's own clock (it need not start at 0); an optional channel
    that the log does not hold is None.  ``columns`` maps each channel read to the log's
    column it came from."""

    path: str
    t: np.ndarray
    psi_float: np.ndarray
    rudder: np.ndarray
    columns: dict[str, str]
    optional: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def present(self) -> tuple[str, ...]:
        """The optional channels the log holds, in :data:`CHANNELS` order."""
        return tuple(c.name for c in CHANNELS if c.name in self.optional)

    def get(self, name: str) -> np.ndarray | None:
        """The channel ``name`` (SI) or None when the log does not hold it."""
        if name in REQUIRED:
            return getattr(self, name)
        if name not in _BY_NAME:
            raise KeyError(name)
        return self.optional.get(name)

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])


def column_name(channel: str, unit: str) -> str:
    """The column name of a channel in a unit (``("psi_float", "deg")`` -> ``psi_float_deg``)."""
    return f"{channel}_{unit}"


def parse_column_name(name: str) -> tuple[Channel, str, float] | None:
    """The channel, unit suffix and factor to SI of a column name, or None when it names none."""
    for ch in CHANNELS:
        for base in (ch.name, *ch.aliases):
            for unit, factor in UNITS[ch.kind].items():
                if name == column_name(base, unit):
                    return ch, unit, factor
    return None


def parse_mapping(text: str, source: str = "--columns") -> dict[str, str]:
    """``"t_s=Time,psi_float_deg=hdg"`` -> ``{"t_s": "Time", "psi_float_deg": "hdg"}`` (checked:
    each key a channel with its unit, each log column used once)."""
    out: dict[str, str] = {}
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        key, sep, col = (s.strip() for s in part.partition("="))
        if not sep or not key or not col:
            raise ConfigError(None, source, f"{part!r}: expected CHANNEL_UNIT=COLUMN (e.g. psi_float_deg=hdg)")
        out[key] = col
    check_mapping(out, source)
    return out


def check_mapping(mapping: Mapping[str, str], source: str = "--columns") -> None:
    """Each key names a channel with its unit (``psi_float_deg``); no log column twice."""
    seen: dict[str, str] = {}
    for key, col in mapping.items():
        if parse_column_name(key) is None:
            raise ConfigError(
                None, source, f"{key!r} is not a channel with a unit (expected one of: {', '.join(known_names())})"
            )
        if col in seen:
            raise ConfigError(None, source, f"column {col!r} is mapped twice ({seen[col]} and {key})")
        seen[col] = key


def known_names() -> list[str]:
    """Every recognised column name (each channel in each unit of its kind)."""
    return [column_name(c.name, u) for c in CHANNELS for u in UNITS[c.kind]]


def read_log(
    path: str | Path, columns: Mapping[str, str] | None = None, max_gap_factor: float = MAX_GAP_FACTOR
) -> TrialLog:
    """Read and check a logged run.

    Parameters
    ----------
    path : path
        The CSV file: a header row of column names (units in the names), then one row per
        sample; lines starting with ``#`` and blank lines are skipped.
    columns : mapping, optional
        ``{channel_unit: log column}`` for columns of other names (``{"t_s": "Time"}``).
    max_gap_factor : float
        A time step longer than this many median steps is a gap (an error).

    Returns
    -------
    TrialLog
        SI units and radians.

    Raises
    ------
    ConfigError
        Naming the file, the column and the 1-based data row: a missing required column, a
        value that is not a finite number, time not increasing, a gap.
    """
    path = Path(path)
    mapping = dict(columns or {})
    check_mapping(mapping)
    header, rows, lines = _read_rows(path)
    where = _locate(path, header, mapping)
    raw = {name: _numbers(path, rows, lines, header[i], i) for name, (i, _) in where.items()}
    values = {name: raw[name] * factor for name, (_, factor) in where.items()}
    _check_time(path, header[where["t"][0]], raw["t"], lines, max_gap_factor)
    for name in values:
        if _BY_NAME[name].unwrap:
            values[name] = np.unwrap(values[name])
    return TrialLog(
        path=str(path),
        t=values.pop("t"),
        psi_float=values.pop("psi_float"),
        rudder=values.pop("rudder"),
        columns={name: header[i] for name, (i, _) in where.items()},
        optional=values,
    )


def _read_rows(path: Path) -> tuple[list[str], list[list[str]], list[int]]:
    """Header, data rows and each data row's line number in the file."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise ConfigError(path, None, "no such log file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(path, None, f"cannot read the log ({exc})") from None
    header: list[str] | None = None
    rows: list[list[str]] = []
    lines: list[int] = []
    for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
            continue
        if header is None:
            header = [c.strip() for c in row]
            continue
        if len(row) != len(header):
            raise ConfigError(
                path,
                None,
                f"data row {len(rows) + 1} (line {lineno}) has {len(row)} fields, the header has {len(header)}",
            )
        rows.append(row)
        lines.append(lineno)
    if header is None:
        raise ConfigError(path, None, "empty log: expected a header row of column names (docs/logs.md)")
    if len(rows) < 2:
        raise ConfigError(path, None, f"the log has {len(rows)} data row(s); at least 2 are needed")
    return header, rows, lines


def _locate(path: Path, header: list[str], mapping: dict[str, str]) -> dict[str, tuple[int, float]]:
    """channel -> (column index, factor to SI)."""
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise ConfigError(path, None, f"column {dup[0]!r} appears more than once in the header")
    renamed = {col: key for key, col in mapping.items()}
    for col in renamed:
        if col not in header:
            raise ConfigError(path, None, f"column {col!r} (mapped with {renamed[col]}={col}) is not in the header")
    where: dict[str, tuple[int, float]] = {}
    for i, h in enumerate(header):
        if h in renamed:
            parsed = parse_column_name(renamed[h])
        elif h in mapping:  # a recognised name that the mapping gives to another column
            continue
        else:
            parsed = parse_column_name(h)
        if parsed is None:
            continue
        ch, _, factor = parsed
        if ch.name in where:
            other = header[where[ch.name][0]]
            raise ConfigError(path, None, f"columns {other!r} and {h!r} both hold the {ch.what}; keep one")
        where[ch.name] = (i, factor)
    _check_required(path, where)
    return where


def _check_required(path: Path, where: dict) -> None:
    for name in REQUIRED:
        if name not in where:
            ch = _BY_NAME[name]
            names = " or ".join(column_name(name, u) for u in UNITS[ch.kind])
            raise ConfigError(
                path,
                None,
                f"missing required column: the {ch.what}, expected {names} "
                f"(or map another column: --columns {column_name(name, next(iter(UNITS[ch.kind])))}=NAME)",
            )


def _numbers(path: Path, rows: list[list[str]], lines: list[int], name: str, i: int) -> np.ndarray:
    out = np.empty(len(rows))
    for k, row in enumerate(rows):
        cell = row[i].strip()
        try:
            v = float(cell)
        except ValueError:
            v = math.nan
        if not math.isfinite(v):
            what = "empty" if not cell else f"{cell!r} is not a finite number"
            raise ConfigError(path, None, f"column {name!r}, data row {k + 1} (line {lines[k]}): {what}")
        out[k] = v
    return out


def _check_time(path: Path, name: str, t: np.ndarray, lines: list[int], max_gap_factor: float) -> None:
    """Time strictly increasing, no step longer than ``max_gap_factor`` median steps."""
    d = np.diff(t)
    bad = np.flatnonzero(d <= 0)
    if bad.size:
        k = int(bad[0]) + 1  # 0-based index of the offending row
        kind = "repeats the previous row's time" if d[k - 1] == 0 else "is earlier than the previous row's"
        raise ConfigError(
            path,
            None,
            f"column {name!r}, data row {k + 1} (line {lines[k]}): time {t[k]:g} {kind} ({t[k - 1]:g}); "
            "the log must be sorted by time without duplicates",
        )
    med = float(np.median(d))
    gaps = np.flatnonzero(d > max_gap_factor * med)
    if gaps.size:
        k = int(gaps[0]) + 1
        raise ConfigError(
            path,
            None,
            f"column {name!r}, data row {k + 1} (line {lines[k]}): a gap of {d[k - 1]:g} after {t[k - 1]:g}, "
            f"more than {max_gap_factor:g} x the median step {med:g} (split the log at the gap)",
        )
