"""The planner: one checked plan per sample from a warm or cold start, with a cold retry.

Per sample (``docs/nmpc.md``, per-sample order):

1. the guess: the shifted previous plan (warm start); with none, or when the caller asks for
   it, a *cold start* -- a roll-out of the safe controller's feedback law on the prediction
   model -- or, after a detour, the roll-out with the rudder held;
2. the solve (``initial_iterations`` SQP steps from a cold start, ``sqp_iterations`` warm);
3. the check (:meth:`Planner.problem`): finite, planned rudder within the angle and move
   limits (plus ``limit_tolerance_rad``), predicted states inside :data:`STATE_ENVELOPE`;
4. a discarded warm start is retried at once from a cold start.

The outcome is a :class:`PlanOutcome` with a :class:`PlanStatus` code (as acados' solvers
return integer status codes) and, for a failure, its reason in words.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from ...estimation import RIX
from .transcription import MultipleShooting

#: physical envelope of a predicted state (reduced names; SI, rad): a plan outside it is invalid
STATE_ENVELOPE = {"phi": 1.4, "theta": 1.4, "u": 3.0, "v": 3.0, "p": 3.0, "q": 3.0, "r_F": 1.0, "r_G": 1.0}


class PlanStatus(IntEnum):
    """How a sample's planning ended (0 and 1: a valid plan)."""

    OK = 0
    OK_AFTER_COLD_RETRY = 1
    SOLVER_FAILED = 2
    PLAN_REJECTED = 3
    SOLVER_ERROR = 4

    @property
    def valid(self) -> bool:
        return self <= PlanStatus.OK_AFTER_COLD_RETRY


@dataclass(frozen=True)
class PlanOutcome:
    """A sample's plan ``w`` (None without a valid one), its status, the failure ``reason``
    (words; "" when valid), the guess it was solved from and whether that was a cold start."""

    status: PlanStatus
    w: np.ndarray | None
    reason: str
    guess: np.ndarray
    cold: bool

    @property
    def valid(self) -> bool:
        return self.status.valid


def is_interrupt(exc: BaseException) -> bool:
    """Ctrl-C, possibly wrapped by CasADi in a RuntimeError."""
    text = str(exc)
    return isinstance(exc, KeyboardInterrupt) or "KeyboardInterrupt" in text or "interrupted" in text.lower()


class Planner:
    """See the module docstring.

    Parameters
    ----------
    ms, qp_solver
        The prediction in use and its solver (:meth:`use` switches them).
    initial_iterations, sqp_iterations : int
        SQP steps from a cold and from a warm start.
    limit_tol : float
        rad, tolerance of the plan check on the rudder limits.
    safe_law : callable
        ``(x_named, set_point) -> rudder`` (rad): the safe controller's feedback law, for the
        cold-start roll-out.
    """

    def __init__(self, ms, qp_solver, initial_iterations: int, sqp_iterations: int, limit_tol: float, safe_law):
        self.initial_iterations, self.sqp_iterations, self.limit_tol = initial_iterations, sqp_iterations, limit_tol
        self._safe_law: Callable = safe_law
        self.use(ms, qp_solver)
        self.reset()

    def use(self, ms: MultipleShooting, qp_solver) -> None:
        self.ms, self.qp_solver = ms, qp_solver

    def reset(self) -> None:
        #: the last valid plan (the next warm start), None after a failure
        self.w: np.ndarray | None = None
        #: warm starts discarded and solved again cold, by reason
        self.retries: dict[str, int] = {}

    def reset_plan(self) -> None:
        """Forget the plan: the next sample starts cold."""
        self.w = None

    def cold_start(self, p: np.ndarray) -> np.ndarray:
        """Roll-out of the safe controller's feedback law on the prediction model."""
        sp = self.ms.parts(p).sp
        names = list(RIX)

        def law(x, d_prev, k):
            return self._safe_law(dict(zip(names, x)), float(sp[k]))

        return self.ms.rollout(p, law)

    def problem(self, w: np.ndarray, d_meas: float) -> str:
        """Why the plan ``w`` must not be used ("" when it may): non-finite values, a planned
        rudder outside the angle or move limits (plus ``limit_tol``), or predicted states
        outside :data:`STATE_ENVELOPE`."""
        if not np.isfinite(w).all():
            return "plan not finite"
        ms, tol = self.ms, self.limit_tol
        D = ms.rudder_plan(w)
        if float(np.max(np.abs(D))) > ms.angle + tol:
            return f"planned rudder outside +-{math.degrees(ms.angle):.0f} deg"
        moves = np.abs(np.diff(D, prepend=d_meas))
        if float(np.max(moves)) > ms.move + tol:
            return f"planned rudder move above {math.degrees(ms.move):.0f} deg per period"
        X = w[ms.ix]
        for n, lim in STATE_ENVELOPE.items():
            if float(np.max(np.abs(X[:, RIX[n]]))) > lim:
                return f"predicted {n} outside the physical envelope (|{n}| > {lim:g})"
        return ""

    def _solve(self, w0: np.ndarray, p: np.ndarray, iters: int, d_meas: float) -> tuple[PlanStatus, np.ndarray, str]:
        """One checked solve: (status, plan, failure reason)."""
        try:
            w, ok, why = self.qp_solver.solve(w0, p, iters)
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # a solver error is a failed solve, never a crash of the loop
            if is_interrupt(exc):
                raise KeyboardInterrupt from exc
            return PlanStatus.SOLVER_ERROR, w0, f"exception {type(exc).__name__}: {exc}"
        if not ok:
            return PlanStatus.SOLVER_FAILED, w, why
        why = self.problem(w, d_meas)
        return (PlanStatus.PLAN_REJECTED if why else PlanStatus.OK), w, why

    def plan(self, p: np.ndarray, d_meas: float, cold: bool, from_held_rudder: bool) -> PlanOutcome:
        """Plan for the parameters ``p`` with the measured rudder ``d_meas`` (rad); ``cold``
        forces a cold start (the way round changed), ``from_held_rudder`` starts from the
        roll-out with the rudder held (a detour handed over)."""
        ms = self.ms
        cold = cold or self.w is None or not np.isfinite(p).all()
        if from_held_rudder:
            w0 = ms.rollout(p)
        else:
            w0 = self.cold_start(p) if cold else ms.shift(self.w)
        status, w, why = self._solve(w0, p, self.initial_iterations if cold else self.sqp_iterations, d_meas)
        if not status.valid and not cold:
            self.retries[why] = self.retries.get(why, 0) + 1
            status, w, why = self._solve(self.cold_start(p), p, self.initial_iterations, d_meas)
            if status.valid:
                status = PlanStatus.OK_AFTER_COLD_RETRY
        self.w = w if status.valid else None
        return PlanOutcome(status, self.w, why, w0, cold)
