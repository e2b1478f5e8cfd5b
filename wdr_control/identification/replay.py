"""Replay a logged run on a study's plant: the logged rudder drives the wave-resolved model
(the study's ``[plant]`` vehicle, sea and current) from the logged initial state, and the
predicted headings and speed are compared with the logged ones over the run and per window.

The rudder enters as the actuator's *command*, through the model file's angle and rate limits
(:func:`~wdr_control.plant.rudder_after_step`), one command per plant step:

* ``hold`` (default): over each logged interval ``(t_i-1, t_i]`` the command is the angle
  logged at ``t_i``, so the actuator moves from the angle logged at ``t_i-1`` toward it at
  its rate limit and stops there.  This is exactly the toolkit's own actuator whenever the
  controller's command changes only at logged times (a controller period that is a multiple
  of ``record_dt_s``): its own run CSVs replay to round-off.
* ``linear``: the command at the end of each plant step is the logged angle interpolated
  linearly there (a logged path within the rate limit passes the actuator unchanged).

The run is one simulation (:func:`~wdr_control.simulation.simulate`, the closed loop's own
code path with a controller that plays the log back): no state is reset from the log after
the start, so a heading error that the model accumulates shows in the later windows.
Everything is SI and radians inside; the tables and the JSON give degrees (names ``_deg``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..controllers.base import ControlContext, Controller
from ..errors import ConfigError
from ..model import IX
from ..output.folders import staged_dir
from ..output.replay_plots import FORMATS, plot_replay
from ..output.writers import clean_nan, write_csv, write_json
from ..plant.compiled_plant import NX
from ..settings.log_file import TrialLog
from ..settings.study import Study
from ..simulation import initial_state, simulate, study_envs, study_plant

RUDDER_MODES = ("hold", "linear")
#: default length (s) of the windows of the error table
WINDOW_S = 60.0


class LoggedRudder(Controller):
    """Plays a logged rudder back as the actuator's command, one command per plant step
    (``period_s = dt_s``); it uses no measurement (open loop)."""

    target = None

    def __init__(self, t_s: np.ndarray, rudder_rad: np.ndarray, mode: str, context: ControlContext):
        super().__init__("replay", {}, context)
        self.period_s = context.dt_s
        self._t, self._d, self._mode, self._dt = np.asarray(t_s), np.asarray(rudder_rad), mode, context.dt_s

    def step(self, meas, setpoint) -> float:
        t_end = meas.t_s + self._dt  # the command acts over the step that ends here
        if self._mode == "linear":
            return float(np.interp(t_end, self._t, self._d))
        i = int(np.searchsorted(self._t, t_end - 1e-6 * self._dt, side="left"))
        return float(self._d[min(i, len(self._d) - 1)])


@dataclass
class ReplayResult:
    """Logged and predicted signals at the log's times ``t`` (s from the log's start; SI/rad),
    the errors over the run and per window, and what the replay assumed."""

    log_path: str
    study: str
    rudder_mode: str
    window_s: float
    t: np.ndarray
    rudder: np.ndarray
    logged: dict[str, np.ndarray]
    predicted: dict[str, np.ndarray]
    #: how the speed was compared (``u_float``, ``gps_velocity``, ``gps_position``) or None
    speed_kind: str | None
    initial: dict[str, float]
    warnings: list[str] = field(default_factory=list)

    @property
    def signals(self) -> tuple[str, ...]:
        """The compared signals: ``psi_float``, then ``psi_glider`` and ``speed`` when logged."""
        return tuple(self.logged)

    def error(self, name: str) -> np.ndarray:
        """Predicted minus logged (SI/rad) at the log's times."""
        return self.predicted[name] - self.logged[name]

    def windows(self) -> list[tuple[float, float, np.ndarray]]:
        """(start, end, row mask) of each window of ``window_s`` from the log's start; a last
        shorter window is kept when it holds at least 2 samples."""
        out = []
        n = max(1, int(math.ceil(self.t[-1] / self.window_s - 1e-9)))
        for k in range(n):
            a, b = k * self.window_s, min((k + 1) * self.window_s, float(self.t[-1]))
            mask = (self.t >= a - 1e-9) & ((self.t < b - 1e-9) if k < n - 1 else (self.t <= b + 1e-9))
            if mask.sum() >= 2:
                out.append((a, b, mask))
        return out

    def _stats(self, mask: np.ndarray) -> dict[str, float]:
        row: dict[str, float] = {}
        for name in self.signals:
            e = self.error(name)[mask]
            scale, unit = (1.0, "mps") if name == "speed" else (180.0 / math.pi, "deg")
            row[f"{name}_rms_{unit}"] = float(np.sqrt(np.mean(e**2))) * scale
            row[f"{name}_max_{unit}"] = float(np.max(np.abs(e))) * scale
        return row

    def overall(self) -> dict[str, float]:
        """RMS and largest absolute error of each signal over the whole run (deg, m/s)."""
        return self._stats(np.ones(len(self.t), bool))

    def window_table(self) -> dict[str, np.ndarray]:
        """One row per window: start, end (s), samples, RMS and largest error of each signal."""
        rows = [
            {"t_start_s": a, "t_end_s": b, "samples": float(m.sum()), **self._stats(m)} for a, b, m in self.windows()
        ]
        return {k: np.array([r[k] for r in rows]) for k in rows[0]}

    def series(self) -> dict[str, np.ndarray]:
        """The time series at the log's times, in the units of the toolkit's CSVs (deg, m/s)."""
        cols = {"t_s": self.t, "rudder_deg": np.degrees(self.rudder)}
        for name in self.signals:
            conv, unit = (np.asarray, "mps") if name == "speed" else (np.degrees, "deg")
            cols[f"{name}_logged_{unit}"] = conv(self.logged[name])
            cols[f"{name}_predicted_{unit}"] = conv(self.predicted[name])
        return cols

    def summary(self) -> dict:
        """What ``replay.json`` holds."""
        table = self.window_table()
        return {
            "log": self.log_path,
            "study": self.study,
            "rudder_mode": self.rudder_mode,
            "duration_s": float(self.t[-1]),
            "samples": len(self.t),
            "signals": list(self.signals),
            "speed_compared": self.speed_kind,
            "initial": self.initial,
            "window_s": self.window_s,
            "overall": self.overall(),
            "windows": [{k: float(v[i]) for k, v in table.items()} for i in range(len(table["t_start_s"]))],
            "warnings": self.warnings,
        }


