"""A float that yields to the umbilical: its heave departs from the wave surface under the
link tension's departure from its static value (docs/model.md, "A float that yields").

The paper prescribes the float's heave as that of the surface wave (Sec. 4, Eq. 12): the
float is a perfect wave follower, however hard the umbilical pulls.  That is the right limit
while the tension stays near its static value, the glider's weight in water ``W``.  In
steeper seas the glider's heave drag and foils load the float by several times ``W`` on the
upstroke and the link snaps taut after a slack phase; a real float is then pulled down into
the wave (its waterplane is a spring) and, past its reserve buoyancy, under it.  The
wave-resolved plant adds the float's heave below the wave surface ``s`` (m, down positive,
the NED sense) and its rate as states, with

    (m_F + a_F) s'' = F_v - W - B(s) - c_F s',      F_v = F cos(phi) cos(theta),

where ``F`` is the link tension (:mod:`.umbilical`), ``B(s)`` the change of the float's
buoyancy, ``rho g A_wp s`` between the limits of the float leaving the water
(``-(m_F g + W)``: no buoyancy left) and going under (``+ B_reserve``), smoothly saturated;
``a_F`` the float's heave added mass and ``c_F`` its heave damping (radiation and viscous).
Unloaded (``F_v = W``, ``s = 0``) the float follows the wave exactly, as in the paper.
The float's heave in Eqs. (12)-(13) is then the wave's plus ``s``.
"""

from __future__ import annotations

import casadi as ca

from .params import ModelParams
from .sea import GRAVITY

#: N: width of the smooth corners of the buoyancy limits (a few per cent of the reserve)
CORNER_N = 25.0


def _softplus(x, width):
    """A smooth max(x, 0) with corners of ``width``: exact to 1e-9 x width beyond 20 widths."""
    return ca.fmax(x, 0) + width * ca.log1p(ca.exp(-ca.fabs(x) / width))


def buoyancy_change(P: ModelParams, s):
    """B(s) (N, up positive on the float): the float's buoyancy beyond its static value when
    it sits ``s`` m (down positive) below the wave surface: ``rho g A_wp s`` within
    ``[-(m_F g + W), B_reserve]``, smoothly saturated."""
    lo = -(P.m_F * GRAVITY + P.W)
    hi = P.float_reserve_buoyancy

    def clipped(force):
        return lo + _softplus(force - lo, CORNER_N) - _softplus(force - hi, CORNER_N)

    # less its (round-off small) value at s = 0: the float at rest on the surface is exactly static
    return clipped(P.rho * GRAVITY * P.float_waterplane_area * s) - clipped(0.0)


def heave_acceleration(P: ModelParams, s, s_dot, F_vertical):
    """s'' (m/s^2, down positive): the float's heave acceleration relative to the wave surface
    under the vertical pull ``F_vertical`` (N, down) of the umbilical."""
    m = P.m_F + P.float_heave_added_mass
    return (F_vertical - P.W - buoyancy_change(P, s) - P.float_heave_damping * s_dot) / m
