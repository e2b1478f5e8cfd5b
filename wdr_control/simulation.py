"""Closed-loop simulation: the wave-resolved plant integrated at a fixed step (RK4 over the
compiled CasADi model), the rudder actuator (angle and rate limits), sensors with optional
noise, and a controller sampled every ``period_s``.

Per controller sample there is one call into compiled code that advances the plant by
``period_s / dt_s`` steps (``mapaccum`` over the C-compiled RK4 step), so there is no
Python work per plant step.  Everything is SI and radians; degrees appear only in the
recorded columns (names ending ``_deg``).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

from .compiled import compile_function
from .config import ControllerSpec, Study
from .controllers import CONTROLLER_TYPES, load_class
from .controllers.base import ControlContext, Controller, Measurement
from .model import IX, OUTPUT_NAMES, build_model, make_env
from .model.params import ModelParams
from .tomlcheck import ConfigError

_Y = {n: i for i, n in enumerate(OUTPUT_NAMES)}

#: CSV columns (at least these, in this order), recorded every ``record_dt_s``
COLUMNS = ("t_s", "psi_float_deg", "psi_glider_deg", "r_float_deg_s", "r_glider_deg_s", "rudder_deg",
           "setpoint_deg", "u_float_mps", "u_glider_mps", "theta_deg", "phi_deg", "north_m", "east_m",
           "rudder_cmd_deg", "float_north_m", "float_east_m", "heave_float_m", "thrust_n")


@dataclass
class SimResult:
    """One controller's run: time series (every record_dt_s) and run statistics."""
    controller: str
    target: str | None
    columns: dict[str, np.ndarray]
    solver: dict | None
    wall_s: float
    messages: list[str] = field(default_factory=list)
    change_times: tuple[float, ...] = ()

    @property
    def t(self) -> np.ndarray:
        return self.columns["t_s"]


class Plant:
    """Compiled plant functions for one (model, variant, dt), built once and reused."""
    _cache: dict = {}

    def __init__(self, P: ModelParams, variant: str, dt: float):
        self.P, self.variant, self.dt = P, variant, dt
        self.model = build_model(P, variant)
        self._step_sx = self.model.plant_step(dt)
        self.outputs = compile_function(self.model.output_fn)
        self._blocks: dict[int, _Buffered] = {}
        self._maps: dict[int, _Buffered] = {}

    @classmethod
    def get(cls, P: ModelParams, variant: str, dt: float) -> "Plant":
        key = (P, variant, round(dt, 12))
        if key not in cls._cache:
            cls._cache[key] = Plant(P, variant, dt)
        return cls._cache[key]

    def block(self, n: int) -> ca.Function:
        """xa, cmd, env -> (trajectory 14 x n, outputs at the end): n plant steps."""
        if n not in self._blocks:
            xa = ca.MX.sym("xa", 14)
            cmd = ca.MX.sym("cmd")
            env = ca.MX.sym("env", self.model.env.numel())
            X = self._step_sx.mapaccum("acc", n)(xa, cmd, env)
            y = self.model.output_fn(X[:12, -1], X[12, -1], X[13, -1], env)
            fn = ca.Function(f"wdr_block{n}", [xa, cmd, env], [X, y])
            self._blocks[n] = _Buffered(compile_function(fn))
        return self._blocks[n]

    def outputs_over(self, traj: np.ndarray, env: np.ndarray) -> np.ndarray:
        """Outputs (OUTPUT_NAMES x N) along a trajectory of augmented states (14 x N)."""
        n = traj.shape[1]
        if n not in self._maps:
            self._maps[n] = _Buffered(self.outputs.map(n))
        return self._maps[n](traj[:12], traj[12], traj[13], env)[0].copy()


