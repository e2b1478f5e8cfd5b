"""RK4 step count per sea state and per plan (``docs/nmpc.md``).

Problem: where the prediction model's fastest mode (the glider's yaw rate, faster with speed
through the water) outruns RK4 at the present step, the condensed QP's linearised prediction
diverges and every plan fails.  Mechanism: at set-up the count is chosen for the study's sea
(:func:`setup_counts`); at run time, after a sample without a valid plan whose guess has a
mode that outruns the count, it is raised (at most ``max_substeps``), and while above the
set-up count it is lowered again every :data:`RECHECK_S` when the valid plan allows it (a
wider margin: hysteresis).  Every count was built at set-up, so a change builds nothing.
Cost: a raised count costs solve time.  Test: ``tests/test_nmpc_substeps.py``.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ....estimation import EKF_SUBSTEPS, PredictionModel
from ....estimation.stiffness import fastest_mode
from ....numerics.memo import memo
from ....numerics.rk4 import rk4_stable_substeps
from ....settings.toml_reader import TableReader
from ..memo import design_prediction
from .keys import RuleKeys

#: the fastest mode is taken this many times faster than found when a count is chosen
MARGIN = 1.25
#: while raised, the count is checked against the plan every this many seconds and lowered
#: when the plan's fastest mode, this many times faster, is stable with fewer
RECHECK_S = 10.0
LOWER_MARGIN = 1.6


@dataclass(frozen=True)
class StepCountSettings:
    """``[step_count]`` (flat aliases ``stable_substeps``, ``max_substeps``)."""

    #: raise the counts where the sea makes the fastest mode outrun RK4
    stable: bool = True
    #: at most this many RK4 steps per period
    max_substeps: int = 8

    @classmethod
    def read(cls, r: TableReader) -> StepCountSettings:
        k = RuleKeys(r, "step_count", {"stable": "stable_substeps", "max_substeps": "max_substeps"})
        s = cls(k.boolean("stable", cls.stable), k.integer("max_substeps", cls.max_substeps, min=1, max=50))
        k.finish()
        return s


def setup_counts(
    pred: PredictionModel, period_s: float, substeps: int, settings: StepCountSettings, rudder_max: float, source: str
) -> tuple[int, int, complex]:
    """(prediction RK4 steps, EKF RK4 steps, fastest mode 1/s): the configured counts raised
    until RK4 is stable on the prediction model's fastest mode in this sea, made
    :data:`MARGIN` times faster, at most ``max_substeps``; unchanged when the rule is off."""
    if not settings.stable:
        return substeps, EKF_SUBSTEPS, 0j
    lam = _fastest_mode(pred.params, tuple(float(v) for v in pred.env_nominal), float(rudder_max))
    need = rk4_stable_substeps([lam], period_s, MARGIN, substeps, 1000)
    if need > settings.max_substeps:
        warnings.warn(
            f"{source}: key 'max_substeps': RK4 needs {need} steps per {period_s:g}-s "
            f"period to stay stable on the prediction model's fastest mode in this sea ({lam.real:.1f} /s), "
            f"more than max_substeps = {settings.max_substeps}; the prediction may diverge",
            stacklevel=4,
        )
    n_ekf = rk4_stable_substeps([lam], period_s, MARGIN, EKF_SUBSTEPS, 1000)
    return min(need, settings.max_substeps), n_ekf, lam


@memo(32)
def _fastest_mode(params, env: tuple[float, ...], rudder_max: float) -> complex:
    """:func:`fastest_mode` of the design model ``params`` in the sea ``env`` (ENV_NAMES),
    remembered in the process (the roll-outs are the set-up's largest cost in a sea seen
    before: a study's second NMPC entry, a repeated run)."""
    return fastest_mode(design_prediction(params), np.array(env), rudder_max)


class StepCountRule:
    """See the module docstring.

    Parameters
    ----------
    settings : StepCountSettings
    period_s : float
    setup : int
        The set-up count (the floor).
    fastest_along : callable
        ``(w, p) -> complex``: the fastest mode (1/s) at the states of the plan ``w``.
    """

    def __init__(self, settings: StepCountSettings, period_s: float, setup: int, fastest_along: Callable):
        self.s, self.period_s, self.setup = settings, period_s, setup
        self._fastest_along = fastest_along
        self.reset()

    def counts(self) -> range:
        """Every count a run may use (each built before the first sample)."""
        top = max(self.setup, self.s.max_substeps) if self.s.stable else self.setup
        return range(self.setup, top + 1)

    def reset(self) -> None:
        #: the count in use
        self.current = self.setup
        self._since = 0.0
        #: (s, new count, mode 1/s) of every change
        self.changes: list[tuple[float, int, complex]] = []

    def after_plan(self, w: np.ndarray, p: np.ndarray, failed: bool, t_s: float) -> int | None:
        """The new count after this sample (``w``: its plan, or the guess when ``failed``),
        or None when it stays."""
        if not self.s.stable:
            return None
        if failed:
            if self.current >= self.s.max_substeps or not np.isfinite(w).all():
                return None
            lam = self._fastest_along(w, p)
            n = rk4_stable_substeps([lam], self.period_s, MARGIN, self.current, self.s.max_substeps)
        else:
            if self.current == self.setup or t_s < self._since + RECHECK_S:
                return None  # the common case: nothing to check this sample
            if not np.isfinite(w).all():
                return None
            self._since = t_s
            lam = self._fastest_along(w, p)
            n = rk4_stable_substeps([lam], self.period_s, LOWER_MARGIN, self.setup, self.current)
        if n == self.current or n not in self.counts():
            return None
        self.current = n
        self.changes.append((t_s, n, lam))
        self._since = t_s
        return n

    def message(self, name: str) -> list[str]:
        if not self.changes:
            return []
        changes = ", ".join(f"{n} at t = {t:.0f} s ({lam.real:.1f} /s)" for t, n, lam in self.changes)
        return [
            f"{name}: RK4 steps per period of the prediction changed with the model's fastest "
            f"mode along the plans (set-up {self.setup}): {changes}"
        ]
