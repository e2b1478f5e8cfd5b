"""The NMPC's optimal-control problem: least-squares cost and the rudder constraints.

Cost (rad, rad/s), over the horizon ``k = 1..N`` of the predicted controlled heading
``psi`` and yaw rate ``r``, the planned rudder ``D`` and its moves ``D - Dprev``::

    sum_k  w_h (psi[k] - sp[k])^2 + w_dd (d[k] - d[k-1])^2 + w_d d[k]^2 + w_r r[k]^2
    + w_hT (psi[N] - sp[N])^2 + w_rT r[N]^2

Constraints (model file): ``|d[k]| <= rudder_max`` and ``|d[k] - d[k-1]| <= rudder_rate_max Ts``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca


@dataclass(frozen=True)
class CostWeights:
    """Least-squares weights (1/rad^2 on angles, s^2/rad^2 on yaw rates)."""

    heading: float
    rudder_rate: float
    rudder: float
    yaw_rate: float
    terminal_heading: float
    terminal_yaw_rate: float


def residuals(psi, r, D, Dprev, sp, w: CostWeights):
    """Stacked least-squares residuals; the cost is half their squared norm.

    Parameters
    ----------
    psi, r : column vectors (N)
        Predicted controlled heading (rad) and yaw rate (rad/s) at ``k = 1..N``.
    D, Dprev : column vectors (N)
        Planned rudder (rad) and the rudder one period before each.
    sp : column vector (N)
        Set points (rad), unwrapped near the current heading.
    w : CostWeights
    """
    res = [math.sqrt(w.heading) * (psi - sp), math.sqrt(w.rudder_rate) * (D - Dprev)]
    if w.rudder > 0:
        res.append(math.sqrt(w.rudder) * D)
    if w.yaw_rate > 0:
        res.append(math.sqrt(w.yaw_rate) * r)
    res += [math.sqrt(w.terminal_heading) * (psi[-1] - sp[-1]), math.sqrt(w.terminal_yaw_rate) * r[-1]]
    return ca.vertcat(*res)


@dataclass(frozen=True)
class RudderLimits:
    """Hard limits of the plan: angle (rad) and move per control period (rad)."""

    angle: float
    move: float
