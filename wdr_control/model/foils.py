"""Hydrofoil thrust from the glider's own motion through the water (the mechanism of the
paper's Sec. 2: "the relative motion direction between the hydrofoil and the water changes
repeatedly, causing the hydrofoil to rotate ... which makes the lift always forward").

Quasi-steady foils, all rows lumped into one planform area ``A`` (docs/model.md, "Thrust
from the foils"):

* inflow at the glider, body frame of the glider: forward speed ``u_r`` through the water
  and vertical velocity ``w_r`` (down positive) *relative to the water* (the glider's heave
  velocity minus the orbital velocity at its depth);
* inflow angle ``phi = atan2(w_r, u_r)``; the hinged foil pitches with the flow until its
  stop ``beta_s`` (smoothly: pitch ``beta_s tanh(phi / beta_s)``), so the angle of attack
  is ``alpha = phi - beta_s tanh(phi / beta_s)``;
* lift coefficient ``C_L = C_Lmax tanh(a alpha / C_Lmax)`` (slope ``a``, smooth stall at
  ``C_Lmax``), drag ``C_D = C_D0 + k C_L^2``;
* lift perpendicular to the inflow, drag along it: with ``V = sqrt(u_r^2 + w_r^2)``

      X = 0.5 rho A V (C_L w_r - C_D u_r)     (forward, N)
      Z = -0.5 rho A V (C_L u_r + C_D w_r)    (down positive, N: resists the heave).

``C_L`` has the sign of ``w_r``, so the lift's forward part ``C_L w_r`` is >= 0 on the up-
and the down-stroke.  Everything is smooth (CasADi derivatives exist everywhere).
"""

from __future__ import annotations

import math

import casadi as ca

from .params import ModelParams


def foil_forces(P: ModelParams, u_r, w_r):
    """(X forward, Z down) in N of the glider's foils at relative inflow ``u_r`` (m/s,
    forward) and ``w_r`` (m/s, the glider's vertical velocity relative to the water, down
    positive); any CasADi type."""
    V = ca.sqrt(u_r**2 + w_r**2 + 1e-12)
    phi = ca.atan2(w_r, u_r)
    beta_s = P.foil_pitch_stop
    alpha = phi - beta_s * ca.tanh(phi / beta_s)
    CL = P.foil_lift_max * ca.tanh(P.foil_lift_slope * alpha / P.foil_lift_max)
    CD = P.foil_drag_zero + P.foil_drag_induced * CL**2
    q = 0.5 * P.rho * P.foil_area * V
    return q * (CL * w_r - CD * u_r), -q * (CL * u_r + CD * w_r)


def phase_points(n: int) -> list[float]:
    """Midpoints ``s_j = (j + 1/2) pi / n`` of the half wave cycle: the quadrature of
    :func:`mean_foil_thrust` (the thrust is even in the heave, so half a cycle suffices)."""
    return [(j + 0.5) * math.pi / n for j in range(n)]


def mean_foil_thrust(P: ModelParams, u_r, W, n: int = 8):
    """Mean forward foil thrust (N) over a wave cycle of sinusoidal relative heave
    ``w_r = W sin s`` of amplitude ``W`` (m/s) at forward speed ``u_r`` (m/s): the midpoint
    rule with ``n`` points on half a cycle (the wave-averaged model's thrust)."""
    total = 0
    for s in phase_points(n):
        total = total + foil_forces(P, u_r, W * math.sin(s))[0]
    return total / n
