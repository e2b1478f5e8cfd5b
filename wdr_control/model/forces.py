"""Assembly of body-frame forces into the six DOFs, Eqs. (37)-(39), used for the
hydrodynamic forces, the restoring forces (Eqs. 40-43) and the control forces (Eqs. 44-45).
All vectors are physical forces (N) and moments (N m) acting on the WDR (right-hand side of
Eq. 16, docs/model.md R4.1).
"""

from __future__ import annotations

import casadi as ca

from .params import ModelParams


def assemble(P: ModelParams, RFO, RGO, F_float, N_float, F_glider, N_glider):
    """Eqs. (37)-(38): rotate the body forces to O, sum forces (rows 1-2) and the moments
    r x F about the CG (rows 3-4); the yaw moments enter rows 5-6 directly.

    ``F_float``/``F_glider``: [X, Y, Z] in the body's own frame (N).  With
    ``P.z_in_translation`` false, the vertical forces are dropped from rows 1-2 as in the
    extracted Eq. (39).
    """
    FO_F = RFO.T @ F_float  # Eq. (37), O_F R = (F_O R)^T, Eq. (5)
    FO_G = RGO.T @ F_glider
    fx = FO_F[0] + FO_G[0]
    fy = FO_F[1] + FO_G[1]
    if not P.z_in_translation:  # extracted Eq. (39): no Z in rows 1-2 (rows 3-4 keep them)
        fx = fx - RFO[2, 0] * F_float[2] - RGO[2, 0] * F_glider[2]
        fy = fy - RFO[2, 1] * F_float[2] - RGO[2, 1] * F_glider[2]
    dF, dG = P.d_F, P.d_G
    # r^F = [0,0,-d_F], r^G = [0,0,d_G]:  r^F x F = [d_F F_y, -d_F F_x, 0], r^G x F = [-d_G F_y, d_G F_x, 0]
    roll = dF * FO_F[1] - dG * FO_G[1]
    pitch = -dF * FO_F[0] + dG * FO_G[0]
    return ca.vertcat(fx, fy, roll, pitch, N_float, N_glider)


def restoring(P: ModelParams, RFO, RGO):
    """Eqs. (40)-(43): float net buoyancy [0,0,-W] and glider weight in water [0,0,W];
    the result is the physical restoring moment -(d_F+d_G)[kappa W, s_theta W] (Eq. 42)."""
    return assemble(P, RFO, RGO, ca.vertcat(0, 0, -P.W), 0, ca.vertcat(0, 0, P.W), 0)


def control(P: ModelParams, RFO, RGO, X_tau, Y_tau, N_tau):
    """Eq. (44): the glider's thrust and rudder forces assembled like Eq. (39) with Z_tau = 0."""
    return assemble(P, RFO, RGO, ca.vertcat(0, 0, 0), 0, ca.vertcat(X_tau, Y_tau, 0), N_tau)
