"""Condensed real-time iteration: the QP data from two compiled pieces, condensing to the
rudder moves, a dense QP solved by DAQP.

Per SQP step (Gauss-Newton, multiple-shooting linearisation, see ``docs/nmpc.md``):

1. the QP data (:func:`condensed_qp_function`, the pieces in :mod:`.condensing`): the
   horizon's RK4 step with its forward sensitivities, called once per RK4 step of the period
   (step length and ramp fractions are inputs, so one compiled function serves every step
   count), then the condensing of the linearised dynamics
   ``dx[k+1] = A_k dx[k] + B0_k dd[k-1] + B1_k dd[k] + defect_k`` (``dx[0]`` = estimate minus
   guess) into ``dx = s + S dd`` and the dense QP of the N rudder steps ``dd``:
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

from ...numerics.compile_cache import compile_functions
from ...numerics.compiler_flags import fast_flags
from ...numerics.memo import memo
from .condensing import condense, horizon_substep, substep_schedule
from .transcription import MultipleShooting


class _Horizon:
    """A transcription as a memo key: equal for every transcription of one prediction model
    and horizon (what :func:`~.condensing.horizon_substep` depends on), whatever its step count."""

    def __init__(self, ms: MultipleShooting):
        self.ms = ms

    def __hash__(self) -> int:
        return hash((id(self.ms.pred), self.ms.N))

    def __eq__(self, other) -> bool:
        return isinstance(other, _Horizon) and other.ms.pred is self.ms.pred and other.ms.N == self.ms.N


@memo(maxsize=8)
def _horizon_substep(key: _Horizon) -> ca.Function:
    """:func:`~.condensing.horizon_substep`, built once per prediction model and horizon:
    every step count of an NMPC shares it (and so its compiled library)."""
    return horizon_substep(key.ms)


#: optimisation levels of the two pieces: the horizon step is nearly all of the solve's work
#: (the model Jacobian at every RK4 stage; -O2: 5 % fewer instructions than -O1), the
#: condensing is not (-O2 gains nothing there); both with this machine's
#: :func:`~wdr_control.numerics.compiler_flags.fast_flags` (the same numbers, ~12 % faster)
STEP_OPT, CONDENSE_OPT = "-O2", "-O1"


def condensed_qp_function(ms: MultipleShooting, levenberg: float, compile: bool = False) -> ca.Function:
    """``(w, p) -> (H, g, X0, S)``: the dense QP in the rudder steps and the affine state
    update ``X = X0 + S dd`` (X stacked per period, nx (N + 1)); see the module docstring.
    ``ms.substeps`` calls of the horizon's RK4 step, then the condensing; with ``compile`` both
    are compiled C, built concurrently on a cold cache (the chain itself is a handful of
    calls in CasADi's virtual machine)."""
    nx, N = ms.nx, ms.N
    step, cond = _horizon_substep(_Horizon(ms)), condense(ms, levenberg)
    if compile:
        step, cond = compile_functions([step, cond], [fast_flags(STEP_OPT), fast_flags(CONDENSE_OPT)])
    w, p = ms.w, ms.p
    x = ms.X[:, :N]
    S = ca.DM(np.tile(np.hstack([np.eye(nx), np.zeros((nx, 2))]), (1, N)))
    for a in substep_schedule(ms.substeps, ms.Ts):
        x, S = step(w, p, x, S, ca.DM(a))
    return ca.Function(f"nmpc_condensed_{N}", [w, p], cond(w, p, x, S), ["w", "p"], ["H", "g", "X0", "S"])


def condensed_qp_data(ms: MultipleShooting, levenberg: float, compile: bool = True) -> ca.Function:
    """:func:`condensed_qp_function` on compiled pieces when ``compile`` (on-disk cache)."""
    return condensed_qp_function(ms, levenberg, compile)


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
