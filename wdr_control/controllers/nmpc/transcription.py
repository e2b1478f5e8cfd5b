"""Multiple-shooting transcription of the NMPC problem.

Decision vector, interleaved ``w = [X0, D0, X1, D1, ..., X_{N-1}, D_{N-1}, X_N]`` (a banded
KKT system): ``X_k`` the reduced state (``REDUCED_NAMES``), ``D_k`` the rudder planned for
period ``k``.  Within period ``k`` the rudder ramps linearly from ``D_{k-1}`` to ``D_k``
(``D_{-1}`` = measured rudder), matching the rate-limited actuator; RK4 with ``substeps``
steps per period on the prediction model.  Parameter vector
``p = [x_hat (nx), d_meas, current north/east (2), [b_F, b_G, j] (3), set points (N),
env (ENV_NAMES), gain]``: the disturbance inputs of
:func:`~wdr_control.estimation.disturbances.model_inputs` (yaw-acceleration biases in rad/s^2,
the float yaw-response error ``j``: ``r_F_dot`` is ``1 + j`` times the model's; the rudder
gain ``1 + k``: the model sees ``(1 + k) D``); the environment (waves, mean thrust, the
glider's share of the current) is a runtime parameter, so one compiled problem serves every
sea state.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from ...estimation import PredictionModel
from ...estimation.disturbances import ModelInputs
from .problem import CostWeights, RudderLimits, residuals


class ParamParts(NamedTuple):
    """The parts of a parameter vector ``p`` (numeric or symbolic), in the order of the module
    docstring."""

    x_hat: Any
    d_meas: Any
    sp: Any
    #: the disturbance inputs (current, [b_F, b_G, j], env, gain)
    inputs: ModelInputs


class MultipleShooting:
    """Symbols, constraints, residuals and helpers of the transcribed problem.

    Parameters
    ----------
    pred : PredictionModel
    N : int
        Horizon (periods).
    Ts : float
        Control period (s).
    substeps : int
        RK4 steps per period.
    i_psi, i_r : int
        Reduced-state indices of the controlled heading and yaw rate.
    weights : CostWeights
    limits : RudderLimits
    """

    def __init__(
        self,
        pred: PredictionModel,
        N: int,
        Ts: float,
        substeps: int,
        i_psi: int,
        i_r: int,
        weights: CostWeights,
        limits: RudderLimits,
    ):
        nx = pred.nx
        self.pred, self.N, self.Ts, self.nx, self.substeps = pred, N, Ts, nx, substeps
        xs, d0, d1, c = ca.SX.sym("x", nx), ca.SX.sym("d0"), ca.SX.sym("d1"), ca.SX.sym("c", 2)
        bs = ca.SX.sym("b", 3)  # yaw-acceleration biases (float, glider), float yaw-response error j
        ne = len(pred.env_nominal)
        es = ca.SX.sym("env", ne)
        #: one shooting interval ``(x, d0, d1, current, [b_F, b_G, j], env) -> x_next``
        self.interval = ca.Function(
            "nmpc_interval",
            [xs, d0, d1, c, bs, es],
            [pred.step_ramp(xs, d0, d1, c, Ts, substeps, es, bs[:2], 1.0 + bs[2])],
        )
        self._interval_syms = (xs, d0, d1, c, bs, es)
        self._rollouts: dict[tuple[str, int], ca.Function] = {}
        self.nw = nx * (N + 1) + N
        self.npar = nx + 1 + 2 + 3 + N + ne + 1
        blk = nx + 1
        self.ix = np.array([[k * blk + i for i in range(nx)] for k in range(N + 1)])
        self.id = np.array([k * blk + nx for k in range(N)])
        self.w = ca.MX.sym("w", self.nw)
        self.p = ca.MX.sym("p", self.npar)
        X, D = self.unpack(self.w)
        q = self.parts(self.p)
        self.x_hat, self.d_meas, self.sp = q.x_hat, q.d_meas, q.sp
        #: the symbolic disturbance inputs (current, [b_F, b_G, j], env, rudder gain 1 + k)
        self.inputs = q.inputs
        sp = self.sp
        self.X, self.D = X, D
        self.Dprev = ca.vertcat(self.d_meas, D[:-1])
        self.residuals = residuals(X[i_psi, 1:].T, X[i_r, 1:].T, D, self.Dprev, sp, weights)
        ng_eq = nx * (N + 1)
        self.lbg = np.concatenate([np.zeros(ng_eq), -limits.move * np.ones(N)])
        self.ubg = np.concatenate([np.zeros(ng_eq), limits.move * np.ones(N)])
        self.lbw = -np.inf * np.ones(self.nw)
        self.ubw = np.inf * np.ones(self.nw)
        self.lbw[self.id], self.ubw[self.id] = -limits.angle, limits.angle
        #: rudder limits of the plan (rad, rad per period)
        self.angle, self.move = limits.angle, limits.move

    def interval_rollout(self, name: str, steps: int) -> ca.Function:
        """The shooting interval accumulated over ``steps`` periods (``mapaccum``), built once
        per transcription and name."""
        key = (name, steps)
        if key not in self._rollouts:
            self._rollouts[key] = self.interval.mapaccum(name, steps)
        return self._rollouts[key]

    def parts(self, p) -> ParamParts:
        """The named parts of a parameter vector ``p`` (numeric or symbolic): the one place
        that knows the layout of the module docstring."""
        nx, N = self.nx, self.N
        sp0 = nx + 6
        inputs = ModelInputs(p[nx + 1 : nx + 3], p[nx + 3 : sp0], p[sp0 + N : self.npar - 1], p[self.npar - 1])
        return ParamParts(p[:nx], p[nx], p[sp0 : sp0 + N], inputs)

    @property
    def interval_jac(self) -> ca.Function:
        """The interval and its Jacobian with respect to (x, d0, d1), by AD of the whole
        expanded interval (the ``rti-qrqp`` solver's data)."""
        if getattr(self, "_interval_jac", None) is None:
            syms = self._interval_syms
            xn = self.interval(*syms)
            jac = ca.jacobian(xn, ca.vertcat(*syms[:3]))
            self._interval_jac = ca.Function("nmpc_interval_jac", list(syms), [xn, jac])
        return self._interval_jac

    def unpack(self, w):
        """(X nx x (N+1), D N) of a symbolic decision vector."""
        X = ca.horzcat(*[w[self.ix[k].tolist()] for k in range(self.N + 1)])
        D = ca.vertcat(*[w[int(i)] for i in self.id])
        return X, D

    def _interval_args(self):
        X, D, q = self.X, self.D, self.inputs
        return (
            X[:, : self.N],
            (q.gain * self.Dprev).T,
            (q.gain * D).T,
            ca.repmat(q.current, 1, self.N),
            ca.repmat(q.dist, 1, self.N),
            ca.repmat(q.env, 1, self.N),
        )

    def constraints(self):
        """Nonlinear constraints g(w, p): initial state, shooting defects, rudder moves."""
        Xn = self.interval.map(self.N)(*self._interval_args())
        return ca.vertcat(self.X[:, 0] - self.x_hat, ca.vec(self.X[:, 1:] - Xn), self.D - self.Dprev)

    def linearised_constraints(self):
        """(g(w, p), dg/dw) with the interval Jacobians mapped over the horizon and placed
        into the constraint Jacobian through a linear stand-in of g (exact)."""
        nx, N = self.nx, self.N
        Xn, Jall = self.interval_jac.map(N)(*self._interval_args())
        wl = ca.MX.sym("wl", self.nw)
        Xl, Dl = self.unpack(wl)
        Dlp = ca.vertcat(0, Dl[:-1])
        gl = [Xl[:, 0]]
        for k in range(N):
            Jk = Jall[:, (nx + 2) * k : (nx + 2) * (k + 1)]
            B0, B1 = self.inputs.gain * Jk[:, nx], self.inputs.gain * Jk[:, nx + 1]
            gl.append(Xl[:, k + 1] - ca.mtimes(Jk[:, :nx], Xl[:, k]) - B0 * Dlp[k] - B1 * Dl[k])
        gl.append(Dl - Dlp)
        Jg = ca.jacobian(ca.vertcat(*gl), wl)
        gval = ca.vertcat(self.X[:, 0] - self.x_hat, ca.vec(self.X[:, 1:] - Xn), self.D - self.Dprev)
        return gval, Jg

    def residual_jacobian(self) -> ca.DM:
        """The Jacobian of the residuals with respect to ``w`` (sparse, constant: the residuals
        are linear in the decision vector), for the Gauss-Newton Hessian of both RTI solvers."""
        jr_fn = ca.Function("nmpc_jr", [self.w, self.p], [ca.jacobian(self.residuals, self.w)])
        return ca.sparsify(jr_fn(np.zeros(self.nw), np.zeros(self.npar)))

    def params(self, xr, d_meas: float, sp, inputs: ModelInputs) -> np.ndarray:
        """Numeric parameter vector ``p``: the state estimate ``xr``, the measured rudder
        ``d_meas`` (rad), the set points ``sp`` (rad, N) and the disturbance inputs (numeric
        :class:`~wdr_control.estimation.disturbances.ModelInputs`)."""
        return np.concatenate([xr, [d_meas], inputs.current, inputs.dist, sp, inputs.env, [inputs.gain]])

    def rudder_plan(self, w: np.ndarray) -> np.ndarray:
        """The planned rudder D (rad) of a numeric decision vector."""
        return w[self.id]

    def shift(self, w: np.ndarray) -> np.ndarray:
        """Shift the plan one period: X_k <- X_{k+1}, D_k <- D_{k+1} (last repeated)."""
        ws = w.copy()
        X = w[self.ix]
        ws[self.ix[:-1].ravel()] = X[1:].ravel()
        ws[self.id[:-1]] = w[self.id][1:]
        return ws

    def rollout(self, p: np.ndarray, law=None) -> np.ndarray:
        """Cold start: the prediction of parameters ``p`` rolled out over the horizon (no
        gaps) under the feedback law ``law(x, d_prev, k) -> rudder`` (rad; default: the
        measured rudder held), the planned rudder clipped to the angle and move limits."""
        q = self.parts(p)
        x, d_prev = np.asarray(q.x_hat, float), float(q.d_meas)
        cur, yb, env, gain = q.inputs.current, q.inputs.dist, q.inputs.env, float(q.inputs.gain)
        w = np.zeros(self.nw)
        w[self.ix[0]] = x
        for k in range(self.N):
            d = d_prev if law is None else float(law(x, d_prev, k))
            d = float(np.clip(np.clip(d, d_prev - self.move, d_prev + self.move), -self.angle, self.angle))
            xn = np.array(self.interval(x, gain * d_prev, gain * d, cur, yb, env)).ravel()
            x = xn if np.all(np.isfinite(xn)) else x
            w[self.ix[k + 1]], w[self.id[k]], d_prev = x, d, d
        return w
