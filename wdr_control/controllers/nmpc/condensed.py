"""Condensed real-time iteration: one compiled shooting interval, condensing to the rudder
moves, a dense QP solved by DAQP.

Per SQP step (Gauss-Newton, multiple-shooting linearisation, see ``docs/nmpc.md``):

1. one compiled C function evaluates every shooting interval of the horizon and its
   Jacobian: the interval's sensitivity is chained through the RK4 stages from the
   right-hand side and its Jacobian (:func:`interval_with_sensitivity`), so the generated
   code holds one model Jacobian, called per stage, instead of the expanded Jacobian of the
   whole interval; the same function condenses the linearised dynamics
   ``dx[k+1] = A_k dx[k] + B0_k dd[k-1] + B1_k dd[k] + defect_k`` (``dx[0]`` = estimate minus
   guess) into ``dx = s + S dd`` and forms the dense QP of the N rudder steps ``dd``:
   ``H = J'J + levenberg I``, ``g = J'r0`` (the residuals are linear in the decision vector);
2. DAQP (dense active set) solves ``min 1/2 dd'H dd + g'dd`` subject to the rudder-angle box
   and the move limits;
3. ``w + (s + S dd, dd)`` is the new guess.

Inputs and outputs go through preallocated numpy buffers (CasADi's buffer calls: no
per-call conversion).  ``solve(w, p, iters) -> (w_new, ok, reason)``; a failed step returns
the input ``w``.  :meth:`CondensedRTI.linearise` and :meth:`CondensedRTI.qp_step` are the two
stages (a test injects faults there).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ...estimation import RIX
from ...numerics.compile_cache import compile_function
from .transcription import MultipleShooting


def interval_with_sensitivity(ms: MultipleShooting) -> ca.Function:
    """``(x, d0, d1, c, b, env) -> (x_next, J)`` of one shooting interval (rudder ramping
    from ``d0`` to ``d1``), ``J = d x_next / d (x, d0, d1)`` (nx x (nx + 2)), by forward
    sensitivities through each RK4 stage with the model's right-hand-side Jacobian
    ``pred.f_jac`` (exact: the same numbers as AD of the expanded interval)."""
    pred, nx = ms.pred, ms.nx
    h = ms.Ts / ms.substeps
    x0 = ca.MX.sym("x", nx)
    d0, d1 = ca.MX.sym("d0"), ca.MX.sym("d1")
    c, b, e = ca.MX.sym("c", 2), ca.MX.sym("b", 3), ca.MX.sym("env", len(pred.env_nominal))
    fj = pred.f_jac
    x, S = x0, ca.horzcat(ca.MX.eye(nx), ca.MX.zeros(nx, 2))
    # r_F_dot is 1 + j times the model's (b = [b_F, b_G, j])
    iF = RIX["r_F"]
    scale = ca.vertcat(*[1.0 + b[2] if i == iF else ca.MX(1.0) for i in range(nx)])

    def stage(xs, Ss, a):
        f, A, B = fj(xs, d0 + (d1 - d0) * a, c, b[:2], e)
        f, A, B = f * scale, A * ca.repmat(scale, 1, nx), B * scale
        dd = ca.horzcat(ca.MX.zeros(1, nx), ca.MX(1.0 - a), ca.MX(a))
        return f, ca.mtimes(A, Ss) + ca.mtimes(B, dd)

    for i in range(ms.substeps):
        a0, am, a1 = i / ms.substeps, (i + 0.5) / ms.substeps, (i + 1) / ms.substeps
        k1, K1 = stage(x, S, a0)
        k2, K2 = stage(x + h / 2 * k1, S + h / 2 * K1, am)
        k3, K3 = stage(x + h / 2 * k2, S + h / 2 * K2, am)
        k4, K4 = stage(x + h * k3, S + h * K3, a1)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        S = S + h / 6 * (K1 + 2 * K2 + 2 * K3 + K4)
    return ca.Function("nmpc_interval_sens", [x0, d0, d1, c, b, e], [x, S])


def condensed_qp_function(ms: MultipleShooting, levenberg: float) -> ca.Function:
    """``(w, p) -> (H, g, X0, S)``: the dense QP in the rudder steps and the affine state
    update ``X = X0 + S dd`` (X stacked per period, nx (N + 1)); see the module docstring."""
    nx, N = ms.nx, ms.N
    w, p = ms.w, ms.p
    Xn, Jall = interval_with_sensitivity(ms).map(N, "serial")(*ms._interval_args())
    X = ms.X
    S = ca.MX(nx, N)
    s = ms.x_hat - X[:, 0]
    Ss, ss = [S], [s]
    eye = ca.DM.eye(N)
    for k in range(N):
        Jk = Jall[:, (nx + 2) * k : (nx + 2) * (k + 1)]
        # the interval sees the rudder times the effectiveness 1 + k
        Sn = ca.mtimes(Jk[:, :nx], S) + ca.mtimes(ms.inputs.gain * Jk[:, nx + 1], eye[k, :])
        if k > 0:
            Sn = Sn + ca.mtimes(ms.inputs.gain * Jk[:, nx], eye[k - 1, :])
        s = ca.mtimes(Jk[:, :nx], s) + Xn[:, k] - X[:, k + 1]
        S = Sn
        Ss.append(S)
        ss.append(s)
    S_all = ca.vertcat(*Ss)  # nx (N+1) x N, rows in the order of ms.ix
    s_all = ca.vertcat(*ss)
    # d w / d dd (nw x N) and the affine shift of w, in the interleaved layout of ms
    ix, idd = ms.ix.ravel(), ms.id
    M = ca.MX(ms.nw, N)
    M[ix.tolist(), :] = S_all
    M[idd.tolist(), :] = ca.DM.eye(N)
    w0 = ca.MX(ms.nw, 1)
    w0[ix.tolist()] = s_all
    res = ms.residuals
    Jr = ms.residual_jacobian()
    r0 = ca.substitute(res, w, w + w0)
    J = ca.mtimes(Jr, M)
    H = ca.mtimes(J.T, J) + levenberg * ca.DM.eye(N)
    g = ca.mtimes(J.T, r0)
    return ca.Function(
        f"nmpc_condensed_{N}",
        [w, p],
        [ca.densify(H), ca.densify(g), ca.densify(X[:, :].reshape((-1, 1)) + s_all), ca.densify(S_all)],
        ["w", "p"],
        ["H", "g", "X0", "S"],
    )


def condensed_qp_data(ms: MultipleShooting, levenberg: float, compile: bool = True) -> ca.Function:
    """:func:`condensed_qp_function`, compiled to C when ``compile`` (on-disk cache)."""
    fn = condensed_qp_function(ms, levenberg)
    return compile_function(fn, opt="-O1") if compile else fn


class CondensedRTI:
    """Gauss-Newton SQP steps on the condensed QP with DAQP (see the module docstring).

    Parameters
    ----------
    ms : MultipleShooting
    levenberg : float
        Regularisation added to the condensed Hessian.
    compile : bool
        Compile the QP data to C (on-disk cache).
    qp_solver : str
        CasADi conic plugin for the dense QP ("daqp"; "qpoases" also works).
    qp_data : casadi.Function, optional
        :func:`condensed_qp_data` of these arguments, when the caller has it already.
    """

    def __init__(
        self,
        ms: MultipleShooting,
        levenberg: float,
        compile: bool = True,
        qp_solver: str = "daqp",
        qp_data: ca.Function | None = None,
    ):
        self.ms = ms
        N, nx = ms.N, ms.nx
        self.qp_data = qp_data if qp_data is not None else condensed_qp_data(ms, levenberg, compile)
        self.qp_solver_name = qp_solver
        dmove = ca.sparsify(ca.DM.eye(N) - ca.DM(np.eye(N, k=-1)))  # D_k - D_{k-1}
        opts = {"error_on_fail": False}
        if qp_solver == "qpoases":
            opts.update({"printLevel": "none"})
        self.qp = ca.conic("nmpc_dense_qp", qp_solver, {"h": ca.Sparsity.dense(N, N), "a": dmove.sparsity()}, opts)
        # preallocated buffers (column-major as CasADi stores them)
        self._w = np.zeros(ms.nw)
        self._p = np.zeros(ms.npar)
        self._H = np.zeros(N * N)
        self._g = np.zeros(N)
        self._X0 = np.zeros(nx * (N + 1))
        self._S = np.zeros(nx * (N + 1) * N)
        self._data_buf, self._data_eval = self.qp_data.buffer()
        for i, a in enumerate((self._w, self._p)):
            self._data_buf.set_arg(i, memoryview(a))
        for i, a in enumerate((self._H, self._g, self._X0, self._S)):
            self._data_buf.set_res(i, memoryview(a))
        self._lbx, self._ubx = np.zeros(N), np.zeros(N)
        self._lba, self._uba = np.zeros(N), np.zeros(N)
        self._Anz = np.asarray(dmove.nonzeros(), float)
        self._dd = np.zeros(N)
        self._cost = np.zeros(1)
        self._lam_a, self._lam_x = np.zeros(N), np.zeros(N)
        names = self.qp.name_in()
        self._qp_buf, self._qp_eval = self.qp.buffer()
        args = {"h": self._H, "g": self._g, "a": self._Anz, "lba": self._lba, "uba": self._uba}
        args.update({"lbx": self._lbx, "ubx": self._ubx})
        self._qp_zero_args = []
        for i, n in enumerate(names):
            if n in args:
                self._qp_buf.set_arg(i, memoryview(args[n]))
            else:
                z = np.zeros(self.qp.nnz_in(i))
                self._qp_zero_args.append(z)
                self._qp_buf.set_arg(i, memoryview(z))
        outs = {"x": self._dd, "cost": self._cost, "lam_a": self._lam_a, "lam_x": self._lam_x}
        for i, n in enumerate(self.qp.name_out()):
            self._qp_buf.set_res(i, memoryview(outs[n]))

    def linearise(self, w: np.ndarray, p: np.ndarray) -> bool:
        """Evaluate the condensed QP data at the guess ``w``; False when it is not finite."""
        self._w[:] = w
        self._p[:] = p
        self._data_eval()
        return bool(np.isfinite(self._H).all() and np.isfinite(self._g).all() and np.isfinite(self._X0).all())

    def qp_step(self, w: np.ndarray, d_meas: float) -> tuple[np.ndarray, str]:
        """Solve the condensed QP at the last linearisation; (rudder steps dd, failure reason)."""
        ms = self.ms
        D = w[ms.id]
        self._lbx[:] = -ms.angle - D
        self._ubx[:] = ms.angle - D
        moves = np.diff(D, prepend=d_meas)
        self._lba[:] = -ms.move - moves
        self._uba[:] = ms.move - moves
        self._dd[:] = 0.0
        self._qp_eval()
        dd = self._dd
        if not np.isfinite(dd).all():
            return dd, "QP returned a non-finite step"
        viol = max(
            float(np.max(self._lbx - dd)),
            float(np.max(dd - self._ubx)),
            float(np.max(self._lba - (dd - np.concatenate([[0.0], dd[:-1]])))),
            float(np.max((dd - np.concatenate([[0.0], dd[:-1]])) - self._uba)),
        )
        if viol > self.feasibility_tol:
            return dd, self._status_of_violation(viol)
        np.clip(dd, self._lbx, self._ubx, out=dd)  # a violation within the tolerance: onto the box
        return dd, ""

    def _status_of_violation(self, viol: float) -> str:
        """The reason of a QP solution that violates its own constraints by ``viol``: the
        solver's status from an ordinary (statistics-keeping) call of the same QP."""
        N = self.ms.N
        try:
            self.qp(
                h=ca.DM(self._H.reshape(N, N)),
                g=self._g,
                a=ca.DM(np.eye(N) - np.eye(N, k=-1)),
                lba=self._lba,
                uba=self._uba,
                lbx=self._lbx,
                ubx=self._ubx,
            )
            status = self.qp.stats().get("return_status", "no status")
        except RuntimeError as exc:
            status = str(exc).splitlines()[0]
        return f"{self.qp_solver_name} solution violates its constraints by {viol:.2g} ({status})"

    def solve(self, w: np.ndarray, p: np.ndarray, iters: int) -> tuple[np.ndarray, bool, str]:
        """Up to ``iters`` Gauss-Newton steps from ``w``.  A step that lands where the
        prediction is not finite is halved (up to ``backtracks`` times); if it still is, the
        previous iterate (finite, linearised) is the result.  A non-finite linearisation at
        ``w`` itself is a failure."""
        ms = self.ms
        d_meas = float(p[ms.nx])
        N, nx = ms.N, ms.nx
        w_prev = None
        for _ in range(iters):
            if not self.linearise(w, p):
                if w_prev is None:
                    return w, False, "prediction model not finite at the linearisation point"
                w = self._backtrack(w_prev, w, p)
                if w is None:
                    return w_prev, True, ""
            w_prev = w
            dd, why = self.qp_step(w, d_meas)
            if why:
                return w, False, why
            if not np.isfinite(dd).all():
                return w, False, "QP returned a non-finite step"
            wn = w.copy()
            X = self._X0 + self._S.reshape(N, nx * (N + 1)).T @ dd
            wn[ms.ix.ravel()] = X
            wn[ms.id] = w[ms.id] + dd
            w = wn
            if np.max(np.abs(dd)) < 1e-8:
                break
        return w, True, ""

    backtracks = 4
    #: a QP solution may violate its bounds by this much (rad; the NMPC sets its
    #: ``limit_tolerance_rad``): DAQP reports "optimal" for steps a few 1e-6 rad outside a
    #: rudder bound held at the limit
    feasibility_tol = 1e-6

    def _backtrack(self, w_prev: np.ndarray, w: np.ndarray, p: np.ndarray) -> np.ndarray | None:
        """The first of ``w_prev + (w - w_prev) / 2^i`` (i = 1 .. backtracks) whose
        linearisation is finite (then the QP data are that point's), or None."""
        step = w - w_prev
        for i in range(1, self.backtracks + 1):
            wi = w_prev + step / 2**i
            if self.linearise(wi, p):
                return wi
        return None