def initial_from_log(log: TrialLog, study: Study) -> tuple[np.ndarray, dict[str, float]]:
    """The model state (12, SI/rad) at the log's first row: headings and yaw rates logged (a
    glider heading not logged: the float's; yaw rates not logged: 0), the CG's surge speed
    from the logged float surge speed, else the GPS velocity along the float heading, else the
    study's ``[initial] speed_mps``; the position logged (CG, else the float's GPS), else 0.
    Returns the state and where each value came from."""
    x0 = initial_state(study)
    src: dict[str, str] = {}

    def first(name):
        v = log.get(name)
        return None if v is None else float(v[0])

    def put(state, value, how):
        x0[IX[state]] = value
        src[state] = how

    put("psi_F", log.psi_float[0], "log")
    g = first("psi_glider")
    put("psi_G", log.psi_float[0] if g is None else g, "log: float heading" if g is None else "log")
    for state, ch in (("r_F", "r_float"), ("r_G", "r_glider")):
        v = first(ch)
        put(state, 0.0 if v is None else v, "0 (not logged)" if v is None else "log")
    u, vn, ve = first("u_float"), first("float_v_north"), first("float_v_east")
    if u is not None:
        put("u", u, "log: float surge speed")
    elif vn is not None and ve is not None:
        psi = log.psi_float[0]
        put("u", vn * math.cos(psi) + ve * math.sin(psi), "log: GPS velocity along the float heading")
    else:
        put("u", study.initial.speed_mps, "study [initial] speed_mps")
    for state, ch, alt in (("xi", "north", "float_north"), ("eta", "east", "float_east")):
        v = first(ch) if log.get(ch) is not None else first(alt)
        put(state, 0.0 if v is None else v, "0 (not logged)" if v is None else "log")
    return x0, src


