"""The score of a candidate controller on a training sweep, from the sweep's summary.

Lexicographic, judged with the sweep's ``[criteria]`` (the same for every controller):

1. lost control where the plant does not force it (fewer is better);
2. runs passing every criterion where the plant allows it (more is better; every run when the
   reach instrument assessed no scenario);
3. the median IAE (deg s) of the controlled heading over the runs that did not diverge.

:func:`scalar` folds the three into one number, lower is better, that keeps this order
exactly: ``lost * (n + 1) + failed + m / (m + IAE_SCALE_DEG_S)`` with ``n`` the runs,
``failed`` the reachable runs that did not pass and ``m`` the median IAE, so one lost run
outweighs every pass count and one pass outweighs any IAE.

The criteria missed (summed over every run and criterion) are counted and reported beside the
score, not ranked: a search that ranked them between the pass count and the IAE picked a
calmer LQI that passed 39 held-out scenarios instead of 53
(docs/experiments/2026-12-21-antiwindup-turns.md).  Optuna's TPE sampler ranks
trials (it splits them into a better and a worse group by their score), so the fold's scale
does not steer the search, only its order does.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

#: the IAE (deg s) at which the IAE term is 1/2 (any positive value keeps the order)
IAE_SCALE_DEG_S = 1000.0


@dataclass(frozen=True)
class Score:
    """One candidate's standing on a sweep."""

    runs: int
    lost: int  #: lost control where not forced by the plant
    passed: int  #: passed where reachable (or of all runs, see :attr:`judged`)
    judged: int  #: the runs ``passed`` counts over (reachable runs, or all)
    iae_p50_deg_s: float | None
    criteria_missed: int = 0  #: criteria missed, summed over every run (reported, not ranked)
    criteria_judged: int = 0  #: runs x criteria

    @property
    def value(self) -> float:
        return scalar(self)

    def as_dict(self) -> dict:
        return {**asdict(self), "score": self.value}


def scalar(s: Score) -> float:
    """The lexicographic score as one number (lower is better; the module docstring)."""
    m = s.iae_p50_deg_s
    iae_term = 1.0 if m is None or not math.isfinite(m) else m / (m + IAE_SCALE_DEG_S)
    return s.lost * (s.runs + 1) + (s.judged - s.passed) + iae_term


def from_summary(summary: dict, controller: str) -> Score:
    """The :class:`Score` of ``controller`` in a sweep ``summary`` (``summary.json``)."""
    c = summary["controllers"][controller]
    reach = summary.get("reach") or {}
    assessed = len(reach.get("not_assessed", [])) < summary.get("scenarios", 0)
    judged = c["reachable_runs"] if assessed else c["runs"]
    passed = c["passed_where_reachable"] if assessed else c["passed"]
    lost = c["lost_control_not_forced"] if assessed else c["lost_control"]
    met = c.get("criteria_met") or {}
    missed = sum(int(c["runs"]) - int(n) for n in met.values())
    return Score(
        c["runs"], int(lost), int(passed), int(judged), c["iae_deg_s"]["p50"], missed, int(c["runs"]) * len(met)
    )
