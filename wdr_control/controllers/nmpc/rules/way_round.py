"""Which way round the set point lies: the wrapped error, kept across +-180 deg.

Problem: near a half turn, compass noise flips the sign of the wrapped error, and the plan
would turn first one way, then the other.  Mechanism: the set points of the horizon are
unwrapped to lie within pi of the estimated heading, except that the previous sample's way
round is kept while the error that way is below ``180 deg + wrap_hysteresis_deg``, and a way
committed by the turn rule (:mod:`.turns`) is kept until the error is below
``release_deg``.  Cost: none in the common case.  Test: ``tests/test_nmpc_rules.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ....numerics.angles import wrap_pi


@dataclass(frozen=True)
class WayRoundSettings:
    #: rad, the hysteresis beyond 180 deg of error
    wrap_hysteresis: float = math.radians(30.0)
    #: rad, a committed way round is kept until the error is below this
    release: float = math.radians(90.0)


class WayRound:
    """See the module docstring."""

    def __init__(self, settings: WayRoundSettings):
        self.s = settings
        self.reset()

    def reset(self) -> None:
        #: +1/-1: the way round committed by the turn rule (0: none)
        self.committed = 0
        self._way = 0

    def ambiguous(self, target: float, psi: float) -> bool:
        """A set point ``target`` (rad) within the hysteresis of a half turn from ``psi``."""
        return abs(wrap_pi(target - psi)) > math.pi - self.s.wrap_hysteresis

    def setpoints(self, psi: float, known: np.ndarray) -> np.ndarray:
        """The horizon's set points (rad) for the known schedule ``known`` (rad, any
        wrapping) seen from the estimated heading ``psi`` (rad)."""
        err = wrap_pi(known - psi)
        if self.committed:
            # a committed turn direction: the long way round while it is within the hysteresis
            long_way = float(err[0]) * self.committed < 0
            if abs(float(err[0]) + (self.committed * 2 * math.pi if long_way else 0.0)) < self.s.release:
                self.committed = 0
            elif long_way:
                err = err + self.committed * 2 * math.pi
        elif self._way and float(err[0]) * self._way < 0:
            # the wrapped error changed sign: across +-180 deg, keep the previous way round
            kept = err + self._way * 2 * math.pi
            if abs(float(kept[0])) < math.pi + self.s.wrap_hysteresis:
                err = kept
        self._way = 1 if err[0] > 0 else -1
        return psi + err
