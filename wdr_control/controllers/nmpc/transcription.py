"""Multiple-shooting transcription of the NMPC problem.

Decision vector, interleaved ``w = [X0, D0, X1, D1, ..., X_{N-1}, D_{N-1}, X_N]`` (a banded
KKT system): ``X_k`` the reduced state (``REDUCED_NAMES``), ``D_k`` the rudder planned for
period ``k``.  Within period ``k`` the rudder ramps linearly from ``D_{k-1}`` to ``D_k``
(``D_{-1}`` = measured rudder), matching the rate-limited actuator; RK4 with ``substeps``
steps per period on the prediction model.  Parameter vector
``p = [x_hat (nx), d_meas, current north/east (2), rudder offset, set points (N), env (ENV_NAMES)]``:
the environment (waves, mean thrust) is a runtime parameter, so one compiled problem serves
every sea state.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ...estimation import PredictionModel
from .problem import CostWeights, RudderLimits, residuals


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
        self.pred, self.N, self.Ts, self.nx = pred, N, Ts, nx
        xs, d0, d1, c = ca.SX.sym("x", nx), ca.SX.sym("d0"), ca.SX.sym("d1"), ca.SX.sym("c", 2)
        ne = len(pred.env_nominal)
        es = ca.SX.sym("env", ne)
        #: one shooting interval ``(x, d0, d1, current, env) -> x_next``
        self.interval = ca.Function(
            "nmpc_interval", [xs, d0, d1, c, es], [pred.step_ramp(xs, d0, d1, c, Ts, substeps, es)]
        )
        xn_s = self.interval(xs, d0, d1, c, es)
        #: the interval and its Jacobian with respect to (x, d0, d1)
        self.interval_jac = ca.Function(
            "nmpc_interval_jac", [xs, d0, d1, c, es], [xn_s, ca.jacobian(xn_s, ca.vertcat(xs, d0, d1))]
        )
        self.nw = nx * (N + 1) + N
        self.npar = nx + 1 + 2 + 1 + N + ne
        blk = nx + 1
        self.ix = np.array([[k * blk + i for i in range(nx)] for k in range(N + 1)])
        self.id = np.array([k * blk + nx for k in range(N)])
        self.w = ca.MX.sym("w", self.nw)
        self.p = ca.MX.sym("p", self.npar)
        X, D = self.unpack(self.w)
        p = self.p
        self.x_hat, self.d_meas, self.cur, self.bias = p[:nx], p[nx], p[nx + 1 : nx + 3], p[nx + 3]
        sp = p[nx + 4 : nx + 4 + N]
        self.env = p[nx + 4 + N :]
        self.X, self.D = X, D
        self.Dprev = ca.vertcat(self.d_meas, D[:-1])
        self.residuals = residuals(X[i_psi, 1:].T, X[i_r, 1:].T, D, self.Dprev, sp, weights)
        ng_eq = nx * (N + 1)
        self.lbg = np.concatenate([np.zeros(ng_eq), -limits.move * np.ones(N)])
        self.ubg = np.concatenate([np.zeros(ng_eq), limits.move * np.ones(N)])
        self.lbw = -np.inf * np.ones(self.nw)
        self.ubw = np.inf * np.ones(self.nw)
        self.lbw[self.id], self.ubw[self.id] = -limits.angle, limits.angle

    def unpack(self, w):
        """(X nx x (N+1), D N) of a symbolic decision vector."""
        X = ca.horzcat(*[w[self.ix[k].tolist()] for k in range(self.N + 1)])
        D = ca.vertcat(*[w[int(i)] for i in self.id])
        return X, D

    def _interval_args(self):
        X, D = self.X, self.D
        return (
            X[:, : self.N],
            (self.Dprev + self.bias).T,
            (D + self.bias).T,
            ca.repmat(self.cur, 1, self.N),
            ca.repmat(self.env, 1, self.N),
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
            gl.append(Xl[:, k + 1] - ca.mtimes(Jk[:, :nx], Xl[:, k]) - Jk[:, nx] * Dlp[k] - Jk[:, nx + 1] * Dl[k])
        gl.append(Dl - Dlp)
        Jg = ca.jacobian(ca.vertcat(*gl), wl)
        gval = ca.vertcat(self.X[:, 0] - self.x_hat, ca.vec(self.X[:, 1:] - Xn), self.D - self.Dprev)
        return gval, Jg

    def params(self, xr, d_meas: float, current_ne, bias: float, sp, env=None) -> np.ndarray:
        """Numeric parameter vector ``p`` (``env`` defaults to the prediction's ``env_nominal``)."""
        env = self.pred.env_nominal if env is None else env
        return np.concatenate([xr, [d_meas], current_ne, [bias], sp, env])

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

    def rollout(self, xr, rudder: float, model_rudder: float, current_ne, env=None) -> np.ndarray:
        """Cold start: the prediction rolled out with ``model_rudder`` held (no gaps); the
        planned rudder is ``rudder`` throughout."""
        env = self.pred.env_nominal if env is None else env
        w = np.zeros(self.nw)
        x = np.asarray(xr, float)
        w[self.ix[0]] = x
        for k in range(self.N):
            x = np.array(self.interval(x, model_rudder, model_rudder, current_ne, env)).ravel()
            if not np.all(np.isfinite(x)):
                x = w[self.ix[k]]
            w[self.ix[k + 1]] = x
        w[self.id] = rudder
        return w
