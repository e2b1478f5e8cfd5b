"""Does the prediction model still get the direction of the heading right?

The EKF explains a model error with whichever of its disturbance and model-error states fits
the measurements best, and some combinations fit the GPS track while turning the rudder's
effect round.  Example (robustness sweep, seed 13, scenario 8): weak waves, a head current on
both bodies, the vehicle drifting backwards over ground.  In the first 8 s the EKF put the
current on the float alone (share ``m`` 0.5 -> 0.05, a stronger current instead): the same
ground track, but the glider then moves *backwards through the water* in the model, so the
model's rudder acts reversed.  The plan steered away from the set point for 40 s, and after a
detour brought the float back, away again for good (lost control; PID and LQI kept it).

:class:`ProgressCheck` watches for that failure, using nothing the other controllers lack:
every ``every_s`` it rolls the prediction model out from the estimate of ``window_s`` ago,
with the disturbance estimates of that time and the rudder actually sent since then, and
compares the change of the heading error it predicts with the change the estimator saw.
When the roll-out says the error fell by more than ``tolerance`` while the heading moved away
from the set point by more than ``tolerance``, at ``in_a_row`` checks in a row, the model has
the rudder's effect wrong: the caller then resets the estimator's model-error states to their
priors (``CurrentEKF.reset_model_errors``) and starts the plan cold.  The history restarts with
every new set point, so a window never spans a set-point change.  The roll-out runs on
compiled C (``compile``; :func:`.memo.compiled_rollout`).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from ...estimation.disturbances import ModelInputs
from ...numerics.angles import wrap_pi
from .memo import compiled_rollout
from .transcription import MultipleShooting


def _error(target: float, psi: float) -> float:
    """|target - psi| wrapped to [0, pi] (rad)."""
    return abs(wrap_pi(target - psi))


@dataclass
class Snapshot:
    """What the prediction needs from one sample (SI, rad): the reduced state estimate, the
    measured rudder and the disturbance inputs of the estimate then."""

    xr: np.ndarray
    rudder: float
    inputs: ModelInputs


class ProgressCheck:
    """Predicted against observed progress toward the set point (see the module docstring).

    Parameters
    ----------
    ms : MultipleShooting
        The NMPC's transcription (its shooting interval and period).
    i_psi : int
        Reduced-state index of the controlled heading.
    window_s, every_s : float
        Length of the compared stretch and time between checks (s).
    tolerance : float
        Change of |error| (rad) that counts as progress (or its opposite).
    in_a_row : int
        Disagreeing checks in a row that make a verdict.
    compile : bool
        Roll out on compiled C (else the CasADi virtual machine).
    """

    def __init__(
        self,
        ms: MultipleShooting,
        i_psi: int,
        window_s: float,
        every_s: float,
        tolerance: float,
        in_a_row: int = 2,
        compile: bool = False,
    ):
        self.i_psi, self.tolerance, self.in_a_row = i_psi, tolerance, in_a_row
        self.steps = max(1, round(window_s / ms.Ts))
        self.every = max(1, round(every_s / ms.Ts))
        self.use(ms, compile)
        self._hist: deque = deque(maxlen=self.steps + 1)
        self.reset()

    def use(self, ms: MultipleShooting, compile: bool = False) -> None:
        """Roll out with the shooting interval of ``ms`` (the same period) from now on, compiled
        to C when ``compile``; the history is kept."""
        self._roll = compiled_rollout(ms, "nmpc_progress_rollout", self.steps, compile)

    def reset(self) -> None:
        """Forget the history (a new set point, or after a verdict)."""
        self._hist.clear()
        self._disagree = 0
        self._since = 0

    def push(self, snap: Snapshot) -> None:
        """The snapshot of this sample (before its command is known)."""
        self._hist.append([snap, math.nan])
        self._since += 1

    def sent(self, cmd: float) -> None:
        """The rudder command (rad) sent at the sample last pushed."""
        if self._hist:
            self._hist[-1][1] = cmd

    def predicted(self) -> float:
        """Controlled heading (rad) the prediction model gives now, rolled out from the oldest
        snapshot of the history with the commands sent since then."""
        first = self._hist[0][0]
        d1 = np.array([c for _, c in list(self._hist)[:-1]])
        d0 = np.concatenate([[first.rudder], d1[:-1]])
        q = first.inputs
        X = np.array(self._roll(first.xr, q.gain * d0, q.gain * d1, q.current, q.dist, q.env))
        return float(X[self.i_psi, -1])

    def check(self, target: float, psi_now: float) -> bool:
        """True when the verdict is in: the model's progress disagreed with the observed
        ``in_a_row`` checks in a row (``target``, ``psi_now``: rad)."""
        if len(self._hist) < self.steps + 1 or self._since < self.every:
            return False
        self._since = 0
        psi_pred = self.predicted()
        if not math.isfinite(psi_pred):
            return False
        e0 = _error(target, float(self._hist[0][0].xr[self.i_psi]))
        predicted_change = _error(target, psi_pred) - e0
        observed_change = _error(target, psi_now) - e0
        away = predicted_change < -self.tolerance and observed_change > self.tolerance
        self._disagree = self._disagree + 1 if away else 0
        if self._disagree >= self.in_a_row:
            self.reset()
            return True
        return False
