"""Hydrodynamic closure: the body-frame forces of Sec. 3.4 of the paper's Ref. [26]
(not available), written as a documented stand-in.  Coefficients live in the model file.

Forces are physical (N, N m), in each body's own level frame, about its hinge, computed
from velocities relative to the current (Eq. 16 text) and, for added mass (Sec. 4:
0.1 x mass horizontally, 2.1 x mass vertically), from the hinge accelerations of Eq. (6).
"""

from __future__ import annotations

import casadi as ca

from .params import BodyHydro, ModelParams


def _damp(lin, quad, x):
    """Linear + quadratic damping force opposing x: -(lin x + quad |x| x)."""
    return -(lin * x + quad * ca.fabs(x) * x)


def float_forces(P: ModelParams, vel_r, r_F, acc):
    """Float X^F, Y^F, Z^F, N^F about the hinge.

    vel_r: [u, v, w] of the float hinge relative to the current (float frame, m/s).
    acc:   [du, dv, dw] hinge acceleration (float frame, m/s^2) for added mass.
    Lateral resistance acts at a point l = lateral_center_aft behind the hinge, so the
    moment about the hinge is N = -l Y_c: a sideslip v > 0 (flow from starboard, glider
    heading clockwise of the float) turns the float towards the glider (weathervaning,
    docs/model.md R6.3-16).  Z^F = 0: the float heave is prescribed by the wave and the
    vertical float force is a constraint force the model does not resolve (docs/model.md).
    """
    h: BodyHydro = P.float_hydro
    a_h = P.added_horizontal * P.m_F
    l = h.lateral_center_aft
    v_c = vel_r[1] - l * r_F
    Y_c = _damp(h.sway_linear, h.sway_quadratic, v_c)
    X = _damp(h.surge_linear, h.surge_quadratic, vel_r[0]) - a_h * acc[0]
    Y = Y_c - a_h * acc[1]
    N = -l * Y_c - h.yaw_linear * r_F - h.yaw_quadratic * ca.fabs(r_F) * r_F
    return ca.vertcat(X, Y, 0), N


def glider_forces(P: ModelParams, vel_r, r_G, acc):
    """Glider X^G, Y^G, Z^G, N^G about the hinge (hydrodynamic centre on the hinge, Eq. 48),
    with heave added mass 2.1 m_G and quadratic heave drag of the foil rack."""
    h: BodyHydro = P.glider_hydro
    a_h = P.added_horizontal * P.m_G
    a_v = P.added_vertical * P.m_G
    X = _damp(h.surge_linear, h.surge_quadratic, vel_r[0]) - a_h * acc[0]
    Y = _damp(h.sway_linear, h.sway_quadratic, vel_r[1]) - a_h * acc[1]
    Z = _damp(h.heave_linear, h.heave_quadratic, vel_r[2]) - a_v * acc[2]
    N = -h.yaw_linear * r_G - h.yaw_quadratic * ca.fabs(r_G) * r_G
    return ca.vertcat(X, Y, Z), N


def rudder_forces(P: ModelParams, delta, inflow):
    """Eq. (45) with physical signs (docs/model.md R6.3-19).

    delta (rad) > 0 turns the robot to starboard.  q = 0.5 rho S v^2 with v the inflow
    speed (relative glider surge speed).  Side force Y = -q C_L(delta) (to port at the
    stern), yaw moment N = -l_delta Y > 0, drag D = q C_D(delta) >= 0 opposing motion
    ('resists') or added as printed ('paper').  Returns (X_rudder, Y, N).
    """
    qd = 0.5 * P.rho * P.S * inflow**2
    CL = P.CL_slope * delta
    CD = P.CD0 + P.CD2 * delta**2
    X = -qd * CD if P.rudder_drag == "resists" else qd * CD
    Y = -qd * CL
    N = -P.rudder_arm * Y
    return X, Y, N


def thrust(P: ModelParams, T_ref, u_r, pulse_phase=None):
    """Hydrofoil thrust along x_G (N): the Table-2 reference thrust (already scaled to the
    wave height, see ModelParams.mean_thrust_reference) times a speed factor
    1 + k (u_op - u_r)/u_op (floored at 0).  With pulse 'heave_squared' (wave-resolved
    only) the thrust is 2 T sin^2(phase): same mean, pulsed at twice the wave frequency."""
    factor = ca.fmax(0, 1 + P.thrust_speed_k * (P.thrust_u_op - u_r) / P.thrust_u_op)
    T = T_ref * factor
    if pulse_phase is not None and P.thrust_pulse == "heave_squared":
        T = 2 * T * ca.sin(pulse_phase) ** 2
    return T
