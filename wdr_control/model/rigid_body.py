"""Rigid-body inertia of the WDR: M_RB (Eqs. 17-31), C_RB (Eqs. 33-36) and the additional
forces M-bar (Eqs. 30, 32, 49), in the simplified form of Eqs. (46)-(48):
x_G = y_G = z_G = 0, I_xy = 0, glider CG on the hinge, float CG at x^F_G = x_F on the
float's centre line, I_x = I_y = m_F d_F^2 + m_G d_G^2.  Units: kg, kg m^2, N, N m.
"""

from __future__ import annotations

import casadi as ca

from .params import ModelParams


def rotation_entries(RFO, RGO):
    """Named entries of Eqs. (2)-(3) (Table A1 symbols)."""
    return dict(
        alpha=RFO[0, 0],
        beta=RFO[0, 1],
        varpi=RFO[0, 2],
        gamma=RFO[1, 0],
        chi=RFO[1, 1],
        partial=RFO[1, 2],
        kappa=RFO[2, 1],
        mu=RFO[2, 2],
        l12=RGO[0, 1],
        l13=RGO[0, 2],
    )


def mass_matrix(P: ModelParams, e) -> ca.SX:
    """M_RB, Eqs. (19), (23)-(24), (26), (28)-(29), (31) with (46)-(48)."""
    m, mF, xF, dF = P.m, P.m_F, P.x_F, P.d_F
    I = P.I_xy
    g, c = e["gamma"], e["chi"]
    M = ca.SX.zeros(6, 6) if isinstance(g, ca.SX) else ca.MX.zeros(6, 6)
    M[0, 0] = m  # Eq. (19)
    M[1, 1] = m
    M[2, 2] = I  # Eq. (48): I_x = I_y = m_F d_F^2 + m_G d_G^2
    M[3, 3] = I
    col5 = ca.vertcat(
        mF * xF * g,  # Eq. (23): m_F(-y^F_G alpha + x^F_G gamma)
        mF * xF * c,  # Eq. (23): m_F(-y^F_G beta + x^F_G chi)
        mF * dF * xF * c,  # Eq. (26)
        -mF * dF * xF * g,
    )  # Eq. (26)
    M[0:4, 4] = col5
    M[4, 0:4] = col5.T  # Eq. (29): row 5 mirrors column 5 (symmetric M_RB)
    M[4, 4] = P.Iz_F  # Eq. (29)
    M[5, 5] = P.Iz_G  # Eq. (31); glider columns vanish by (48)
    return M


def coriolis_forces(P: ModelParams, e, nu, w, hv):
    """C_RB(nu) nu, Eqs. (33)-(36) with (46)-(48).

    ``hv`` holds the inertial hinge velocities u_F, v_F, u_G, v_G of Eq. (6).
    ``P.coriolis_block == 'consistent'`` drops C32 and C41 (docs/model.md R6.2-13).
    """
    u, v, p, q, rF, rG = [nu[i] for i in range(6)]
    m, mF, mG, xF, dF, dG = P.m, P.m_F, P.m_G, P.x_F, P.d_F, P.d_G
    uF, vF, uG, vG = hv["u_F"], hv["v_F"], hv["u_G"], hv["v_G"]
    al, be, ga, ch, l12 = e["alpha"], e["beta"], e["gamma"], e["chi"], e["l12"]
    cth = ca.cos(hv["theta"])
    cph = ca.cos(hv["phi"])
    # Eq. (33): 4x4 block with x_G = y_G = 0, I_xz = I_yz = 0
    C14, C23 = m * w, -m * w
    C32, C41 = (m * w, -m * w) if P.coriolis_block == "paper" else (0.0, 0.0)
    # Eq. (34): forces of the bodies' own yaw rates, rotated to O
    C15 = -mF * (xF * rF + vF) * al + mF * uF * ga
    C25 = -mF * (xF * rF + vF) * be + mF * uF * ch
    C16 = -mG * vG * cth
    C26 = -mG * vG * l12 + mG * uG * cph
    # Eq. (35): their moments about the CG
    C35 = dF * mF * (-(xF * rF + vF) * be + uF * ch)
    C45 = dF * mF * ((xF * rF + vF) * al - uF * ga)
    C36 = dG * mG * (vG * l12 - uG * cph)
    C46 = -dG * mG * vG * cth
    # Eq. (36)
    C55 = mF * xF * uF
    return ca.vertcat(
        C14 * q + C15 * rF + C16 * rG,
        C23 * p + C25 * rF + C26 * rG,
        C32 * v + C35 * rF + C36 * rG,
        C41 * u + C45 * rF + C46 * rG,
        C55 * rF,
        0.0,
    )


def additional_forces(P: ModelParams, e, dw, p, q, r):
    """M-bar, Eq. (49) (from Eqs. 30 and 32 with (48)): only the float row is non-zero.

    ``P.eq49_signs == 'derived'`` uses the signs of Eq. (30) (-r terms); 'extracted' the
    '+' printed in the extraction of Eq. (49) (docs/model.md R6.3-17).
    """
    s = -1.0 if P.eq49_signs == "derived" else 1.0
    MF = P.m_F * P.x_F * (e["partial"] * (dw + P.d_F * (p**2 + q**2)) + s * P.d_F * r * (e["gamma"] * p + e["chi"] * q))
    return ca.vertcat(0, 0, 0, 0, MF, 0)
