"""Sweep files: a base study, the keys to vary (grids and distributions), samples, seed and
the pass/fail ``[criteria]`` (see ``docs/sweep.md`` and the shipped
``studies/sweeps/robustness.toml``).

Only the file is read and checked here; drawing the scenarios is :mod:`wdr_control.sweep`.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .locate import resolve_named_file, shipped_dir
from .study import MAX_SEED, Criteria, load_study, read_criteria, study_from_data
from .study import refuse_plugins as refuse_in_study
from .sweep_waves import check_sweep_waves, fit_waves, swept_waves
from .toml_reader import MAX_NAME_BYTES, TableReader, check_name, read_toml

#: Longest sweep name (bytes): its scenarios are named ``<name>-<index>``, its seeded variants
#: ``<name>-seed<N>``, and each must stay a valid file name.
MAX_SWEEP_NAME_BYTES = MAX_NAME_BYTES - 40
#: distribution kinds of a ``[vary]`` table entry
DISTRIBUTIONS = ("uniform", "normal", "choice", "integers")
#: the keys a study table cannot do without (one of each tuple), for a table the sweep creates
REQUIRED_WHEN_CREATED = {"wind": ("speed_mps",), "current": ("speed_mps",), "setpoint": ("heading_deg", "schedule")}
#: top-level study keys and tables a sweep may vary
VARIABLE_TOP = (
    "duration_s", "dt_s", "record_dt_s", "waves", "wind", "current", "initial", "setpoint", "sensors", "plant"
)  # fmt: skip


@dataclass(frozen=True)
class Vary:
    """One varied study key: a grid axis (``grid``) or a distribution (``kind``, ``args``)."""

    key: str  #: dotted study key, exactly as written in ``[vary]``
    grid: tuple[Any, ...] | None = None
    kind: str | None = None
    args: tuple[Any, ...] = ()


@dataclass(frozen=True)
class SweepSpec:
    name: str
    path: str
    base_path: str  #: the base study file (resolved)
    controllers: tuple[str, ...] | None  #: subset of the base study's controllers (None: all)
    samples: int
    seed: int
    vary: tuple[Vary, ...]
    fixed: tuple[tuple[str, Any], ...]  #: ``[fixed]``: dotted study keys set in every scenario
    criteria: Criteria | None  #: None: the base study's own ``[criteria]`` (or the defaults)
    raw: dict  #: the parsed file (for the fingerprint)

    def swept_waves(self) -> dict[str, str]:
        """``{waves key: where the sweep sets it}`` for its ``waves.*`` keys (fixed and varied)."""
        keys = [(k, f'fixed."{k}"') for k, _ in self.fixed] + [(v.key, f'vary."{v.key}"') for v in self.vary]
        return swept_waves(keys)

    @property
    def grid(self) -> tuple[Vary, ...]:
        return tuple(v for v in self.vary if v.grid is not None)

    @property
    def draws(self) -> tuple[Vary, ...]:
        return tuple(v for v in self.vary if v.grid is None)

    @property
    def n_grid(self) -> int:
        return math.prod(len(v.grid) for v in self.grid) if self.grid else 1

    @property
    def n_scenarios(self) -> int:
        return self.n_grid * self.samples

    def with_seed(self, seed: int) -> SweepSpec:
        """The same sweep drawn with another seed (a fresh set of scenarios from the same
        distributions), named ``<name>-seed<seed>``."""
        return replace(self, seed=int(seed), name=f"{self.name}-seed{int(seed)}", raw={**self.raw, "seed": int(seed)})

    def fingerprint(self) -> str:
        """Hash of what decides the scenarios and their judgement (for ``--resume``)."""
        keep = {k: v for k, v in self.raw.items() if k != "name"}
        keep["_base"] = Path(self.base_path).read_text()
        return hashlib.sha256(json.dumps(keep, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _number(x) -> bool:
    return not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(float(x))


def _vary(key: str, value: Any, path: Path, table: str = "vary") -> Vary:
    where = f'{table}."{key}"'
    top = key.split(".")[0]
    if top not in VARIABLE_TOP or (top not in ("duration_s", "dt_s", "record_dt_s") and "." not in key):
        raise ConfigError(
            path, where, f"not a study key that can be varied (the first part must be one of {', '.join(VARIABLE_TOP)})"
        )
    if top == "plant" and not (key.startswith("plant.scale.") or key.startswith("plant.set.") or key == "plant.model"):
        raise ConfigError(
            path, where, 'plant keys are "plant.scale.<model key>", "plant.set.<model key>", "plant.model"'
        )
    if isinstance(value, list):
        if not value:
            raise ConfigError(path, where, "a grid axis needs at least one value")
        return Vary(key, grid=tuple(value))
    if not isinstance(value, dict) or len(value) != 1:
        raise ConfigError(
            path,
            where,
            "expected a list (grid axis) or a table with one distribution: "
            "{ uniform = [lo, hi] }, { normal = [mean, std] }, { choice = [...] }, { integers = [lo, hi] }",
        )
    kind, args = next(iter(value.items()))
    if kind not in DISTRIBUTIONS:
        raise ConfigError(path, f"{where}.{kind}", f"unknown distribution (expected one of {', '.join(DISTRIBUTIONS)})")
    if not isinstance(args, list) or not args:
        raise ConfigError(path, f"{where}.{kind}", "expected a non-empty list")
    if kind in ("uniform", "normal", "integers"):
        if len(args) != 2 or not all(_number(a) for a in args):
            raise ConfigError(path, f"{where}.{kind}", "expected two numbers [a, b]")
        if kind == "uniform" and not args[0] <= args[1]:
            raise ConfigError(path, f"{where}.{kind}", f"needs lo <= hi, got {args}")
        if kind == "uniform" and not math.isfinite(float(args[1]) - float(args[0])):
            raise ConfigError(path, f"{where}.{kind}", f"the range hi - lo must be a finite number, got {args}")
        if kind == "normal" and args[1] < 0:
            raise ConfigError(path, f"{where}.{kind}", f"the standard deviation must be >= 0, got {args[1]}")
        if kind == "integers" and (not all(isinstance(a, int) for a in args) or args[0] > args[1]):
            raise ConfigError(path, f"{where}.{kind}", f"expected two integers lo <= hi, got {args}")
        if kind == "integers" and not all(-(2**63) <= a <= MAX_SEED for a in args):
            raise ConfigError(path, f"{where}.{kind}", f"integers must lie in [-2**63, 2**63 - 1] (64-bit), got {args}")
    return Vary(key, kind=kind, args=tuple(args))


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and check a sweep file; raises :class:`ConfigError` naming file and key."""
    path = Path(path)
    data = read_toml(path)
    top = TableReader(data, path)
    name = check_name(top.raw("name", path.stem), path, "name")  # it names the results folder
    if len(name.encode()) > MAX_SWEEP_NAME_BYTES:
        raise top.error(
            "name", f"name is {len(name.encode())} bytes; at most {MAX_SWEEP_NAME_BYTES} (scenarios add '-<index>')"
        )
    base_ref = top.string("base", required=True)
    base_path = resolve_named_file(base_ref, "studies", path, "base")
    ctl = top.raw("controllers")
    controllers = None
    if ctl is not None:
        if not isinstance(ctl, list) or not ctl or not all(isinstance(c, str) for c in ctl):
            raise top.error("controllers", "expected a non-empty list of controller names of the base study")
        if len(set(ctl)) != len(ctl):
            raise top.error("controllers", "controller names repeat")
        controllers = tuple(ctl)
    samples = top.integer("samples", 1, min=1, max=1_000_000)
    seed = top.integer("seed", 1, min=0, max=MAX_SEED)
    fx = top.table("fixed")
    fixed = []
    for k, v in fx.data.items() if fx else ():
        _vary(k, [v], path, "fixed")  # the same key rules as [vary]
        fixed.append((k, v))
    if fx is not None:
        fx.finish(allowed_extra=fx.data.keys())
    vr = top.table("vary")
    vary = tuple(_vary(k, v, path) for k, v in (vr.data.items() if vr else ()))
    if vr is not None:
        vr.finish(allowed_extra=vr.data.keys())
    cr = top.table("criteria")
    criteria = read_criteria(cr) if cr is not None else None
    top.finish()
    if any(k == v.key for k, _ in fixed for v in vary):
        raise top.error("fixed", "a key is both [fixed] and [vary]")
    spec = SweepSpec(name, str(path), str(base_path), controllers, samples, seed, vary, tuple(fixed), criteria, data)
    if spec.n_scenarios > 1_000_000:
        raise ConfigError(path, "samples", f"{spec.n_scenarios} scenarios is more than 1,000,000")
    _check_waves(spec)
    _check_created_tables(spec)
    if fixed:
        _check_fixed(spec)
    return spec