def replay(
    log: TrialLog,
    study: Study,
    rudder: str = "hold",
    window_s: float = WINDOW_S,
    progress: Callable[[float], None] | None = None,
) -> ReplayResult:
    """Drive the study's plant with the log's rudder from the log's initial state.

    Parameters
    ----------
    log : TrialLog
        The logged run (:func:`~wdr_control.settings.log_file.read_log`).
    study : Study
        The plant (``[plant]`` vehicle, ``dt_s``), sea (``[waves]``, ``[wind]``) and current;
        its controllers, set point and sensors are not used.
    rudder : {"hold", "linear"}
        How the logged rudder becomes the actuator's command (module docstring).
    window_s : float
        Length (s) of the windows of the error table.
    progress : callable, optional
        Called with the fraction done (0..1).

    Returns
    -------
    ReplayResult

    Raises
    ------
    ConfigError
        A bad ``rudder`` or ``window_s``, or a log shorter than one plant step.
    SimulationError
        When the replayed state diverges.
    """
    if rudder not in RUDDER_MODES:
        raise ConfigError(None, "--rudder", f"{rudder!r}: expected one of {', '.join(RUDDER_MODES)}")
    if not (math.isfinite(window_s) and window_s > 0):
        raise ConfigError(None, "--window-s", f"{window_s:g}: expected a window length > 0 s")
    t = log.t - log.t[0]
    dt = study.dt_s
    if t[-1] < dt:
        raise ConfigError(log.path, None, f"the log lasts {t[-1]:g} s, less than the study's plant step {dt:g} s")
    duration = dt * math.ceil(t[-1] / dt - 1e-9)
    run = dataclasses.replace(study, duration_s=duration, record_dt_s=dt, setpoint=None, controllers=(), sensors=None)
    x0, src = initial_from_log(log, run)
    P = run.plant_model
    warnings = []
    over = int(np.sum(np.abs(log.rudder) > P.rudder_max + 1e-9))
    if over:
        warnings.append(
            f"the logged rudder exceeds the model's limit of +-{math.degrees(P.rudder_max):g} deg in {over} rows; "
            "the actuator clips it"
        )
    plant = study_plant(run)
    xa0 = plant.initial(x0)
    xa0[NX] = float(np.clip(log.rudder[0], -P.rudder_max, P.rudder_max))
    env_true, env_nom = study_envs(run)
    ctx = ControlContext(params=run.model, dt_s=dt, duration_s=duration, env_nominal=env_nom, env_true=env_true,
                         x0=x0, setpoint=None, source=log.path)  # fmt: skip
    res = simulate(run, LoggedRudder(t, log.rudder, rudder, ctx), progress=progress, xa0=xa0)
    cols = res.columns
    ts = cols["t_s"]

    def at_log(name):
        return np.interp(t, ts, cols[name])

    logged = {"psi_float": log.psi_float}
    predicted = {"psi_float": np.radians(at_log("psi_float_deg"))}
    if log.get("psi_glider") is not None:
        logged["psi_glider"] = log.get("psi_glider")
        predicted["psi_glider"] = np.radians(at_log("psi_glider_deg"))
    speed_kind, speeds = _speeds(log, t, ts, cols)
    if speeds is not None:
        logged["speed"], predicted["speed"] = speeds
    initial = {f"{k}": float(x0[IX[k]]) for k in src}
    return ReplayResult(
        log_path=log.path,
        study=study.name,
        rudder_mode=rudder,
        window_s=float(window_s),
        t=t,
        rudder=log.rudder,
        logged=logged,
        predicted=predicted,
        speed_kind=speed_kind,
        initial={**{f"{k}_si": v for k, v in initial.items()}, **{f"{k}_from": s for k, s in src.items()}},
        warnings=warnings + list(res.plant_warnings),
    )


def _speeds(log: TrialLog, t: np.ndarray, ts: np.ndarray, cols: dict) -> tuple[str | None, tuple | None]:
    """(kind, (logged, predicted)) of the compared speed (m/s) at the log's times: the float's
    surge speed if logged, else its speed over ground from the GPS velocity, else from the GPS
    positions (both differentiated at the log's times)."""
    if log.get("u_float") is not None:
        return "u_float", (log.get("u_float"), np.interp(t, ts, cols["u_float_mps"]))
    vn, ve = log.get("float_v_north"), log.get("float_v_east")
    if vn is not None and ve is not None:
        pn, pe = np.gradient(cols["float_north_m"], ts), np.gradient(cols["float_east_m"], ts)
        return "gps_velocity", (np.hypot(vn, ve), np.interp(t, ts, np.hypot(pn, pe)))
    n, e = log.get("float_north"), log.get("float_east")
    if n is not None and e is not None:
        pn, pe = np.interp(t, ts, cols["float_north_m"]), np.interp(t, ts, cols["float_east_m"])
        return "gps_position", (_speed_along(n, e, t), _speed_along(pn, pe, t))
    return None, None


def _speed_along(north: np.ndarray, east: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Speed (m/s) along a track of positions (m) at times ``t`` (s), by central differences."""
    return np.hypot(np.gradient(north, t), np.gradient(east, t))


def write_replay(result: ReplayResult, out: Path, plots: bool = True, fmt: str = "png") -> list[str]:
    """Write a replay's results folder (staged: nothing half-written): ``replay.json``
    (:meth:`ReplayResult.summary`), ``replay.csv`` (one row per window), ``replay_series.csv``
    (logged and predicted at the log's times) and the figure ``replay.<fmt>``.  Returns the
    file names written."""
    if fmt not in FORMATS:
        raise ConfigError(None, "--format", f"{fmt!r}: expected one of {', '.join(FORMATS)}")
    with staged_dir(out) as tmp:
        write_json(tmp / "replay.json", clean_nan(result.summary()))
        write_csv(tmp / "replay.csv", result.window_table())
        write_csv(tmp / "replay_series.csv", result.series())
        if plots:
            plot_replay(result.series(), tmp, f"replay of {Path(result.log_path).name} on {result.study}", fmt)
        names = sorted(p.name for p in tmp.iterdir())
    return names
