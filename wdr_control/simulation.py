"""Closed-loop simulation of one scenario: the wave-resolved plant
(:class:`~wdr_control.plant.Plant`, RK4 at a fixed step with the rudder actuator), sensors
with optional noise, and a controller sampled every ``period_s``; the recording schema
(:data:`COLUMNS`) is defined here once.

Everything is SI and radians; degrees appear only in the recorded columns (names ending
``_deg``).
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import interrupts
from .controllers.base import ControlContext, Controller
from .controllers.registry import CONTROLLER_TYPES, load_class
from .controllers.sensor_gate import describe as describe_sensor
from .controllers.sensor_gate import failed_channels
from .errors import ConfigError, ControllerError, SimulationError
from .model import IX, OUT_IX, ModelParams, make_env
from .model.sea import plant_size
from .model.wdr import is_irregular, make_sea, sea_input
from .plant import Plant, measure
from .plant.compiled_plant import NX, NXA
from .plant.sensors import draw_noise, noise_scales
from .settings.study import ControllerSpec, Criteria, Study, controller_settings

#: CSV columns (at least these, in this order), recorded every ``record_dt_s``
COLUMNS = (
    "t_s",
    "psi_float_deg",
    "psi_glider_deg",
    "r_float_deg_s",
    "r_glider_deg_s",
    "rudder_deg",
    "setpoint_deg",
    "u_float_mps",
    "u_glider_mps",
    "theta_deg",
    "phi_deg",
    "north_m",
    "east_m",
    "rudder_cmd_deg",
    "float_north_m",
    "float_east_m",
    "heave_float_m",
    "thrust_n",
    "wave_elevation_m",
    "tension_n",
    "rudder_inflow_angle_deg",
)


@dataclass
class SimResult:
    """One controller's run: time series (every record_dt_s) and run statistics."""

    controller: str
    target: str | None
    columns: dict[str, np.ndarray]
    solver: dict | None
    wall_s: float  #: s, wall-clock time of the closed loop (not of the recording)
    messages: list[str] = field(default_factory=list)
    change_times: tuple[float, ...] = ()
    #: samples whose command was not a rudder angle (not a finite number, a bool, or beyond
    #: :func:`command_bound`; the actuator held the previous command)
    faults: int = 0
    #: controller samples in the run
    samples: int = 0
    #: how far ahead (s) the controller used the set-point schedule (0: no preview)
    preview_s: float = 0.0
    #: the study's ``[setpoint] preview_s``: the start of every controller's step windows
    window_preview_s: float = 0.0
    #: warnings about the plant's validity for this study (:func:`plant_warnings`)
    plant_warnings: list[str] = field(default_factory=list)
    #: sensor faults by reason (``{"psi_float not finite": samples}``), from the controller's
    #: :attr:`~wdr_control.controllers.Controller.sensor_gate` (empty: none, or no gate)
    sensor_faults: dict[str, int] = field(default_factory=dict)
    #: samples in which each sensor channel (``psi_float``, ...) was invalid
    sensor_channel_faults: dict[str, int] = field(default_factory=dict)
    #: the study's ``[criteria] max_failure_fraction``: a sensor invalid in a larger share of the
    #: samples fails the run (:func:`~wdr_control.controllers.sensor_gate.failed_channels`)
    max_failure_fraction: float = Criteria.max_failure_fraction
    #: s, CPU time of the closed loop (``time.process_time``; for benchmarks: it changes nothing)
    cpu_s: float = 0.0

    def to_pandas(self):
        """The recorded time series as a ``pandas.DataFrame``: the columns of the run's CSV, in
        its order and with its names (units in the names: ``t_s``, ``psi_float_deg``, ...; angles
        in degrees), one row every ``record_dt_s``; ``attrs`` holds ``controller`` and ``target``.

        Needs pandas, the optional extra ``pip install 'wdr-control[pandas]'``.

        Raises
        ------
        ImportError
            When pandas is not installed (the message names the extra).
        """
        try:
            import pandas as pd
        except ImportError as exc:
            raise ImportError(
                "SimResult.to_pandas() needs pandas, an optional extra: pip install 'wdr-control[pandas]' "
                "(or pip install pandas)"
            ) from exc
        df = pd.DataFrame({name: np.asarray(v, float) for name, v in self.columns.items()})
        df.attrs.update(controller=self.controller, target=self.target)
        return df


