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
