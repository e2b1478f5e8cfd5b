"""Which way round to turn: arrival times of full-rudder roll-outs of the prediction model.

A current comparable to the through-water speed, or the waves' yaw moment, makes some arcs of
heading hard to cross: there the trim rudder exceeds the limit (a weather-vaning barrier), so a
turn the short way round stalls while the other way round is open, or the short way is merely
much slower.  The NMPC's horizon (40 s) is shorter than such a turn, so its plan cannot tell.
:class:`TurnDirection` rolls the prediction model (the NMPC's own, with the estimator's current
and yaw biases) out over ``lookahead_s`` with the rudder driven at the move limit to full
deflection, once to each side, and reports when each roll-out first comes within ``tolerance``
of the set point and which way round it went.  It uses no information the other controllers
lack.  The roll-outs run on compiled C (``compile``; :func:`.memo.compiled_rollout`, the
same operations as the CasADi virtual machine's, ``tests/test_setup_memo.py``).
"""

from __future__ import annotations

import math

import numpy as np

from ...estimation.disturbances import ModelInputs
from ...numerics.angles import wrap_pi
from .memo import compiled_rollout
from .transcription import MultipleShooting


class TurnDirection:
    """Arrival times of the two full-rudder roll-outs (see the module docstring).

    Parameters
    ----------
    ms : MultipleShooting
        The NMPC's transcription (its shooting interval, period and rudder limits).
    i_psi : int
        Reduced-state index of the controlled heading.
    lookahead_s : float
        Length of the roll-outs (s).
    compile : bool
        Roll out on compiled C (else the CasADi virtual machine).
    """

    def __init__(self, ms: MultipleShooting, i_psi: int, lookahead_s: float, compile: bool = False):
        self.i_psi = i_psi
        self.steps = max(1, round(lookahead_s / ms.Ts))
        self.use(ms, compile)

    def use(self, ms: MultipleShooting, compile: bool = False) -> None:
        """Roll out with the shooting interval of ``ms`` (the same period) from now on, compiled
        to C when ``compile``."""
        self.ms = ms
        self._roll = compiled_rollout(ms, "nmpc_turn_rollout", self.steps, compile)

    def headings(self, x0, d_meas: float, full: float, inputs: ModelInputs) -> np.ndarray:
        """Controlled heading (rad, unwrapped) after each period of the roll-out with the
        rudder moving from ``d_meas`` at the move limit to ``full`` (rad) and held there, with
        the disturbance inputs ``inputs``."""
        ms = self.ms
        k = np.arange(1, self.steps + 1)
        d1 = d_meas + np.clip(full - d_meas, -ms.move * k, ms.move * k)
        d0 = np.concatenate([[d_meas], d1[:-1]])
        q = inputs
        X = np.array(self._roll(x0, q.gain * d0, q.gain * d1, q.current, q.dist, q.env))
        return X[self.i_psi]

    def rollouts(self, x0, d_meas: float, target: float, tolerance: float, inputs: ModelInputs) -> dict:
        """``{+1: (s, way), -1: (s, way)}`` by rudder side: the earliest arrival (s after now;
        ``inf`` when none within the look-ahead) within ``tolerance`` (rad) of ``target`` (rad,
        any wrapping) of the roll-out with full positive (+1) or negative (-1) rudder, and the
        way round it arrives (+1: heading above the present one, -1: below, 0: no arrival).
        A roll-out may arrive the other way round than its rudder turns first: in a current
        the float can swing back past its start (a detour round a weather-vaning stall)."""
        out = {}
        psi0 = float(x0[self.i_psi])
        for side in (1, -1):
            psi = self.headings(x0, d_meas, side * self.ms.angle, inputs)
            near = np.nonzero(np.abs(wrap_pi(target - psi)) < tolerance)[0]
            out[side] = (math.inf, 0)
            if len(near) and np.isfinite(psi[: near[0] + 1]).all():
                i = int(near[0])
                out[side] = ((i + 1) * self.ms.Ts, 1 if psi[i] > psi0 else -1)
        return out

    @staticmethod
    def by_way(rollouts: dict) -> dict:
        """``{+1: s, -1: s}``: the earliest arrival of either roll-out of :meth:`rollouts` per
        way round (``inf`` when neither arrives that way)."""
        out = {1: math.inf, -1: math.inf}
        for t, way in rollouts.values():
            if way:
                out[way] = min(out[way], t)
        return out

    def arrivals(self, x0, d_meas: float, target: float, tolerance: float, inputs: ModelInputs) -> dict:
        """``{+1: s, -1: s}``: the earliest arrival (s after now; ``inf`` when none within the
        look-ahead) within ``tolerance`` (rad) of ``target`` (rad, any wrapping) of a
        full-rudder roll-out turning the positive (+1) or negative (-1) way round."""
        return self.by_way(self.rollouts(x0, d_meas, target, tolerance, inputs))
