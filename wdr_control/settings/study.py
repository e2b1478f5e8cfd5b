"""Study files: the one user-facing input format (TOML), parsed into frozen dataclasses.

This is the only layer that reads files and turns degrees into radians.  A mistake stops
here with one :class:`~wdr_control.errors.ConfigError` naming the file and the key.
See ``studies/default.toml`` for the keys; angles in files are degrees clockwise from north.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..model import GRAVITY, ModelParams
from ..model.sea import SEA_MAX
from .locate import resolve_named_file, shipped_file
from .model_file import load_model_file
from .toml_reader import TableReader, check_name, read_toml

#: Longest run accepted (s): about 116 days.
MAX_DURATION_S = 1e7
#: Smallest plant step accepted (s).
MIN_DT_S = 1e-4
#: Highest regular wave accepted (m): far beyond the taut-umbilical range of the model
#: (docs/model.md); higher seas make the plant diverge.
MAX_WAVE_HEIGHT_M = 1.0
#: Breaking limit of the wave steepness H / length (Stokes/Michell: about 1/7).
MAX_STEEPNESS = 1.0 / 7.0
#: Memory a single run may ask for (bytes).
MAX_RUN_BYTES = 2 * 2**30
#: Largest |heading| or |direction| accepted (deg): ten turns either way (headings are unwrapped).
MAX_ANGLE_DEG = 3600.0
#: Largest compass noise (standard deviation, deg) and gyro noise (deg/s) accepted.
MAX_HEADING_STD_DEG = 90.0
MAX_YAW_RATE_STD_DEG_S = 90.0
#: Largest GPS velocity noise (standard deviation, m/s) accepted.
MAX_GPS_STD_MPS = 10.0
#: Largest random seed accepted (a 64-bit signed integer, as TOML's integers).
MAX_SEED = 2**63 - 1


#: Floats a run keeps per plant step: the augmented state (``plant.compiled_plant.NXA``).
STEP_FLOATS = 18
#: Floats a run keeps per record and controller: the CSV columns (21, the true current's 2, and
#: the controller's logged signals: the NMPC's 11), rounded up.
RECORD_FLOATS = 48


def run_memory_bytes(duration_s: float, dt_s: float, record_dt_s: float, controllers: int = 1) -> float:
    """Memory (bytes) a study's run allocates in proportion to its duration, computed before it
    starts: the augmented trajectory of one controller's run (:data:`STEP_FLOATS` per plant
    step; the controllers run one after the other) and the recorded columns of every
    controller (:data:`RECORD_FLOATS` per record, all kept until the results are written) plus
    one more controller's worth for the copies made while writing and judging them.  What does
    not grow with the duration (the interpreter, the compiled code, the plant's output buffers
    of ``simulation.OUTPUT_CHUNK`` records; about 250 MB) is not counted."""
    steps, records = duration_s / dt_s + 1, duration_s / record_dt_s + 1
    return 8.0 * (STEP_FLOATS * steps + RECORD_FLOATS * records * (max(1, controllers) + 1))


@dataclass(frozen=True)
class Setpoint:
    """Piecewise-constant heading schedule: ``schedule[i] = (t_s, heading_rad)``.

    ``preview_s`` (s, ``[setpoint] preview_s``, default 0 = none) is how far ahead a
    controller may know the schedule (:meth:`known`); it is the same for every controller
    of the study, and the per-step criteria windows start ``preview_s`` before each change
    (:func:`wdr_control.metrics.step_windows`)."""

    target: str  #: "float" or "glider"
    schedule: tuple[tuple[float, float], ...]
    preview_s: float = 0.0

    def at(self, t_s: float) -> float:
        """Heading set point (rad) in force at time ``t_s`` (s)."""
        value = self.schedule[0][1]
        for t0, h in self.schedule:
            if t_s + 1e-9 >= t0:
                value = h
            else:
                break
        return value

    def preview(self, times_s: Sequence[float]) -> np.ndarray:
        """Set points (rad) in force at the times ``times_s`` (s): the schedule itself."""
        return self._at_many(np.asarray(times_s, dtype=float))

    def known(self, t_now_s: float, times_s: Sequence[float]) -> np.ndarray:
        """Set points (rad) at future times (s) as a controller knows them at ``t_now_s``:
        the schedule up to ``t_now_s + preview_s``, held after that."""
        horizon = t_now_s + self.preview_s
        times = np.asarray(times_s, dtype=float)
        return self._at_many(np.where(times > horizon, horizon, times))

    @cached_property
    def _starts_values(self) -> tuple[np.ndarray, np.ndarray]:
        """(running maximum of the start times (s), headings (rad)) of the schedule."""
        t0 = np.maximum.accumulate(np.array([t for t, _ in self.schedule], dtype=float))
        return t0, np.array([h for _, h in self.schedule], dtype=float)

    def _at_many(self, times_s: np.ndarray) -> np.ndarray:
        """:meth:`at` of every entry of ``times_s`` (s) by one ``searchsorted``: the entry in
        force is the last of the leading run of entries that have started (``t_s + 1e-9 >=
        t0``), i.e. the last whose running maximum of start times has (so also for an unsorted
        schedule); when none has, or ``t_s`` is NaN, the first."""
        starts, values = self._starts_values
        x = times_s + 1e-9
        i = np.searchsorted(starts, x, side="right") - 1
        return values[np.where((i < 0) | np.isnan(x), 0, i)]

    def change_times(self) -> list[float]:
        """Times (s) at which the set point changes (the first is the start)."""
        return [t for t, _ in self.schedule]


@dataclass(frozen=True)
class Waves:
    """Regular waves (``spectrum = "regular"``: height_m, length_m) or an irregular sea
    (JONSWAP / Pierson-Moskowitz: height_m = significant height, length_m = peak wave length)."""

    height_m: float
    length_m: float
    direction_rad: float  # direction the waves travel toward, clockwise from north (mean direction)
    spectrum: str = "regular"  # "regular" | "jonswap" | "pierson-moskowitz"
    significant_height_m: float = 0.0
    peak_period_s: float = 0.0
    gamma: float = 3.3  # JONSWAP peak enhancement (1 for Pierson-Moskowitz)
    spreading_rad: float = 0.0  # directional standard deviation of the cos-2s spreading
    components: int = 0
    seed: int = 0


@dataclass(frozen=True)
class Wind:
    speed_mps: float
    direction_rad: float  # direction it blows toward, clockwise from north


@dataclass(frozen=True)
class Current:
    speed_mps: float
    direction_rad: float  # direction it flows toward, clockwise from north
    acts_on: str  # "float" (the paper's surface current) or "both"


@dataclass(frozen=True)
class Initial:
    heading_float_rad: float = 0.0
    heading_glider_rad: float = 0.0
    speed_mps: float = 0.0  # initial surge speed of the CG (default: at rest)


@dataclass(frozen=True)
class Sensors:
    heading_std_rad: float = 0.0
    yaw_rate_std_rads: float = 0.0
    gps_velocity_std_mps: float = 0.0
    seed: int = 1


@dataclass(frozen=True)
class ControllerSpec:
    name: str
    type: str  # key of CONTROLLER_TYPES, or "python"
    settings: dict[str, Any]  # merged settings (controller file, then study overrides)
    source: str  # file the settings come from (for error messages)
    cls: str | None = None  # "module:Class" for type = "python"
    model: ModelParams | None = None  # the entry's own design model (None: the study's ``model``)


@dataclass(frozen=True)
class Criteria:
    """Pass/fail criteria of a closed-loop run (``[criteria]`` of a study or sweep file), the
    same for every controller; judged by :func:`wdr_control.metrics.judge` on the controlled
    heading after the last set-point change.  Defaults are the paper scenario's criteria."""

    settling_time_s: float = 90.0  #: settles into +-2 deg within this time of the last change
    overshoot_deg: float = 3.0  #: overshoot beyond the last set point
    steady_error_deg: float = 0.5  #: |mean error| over the last 100 s
    oscillation_pp_deg: float = 2.0  #: peak-to-peak error over the last 100 s
    max_failure_fraction: float = 0.01  #: solver failures / solves (controllers with a solver)
    lost_control_error_deg: float = 20.0  #: lost control: |error| above this ...
    lost_control_duration_s: float = 60.0  #: ... for longer than this ...
    lost_control_grace_s: float = 120.0  #: ... once this long after a set-point change has passed
    #: rudder activity: total rudder travel over the run's duration (deg/min) ...
    rudder_travel_deg_per_min: float = 60.0
    #: ... and the share of the time the rudder moves at its rate limit (docs/sweep.md "Criteria")
    rate_limited_fraction: float = 0.1

    #: the criteria that give a column each (``lost_control`` is reported separately)
    NAMES = ("settling_time_s", "overshoot_deg", "steady_error_deg", "oscillation_pp_deg", "max_failure_fraction")
    #: the rudder-activity criteria (their columns follow every other column of ``runs.csv``)
    ACTIVITY_NAMES = ("rudder_travel_deg_per_min", "rate_limited_fraction")


def read_criteria(r: TableReader | None) -> Criteria:
    """The ``[criteria]`` table (every key optional; see :class:`Criteria` for the defaults)."""
    if r is None:
        return Criteria()
    d = Criteria()
    c = Criteria(
        settling_time_s=r.number("settling_time_s", d.settling_time_s, positive=True, unit="s"),
        overshoot_deg=r.number("overshoot_deg", d.overshoot_deg, nonnegative=True, unit="deg"),
        steady_error_deg=r.number("steady_error_deg", d.steady_error_deg, nonnegative=True, unit="deg"),
        oscillation_pp_deg=r.number("oscillation_pp_deg", d.oscillation_pp_deg, nonnegative=True, unit="deg"),
        max_failure_fraction=r.number("max_failure_fraction", d.max_failure_fraction, min=0.0, max=1.0),
        lost_control_error_deg=r.number("lost_control_error_deg", d.lost_control_error_deg, positive=True, unit="deg"),
        lost_control_duration_s=r.number("lost_control_duration_s", d.lost_control_duration_s, positive=True, unit="s"),
        lost_control_grace_s=r.number("lost_control_grace_s", d.lost_control_grace_s, nonnegative=True, unit="s"),
        rudder_travel_deg_per_min=r.number(
            "rudder_travel_deg_per_min", d.rudder_travel_deg_per_min, positive=True, unit="deg/min"
        ),
        rate_limited_fraction=r.number("rate_limited_fraction", d.rate_limited_fraction, min=0.0, max=1.0),
    )
    r.finish()
    return c


