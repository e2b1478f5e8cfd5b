"""Scenarios of a sweep: grid points x samples, each a complete study (TOML dict).

Scenario ``i`` (0-based) is grid point ``i // samples`` and sample ``i % samples``; its
random draws come from ``numpy.random.default_rng(SeedSequence([seed, i]))`` in the order of
``[vary]``, so a scenario is the same whatever subset, order, worker count or engine runs it.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..settings import read_toml, resolve_named_file
from ..settings.sweep_file import SweepSpec, Vary
from ..settings.sweep_waves import fit_waves


def draw(v: Vary, rng: np.random.Generator) -> Any:
    """One value of a distribution (Python scalars: float, int, or the chosen item)."""
    a = v.args
    if v.kind == "uniform":
        return float(rng.uniform(a[0], a[1]))
    if v.kind == "normal":
        return float(rng.normal(a[0], a[1]))
    if v.kind == "integers":
        return int(rng.integers(a[0], a[1], endpoint=True))
    if v.kind == "choice":
        return a[int(rng.integers(0, len(a)))]
    raise ValueError(v.kind)


def scenario_values(spec: SweepSpec, index: int) -> dict[str, Any]:
    """The varied values of scenario ``index``, keyed exactly as in ``[vary]`` (file order)."""
    if not 0 <= index < spec.n_scenarios:
        raise IndexError(index)
    g, _s = divmod(index, spec.samples)
    point = _grid_point([v.grid for v in spec.grid], g)
    grid_vals = {v.key: val for v, val in zip(spec.grid, point)}
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, index]))
    drawn = {v.key: draw(v, rng) for v in spec.draws}
    return {v.key: grid_vals[v.key] if v.grid is not None else drawn[v.key] for v in spec.vary}


def _grid_point(axes: list[tuple[Any, ...]], g: int) -> tuple[Any, ...]:
    """Point ``g`` of the Cartesian product of ``axes`` in ``itertools.product`` order (the
    last axis fastest), without building the product (a grid of 10^5 points is 10^5 lookups)."""
    point = []
    for axis in reversed(axes):
        g, k = divmod(g, len(axis))
        point.append(axis[k])
    return tuple(reversed(point))


def _absolute(ref: str, kind: str, referrer: str | Path, key: str) -> str:
    return str(resolve_named_file(ref, kind, referrer, key))


def base_document(spec: SweepSpec) -> dict[str, Any]:
    """The base study as a TOML dict with every file reference made absolute (so a case file
    anywhere reads the same files) and only the sweep's controllers."""
    base = Path(spec.base_path)
    doc = read_toml(base)
    doc["model"] = _absolute(doc.get("model", "ocean_rambler"), "models", base, "model")
    plant = doc.get("plant")
    if isinstance(plant, dict) and isinstance(plant.get("model"), str):
        plant["model"] = _absolute(plant["model"], "models", base, "plant.model")
    entries = doc.get("controllers", [])
    if not isinstance(entries, list):
        raise ConfigError(base, "controllers", "expected an array of tables [[controllers]]")
    names = [e.get("name") for e in entries if isinstance(e, dict)]
    if spec.controllers is not None:
        missing = [c for c in spec.controllers if c not in names]
        if missing:
            raise ConfigError(
                spec.path, "controllers", f"{missing[0]!r} is not a controller of the base study {base} ({names})"
            )
        entries = [e for n in spec.controllers for e in entries if e.get("name") == n]
    for i, e in enumerate(entries):
        if isinstance(e.get("config"), str):
            e["config"] = _absolute(e["config"], "controllers", base, f"controllers[{i}].config")
        if isinstance(e.get("model"), str):
            e["model"] = _absolute(e["model"], "models", base, f"controllers[{i}].model")
    doc["controllers"] = entries
    for k, v in spec.fixed:
        set_key(doc, k, v, spec.path)
    if spec.criteria is not None:  # the sweep's criteria replace the base study's
        doc["criteria"] = {k: getattr(spec.criteria, k) for k in spec.criteria.__dataclass_fields__}
    return doc


def set_key(doc: dict[str, Any], key: str, value: Any, spec_path: str | Path) -> None:
    """Write one varied value into a study dict (``plant.scale.<model key>`` keeps the model
    key whole; other keys are table paths; missing tables are created)."""
    for table in ("plant.scale.", "plant.set."):
        if key.startswith(table):
            node = doc.setdefault("plant", {})
            node = node.setdefault(table.split(".")[1], {})
            node[key[len(table) :]] = value
            return
    parts = key.split(".")
    node = doc
    for p in parts[:-1]:
        nxt = node.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise ConfigError(spec_path, f'vary."{key}"', f"{p!r} is not a table of the base study")
        node = nxt
    if key == "setpoint.heading_deg":
        node.pop("schedule", None)  # a varied heading replaces a base schedule
    if key == "plant.model":
        value = _absolute(value, "models", spec_path, f'vary."{key}"')
    node[parts[-1]] = value


def case_document(spec: SweepSpec, base: dict[str, Any], index: int) -> tuple[dict[str, Any], dict[str, Any]]:
    """(study dict of scenario ``index``, its varied values)."""
    vals = scenario_values(spec, index)
    doc = copy.deepcopy(base)
    doc["name"] = f"{spec.name}-{index}"
    for k, v in vals.items():
        set_key(doc, k, v, spec.path)
    fit_waves(doc, spec.swept_waves())  # the base's keys of another kind of sea dropped
    return doc, vals
