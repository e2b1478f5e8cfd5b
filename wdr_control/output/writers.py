"""Result writers: CSV time series and JSON (NaN/inf become null)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def write_csv(path: Path, columns: dict[str, np.ndarray]) -> None:
    """One column per signal, a header row of the names (units in the names); values with
    17 significant digits, so every float reads back exactly."""
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], float) for n in names])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")


def write_json(path: Path, obj) -> None:
    """Indented JSON; numpy scalars and arrays are converted, NaN is not allowed (use clean_nan)."""
    path.write_text(json.dumps(obj, indent=2, allow_nan=False, default=_default) + "\n")


def _default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


def clean_nan(obj):
    """Replace NaN/inf by None so that JSON stays valid."""
    if isinstance(obj, dict):
        return {k: clean_nan(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean_nan(v) for v in obj]
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj
