"""The search space a controller file declares: its ``[tune]`` table.

Each entry names a top-level setting of the same file and the range ``wdr-control tune`` may
search, in the setting's own unit (the unit is in the key's name, e.g. ``integrator_band_deg``)::

    [tune]
    q_heading = { min = 0.1, max = 10.0, log = true }   # searched on a log scale
    integrator_band_deg = { min = 5.0, max = 90.0 }      # linear (log = false is the default)

Rules (a mistake is a :class:`~wdr_control.errors.ConfigError` naming the file and the key):
the setting must be written in the file with a number (its value is the starting point, the
first trial); ``min < max``, both finite; ``log = true`` needs ``min > 0``; an integer setting
is searched over integers.  The controller reader ignores the table (it is not a setting).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..settings import read_toml

#: the keys of one ``[tune]`` entry
ENTRY_KEYS = ("min", "max", "log")


@dataclass(frozen=True)
class TuneParam:
    """One tunable setting: its key, range (the setting's unit), scale and type."""

    key: str
    low: float
    high: float
    log: bool = False
    integer: bool = False

    def contains(self, value: float) -> bool:
        return self.low <= value <= self.high


@dataclass(frozen=True)
class TuneSpace:
    """A controller file, its settings and its tunable parameters (file order)."""

    path: Path
    settings: dict[str, Any]  #: the file's settings without ``[tune]``
    params: tuple[TuneParam, ...]

    def start(self) -> dict[str, float]:
        """The file's own values of the tunable keys (the first trial when all lie in range)."""
        return {p.key: self.settings[p.key] for p in self.params}


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(float(x))


def read_tune_space(path: str | Path) -> TuneSpace:
    """Read a controller file and check its ``[tune]`` table.

    Raises
    ------
    ConfigError
        No ``[tune]`` table, or an entry that breaks a rule of the module docstring.
    """
    path = Path(path)
    data = read_toml(path)
    table = data.get("tune")
    if table is None:
        example = "q_heading = { min = 0.1, max = 10, log = true }"
        raise ConfigError(path, "tune", f"no [tune] table: list the settings to tune, e.g. {example}")
    if not isinstance(table, dict) or not table:
        raise ConfigError(path, "tune", "expected a table of settings, each { min = ..., max = ..., log = false }")
    settings = {k: v for k, v in data.items() if k != "tune"}
    params = tuple(_param(key, entry, settings, path) for key, entry in table.items())
    return TuneSpace(path, settings, params)


def _check_bounds(entry: dict, path: Path, where: str) -> None:
    for bound in ("min", "max"):
        if bound not in entry:
            raise ConfigError(path, f"{where}.{bound}", "missing")
        if not _number(entry[bound]):
            raise ConfigError(path, f"{where}.{bound}", f"expected a finite number, got {entry[bound]!r}")


def _param(key: str, entry: Any, settings: dict[str, Any], path: Path) -> TuneParam:
    where = f"tune.{key}"
    if not isinstance(entry, dict):
        raise ConfigError(path, where, "expected a table { min = ..., max = ..., log = false }")
    extra = sorted(set(entry) - set(ENTRY_KEYS))
    if extra:
        raise ConfigError(path, f"{where}.{extra[0]}", f"unknown key (expected {', '.join(ENTRY_KEYS)})")
    if key not in settings:
        raise ConfigError(path, where, f"the file sets no {key!r}: write it with its starting value to tune it")
    value = settings[key]
    if not _number(value):
        raise ConfigError(path, where, f"{key} = {value!r} is not a number, it cannot be tuned")
    _check_bounds(entry, path, where)
    low, high = float(entry["min"]), float(entry["max"])
    if not low < high:
        raise ConfigError(path, where, f"needs min < max, got min = {entry['min']}, max = {entry['max']}")
    log = entry.get("log", False)
    if not isinstance(log, bool):
        raise ConfigError(path, f"{where}.log", f"expected true or false, got {log!r}")
    if log and low <= 0:
        raise ConfigError(path, f"{where}.min", f"log = true needs min > 0, got {entry['min']}")
    integer = isinstance(value, int)
    if integer and not (float(low).is_integer() and float(high).is_integer()):
        raise ConfigError(path, where, f"{key} is an integer setting: min and max must be integers")
    return TuneParam(key, low, high, log, integer)
