"""The supervisor: the NMPC's rules, run in one documented order every sample.

Per sample, as :meth:`NMPC.step <wdr_control.controllers.nmpc.NMPC.step>` executes it:

1. the sensor gate checks the measurement (an invalid channel: its last valid sample, counted
   as a sensor fault), and the estimator updates with the valid channels;
2. the safe controller steps on the raw measurement (it checks it itself; it runs every
   sample, kept bumpless);
3. :meth:`Supervisor.new_setpoint` -- a new set point: the turn rule and the progress check
   start afresh;
4. holding (:mod:`.rules.holding`) -- the EKF's disturbance walks slowed or restored;
5. (the solve timer starts)
6. progress check (:mod:`.rules.progress`) -- a verdict resets the estimator's model errors
   and the plan starts cold;
7. way round (:mod:`.rules.way_round`) -- the horizon's set points;
8. turn check (:mod:`.rules.turns`) -- the way round may change (set points formed again,
   cold start), or a detour is flown (full rudder, no plan: the sample ends here);
9. the planner (:mod:`.planner`) -- warm or cold start, check, cold retry;
10. (the solve timer stops) deadline (:mod:`.rules.deadline`) -- counted only;
11. safe handover (:mod:`.rules.handover`) -- which command is sent;
12. step count (:mod:`.rules.step_count`) -- the RK4 step count for the next sample.

The estimator hooks the rules use (``scale_disturbance_walks``, ``reset_model_errors``) are
an optional protocol: an estimator without them (the oracle) is simply not adjusted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...estimation.disturbances import ModelInputs
from .planner import PlanOutcome
from .rules.deadline import DeadlineMonitor
from .rules.handover import SafeHandover
from .rules.holding import HoldingRule
from .rules.progress import ProgressRule
from .rules.step_count import StepCountRule
from .rules.turns import TurnRule


@dataclass
class Shaped:
    """What steps 6-8 leave for the planner: the estimate (possibly reset), the horizon's
    set points (rad), whether the way round changed, the disturbance inputs, and the detour
    side (+-1) when one is flown (0: plan)."""

    est: object
    sp: np.ndarray
    turned: bool
    inputs: ModelInputs
    detour: int


class Supervisor:
    """The rules (attributes by name) and the order they run in (the module docstring)."""

    def __init__(
        self,
        turn: TurnRule,
        progress: ProgressRule,
        holding: HoldingRule,
        handover: SafeHandover,
        step_count: StepCountRule,
        deadline: DeadlineMonitor,
    ):
        self.turn, self.progress, self.holding = turn, progress, holding
        self.handover, self.step_count, self.deadline = handover, step_count, deadline
        self._target = math.nan

    def reset(self, estimator) -> None:
        for rule in (self.turn, self.progress, self.holding, self.handover, self.step_count, self.deadline):
            rule.reset()
        self._target = math.nan
        _scale_walks(estimator, 1.0)

    def prepare(self, estimator, est, target: float, psi: float, t_s: float, k: int, first: bool) -> None:
        """Steps 3 and 4 (``target``, ``psi``: rad)."""
        if target != self._target:
            self._target = target
            self.turn.new_setpoint(target, psi, k, first)
            self.progress.new_setpoint()
        scale = self.holding.update(psi, target, t_s)
        if scale is not None:
            _scale_walks(estimator, scale)

    def shape(self, ctl, estimator, est, meas, setpoint, target: float) -> Shaped:
        """Steps 6 to 8."""
        env = ctl.pred.env_nominal
        if self.progress.on and setpoint is not None:
            inputs = est.disturbances.inputs(env)
            if self.progress.wrong(est.xr, meas.rudder, inputs, target, meas.t_s):
                _reset_errors(estimator)
                est = estimator.estimate()
                ctl.planner.reset_plan()
        inputs = est.disturbances.inputs(env)
        psi = float(est.xr[ctl.i_psi])
        sp = ctl.setpoints(self.turn.way, psi, meas.t_s, setpoint)
        turned = self.turn.check(ctl.k, est.xr, float(sp[0]), meas.rudder, ctl.cmd_prev, inputs)
        if turned:
            sp = ctl.setpoints(self.turn.way, psi, meas.t_s, setpoint)
        return Shaped(est, sp, turned, inputs, self.turn.detour)

    def settle(self, outcome: PlanOutcome, solve_ms: float, p: np.ndarray, t_s: float, first: bool) -> tuple[bool, int]:
        """Steps 10 to 12: (send the safe controller's command?, new RK4 step count or 0)."""
        if not first:
            self.deadline.record(solve_ms)
        use_safe = self.handover.record(outcome.valid, outcome.reason)
        w = outcome.w if outcome.valid else outcome.guess
        return use_safe, self.step_count.after_plan(w, p, not outcome.valid, t_s) or 0


def _scale_walks(estimator, scale: float) -> None:
    hook = getattr(estimator, "scale_disturbance_walks", None)
    if hook is not None:
        hook(scale)


def _reset_errors(estimator) -> None:
    """Reset the estimator's model-error states (an estimator without any is left as it is)."""
    hook = getattr(estimator, "reset_model_errors", None)
    if hook is not None:
        hook()
