"""The classical fourth-order Runge-Kutta step, shared by the plant and the prediction model."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def rk4(f: Callable[[Any, Any], Any], x: Any, h: float, u0: Any, u_mid: Any, u1: Any) -> Any:
    """One classical Runge-Kutta step of ``x' = f(x, u)`` over ``h`` seconds.

    Parameters
    ----------
    f : callable
        ``f(x, u) -> x'`` (CasADi expressions or numbers).
    x : state at the start of the step.
    h : float
        Step length (s).
    u0, u_mid, u1 :
        The input (a rudder angle, a time: whatever ``f`` understands) at the start,
        midpoint and end of the step.

    Returns
    -------
    The state after the step.
    """
    k1 = f(x, u0)
    k2 = f(x + h / 2 * k1, u_mid)
    k3 = f(x + h / 2 * k2, u_mid)
    k4 = f(x + h * k3, u1)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def rk4_amplification(z: complex) -> float:
    """|R(z)| of the classical RK4 step on ``x' = lambda x``, ``z = h lambda``:
    ``R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24``.  The step is stable for a mode when this is
    at most 1 (on the negative real axis: ``-2.785 <= z <= 0``)."""
    return abs(1.0 + z + z**2 / 2.0 + z**3 / 6.0 + z**4 / 24.0)


def rk4_stable_substeps(eigenvalues, period_s: float, margin: float = 1.0, minimum: int = 1, maximum: int = 64) -> int:
    """The smallest number of RK4 steps per ``period_s`` (s), at least ``minimum``, for
    which every decaying mode in ``eigenvalues`` (1/s, complex), made ``margin`` times
    faster, is stable (:func:`rk4_amplification` <= 1).  Modes that grow (``Re >= 0``) are
    left out: no step length makes them decay.  Capped at ``maximum``."""
    lams = [complex(lam) * margin for lam in eigenvalues if complex(lam).real < 0.0]
    for n in range(max(1, int(minimum)), int(maximum) + 1):
        h = period_s / n
        if all(rk4_amplification(h * lam) <= 1.0 for lam in lams):
            return n
    return int(maximum)