@dataclass(frozen=True)
class Study:
    name: str
    path: str
    model: ModelParams
    duration_s: float
    dt_s: float
    waves: Waves | None
    current: Current | None
    initial: Initial
    setpoint: Setpoint | None
    controllers: tuple[ControllerSpec, ...]
    sensors: Sensors | None = None
    record_dt_s: float = 0.1
    #: the true vehicle the plant simulates (``[plant]``); ``model`` is the controllers' design model
    plant_model: ModelParams | None = None
    criteria: Criteria = Criteria()
    wind: Wind | None = None
    #: the plant's model variant: ``"resolved"`` (every study file: the wave-resolved plant) or
    #: ``"averaged"`` (the wave-averaged design model as the plant, regular-wave equivalent of the
    #: sea; set in code only, ``dataclasses.replace(study, plant_variant="averaged")``, to compare
    #: the design model with the plant: :mod:`wdr_control.physics_checks`)
    plant_variant: str = "resolved"

    def __post_init__(self):
        if self.plant_model is None:
            object.__setattr__(self, "plant_model", self.model)
        if self.plant_variant not in ("resolved", "averaged"):
            raise ValueError(f"plant_variant must be 'resolved' or 'averaged', got {self.plant_variant!r}")


def controller_settings(data: dict[str, Any]) -> dict[str, Any]:
    """A controller file's settings: the file without its ``[tune]`` table (the search space
    of ``wdr-control tune``, docs/tuning.md), which is not a setting of the controller."""
    if isinstance(data.get("tune"), dict):
        return {k: v for k, v in data.items() if k != "tune"}
    return data


