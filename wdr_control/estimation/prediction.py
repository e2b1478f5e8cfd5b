"""The prediction model: the wave-averaged WDR equations (``build_model(P, "averaged")``),
reduced to the heading-relevant states, with the current given as a (north, east) vector.

In the averaged variant the horizontal position (xi, eta) does not feed back into the
dynamics, so it is dropped: reduced state (SI, rad)::

    xr = [phi, theta, psi_F, psi_G, u, v, p, q, r_F, r_G]        (see REDUCED_NAMES)

Disturbance inputs of the estimator and the NMPC (not physics: constant unknowns that make
the averaged model agree with the vehicle in steady state, docs/nmpc.md):

* the current (m/s, flowing toward) ``c = [c_north, c_east]``;
* yaw-acceleration biases ``b = [b_F, b_G]`` (rad/s^2) added to ``r_F_dot`` and ``r_G_dot``:
  any unmodelled yaw moment on the float and on the glider (current on the glider, wrong
  drag, rudder lift or inertia, a rudder offset, wave-induced yaw) divided by the yaw
  inertia the model has;
* a rudder-effectiveness error ``k`` (dimensionless): the model sees ``(1 + k) delta``
  (a rudder lift slope, or a glider yaw response to the rudder, unlike the model's).  The
  callers scale the rudder (``gain = 1 + k`` of :meth:`PredictionModel.step_actuator`, the
  NMPC's shooting interval), so the model's functions keep the rudder angle as their input;
* a float yaw-response error ``j`` (dimensionless): ``r_F_dot`` is ``(1 + j)`` times the
  model's (a float yaw inertia, with its added inertia, unlike the model's), applied by the
  same callers (``float_yaw_gain = 1 + j``).

The current's model
environment vector is rebuilt from it (speed = |c|, direction = atan2(c_east, c_north)).
The rest of the environment (waves, mean thrust: ``env``, ENV_NAMES) is a runtime input of
every function too, so compiled predictions serve every sea state (its current entries are
ignored); it defaults to the ``env_nominal`` the model was made with.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..model import ENV_IX, ENV_NAMES, FULL_FROM_REDUCED, MEAS_NAMES, OUT_IX, REDUCED_NAMES, RIX, build_model
from ..numerics.rk4 import rk4
from ..plant.actuator import rudder_after_step

__all__ = ["PredictionModel", "reduce_state", "REDUCED_NAMES", "RIX", "MEAS_NAMES"]
_FULL_FROM_REDUCED = list(FULL_FROM_REDUCED)
_Y_IDX = [OUT_IX[n] for n in MEAS_NAMES]


def reduce_state(x_full) -> np.ndarray:
    """Full model state (12, STATE_NAMES) -> reduced state (10, REDUCED_NAMES)."""
    return np.asarray(x_full, dtype=float).ravel()[_FULL_FROM_REDUCED]


def _min_current(c):
    """Keep |c| away from 0 so that the (speed, direction) rebuild stays differentiable."""
    return ca.vertcat(ca.if_else(ca.fabs(c[0]) + ca.fabs(c[1]) < 1e-7, 1e-7, c[0]), c[1])


class PredictionModel:
    """The averaged WDR model as reduced-state CasADi Functions.

    Parameters
    ----------
    params : ModelParams
    env_nominal : array (8,)
        Environment without current (waves, mean thrust), as in ``ControlContext.env_nominal``.
    current_on_glider : float
        Share of the current the glider feels (0: float only, the paper's surface current;
        1: the whole water column moves; in between: a sheared current).
    """

    def __init__(self, params, env_nominal, current_on_glider: float = 0.0):
        self.params = params
        self.model = build_model(params, "averaged")
        self.env_nominal = np.asarray(env_nominal, dtype=float).copy()
        self.current_on_glider = float(current_on_glider)
        # the share is a runtime input (the env entry), defaulting to this assumption
        self.env_nominal[ENV_IX["current_on_glider"]] = self.current_on_glider
        self.nx = len(REDUCED_NAMES)
        xr = ca.SX.sym("xr", self.nx)
        d = ca.SX.sym("delta")
        c = ca.SX.sym("c", 2)
        e = ca.SX.sym("env", len(ENV_NAMES))
        b = ca.SX.sym("b", 2)
        cs = _min_current(c)
        x_full = ca.SX.zeros(12)
        for i, j in enumerate(_FULL_FROM_REDUCED):
            x_full[j] = xr[i]
        runtime = {
            "current_speed_mps": ca.sqrt(cs[0] ** 2 + cs[1] ** 2),
            "current_dir_rad": ca.atan2(cs[1], cs[0]),
        }
        env = ca.vertcat(*[runtime.get(n, e[ENV_IX[n]]) for n in ENV_NAMES])
        M = self.model
        xdot_full = M.f(x_full, d, 0.0, env)
        xdot = ca.vertcat(*[xdot_full[j] for j in _FULL_FROM_REDUCED])
        xdot[RIX["r_F"]] += b[0]
        xdot[RIX["r_G"]] += b[1]
        y_full = M.output_fn(x_full, d, 0.0, env)
        y = ca.vertcat(*[y_full[j] for j in _Y_IDX])
        #: xr_dot = f(xr, delta, c, b, env), ``b`` the yaw-acceleration biases (rad/s^2)
        self.f = ca.Function("pred_f", [xr, d, c, b, e], [xdot], ["xr", "delta", "c", "b", "env"], ["xr_dot"])
        #: (xr_dot, d xr_dot / d xr, d xr_dot / d delta): the right-hand side and its Jacobian
        self.f_jac = ca.Function(
            "pred_f_jac",
            [xr, d, c, b, e],
            [xdot, ca.jacobian(xdot, xr), ca.jacobian(xdot, d)],
            ["xr", "delta", "c", "b", "env"],
            ["xr_dot", "A", "B"],
        )
        #: y = h(xr, delta, c, env), measured outputs MEAS_NAMES
        self.h = ca.Function("pred_h", [xr, d, c, e], [y], ["xr", "delta", "c", "env"], ["y"])

    def _env(self, env):
        return self.env_nominal if env is None else env

    @staticmethod
    def _b(yaw_bias):
        return ca.DM.zeros(2) if yaw_bias is None else yaw_bias

    def _rhs(self, c, b, env, float_yaw_gain):
        """``(x, delta) -> xr_dot`` with ``r_F_dot`` scaled by ``float_yaw_gain``."""
        iF = RIX["r_F"]
        scale = ca.vertcat(*[float_yaw_gain if i == iF else 1.0 for i in range(self.nx)])

        def f(x_, d_):
            return self.f(x_, d_, c, b, env) * scale

        return f

    def step_ramp(self, xr, d0, d1, c, dt: float, substeps: int, env=None, yaw_bias=None, float_yaw_gain=1.0):
        """RK4 over ``dt`` s in ``substeps`` steps with the rudder ramping linearly from
        ``d0`` to ``d1`` (rad) -- the rate-limited actuator within one control period;
        ``env`` (ENV_NAMES, symbolic or numeric) defaults to ``env_nominal``, ``yaw_bias``
        (rad/s^2, float and glider) to zero; ``r_F_dot`` is scaled by ``float_yaw_gain``."""
        h = dt / substeps

        def ramp(a):
            return d0 + (d1 - d0) * a

        x = xr
        for i in range(substeps):
            u = (ramp(i / substeps), ramp((i + 0.5) / substeps), ramp((i + 1) / substeps))
            x = self.rk4_step(x, h, *u, c, env, yaw_bias, float_yaw_gain)
        return x

    def rk4_step(self, xr, h, u0, u_mid, u1, c, env=None, yaw_bias=None, float_yaw_gain=1.0):
        """One RK4 step of ``h`` s with the rudder ``u0``, ``u_mid``, ``u1`` (rad) at its start,
        midpoint and end (``h`` a number or a symbol); the other inputs as in :meth:`step_ramp`."""
        f = self._rhs(c, self._b(yaw_bias), self._env(env), float_yaw_gain)
        return rk4(f, xr, h, u0, u_mid, u1)

    def step_actuator(
        self, xr, delta, cmd, c, dt: float, substeps: int, env=None, yaw_bias=None, gain=1.0, float_yaw_gain=1.0
    ):
        """RK4 over ``dt`` s with the plant's actuator: rudder ``delta`` (rad) moves toward the
        clipped command ``cmd`` at the model's maximum rate; the model sees
        ``gain * rudder`` (``gain``: the rudder effectiveness, default 1) and the
        yaw-acceleration biases ``yaw_bias`` (rad/s^2, default zero); ``r_F_dot`` is scaled by
        ``float_yaw_gain``.  Returns (xr_next, delta_next)."""
        h = dt / substeps
        f = self._rhs(c, self._b(yaw_bias), self._env(env), float_yaw_gain)

        x, dl = xr, delta
        for _ in range(substeps):
            d_new = rudder_after_step(self.params, dl, cmd, h)
            dm0, dm1 = gain * dl, gain * d_new
            x = rk4(f, x, h, dm0, 0.5 * (dm0 + dm1), dm1)
            dl = d_new
        return x, dl