def _check_waves(spec: SweepSpec) -> None:
    """The sweep's ``waves.*`` keys against each other and the base study's ``[waves]``
    (:func:`~wdr_control.settings.sweep_waves.check_sweep_waves`)."""
    spectra = dict(spec.fixed).get("waves.spectrum")
    spectra = None if "waves.spectrum" not in dict(spec.fixed) else [spectra]
    for v in spec.vary:
        if v.key == "waves.spectrum":
            spectra = list(v.grid) if v.grid is not None else list(v.args) if v.kind == "choice" else []
    check_sweep_waves(spec.path, read_toml(Path(spec.base_path)).get("waves"), spec.swept_waves(), spectra)


def _check_created_tables(spec: SweepSpec) -> None:
    """A table the base study lacks and the sweep creates (``"wind.direction_deg"`` on a base
    without ``[wind]``) needs its required keys from the sweep: refused here naming the sweep
    file and the key that creates it, not in every scenario's case file."""
    base = read_toml(Path(spec.base_path))
    keys = [(k, f'fixed."{k}"') for k, _ in spec.fixed] + [(v.key, f'vary."{v.key}"') for v in spec.vary]
    for table, required in REQUIRED_WHEN_CREATED.items():
        mine = [(k.split(".", 1)[1], where) for k, where in keys if k.startswith(table + ".")]
        if not mine or table in base or any(k in required for k, _ in mine):
            continue
        need = " or ".join(f'"{table}.{r}"' for r in required)
        raise ConfigError(
            spec.path,
            mine[0][1],
            f"the base study {spec.base_path} has no [{table}] table: the sweep creates it and must set {need} "
            "in [fixed] or [vary] too",
        )