def _controller(entry: Any, index: int, path: Path) -> ControllerSpec:
    prefix = f"controllers[{index}]"
    if not isinstance(entry, dict):
        raise ConfigError(path, prefix, "expected a table [[controllers]]")
    study_keys = dict(entry)
    if "name" not in study_keys:
        raise ConfigError(path, f"{prefix}.name", "missing (each [[controllers]] needs a name)")
    name = check_name(study_keys.pop("name"), path, f"{prefix}.name")
    settings: dict[str, Any] = {}
    source = str(path)
    own_model = None
    model_ref = study_keys.pop("model", None)
    if model_ref is not None:
        if not isinstance(model_ref, str):
            raise ConfigError(path, f"{prefix}.model", "expected a model file name or path")
        own_model = _referred(
            load_model_file, resolve_named_file(model_ref, "models", path, f"{prefix}.model"), path, f"{prefix}.model"
        )
    cfg = study_keys.pop("config", None)
    if cfg is not None:
        if not isinstance(cfg, str):
            raise ConfigError(path, f"{prefix}.config", "expected a controller file name or path")
        cpath = resolve_named_file(cfg, "controllers", path, f"{prefix}.config")
        data = _referred(read_toml, cpath, path, f"{prefix}.config")
        settings.update(controller_settings(data))
        source = str(cpath)
    if study_keys:
        source = source if cfg is None else f"{source} (overridden by {path})"
    settings.update(study_keys)
    ctype = settings.pop("type", None)
    if ctype is None:
        raise ConfigError(
            source,
            f"{prefix}.type" if cfg is None else "type",
            'missing controller type (e.g. "pid", "lqi", "nmpc", "open-loop", "python")',
        )
    if not isinstance(ctype, str) or not ctype:
        raise ConfigError(source, "type", f"expected a controller type name, got {ctype!r}")
    cls = None
    if ctype == "python":
        cls = settings.pop("class", None)
        if not isinstance(cls, str) or ":" not in cls:
            raise ConfigError(source, "class", 'type = "python" needs class = "module:Class"')
    return ControllerSpec(name=name, type=ctype, settings=settings, source=source, cls=cls, model=own_model)


def _referred(load, ref_path: Path, path: Path, key: str):
    """``load(ref_path)``; a problem with the referred file as a whole (not TOML, not UTF-8,
    too large: no key of its own) is reported against the study ``path`` and its ``key`` that
    named it, with the referred file in the message."""
    try:
        return load(ref_path)
    except ConfigError as exc:
        if exc.key is None and exc.path == str(ref_path):
            raise ConfigError(path, key, f"{ref_path}: {exc.message}") from None
        raise


def _plant_model(top: TableReader, path: Path, model_ref: str, model: ModelParams) -> ModelParams:
    """The ``[plant]`` table: the true vehicle (default: the study's model, unchanged)."""
    pr = top.table("plant")
    if pr is None:
        return model
    ref = pr.string("model", model_ref)
    scale = pr.table("scale")
    setv = pr.table("set")
    pr.finish()
    if ref == model_ref and scale is None and setv is None:
        return model
    mpath = resolve_named_file(ref, "models", path, "plant.model")

    def load(p: Path) -> ModelParams:
        return load_model_file(
            p, scale=_flat(scale.data) if scale else None, set=_flat(setv.data) if setv else None, source=path
        )

    return _referred(load, mpath, path, "plant.model")


