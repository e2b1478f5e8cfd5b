"""The multiple-shooting pieces of the identification: a log resampled on the RK4 grid
(:class:`ShootingData`) and the CasADi function of one shooting interval of the wave-averaged
model with the fitted parameters as symbols (:func:`interval_function`).

The wave-averaged model (``build_model(P, "averaged")``, the NMPC's design model) is the one
fitted: smooth and cheap, and the model the controllers are designed on.  Its horizontal
position does not feed back, so the shooting state is the reduced state (REDUCED_NAMES, 10).
One interval: ``m`` classical RK4 steps of ``h`` s with the rudder linear between the grid
points (logged angle + the fitted zero offset), the measured outputs at the start of every
step.  Inputs: node state (10), relative parameters ``z``, current ``c = [north, east]``
(m/s, flowing toward), rudder at the grid points and midpoints (2m+1, rad), environment
(ENV_NAMES, its current entries replaced by ``c``).  SI units and radians throughout.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import ConfigError
from ..model import ENV_IX, ENV_NAMES, FULL_FROM_REDUCED, OUT_IX, REDUCED_NAMES, build_model
from ..model.params import ModelParams, runtime_values, with_runtime
from ..settings.log_file import TrialLog
from .keys import OFFSET_KEY, THRUST_KEY, FitParam

NR = len(REDUCED_NAMES)
#: measured channel -> (log channel, model output row); the speed channels are the float's
CHANNELS = {
    "psi_float": ("psi_float", OUT_IX["psi_F"]),
    "psi_glider": ("psi_glider", OUT_IX["psi_G"]),
    "r_float": ("r_float", OUT_IX["r_F"]),
    "r_glider": ("r_glider", OUT_IX["r_G"]),
    "u_float": ("u_float", OUT_IX["u_F"]),
    "float_v_north": ("float_v_north", OUT_IX["float_vn"]),
    "float_v_east": ("float_v_east", OUT_IX["float_ve"]),
}


@dataclass
class ShootingData:
    """One log on the shooting grid: ``t`` (s from the log's start, every ``h``), the rudder at
    the grid points and midpoints, the measured channels at the grid points; ``n_int``
    intervals of ``m`` steps (the log's tail shorter than one interval is not used)."""

    path: str
    h: float
    m: int
    n_int: int
    t: np.ndarray
    rudder: np.ndarray  # 2 * n_int * m + 1 values: t_0, t_0 + h/2, t_1, ...
    channels: tuple[str, ...]
    y: np.ndarray  # (n_int * m, len(channels))
    #: the logged initial state's values (psi_F, psi_G, r_F, r_G, u) where logged
    log: TrialLog

    def interval_rudder(self, k: int) -> np.ndarray:
        """The 2m+1 rudder values of interval k."""
        return self.rudder[2 * k * self.m : 2 * (k + 1) * self.m + 1]

    def node_times(self) -> np.ndarray:
        return self.t[:: self.m][: self.n_int]


def resample(log: TrialLog, h: float, interval_s: float) -> ShootingData:
    """The log on a grid of ``h`` s in intervals of ``interval_s`` (rounded to whole steps).

    Raises
    ------
    ConfigError
        A log shorter than one interval.
    """
    m = max(1, round(interval_s / h))
    t_log = log.t - log.t[0]
    steps = int(math.floor(t_log[-1] / h + 1e-9))
    n_int = steps // m
    if n_int < 1:
        raise ConfigError(
            log.path, None, f"the log lasts {t_log[-1]:g} s, shorter than one shooting interval ({m * h:g} s)"
        )
    n = n_int * m
    t = np.arange(n) * h
    tr = np.arange(2 * n + 1) * (h / 2)
    rudder = np.interp(tr, t_log, log.rudder)
    channels = tuple(c for c, (src, _) in CHANNELS.items() if c == "psi_float" or log.get(src) is not None)
    y = np.column_stack(
        [np.interp(t, t_log, log.psi_float if c == "psi_float" else log.get(CHANNELS[c][0])) for c in channels]
    )
    return ShootingData(log.path, h, m, n_int, t, rudder, channels, y, log)


def fitted_params(P: ModelParams, params: list[FitParam], z) -> tuple[ModelParams, object]:
    """``P`` with the fitted parameters ``value = nominal + scale z`` (numbers or symbols);
    returns (vehicle, rudder zero offset rad)."""
    theta = [float(v) for v in runtime_values(P)]
    theta_s: list = list(theta)
    offset: object = 0.0
    k_thrust: object = None
    for i, p in enumerate(params):
        v = p.nominal + p.scale * z[i]
        if p.key == OFFSET_KEY:
            offset = v
        elif p.key == THRUST_KEY:
            k_thrust = v
        else:
            theta_s[p.index] = v
    Q = with_runtime(P, theta_s)
    if k_thrust is not None:
        Q = dataclasses.replace(Q, thrust_table=tuple(tuple(k_thrust * t for t in row) for row in P.thrust_table))
    return Q, offset


def _min_current(c):
    """Keep |c| away from 0 so that (speed, direction) stays differentiable."""
    return ca.vertcat(ca.if_else(ca.fabs(c[0]) + ca.fabs(c[1]) < 1e-7, 1e-7, c[0]), c[1])


def interval_function(
    P: ModelParams, params: list[FitParam], channels: tuple[str, ...], m: int, h: float
) -> tuple[ca.Function, ca.Function]:
    """(``F``, ``F0``): ``F(x, z, c, d, env) -> (x_end, y, J)``: one shooting interval (module docstring);
    ``y`` the channels at the start of each of the ``m`` steps (m x n_ch, flattened by rows
    of time), ``J`` the Jacobian of ``[x_end; y]`` with respect to ``[x; z; c]``.  The same
    without ``J`` is ``F0`` (the line search needs no Jacobian)."""
    x = ca.SX.sym("x", NR)
    z = ca.SX.sym("z", len(params))
    c = ca.SX.sym("c", 2)
    d = ca.SX.sym("d", 2 * m + 1)
    e = ca.SX.sym("env", len(ENV_NAMES))
    Q, offset = fitted_params(P, params, [z[i] for i in range(len(params))])
    M = build_model.__wrapped__(Q, "averaged")  # symbolic coefficients: not memoised
    cs = _min_current(c)
    runtime = {"current_speed_mps": ca.sqrt(cs[0] ** 2 + cs[1] ** 2), "current_dir_rad": ca.atan2(cs[1], cs[0])}
    env = ca.vertcat(*[runtime.get(n, e[ENV_IX[n]]) for n in ENV_NAMES])
    # the model's expressions hold the symbols z: wrap them with z as an input
    fm = ca.Function("ident_xdot", [M.x, M.delta, M.t, M.env, z], [M.xdot, M.outputs])
    xs, ds = ca.SX.sym("xs", NR), ca.SX.sym("ds")
    full = ca.SX.zeros(12)
    for i, j in enumerate(FULL_FROM_REDUCED):
        full[j] = xs[i]
    xdot, yfull = fm(full, ds + offset, 0.0, env, z)
    f = ca.Function("ident_f", [xs, ds, z, e, c], [ca.vertcat(*[xdot[j] for j in FULL_FROM_REDUCED])])
    rows = [CHANNELS[ch][1] for ch in channels]
    g = ca.Function("ident_y", [xs, ds, z, e, c], [ca.vertcat(*[yfull[r] for r in rows])])
    xk, ys = x, []
    for i in range(m):
        d0, dm, d1 = d[2 * i], d[2 * i + 1], d[2 * i + 2]
        ys.append(g(xk, d0, z, e, c))
        k1 = f(xk, d0, z, e, c)
        k2 = f(xk + h / 2 * k1, dm, z, e, c)
        k3 = f(xk + h / 2 * k2, dm, z, e, c)
        k4 = f(xk + h * k3, d1, z, e, c)
        xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    y = ca.vertcat(*ys)
    out = ca.vertcat(xk, y)
    J = ca.jacobian(out, ca.vertcat(x, z, c))
    names = ["x", "z", "c", "d", "env"]
    F = ca.Function("ident_interval", [x, z, c, d, e], [xk, y, J], names, ["x_end", "y", "J"])
    F0 = ca.Function("ident_interval_values", [x, z, c, d, e], [xk, y], names, ["x_end", "y"])
    return F, F0
