"""A umbilical that can go slack: stiff when taut, no force when slack, never compression
(the paper limits its taut model to low sea states and cites a taut/slack switching model,
its Ref. [29]; docs/model.md, "A umbilical that can go slack").

The rigid-link model of Eqs. (1)-(49) gives the tension the link would need to keep the
glider at the full umbilical length, ``T_req``.  The wave-resolved plant adds the link's
extension ``e`` (m, > 0 stretched, < 0 slack) and its rate as states; the glider moves along
the umbilical relative to the rigid motion by

    (m_G + a_v) e'' = T_req - F(e, e'),   F = max(0, k e + c e') for e > 0, else 0,

so ``F >= 0`` is the link's actual tension: a stretch of ``T/k`` when taut, the glider
sinking under its own weight against its heave drag and foils when the float falls faster.
The horizontal thrust reaches the rest of the robot only through the taut link: it is
transmitted with the factor ``tanh(F / F_t)``.
"""

from __future__ import annotations

import casadi as ca

from .params import ModelParams


def link_tension(P: ModelParams, e, e_dot):
    """Tension F (N) >= 0 of the link at extension ``e`` (m) and rate ``e_dot`` (m/s)."""
    taut = ca.fmax(P.umbilical_stiffness * e + P.umbilical_damping * e_dot, 0)
    return ca.if_else(e > 0, taut, 0)


def axial_acceleration(P: ModelParams, T_req, F):
    """e'' (m/s^2): the glider's acceleration along the umbilical relative to the rigid
    motion, from the rigid-link tension ``T_req`` and the actual tension ``F`` (N)."""
    return (T_req - F) / (P.m_G * (1 + P.added_vertical))


def thrust_transmission(P: ModelParams, F):
    """Fraction of the glider's thrust the link passes on at tension ``F`` (N): tanh(F/F_t)."""
    return ca.tanh(F / P.umbilical_thrust_tension)