def _flat(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Dotted keys of a table: quoted ``"a.b" = 1`` and nested ``[plant.scale.a] b = 1`` alike."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            out.update(_flat(v, key))
        else:
            out[key] = v
    return out


def _setpoint(r: TableReader | None) -> Setpoint | None:
    if r is None:
        return None
    target = r.string("target", "float", choices=("float", "glider"))
    if r.has("heading_deg") and r.has("schedule"):
        raise r.error("schedule", "give either heading_deg or schedule, not both")
    if r.has("schedule"):
        sched = r.pairs("schedule", unit=("s", "deg"))
        for t, h in sched:
            if t > MAX_DURATION_S:
                raise r.error("schedule", f"times must be <= {MAX_DURATION_S:g} s, got {t:g}")
            if abs(h) > MAX_ANGLE_DEG:
                raise r.error(
                    "schedule",
                    f"headings must lie in [-{MAX_ANGLE_DEG:g}, {MAX_ANGLE_DEG:g}] deg, got {h:g} at {t:g} s",
                )
        if sched[0][0] > 0:
            sched = [(0.0, sched[0][1])] + sched
    else:
        sched = [(0.0, r.number("heading_deg", required=True, min=-MAX_ANGLE_DEG, max=MAX_ANGLE_DEG, unit="deg"))]
    preview = r.number("preview_s", 0.0, nonnegative=True, max=MAX_DURATION_S, unit="s")
    r.finish()
    return Setpoint(target=target, schedule=tuple((t, math.radians(h)) for t, h in sched), preview_s=preview)


SPECTRA = ("regular", "jonswap", "pierson-moskowitz")


def _waves(wr: TableReader | None) -> Waves | None:
    """The ``[waves]`` table: a regular wave or a spectrum (None for calm water)."""
    if wr is None:
        return None
    spectrum = wr.string("spectrum", "regular", choices=SPECTRA)
    wd = wr.number("direction_deg", 0.0, min=-MAX_ANGLE_DEG, max=MAX_ANGLE_DEG, unit="deg")
    if spectrum == "regular":
        h = wr.number("height_m", required=True, nonnegative=True, max=MAX_WAVE_HEIGHT_M, unit="m")
        lam = wr.number("length_m", required=True, min=1.0, max=500.0, unit="m")
        wr.finish()
        if h / lam > MAX_STEEPNESS:
            raise wr.error(
                "height_m",
                f"wave steepness H/length = {h:g}/{lam:g} = {h / lam:.3f} exceeds the breaking limit "
                f"{MAX_STEEPNESS:.3f} (1/7): no regular wave of that shape exists",
            )
        return Waves(h, lam, math.radians(wd)) if h > 0 else None
    hs = wr.number("significant_height_m", required=True, nonnegative=True, max=MAX_WAVE_HEIGHT_M, unit="m")
    tp = wr.number("peak_period_s", required=True, min=1.0, max=30.0, unit="s")
    gamma = 1.0
    if spectrum == "jonswap":
        gamma = wr.number("gamma", 3.3, min=1.0, max=10.0)
    spread = wr.number("spreading_deg", 0.0, min=0.0, max=80.0, unit="deg")
    n = wr.integer("components", 100, min=1, max=SEA_MAX)
    seed = wr.integer("seed", 1, min=0, max=MAX_SEED)
    wr.finish()
    lam = GRAVITY * tp**2 / (2 * math.pi)
    if hs / lam > MAX_STEEPNESS:
        raise wr.error(
            "significant_height_m",
            f"significant steepness Hs/peak length = {hs:g}/{lam:.2f} = {hs / lam:.3f} exceeds the breaking "
            f"limit {MAX_STEEPNESS:.3f} (1/7)",
        )
    if hs == 0:
        return None
    # fmt: off
    return Waves(hs, lam, math.radians(wd), spectrum=spectrum, significant_height_m=hs, peak_period_s=tp,
                 gamma=gamma, spreading_rad=math.radians(spread), components=n, seed=seed)
    # fmt: on


def load_study(path: str | Path) -> Study:
    """Read and check a study file (see ``studies/default.toml``)."""
    path = Path(path)
    return study_from_data(read_toml(path), path)


def study_from_data(data: dict[str, Any], path: str | Path) -> Study:
    """Check a parsed study (``data``, as read from ``path``: names relative to its folder)."""
    path = Path(path)
    top = TableReader(data, path)
    name = check_name(top.raw("name", path.stem), path, "name")
    model_ref = top.string("model", "ocean_rambler")
    model_path = resolve_named_file(model_ref, "models", path, "model")
    model = _referred(load_model_file, model_path, path, "model")
    plant_model = _plant_model(top, path, model_ref, model)
    duration = top.number("duration_s", required=True, positive=True, max=MAX_DURATION_S, unit="s")
    dt = top.number("dt_s", 0.05, min=MIN_DT_S, max=1.0, unit="s")
    if dt > duration:
        raise top.error("dt_s", f"plant step {dt:g} s is longer than duration_s {duration:g} s")
    record_dt = top.number("record_dt_s", 0.1, positive=True, max=duration, unit="s")
    n_rec = round(record_dt / dt)
    if n_rec < 1 or abs(n_rec * dt - record_dt) > 1e-9 * max(1.0, record_dt):
        raise top.error("record_dt_s", f"{record_dt:g} s must be a whole multiple of the plant step dt_s = {dt:g} s")
    waves = _waves(top.table("waves"))
    wind = None
    wi = top.table("wind")
    if wi is not None:
        ws = wi.number("speed_mps", required=True, nonnegative=True, max=40.0, unit="m/s")
        wdir = wi.number("direction_deg", 0.0, min=-MAX_ANGLE_DEG, max=MAX_ANGLE_DEG, unit="deg")
        wi.finish()
        wind = Wind(ws, math.radians(wdir)) if ws > 0 else None

    current = None
    cr = top.table("current")
    if cr is not None:
        sp = cr.number("speed_mps", required=True, nonnegative=True, max=3.0, unit="m/s")
        cd = cr.number("direction_deg", 0.0, min=-MAX_ANGLE_DEG, max=MAX_ANGLE_DEG, unit="deg")
        on = cr.string("acts_on", "float", choices=("float", "both"))
        cr.finish()
        current = Current(sp, math.radians(cd), on)

    ir = top.table("initial")
    initial = Initial()
    if ir is not None:
        initial = Initial(
            math.radians(ir.number("heading_float_deg", 0.0, min=-MAX_ANGLE_DEG, max=MAX_ANGLE_DEG, unit="deg")),
            math.radians(ir.number("heading_glider_deg", 0.0, min=-MAX_ANGLE_DEG, max=MAX_ANGLE_DEG, unit="deg")),
            ir.number("speed_mps", 0.0, min=-1.0, max=2.0, unit="m/s"),
        )
        ir.finish()

    setpoint = _setpoint(top.table("setpoint"))

    sensors = None
    sr = top.table("sensors")
    if sr is not None:
        sensors = Sensors(
            math.radians(sr.number("heading_std_deg", 0.0, min=0.0, max=MAX_HEADING_STD_DEG, unit="deg")),
            math.radians(sr.number("yaw_rate_std_deg_s", 0.0, min=0.0, max=MAX_YAW_RATE_STD_DEG_S, unit="deg/s")),
            sr.number("gps_velocity_std_mps", 0.0, min=0.0, max=MAX_GPS_STD_MPS, unit="m/s"),
            sr.integer("seed", 1, min=0, max=MAX_SEED),
        )
        sr.finish()

    entries = top.raw("controllers", [])
    if not isinstance(entries, list):
        raise top.error("controllers", "expected an array of tables [[controllers]]")
    specs = tuple(_controller(e, i, path) for i, e in enumerate(entries))
    names = [s.name for s in specs]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise top.error("controllers", f"controller names must be unique, {sorted(dup)[0]!r} repeats")
    criteria = read_criteria(top.table("criteria"))
    top.finish()
    need = run_memory_bytes(duration, dt, record_dt, len(specs))
    if need > MAX_RUN_BYTES:
        raise top.error(
            "duration_s",
            f"a run of {duration:g} s at dt_s = {dt:g} s, recorded every {record_dt:g} s, of {len(specs)} "
            f"controller(s) needs about {need / 2**30:.1f} GiB of memory (limit {MAX_RUN_BYTES / 2**30:.0f} GiB); "
            "shorten it, raise dt_s / record_dt_s, or run fewer controllers",
        )
    # fmt: off
    return Study(
        name=name, path=str(path), model=model, duration_s=duration, dt_s=dt, waves=waves, current=current,
        initial=initial, setpoint=setpoint, controllers=specs, sensors=sensors, record_dt_s=record_dt,
        plant_model=plant_model, criteria=criteria, wind=wind,
    )
    # fmt: on


def refuse_plugins(study: Study, names: Sequence[str] | None = None, context: str = "") -> None:
    """Refuse (``--no-plugins``) a study that names a ``type = "python"`` controller: such an
    entry imports and runs the module it names.  ``names`` limits the check to those
    controllers (a sweep's ``controllers`` subset); raises :class:`ConfigError` naming the
    file and key of the first plug-in, before anything is run or written."""
    for i, spec in enumerate(study.controllers):
        if spec.type != "python" or (names is not None and spec.name not in names):
            continue
        key = "type" if spec.source != study.path else f"controllers[{i}].type"
        raise ConfigError(
            spec.source,
            key,
            f"controller {spec.name!r} is a Python plug-in ({spec.cls}){context}, refused by --no-plugins "
            "(it would import and run that code)",
        )


def default_study_path() -> Path:
    """The shipped default study (the paper's heading-control scenario)."""
    return shipped_file("studies", "default")


def find_study(ref: str | Path | None) -> Path:
    """A study given on the command line: an existing path, or a name looked up in
    ``studies/`` of the working folder, then among the shipped studies; None gives the
    default study."""
    if ref is None:
        return default_study_path()
    p = Path(ref)
    try:
        if p.is_file():
            return p
    except (OSError, ValueError) as exc:  # a name too long, a NUL
        raise ConfigError(p, None, f"cannot be read ({getattr(exc, 'strerror', None) or exc})") from None
    return resolve_named_file(str(ref), "studies", None, None)
