"""The rudder actuator: angle and rate limits of the model file (Sec. 4 of the paper gives
the rudder as the control input; its servo limits are the model file's ``[rudder]``)."""

from __future__ import annotations

import casadi as ca

from ..model import ModelParams


def rudder_after_step(P: ModelParams, delta, cmd, dt: float):
    """Rudder angle (rad) after one step of ``dt`` seconds.

    Parameters
    ----------
    P : ModelParams
        Gives ``rudder_max`` (rad) and ``rudder_rate_max`` (rad/s).
    delta : rudder angle at the start of the step (rad; number or CasADi expression).
    cmd : commanded angle (rad), clipped to +-rudder_max.
    dt : float
        Step (s); the angle moves toward the command by at most ``rudder_rate_max * dt``.
    """
    target = ca.fmin(ca.fmax(cmd, -P.rudder_max), P.rudder_max)
    step = P.rudder_rate_max * dt
    return delta + ca.fmin(ca.fmax(target - delta, -step), step)
