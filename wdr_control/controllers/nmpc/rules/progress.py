"""Progress check as a rule: every ``every_s`` the prediction model is rolled out from the
estimate of ``window_s`` ago with the rudder sent since (:mod:`..progress_check`); when it
says the error fell by more than ``tolerance_deg`` while the heading moved away by more, at
two checks in a row, the model has the rudder's effect wrong.

Problem: an EKF that explains a model error with the wrong states can turn the model's rudder
round (seed-13 scenario 8 of the robustness sweep).  Mechanism: the verdict resets the
estimator's model-error states to their priors and the plan starts cold.  Cost: one 20-s
roll-out every 5 s.  Test: ``tests/test_progress_check.py``, ``tests/test_nmpc_triggers.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ....estimation.disturbances import ModelInputs
from ....settings.toml_reader import TableReader
from ..progress_check import ProgressCheck, Snapshot
from ..transcription import MultipleShooting
from .keys import RuleKeys


@dataclass(frozen=True)
class ProgressSettings:
    """``[progress_check]`` (flat aliases ``model_check_s``, ``model_check_every_s``,
    ``model_check_deg``)."""

    #: s, the compared stretch
    window_s: float = 20.0
    #: s, between checks
    every_s: float = 5.0
    #: deg, progress that counts (0: the rule is off)
    tolerance_deg: float = 3.0

    @classmethod
    def read(cls, r: TableReader) -> ProgressSettings:
        k = RuleKeys(
            r,
            "progress_check",
            {"window_s": "model_check_s", "every_s": "model_check_every_s", "tolerance_deg": "model_check_deg"},
        )
        s = cls(
            k.number("window_s", cls.window_s, positive=True, max=600.0, unit="s"),
            k.number("every_s", cls.every_s, positive=True, max=600.0, unit="s"),
            k.number("tolerance_deg", cls.tolerance_deg, nonnegative=True, max=90, unit="deg"),
        )
        k.finish()
        return s


class ProgressRule:
    """See the module docstring."""

    def __init__(self, settings: ProgressSettings, ms: MultipleShooting, i_psi: int, compile: bool = False):
        self.s = settings
        tol = math.radians(settings.tolerance_deg)
        self.check = ProgressCheck(ms, i_psi, settings.window_s, settings.every_s, tol, compile=compile)
        self.reset()

    @property
    def on(self) -> bool:
        return self.s.tolerance_deg > 0

    def use(self, ms: MultipleShooting, compile: bool = False) -> None:
        self.check.use(ms, compile)

    def reset(self) -> None:
        self.check.reset()
        #: s, the times of the verdicts
        self.verdict_times: list[float] = []

    def new_setpoint(self) -> None:
        """A window never spans a set-point change."""
        self.check.reset()

    def wrong(self, xr: np.ndarray, rudder: float, inputs: ModelInputs, target: float, t_s: float) -> bool:
        """Record this sample (estimate ``xr``, measured ``rudder`` rad, disturbance inputs)
        and return the verdict toward ``target`` (rad)."""
        self.check.push(Snapshot(xr.copy(), rudder, inputs))
        if not self.check.check(target, float(xr[self.check.i_psi])):
            return False
        self.verdict_times.append(t_s)
        return True

    def sent(self, cmd: float) -> None:
        self.check.sent(cmd)
