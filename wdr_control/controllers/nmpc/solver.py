"""Solvers of the transcribed NMPC problem.

* :class:`RTISolver` -- real-time iteration: ``iters`` SQP steps per sample with a
  Gauss-Newton Hessian; the residuals are linear in ``w``, so the Hessian ``Jr' Jr`` (plus a
  Levenberg term) is constant; the gradient, the linearised constraints and the defects are
  one CasADi Function compiled to C (on-disk cache); the QP is solved by CasADi's ``qrqp``.
* :class:`IpoptSolver` -- the full NLP with an exact Hessian (slow; for comparison).

``solve(w, p, iters) -> (w_new, ok, reason)``; a failed step returns the input ``w``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ...numerics.compile_cache import compile_function
from .transcription import MultipleShooting


def failure_reason(solver: str, stats: dict, x: np.ndarray) -> str:
    """Why a solver result cannot be used ("" when it can): the solver's own status when it
    reports failure, else a non-finite result."""
    if not stats.get("success", False):
        return f"{solver} failed ({stats.get('return_status', 'no status')})"
    if not np.all(np.isfinite(x)):
        return f"{solver} returned a non-finite result"
    return ""


class RTISolver:
    """Gauss-Newton SQP steps with ``qrqp`` (see the module docstring)."""

    def __init__(self, ms: MultipleShooting, levenberg: float, compile: bool = True):
        self.ms = ms
        w, p, resv = ms.w, ms.p, ms.residuals
        gval, Jg = ms.linearised_constraints()
        Jr_num = ms.residual_jacobian()
        self.H = ca.sparsify(ca.mtimes(Jr_num.T, Jr_num) + levenberg * ca.DM.eye(ms.nw))
        gr = ca.mtimes(Jr_num.T, resv)
        cost = 0.5 * ca.sumsqr(resv)
        qp_fn = ca.Function(f"nmpc_qp_{ms.N}", [w, p], [gr, Jg, gval, cost], ["w", "p"], ["g", "A", "gval", "cost"])
        # -O1: half the first-build time of -O2 for about the same solve time (docs/nmpc.md)
        self.qp_data = compile_function(qp_fn, opt="-O1") if compile else qp_fn
        self.qp = ca.conic(
            "nmpc_qrqp",
            "qrqp",
            {"h": self.H.sparsity(), "a": Jg.sparsity()},
            {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False},
        )

    def solve(self, w: np.ndarray, p: np.ndarray, iters: int) -> tuple[np.ndarray, bool, str]:
        ms = self.ms
        for _ in range(iters):
            g, A, gval, _cost = self.qp_data(w, p)
            gval = np.array(gval).ravel()
            if not (np.all(np.isfinite(gval)) and np.all(np.isfinite(A.nonzeros()))):
                return w, False, "prediction model not finite at the linearisation point"
            sol = self.qp(h=self.H, g=g, a=A, lba=ms.lbg - gval, uba=ms.ubg - gval, lbx=ms.lbw - w, ubx=ms.ubw - w)
            dw = np.array(sol["x"]).ravel()
            why = failure_reason("QP", self.qp.stats(), dw)
            if why:
                return w, False, why
            w = w + dw
            if np.max(np.abs(dw)) < 1e-8:
                break
        return w, True, ""


class IpoptSolver:
    """The full NLP by IPOPT (exact Hessian), warm-started with the previous multipliers."""

    def __init__(self, ms: MultipleShooting):
        self.ms = ms
        nlp = {"x": ms.w, "p": ms.p, "f": 0.5 * ca.sumsqr(ms.residuals), "g": ms.constraints()}
        self.nlp = ca.nlpsol(
            "nmpc_ipopt",
            "ipopt",
            nlp,
            {
                "ipopt.print_level": 0,
                "print_time": False,
                "ipopt.sb": "yes",
                "ipopt.max_iter": 100,
                "error_on_fail": False,
                "ipopt.warm_start_init_point": "yes",
            },
        )
        self.lam_g = None

    def solve(self, w: np.ndarray, p: np.ndarray, iters: int) -> tuple[np.ndarray, bool, str]:
        ms = self.ms
        args = dict(x0=w, p=p, lbx=ms.lbw, ubx=ms.ubw, lbg=ms.lbg, ubg=ms.ubg)
        if self.lam_g is not None:
            args["lam_g0"] = self.lam_g
        sol = self.nlp(**args)
        wn = np.array(sol["x"]).ravel()
        why = failure_reason("IPOPT", self.nlp.stats(), wn)
        if why:
            return w, False, why
        self.lam_g = np.array(sol["lam_g"]).ravel()
        return wn, True, ""