def _some_value(v: Vary) -> Any:
    """A value a varied key can take: its first grid value or choice, the low end of a uniform
    or integers range, the mean of a normal distribution."""
    return v.grid[0] if v.grid is not None else v.args[0]


def _check_fixed(spec: SweepSpec) -> None:
    """Check the ``[fixed]`` values on the base study, so that a bad one is reported against
    the sweep file's ``fixed."<key>"`` (not as a mistake in every scenario's case file)."""
    path, base = Path(spec.path), Path(spec.base_path)
    doc = read_toml(base)
    # a varied waves key stands in with one of its values: a sea the sweep makes irregular needs
    # its drawn significant_height_m and peak_period_s before the fixed keys after [waves] are read
    stand_ins = [(v.key, _some_value(v), f'vary."{v.key}"') for v in spec.vary if v.key.startswith("waves.")]
    for key, value, where in [*((k, v, f'fixed."{k}"') for k, v in spec.fixed), *stand_ins]:
        table = next((t for t in ("plant.scale.", "plant.set.") if key.startswith(t)), None)
        if table is not None:
            node = doc.setdefault("plant", {})
            if not isinstance(node, dict) or not isinstance(node.setdefault(table.split(".")[1], {}), dict):
                raise ConfigError(path, where, f"{table.rstrip('.')} is not a table of the base study {base}")
            node[table.split(".")[1]][key[len(table) :]] = value
            continue
        parts = key.split(".")
        node = doc
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(path, where, f"{part!r} is not a table of the base study {base}")
        if key == "setpoint.heading_deg":
            node.pop("schedule", None)
        if key == "plant.model" and isinstance(value, str):
            value = str(resolve_named_file(value, "models", path, where))
        node[parts[-1]] = value
    fit_waves(doc, spec.swept_waves())
    try:
        study_from_data(doc, base)
    except ConfigError as exc:
        if exc.path == str(base) and exc.key:
            bare = exc.key.replace('"', "")
            for key, value in spec.fixed:
                if bare == key or bare.startswith(key + "."):
                    raise ConfigError(path, f'fixed."{key}"', f"{value!r}: {exc.message}") from None
            if any(bare == v.key or bare.startswith(v.key + ".") for v in spec.vary):
                return  # a key the scenarios draw (e.g. a required one): each case file is checked
        try:
            load_study(base)
        except ConfigError:
            raise exc from None  # the base study itself is wrong
        raise ConfigError(path, "fixed", f"with these values the base study is refused: {exc}") from None


def refuse_plugins(spec: SweepSpec) -> None:
    """``sweep --no-plugins``: refuse, before any scenario is written or run, a sweep whose
    base study names a ``type = "python"`` controller among those it runs (every case is the
    base study with varied keys, and ``[vary]``/``[fixed]`` cannot name controllers)."""
    refuse_in_study(load_study(spec.base_path), spec.controllers, f" in the base study of sweep {spec.path}")


def find_sweep(ref: str | Path) -> Path:
    """A sweep given on the command line: an existing path, or a name of a sweep in
    ``studies/sweeps/`` of the working folder, then among the shipped ones."""
    p = Path(ref)
    try:
        if p.is_file():
            return p
        if not str(ref).endswith(".toml") and "/" not in str(ref):
            return _named_sweep(str(ref))
    except (OSError, ValueError) as exc:  # a name too long, a NUL
        raise ConfigError(p, None, f"cannot be read ({getattr(exc, 'strerror', None) or exc})") from None
    raise ConfigError(p, None, "file not found")


def _named_sweep(name: str) -> Path:
    for cand in (
        Path.cwd() / "studies" / "sweeps" / f"{name}.toml",
        shipped_dir("studies") / "sweeps" / f"{name}.toml",
    ):
        if cand.is_file():
            return cand.resolve()
    shipped = sorted(p.stem for p in (shipped_dir("studies") / "sweeps").glob("*.toml"))
    raise ConfigError(
        None,
        None,
        f"sweep '{name}' not found (looked for studies/sweeps/{name}.toml in the working folder, then the shipped "
        f"sweeps: {', '.join(shipped) or 'none'}; or give a path to a .toml file)",
    )
