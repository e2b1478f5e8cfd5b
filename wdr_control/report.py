"""Writing a study's results: one CSV per controller, metrics.json, PNG plots.

Results are written to a temporary folder beside the target and moved into place at the
end, so a failed run never leaves a half-written results folder behind.
"""
from __future__ import annotations

import json
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np


@contextmanager
def staged_dir(out: Path):
    """Yield a temporary folder; on success replace ``out`` with it, on error remove it."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if out.exists():
        shutil.rmtree(out)
    tmp.rename(out)


def write_csv(path: Path, columns: dict[str, np.ndarray]) -> None:
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], float) for n in names])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.6g")


def write_json(path: Path, obj) -> None:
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


def format_table(metrics: dict) -> str:
    """Side-by-side metrics table of all controllers (float and glider headings)."""
    rows = [("controller", "target", "body", "IAE deg s", "settle s", "overshoot deg", "steady err deg",
             "osc p-p deg", "max |rudder| deg", "solve med/p95 ms", "wall s")]
    f = lambda v, p=1: "-" if v is None else f"{v:.{p}f}"
    for name, m in metrics["controllers"].items():
        for body in ("float", "glider"):
            h = m.get(body)
            s = m.get("solver")
            rows.append((name if body == "float" else "", (m["target"] or "open loop") if body == "float" else "",
                         body,
                         f(h and h["iae_deg_s"], 0), f(h and h["settling_time_s"]), f(h and h["overshoot_deg"], 2),
                         f(h and h["steady_error_deg"], 2), f(h and h["oscillation_pp_deg"], 2),
                         f(m["rudder"]["max_abs_deg"]) if body == "float" else "",
                         (f"{s['median_ms']:.1f}/{s['p95_ms']:.1f}" if s else "-") if body == "float" else "",
                         f(m["wall_s"], 2) if body == "float" else ""))
    widths = [max(len(str(r[i])) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(r, widths)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