class _Buffered:
    """Call a compiled Function through CasADi's buffer interface: inputs and outputs live
    in preallocated column-major numpy arrays (no per-call conversions)."""

    def __init__(self, fn: ca.Function):
        self.fn = fn
        buf, self._call = fn.buffer()
        self._buf = buf
        self._in = [np.zeros(fn.size_in(i), order="F") for i in range(fn.n_in())]
        self._flat_out = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        self.out = [f.reshape(fn.size_out(i), order="F") for i, f in enumerate(self._flat_out)]
        self._flat_in = [a.reshape(-1, order="F") for a in self._in]
        for i, a in enumerate(self._flat_in):
            buf.set_arg(i, memoryview(a))
        for i, a in enumerate(self._flat_out):
            buf.set_res(i, memoryview(a))

    def __call__(self, *args):
        for dst, a in zip(self._in, args):
            a = np.asarray(a, float)
            if a.size == dst.size:
                dst[...] = a.reshape(dst.shape, order="F")
            else:                                  # broadcast a column over mapped columns
                dst[...] = a.reshape(-1, 1)
        self._call()
        return self.out


def initial_state(study: Study) -> np.ndarray:
    """Model state at t = 0 (Eq. 1 order): at rest unless ``[initial]`` says otherwise."""
    x0 = np.zeros(12)
    x0[IX["psi_F"]] = study.initial.heading_float_rad
    x0[IX["psi_G"]] = study.initial.heading_glider_rad
    x0[IX["u"]] = study.initial.speed_mps
    return x0


def study_envs(study: Study) -> tuple[np.ndarray, np.ndarray]:
    """(true environment, nominal environment without current)."""
    P = study.model
    return make_env(P, study.waves, study.current), make_env(P, study.waves, None)


def make_controller(spec: ControllerSpec, study: Study) -> Controller:
    """Instantiate the controller of a study entry; settings errors raise ConfigError."""
    env_true, env_nom = study_envs(study)
    ctx = ControlContext(params=study.model, dt_s=study.dt_s, duration_s=study.duration_s,
                         env_nominal=env_nom, env_true=env_true, x0=initial_state(study),
                         setpoint=study.setpoint, sensors=study.sensors, source=spec.source)
    if spec.type == "python":
        try:
            cls = load_class(spec.cls)
        except (ImportError, AttributeError, ValueError) as exc:
            raise ConfigError(spec.source, "class", f"cannot import {spec.cls!r} ({exc})") from None
        if not (isinstance(cls, type) and issubclass(cls, Controller)):
            raise ConfigError(spec.source, "class", f"{spec.cls!r} is not a wdr_control.controllers.Controller subclass")
    else:
        cls = load_class(CONTROLLER_TYPES[spec.type])
    ctl = cls(spec.name, dict(spec.settings), ctx)
    if ctl.target is not None and study.setpoint is None:
        raise ConfigError(study.path, "setpoint", f"controller {spec.name!r} is closed-loop and needs a [setpoint] table")
    period = float(ctl.period_s)
    n = round(period / study.dt_s)
    if n < 1 or abs(n * study.dt_s - period) > 1e-9 * max(1.0, period):
        raise ConfigError(spec.source, "period_s", f"controller period {period:g} s must be a whole multiple "
                                                   f"of the plant step dt_s = {study.dt_s:g} s")
    return ctl


