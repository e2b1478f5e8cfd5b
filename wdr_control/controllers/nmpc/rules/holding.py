"""Holding: slower disturbance random walks while the heading holds its set point.

Problem: once settled, the EKF's disturbance random walks still let compass noise and wave
yaw move the current and bias estimates, and the plan steers after them (heading p-p).
Mechanism: while the estimated heading error has stayed within :data:`HOLD_BAND_DEG` for
``after_s``, the walks run at ``walk_scale`` of their intensity; above
:data:`RELEASE_BAND_DEG`, or at a set-point change, they run as set again.  Cost: a current
that changes while holding is followed more slowly.  Test: ``tests/test_nmpc_rules.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ....numerics.angles import wrap_pi
from ....settings.toml_reader import TableReader
from .keys import RuleKeys

#: the estimated error within this band (deg) for after_s starts holding
HOLD_BAND_DEG = 2.0
#: above this error (deg) holding ends
RELEASE_BAND_DEG = 3.0


@dataclass(frozen=True)
class HoldingSettings:
    """``[holding]`` (flat aliases ``hold_walk_scale``, ``hold_after_s``)."""

    #: intensity factor of the disturbance walks while holding (1: off)
    walk_scale: float = 0.3
    #: s, how long the error must stay in the band
    after_s: float = 30.0

    @classmethod
    def read(cls, r: TableReader) -> HoldingSettings:
        k = RuleKeys(r, "holding", {"walk_scale": "hold_walk_scale", "after_s": "hold_after_s"})
        s = cls(
            k.number("walk_scale", cls.walk_scale, positive=True, max=1.0),
            k.number("after_s", cls.after_s, nonnegative=True, max=1e5, unit="s"),
        )
        k.finish()
        return s


class HoldingRule:
    """See the module docstring.  :meth:`update` returns the new walk scale when it changes."""

    def __init__(self, settings: HoldingSettings):
        self.s = settings
        self.reset()

    def reset(self) -> None:
        self._since, self._target = math.nan, math.nan
        #: True while holding
        self.holding = False

    def update(self, psi: float, target: float, t_s: float) -> float | None:
        """Record the estimated heading ``psi`` and set point ``target`` (rad) at ``t_s`` (s);
        the walk scale to use from now on when it changed, else None."""
        if self.s.walk_scale >= 1.0:
            return None
        e = abs(wrap_pi(target - psi)) if math.isfinite(target) else math.inf
        if e > math.radians(RELEASE_BAND_DEG) or target != self._target:
            self._since, self._target = math.nan, target
        elif e < math.radians(HOLD_BAND_DEG) and not math.isfinite(self._since):
            self._since = t_s
        holding = math.isfinite(self._since) and t_s - self._since >= self.s.after_s
        if holding == self.holding:
            return None
        self.holding = holding
        return self.s.walk_scale if holding else 1.0