def initial_state(study: Study) -> np.ndarray:
    """Model state at t = 0 (Eq. 1 order): at rest unless ``[initial]`` says otherwise."""
    x0 = np.zeros(12)
    x0[IX["psi_F"]] = study.initial.heading_float_rad
    x0[IX["psi_G"]] = study.initial.heading_glider_rad
    x0[IX["u"]] = study.initial.speed_mps
    return x0


def study_envs(study: Study, design: ModelParams | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(true environment of the plant, nominal environment without current as the
    controllers' design model ``design`` (default: the study's ``model``) sees it: waves,
    their Stokes drift and the wind, which a float's anemometer measures)."""
    return (
        make_env(study.plant_model, study.waves, study.current, study.wind),
        make_env(design or study.model, study.waves, None, study.wind),
    )


def study_plant(study: Study) -> Plant:
    """The wave-resolved plant of a study: the regular-wave plant, or the irregular-sea plant
    (compiled for :func:`~wdr_control.model.sea.plant_size` components, zero-padded) with its
    sea input set.  A study whose ``plant_variant`` is ``"averaged"`` runs on the wave-averaged
    model instead (an irregular sea enters as its equivalent regular wave of ``make_env``)."""
    if study.plant_variant == "averaged":
        return Plant.get(study.plant_model, "averaged", study.dt_s)
    if not is_irregular(study.waves):
        return Plant.get(study.plant_model, "resolved", study.dt_s)
    n = plant_size(study.waves.components)
    plant = Plant.get(study.plant_model, "resolved", study.dt_s, n)
    plant.set_sea(sea_input(study.waves, n))
    return plant


#: Largest omega * dt_s (rad) of a wave component that the RK4 plant step resolves: RK4's phase
#: error is about (omega dt)^5 / 120 per step, 3e-3 rad per wave period at 0.5 rad.
MAX_OMEGA_DT_RAD = 0.5


def plant_warnings(study: Study) -> list[str]:
    """One-line warnings when the study's sea is outside what the plant step resolves: a wave
    component faster than :data:`MAX_OMEGA_DT_RAD` per ``dt_s``."""
    if study.waves is None:
        return []
    _, omega, *_ = make_sea(study.waves)
    w_max = float(np.max(omega)) if len(omega) else 0.0
    if w_max * study.dt_s <= MAX_OMEGA_DT_RAD:
        return []
    return [
        f"dt_s = {study.dt_s:g} s does not resolve the sea's shortest waves (period {2 * math.pi / w_max:.2f} s, "
        f"omega * dt_s = {w_max * study.dt_s:.2f} rad > {MAX_OMEGA_DT_RAD:g}): use dt_s <= "
        f"{MAX_OMEGA_DT_RAD / w_max:.3f} s (docs/model.md, numerical scheme)"
    ]


def make_controller(spec: ControllerSpec, study: Study, allow_plugins: bool = True) -> Controller:
    """Build the controller of a study entry.

    A ``type = "python"`` entry imports and runs the named module, like an ``import``: the
    study file's folder and the working folder are importable for it.

    Parameters
    ----------
    spec : ControllerSpec
        The entry (type, merged settings, source file).
    study : Study
        The study it runs in (plant step, set point).  The controller is designed on the
        entry's own ``model`` if it names one, else on the study's ``model`` -- never on the
        ``[plant]`` vehicle it will steer.
    allow_plugins : bool
        False refuses ``type = "python"`` entries (``--no-plugins``): a study file from
        someone else then cannot run code.

    Returns
    -------
    Controller

    Raises
    ------
    ConfigError
        Naming the settings file and key of a bad setting, type or class.
    """
    design = spec.model or study.model
    env_true, env_nom = study_envs(study, design)
    ctx = ControlContext(
        params=design,
        dt_s=study.dt_s,
        duration_s=study.duration_s,
        env_nominal=env_nom,
        env_true=env_true,
        x0=initial_state(study),
        setpoint=study.setpoint,
        sensors=study.sensors,
        source=spec.source,
    )
    if spec.type == "python":
        if not allow_plugins:
            raise ConfigError(
                spec.source,
                "type",
                f"controller {spec.name!r} is a Python plug-in ({spec.cls}), refused by --no-plugins",
            )
        try:
            cls = _import_plugin(spec.cls, Path(study.path).resolve().parent)
        except (ImportError, AttributeError, ValueError) as exc:
            raise ConfigError(spec.source, "class", f"cannot import {spec.cls!r} ({exc})") from None
        if not (isinstance(cls, type) and issubclass(cls, Controller)):
            raise ConfigError(
                spec.source, "class", f"{spec.cls!r} is not a wdr_control.controllers.Controller subclass"
            )
    elif spec.type in CONTROLLER_TYPES:
        cls = load_class(CONTROLLER_TYPES[spec.type])
    else:
        raise ConfigError(
            spec.source,
            "type",
            f"unknown controller type {spec.type!r} (expected one of {', '.join(sorted(CONTROLLER_TYPES))}, python)",
        )
    ctl = cls(spec.name, dict(controller_settings(spec.settings)), ctx)
    if ctl.target is not None and study.setpoint is None:
        raise ConfigError(
            study.path, "setpoint", f"controller {spec.name!r} is closed-loop and needs a [setpoint] table"
        )
    period = float(ctl.period_s)
    if not (0 < period <= study.duration_s):
        raise ConfigError(
            spec.source,
            "period_s",
            f"controller period {period:g} s must be > 0 and at most the study's duration_s = {study.duration_s:g} s",
        )
    n = round(period / study.dt_s)
    if n < 1 or abs(n * study.dt_s - period) > 1e-9 * max(1.0, period):
        raise ConfigError(
            spec.source,
            "period_s",
            f"controller period {period:g} s must be a whole multiple of the plant step dt_s = {study.dt_s:g} s",
        )
    return ctl


def simulate(
    study: Study,
    spec: ControllerSpec | Controller,
    progress: Callable[[float], None] | None = None,
    xa0: np.ndarray | None = None,
) -> SimResult:
    """Run one controller of a study on the wave-resolved plant from t = 0 to ``duration_s``.

    Parameters
    ----------
    study : Study
        The scenario (true vehicle ``plant_model``, waves, current, initial state, set point,
        sensors; SI/rad).
    spec : ControllerSpec or Controller
        A ``[[controllers]]`` entry of the study, or a controller built for it.
    progress : callable, optional
        Called with the fraction done (0..1) about every 5 %.
    xa0 : array, optional
        The plant's augmented initial state (NXA, SI/rad; a replay's logged state); default:
        the study's ``[initial]``, at rest with the rudder at 0.

    Returns
    -------
    SimResult
        Time series every ``record_dt_s`` (:data:`COLUMNS` plus the controller's logs; angles
        in degrees), solver statistics, wall time (s) and messages.

    Raises
    ------
    SimulationError
        When the state diverges.
    ControllerError
        When the controller raises (one line naming it, the time and the exception;
        ``KeyboardInterrupt`` propagates as it is).
    """
    ctl = spec if isinstance(spec, Controller) else make_controller(spec, study)
    dt = study.dt_s
    plant = study_plant(study)
    env_true, _ = study_envs(study)
    n = max(1, round(ctl.period_s / dt))
    n_blocks = int(math.ceil(study.duration_s / (n * dt) - 1e-9))
    rng = np.random.default_rng(study.sensors.seed if study.sensors else 0)
    sens = study.sensors
    # the same numbers as six draws per sample, scaled by the standard deviations
    noise = noise_scales(sens) * draw_noise(sens, rng, n_blocks)

    traj = np.empty((NXA, n_blocks * n + 1))
    sub = block_steps(n)  # plant steps per compiled call; n // sub calls per controller sample
    plant_loop = plant.stepper(sub, env_true)
    xa = plant_loop.xa  # advanced in place by plant_loop.advance
    xa[:] = plant.initial(initial_state(study)) if xa0 is None else xa0
    traj[:, 0] = xa
    y = np.asarray(plant.outputs_at(xa, env_true)).ravel()
    cmds = np.empty(n_blocks)
    logs: dict[str, np.ndarray] = {}
    _guarded(study, ctl, 0.0, ctl.reset)
    gate = getattr(ctl, "sensor_gate", None)
    if gate is not None:  # this run's counts only, whatever the controller's reset did
        gate.reset()
    faults, last_cmd, bound = 0, 0.0, command_bound(study.plant_model.rudder_max)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    next_report = 0.05
    for k in range(n_blocks):
        t = k * n * dt
        meas = measure(t, xa, y, env_true, sens, offsets=noise[k])
        cmd = _finite_command(_guarded(study, ctl, t, ctl.step, meas, study.setpoint), bound)
        if cmd is None:  # a fault: the actuator holds the last valid command
            faults += 1
            cmd = last_cmd
        last_cmd = cmd
        cmds[k] = cmd
        for key, val in _guarded(study, ctl, t, ctl.log).items():
            arr = logs.get(key)
            if arr is None:
                arr = logs[key] = np.full(n_blocks, np.nan)
            arr[k] = val
        interrupts.check()  # a Ctrl-C that compiled code turned into a failed evaluation
        for j in range(k * n, (k + 1) * n, sub):
            plant_loop.advance(cmd)
            traj[:, 1 + j : 1 + j + sub] = plant_loop.traj
        y = plant_loop.y  # read by the next sample's measure, before the next advance
        if not all(map(math.isfinite, xa.tolist())):
            raise SimulationError(
                f"{study.path}: the simulation left the model's range of validity (the state became "
                f"non-finite) at t = {t:.1f} s with controller {ctl.name!r}; check the sea state ([waves]) "
                "and the current against docs/model.md"
            )
        if progress is not None and (k + 1) / n_blocks >= next_report and k + 1 < n_blocks:
            progress((k + 1) / n_blocks)
            next_report += 0.05
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    if progress is not None and next_report <= 1.0 + 1e-9:
        progress(1.0)
    cols = _record(study, plant, traj, env_true, cmds, n, logs)
    sched = study.setpoint.change_times() if study.setpoint else []
    sensor = dict(gate.faults) if gate is not None else {}
    channels = dict(gate.channel_faults) if gate is not None else {}
    limit = float(study.criteria.max_failure_fraction)
    return SimResult(
        controller=ctl.name,
        target=ctl.target,
        columns=cols,
        solver=_guarded(study, ctl, study.duration_s, ctl.stats),
        wall_s=wall,
        messages=list(_guarded(study, ctl, study.duration_s, ctl.messages))
        + _fault_messages(ctl.name, faults, n_blocks, bound)
        + _sensor_messages(ctl.name, sensor, channels, n_blocks, limit),
        change_times=tuple(sched),
        faults=faults,
        samples=n_blocks,
        preview_s=float(getattr(ctl, "preview_s", 0.0) or 0.0),
        window_preview_s=study.setpoint.preview_s if study.setpoint else 0.0,
        plant_warnings=plant_warnings(study),
        sensor_faults=sensor,
        sensor_channel_faults=channels,
        max_failure_fraction=limit,
        cpu_s=cpu,
    )


def _import_plugin(spec: str, study_dir: Path) -> type:
    """Import ``module:Class`` with the study's folder and the working folder importable."""
    extra = [str(study_dir), os.getcwd()]
    added = [p for p in extra if p not in sys.path]
    sys.path[:0] = added
    try:
        return load_class(spec)
    finally:
        for p in added:
            if p in sys.path:
                sys.path.remove(p)


def _guarded(study: Study, ctl: Controller, t: float, method: Callable, *args):
    """Call a method of the controller; an exception it raises becomes one
    :class:`~wdr_control.errors.ControllerError` naming the controller, the time and the
    exception.  ``KeyboardInterrupt`` (and a Ctrl-C that compiled code turned into an error)
    propagates as an interrupt; the toolkit's own errors that the command line reports in one
    line (a bad setting, a diverged plant) propagate as they are."""
    try:
        return method(*args)
    except (ConfigError, SimulationError):
        raise
    except Exception as exc:
        interrupts.check()  # raises KeyboardInterrupt if this error came from a Ctrl-C
        what = " ".join(str(exc).split())
        if len(what) > 300:
            what = what[:297] + "..."
        raise ControllerError(
            f"{study.path}: controller {ctl.name!r} raised {type(exc).__name__} in {method.__name__}() "
            f"at t = {t:.1f} s: {what or '(no message)'}"
        ) from exc


def command_bound(rudder_max: float) -> float:
    """The largest ``|command|`` (rad) that is a rudder angle at all: ten times the rudder's
    limit, at least a full turn (2 pi).  The actuator clips a command beyond the limit; one
    beyond this bound (``1e300``, degrees sent as radians) is a fault, not a clipped value."""
    return max(10.0 * float(rudder_max), 2.0 * math.pi)


def _finite_command(value, bound: float = math.inf) -> float | None:
    """The controller's command as a float, or None when it is not a rudder angle: not a
    number, a bool (``True`` is not 1 rad), not finite, or ``|value| > bound`` (rad)."""
    if isinstance(value, (bool, np.bool_)):
        return None
    try:
        cmd = float(value)
    except (TypeError, ValueError):
        return None
    return cmd if math.isfinite(cmd) and abs(cmd) <= bound else None


def _fault_messages(name: str, faults: int, samples: int, bound: float = math.inf) -> list[str]:
    if not faults:
        return []
    return [
        f"{name}: {faults} of {samples} commands were not finite numbers within +-{bound:.3g} rad (not a "
        "number, a bool, non-finite or beyond any rudder angle); the actuator held the previous command "
        "each time (a controller fault)"
    ]


def _sensor_messages(name: str, faults: dict[str, int], channels: dict[str, int], samples: int, limit: float):
    if not faults:
        return []
    reasons = "; ".join(f"{n} x {why}" for why, n in sorted(faults.items(), key=lambda kv: -kv[1]))
    out = [
        f"{name}: {sum(channels.values())} sensor faults in {samples} samples ({reasons}); the controller "
        "used each sensor's last valid sample and did not update its filter or integrator from the bad ones"
    ]
    for c in failed_channels(channels, samples, limit):
        out.append(
            f"{name}: the {describe_sensor(c)} was invalid in {channels[c]} of {samples} samples "
            f"({100 * channels[c] / samples:.1f} %), more than max_failure_fraction = {limit:g}: the run failed"
        )
    return out


#: Recorded samples per call of the plant's mapped outputs.  Every call broadcasts the sea input
#: (6 floats per wave component) to each of its columns, so a call over a whole run held about
#: 5 kB per record of a 100-component sea (1 GB at 3600 s); in calls of this many columns the
#: buffers stay at a few MB whatever the duration.
OUTPUT_CHUNK = 1024


#: The most plant steps one compiled call makes (:func:`block_steps`).
BLOCK_MAX_STEPS = 10


def block_steps(n: int) -> int:
    """Plant steps per compiled call for a controller sample of ``n`` steps: the largest
    divisor of ``n`` up to :data:`BLOCK_MAX_STEPS`.  Controllers at 0.5 s and at 1 s (10 and 20
    steps of 0.05 s) then share one compiled block: an irregular sea's block takes minutes to
    compile, once per size.  The steps are the same RK4 steps in the same order, so the
    trajectory is the same whatever the block size."""
    return max(d for d in range(1, min(n, BLOCK_MAX_STEPS) + 1) if n % d == 0)


def outputs_in_chunks(plant: Plant, traj: np.ndarray, idx: np.ndarray, env: np.ndarray) -> np.ndarray:
    """The plant's outputs (OUTPUT_NAMES x len(idx)) at the columns ``idx`` of ``traj``
    (augmented states, NXA x steps), evaluated in calls of at most :data:`OUTPUT_CHUNK`
    columns.  Each column is evaluated on its own by the same compiled code, so the values are
    those of one call over all columns, bit for bit; the last call is padded with its last
    column, so one buffer size serves every run longer than a chunk."""
    m = len(idx)
    width = min(m, OUTPUT_CHUNK)
    out = None
    for a in range(0, m, width):
        cols = idx[a : a + width]
        if len(cols) < width:
            cols = np.concatenate([cols, np.full(width - len(cols), cols[-1])])
        y = plant.outputs_over(traj[:, cols], env)
        if out is None:
            out = np.empty((y.shape[0], m))
        b = min(a + width, m)
        out[:, a:b] = y[:, : b - a]
    return out


def _record(study, plant, traj, env, cmds, n, logs) -> dict[str, np.ndarray]:
    """Sample the run every record_dt_s into the named columns."""
    dt = study.dt_s
    step = max(1, round(study.record_dt_s / dt))
    idx = np.arange(0, traj.shape[1], step)
    # the time stamps are i * dt of plant step i (the plant's own clock, a running sum of dt,
    # drifts by round-off: 149.99999999999986 would carry the next set point)
    t_all = idx * dt
    keep = t_all <= study.duration_s + 1e-9
    idx, t = idx[keep], t_all[keep]
    Y = outputs_in_chunks(plant, traj, idx, env)

    def g(name):
        return Y[OUT_IX[name]]

    deg = np.degrees
    blk = np.minimum((idx - 1).clip(0) // n, len(cmds) - 1)
    sp = study.setpoint
    cols = {
        "t_s": t,
        "psi_float_deg": deg(g("psi_F")),
        "psi_glider_deg": deg(g("psi_G")),
        "r_float_deg_s": deg(g("r_F")),
        "r_glider_deg_s": deg(g("r_G")),
        "rudder_deg": deg(traj[NX, idx]),
        "setpoint_deg": deg(sp.preview(t)) if sp else np.full(len(t), np.nan),
        "u_float_mps": g("u_F"),
        "u_glider_mps": g("u_G"),
        "theta_deg": deg(g("theta")),
        "phi_deg": deg(g("phi")),
        "north_m": g("north"),
        "east_m": g("east"),
        "rudder_cmd_deg": deg(cmds[blk]),
        "float_north_m": g("float_north"),
        "float_east_m": g("float_east"),
        "heave_float_m": g("zeta_F"),
        "thrust_n": g("thrust"),
        "wave_elevation_m": g("wave_elevation"),
        "tension_n": g("tension"),
        "rudder_inflow_angle_deg": deg(g("rudder_inflow_angle")),
    }
    if study.current is not None:
        c = study.current
        cols["current_north_true_mps"] = np.full(len(t), c.speed_mps * math.cos(c.direction_rad))
        cols["current_east_true_mps"] = np.full(len(t), c.speed_mps * math.sin(c.direction_rad))
    for key, arr in logs.items():
        cols[key] = arr[blk]
    return cols