def simulate(study: Study, spec: ControllerSpec | Controller,
             progress: Callable[[float], None] | None = None) -> SimResult:
    """Run one controller of a study on the wave-resolved plant from t = 0 to duration_s."""
    ctl = spec if isinstance(spec, Controller) else make_controller(spec, study)
    P, dt = study.model, study.dt_s
    plant = Plant.get(P, "resolved", dt)
    env_true, _ = study_envs(study)
    n = max(1, round(ctl.period_s / dt))
    block = plant.block(n)
    n_blocks = int(math.ceil(study.duration_s / (n * dt) - 1e-9))
    rng = np.random.default_rng(study.sensors.seed if study.sensors else 0)
    sens = study.sensors

    traj = np.empty((14, n_blocks * n + 1))
    xa = np.concatenate([initial_state(study), [0.0, 0.0]])
    traj[:, 0] = xa
    y = np.asarray(plant.outputs(xa[:12], xa[12], xa[13], env_true)).ravel()
    cmds = np.empty(n_blocks)
    logs: dict[str, np.ndarray] = {}
    ctl.reset()
    wall0 = time.perf_counter()
    next_report = 0.05
    for k in range(n_blocks):
        t = k * n * dt
        meas = _measure(t, xa, y, env_true, sens, rng)
        cmd = float(ctl.step(meas, study.setpoint))
        if not math.isfinite(cmd):
            cmd = 0.0
        cmds[k] = cmd
        for key, val in ctl.log().items():
            arr = logs.get(key)
            if arr is None:
                arr = logs[key] = np.full(n_blocks, np.nan)
            arr[k] = val
        X, yv = block(xa, cmd, env_true)
        yv = yv.ravel()
        traj[:, 1 + k * n:1 + (k + 1) * n] = X
        xa = X[:, -1].copy()
        y = yv.copy()
        if not np.all(np.isfinite(xa)):
            raise FloatingPointError(f"simulation diverged at t = {t:.1f} s with controller {ctl.name!r}")
        if progress is not None and (k + 1) / n_blocks >= next_report and k + 1 < n_blocks:
            progress((k + 1) / n_blocks)
            next_report += 0.05
    wall = time.perf_counter() - wall0
    if progress is not None and next_report <= 1.0 + 1e-9:
        progress(1.0)
    cols = _record(study, plant, traj, env_true, cmds, n, logs)
    sched = study.setpoint.change_times() if study.setpoint else []
    return SimResult(controller=ctl.name, target=ctl.target, columns=cols, solver=ctl.stats(),
                     wall_s=wall, messages=list(ctl.messages()), change_times=tuple(sched))


def _measure(t, xa, y, env, sens, rng) -> Measurement:
    hs = sens.heading_std_rad if sens else 0.0
    rs = sens.yaw_rate_std_rads if sens else 0.0
    vs = sens.gps_velocity_std_mps if sens else 0.0
    noise = rng.standard_normal(6) if sens else np.zeros(6)
    return Measurement(t_s=t, psi_float=y[_Y["psi_F"]] + hs * noise[0], psi_glider=y[_Y["psi_G"]] + hs * noise[1],
                       r_float=y[_Y["r_F"]] + rs * noise[2], r_glider=y[_Y["r_G"]] + rs * noise[3],
                       float_vn=y[_Y["float_vn"]] + vs * noise[4], float_ve=y[_Y["float_ve"]] + vs * noise[5],
                       rudder=float(xa[12]), x_true=xa[:12].copy(), env=env)


def _record(study, plant, traj, env, cmds, n, logs) -> dict[str, np.ndarray]:
    """Sample the run every record_dt_s into the named columns."""
    dt = study.dt_s
    step = max(1, round(study.record_dt_s / dt))
    idx = np.arange(0, traj.shape[1], step)
    idx = idx[traj[13, idx] <= study.duration_s + 1e-9]
    tr = traj[:, idx]
    Y = plant.outputs_over(tr, env)
    g = lambda name: Y[_Y[name]]
    deg = np.degrees
    t = tr[13]
    blk = np.minimum((np.arange(traj.shape[1])[idx] - 1).clip(0) // n, len(cmds) - 1)
    sp = study.setpoint
    cols = {
        "t_s": t,
        "psi_float_deg": deg(g("psi_F")), "psi_glider_deg": deg(g("psi_G")),
        "r_float_deg_s": deg(g("r_F")), "r_glider_deg_s": deg(g("r_G")),
        "rudder_deg": deg(tr[12]),
        "setpoint_deg": deg(sp.preview(t)) if sp else np.full(len(t), np.nan),
        "u_float_mps": g("u_F"), "u_glider_mps": g("u_G"),
        "theta_deg": deg(g("theta")), "phi_deg": deg(g("phi")),
        "north_m": g("north"), "east_m": g("east"),
        "rudder_cmd_deg": deg(cmds[blk]),
        "float_north_m": g("float_north"), "float_east_m": g("float_east"),
        "heave_float_m": g("zeta_F"), "thrust_n": g("thrust"),
    }
    if study.current is not None:
        c = study.current
        cols["current_north_true_mps"] = np.full(len(t), c.speed_mps * math.cos(c.direction_rad))
        cols["current_east_true_mps"] = np.full(len(t), c.speed_mps * math.sin(c.direction_rad))
    for key, arr in logs.items():
        cols[key] = arr[blk]
    return cols
