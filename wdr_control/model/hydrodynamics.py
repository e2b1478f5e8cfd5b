"""Hydrodynamic closure: the body-frame forces of Sec. 3.4 of the paper's Ref. [26]
(not available), written as a documented stand-in.  Coefficients live in the model file.

Forces are physical (N, N m), in each body's own level frame, about its hinge, computed
from velocities relative to the current (Eq. 16 text) and, for added mass (Sec. 4:
0.1 x mass horizontally, 2.1 x mass vertically), from the hinge accelerations of Eq. (6).
"""

from __future__ import annotations

import math

import casadi as ca

from .params import BodyHydro, ModelParams


def _damp(lin, quad, x):
    """Linear + quadratic damping force opposing x: -(lin x + quad |x| x)."""
    return -(lin * x + quad * ca.fabs(x) * x)


def interp_clamped(xs, ys, x):
    """Piecewise-linear interpolation through (xs, ys), constant beyond the ends; ``xs``
    increasing numbers, ``ys`` numbers or CasADi expressions, ``x`` any CasADi type."""
    y = ys[0]
    for i in range(len(xs) - 1):
        slope = (ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i])
        y = y + slope * (ca.fmin(ca.fmax(x, xs[i]), xs[i + 1]) - xs[i])
    return y


def float_forces(P: ModelParams, vel_r, r_F, acc, dr_F, v_orb_clr=0.0, u_orb_sq=0.0):
    """Float X^F, Y^F, N^F about the hinge (the vertical force Z^F is the constraint force of
    the prescribed heave, computed in :func:`~wdr_control.model.wdr.build_model`).

    vel_r: [u, v, w] of the float hinge relative to the water (current, Stokes drift and, in
    the wave-resolved variant, the orbital velocity at the hinge; float frame, m/s).
    v_orb_clr: sway orbital velocity at the centre of lateral resistance minus the one at
    the hinge (m/s): the first-order wave yaw moment of a float in oblique seas.
    u_orb_sq: squared amplitude of the surge orbital velocity (m^2/s^2) in the wave-averaged
    variant, where the orbital flow is not resolved: its mean effect on the quadratic surge
    drag, mean((U + u_a cos)|U + u_a cos|) = U^2 + u_a^2 / 2 for U >= u_a (sign of U kept).
    acc: [du, dv, dw] hinge acceleration (float frame, m/s^2); dr_F yaw acceleration (rad/s^2).
    Lateral resistance and the sway added mass act at a point l = lateral_center_aft behind
    the hinge, so the moment about the hinge is N = -l Y_c: a sideslip v > 0 (flow from
    starboard, glider heading clockwise of the float) turns the float towards the glider
    (weathervaning, docs/model.md R6.3-16).
    """
    h: BodyHydro = P.float_hydro
    a_x = P.added_horizontal * P.m_F
    a_y = P.added_sway_float * P.m_F
    l = h.lateral_center_aft
    v_c = vel_r[1] - v_orb_clr - l * r_F
    Y_c = _damp(h.sway_linear, h.sway_quadratic, v_c) - a_y * (acc[1] - l * dr_F)
    U = vel_r[0]
    X = _damp(h.surge_linear, h.surge_quadratic, U) - h.surge_quadratic * u_orb_sq / 2 * U / ca.sqrt(U**2 + 1e-4)
    X = X - a_x * acc[0]
    N = -l * Y_c - h.yaw_linear * r_F - h.yaw_quadratic * ca.fabs(r_F) * r_F
    return X, Y_c, N


def wind_forces(P: ModelParams, wind_rel, r_F):
    """Wind on the float: quadratic drag of its windage, X = 0.5 rho_a C_D A_x |V| V_x and
    Y = 0.5 rho_a C_D A_y |V| V_y at the centre of effort ``windage_aft`` behind the hinge,
    N = -l_w Y.  ``wind_rel``: wind minus float hinge velocity (float frame, m/s)."""
    vx = wind_rel[0]
    vy = wind_rel[1] + P.windage_aft * r_F
    spd = ca.sqrt(vx**2 + vy**2 + 1e-8)
    q = 0.5 * P.air_density * spd
    X = q * P.windage_surge * vx
    Y = q * P.windage_sway * vy
    return X, Y, -P.windage_aft * Y


def glider_forces(P: ModelParams, vel_r, r_G, acc, heave_quadratic):
    """Glider X^G, Y^G, Z^G, N^G about the hinge (hydrodynamic centre on the hinge, Eq. 48),
    with heave added mass 2.1 m_G, quadratic heave drag ``heave_quadratic`` (N s^2/m^2: of
    the foil rack under the table closure, of the frame alone when the foils are modelled)
    and the Munk moment of sideslip N = -c u_r v_r (turns the glider away from the flow)."""
    h: BodyHydro = P.glider_hydro
    a_h = P.added_horizontal * P.m_G
    a_v = P.added_vertical * P.m_G
    X = _damp(h.surge_linear, h.surge_quadratic, vel_r[0]) - a_h * acc[0]
    Y = _damp(h.sway_linear, h.sway_quadratic, vel_r[1]) - a_h * acc[1]
    Z = _damp(h.heave_linear, heave_quadratic, vel_r[2]) - a_v * acc[2]
    N = -h.yaw_linear * r_G - h.yaw_quadratic * ca.fabs(r_G) * r_G - h.sideslip_moment * vel_r[0] * vel_r[1]
    return ca.vertcat(X, Y, Z), N


def rudder_inflow_angle(P: ModelParams, vel_r, r_G):
    """Inflow angle at the rudder (rad): atan(v_delta / u) with the local sway velocity
    v_delta = v_r - l_delta r_G of the rudder, ``l_delta`` aft of the glider hinge (the
    surge speed is floored at 0.05 m/s so that the angle stays defined at rest)."""
    v_d = vel_r[1] - P.rudder_arm * r_G
    return ca.atan2(v_d, ca.fmax(vel_r[0], 0.05)), v_d


def rudder_forces(P: ModelParams, delta, vel_r, r_G):
    """Eq. (45) with physical signs (docs/model.md R6.3-19) and the inflow angle.

    delta (rad) > 0 turns the robot to starboard.  The effective angle of attack is
    alpha = delta + atan(v_delta / u) (:func:`rudder_inflow_angle`; a sideslip to
    starboard acts like positive rudder), clipped at +-``rudder_stall``.  q = 0.5 rho S V^2
    with V^2 = u^2 + v_delta^2 of the glider's relative flow.  Side force Y = -q C_L(alpha)
    (to port at the stern), yaw moment N = -l_delta Y, drag D = q C_D(alpha) >= 0 opposing
    motion ('resists') or added as printed ('paper').  Returns (X_rudder, Y, N).
    """
    ang, v_d = rudder_inflow_angle(P, vel_r, r_G)
    alpha = ca.fmin(ca.fmax(delta + ang, -P.rudder_stall), P.rudder_stall)
    qd = 0.5 * P.rho * P.S * (vel_r[0] ** 2 + v_d**2)
    CL = P.CL_slope * alpha
    CD = P.CD0 + P.CD2 * alpha**2
    X = -qd * CD if P.rudder_drag == "resists" else qd * CD
    Y = -qd * CL
    N = -P.rudder_arm * Y
    return X, Y, N


def _encounter(omega, k, u_op):
    """Encounter frequency (rad/s) of a wave of frequency ``omega`` and number ``k`` for a
    robot at ``u_op`` (m/s) heading the way the wave travels (the paper's Sec. 4 case)."""
    return omega - k * u_op


def _reference_heave_velocity(P: ModelParams):
    """Heave-velocity amplitude (m/s) of the reference sea (``thrust_H_ref``,
    ``thrust_lambda_ref``) at the operating speed in following seas."""
    k_ref = 2 * math.pi / P.thrust_lambda_ref
    return P.thrust_H_ref / 2 * _encounter(ca.sqrt(9.81 * k_ref), k_ref, P.thrust_u_op)


def _speed_factor(P: ModelParams, V, u_r):
    """1 + k (u_op' - u_r) / u_op' floored at 0, with u_op' = u_op V / V_ref."""
    u_op = P.thrust_u_op * ca.fmax(V, 1e-6) / _reference_heave_velocity(P)
    return ca.fmax(0, 1 + P.thrust_speed_k * (u_op - u_r) / u_op)


def thrust_efficiency_nodes(P: ModelParams):
    """Foil efficiency eta (N s^2/m^2) at the Table 2 points, such that :func:`foil_thrust`
    returns the table's thrust at the operating speed: V = (H_ref / 2) w_e is the
    heave-velocity amplitude at the encounter frequency w_e of the table's wave at the
    operating speed in following seas, eta = T / (V^2 (V/V_ref)^(n-2) factor(V, u_op)); the
    thrust is interpolated in the umbilical length L (any CasADi type).  Returns (w_e nodes
    increasing, eta nodes)."""
    g = 9.81
    V_ref = _reference_heave_velocity(P)
    nodes = []
    for j, lam in enumerate(P.thrust_lengths):
        k = 2 * math.pi / lam
        w_e = _encounter(math.sqrt(g * k), k, P.thrust_u_op)
        V = P.thrust_H_ref / 2 * w_e
        T_j = interp_clamped(P.thrust_umbilicals, P.thrust_table[j], P.L)
        scale = V**2 * (V / V_ref) ** (P.thrust_height_exponent - 2) * _speed_factor(P, V, P.thrust_u_op)
        nodes.append((w_e, T_j / scale))
    nodes.reverse()  # longer waves: lower encounter frequency
    return [n[0] for n in nodes], [n[1] for n in nodes]


def foil_thrust(P: ModelParams, V2, A2, u_r):
    """Mean hydrofoil thrust along x_G (N) from the heave the float imposes on the glider.

    V2 = sum (a_i w_e,i)^2 (m^2/s^2): squared heave-velocity amplitude at the encounter
    frequencies w_e,i; A2 = sum a_i^2 (m^2).  T = eta(w_e) V^2 (V / V_ref)^(n - 2) times the
    speed factor 1 + k (u_op' - u_r) / u_op' (floored at 0), where w_e = sqrt(V2 / A2) is the
    mean encounter frequency, eta the Table 2 efficiency (:func:`thrust_efficiency_nodes`,
    constant beyond the table), n = ``thrust_height_exponent`` and V_ref the heave velocity
    of the reference sea (``thrust_H_ref``, ``thrust_lambda_ref``, following, at u_op); the
    operating speed u_op' = u_op V / V_ref scales with the heave velocity (the foil's angle
    of attack is set by the ratio of heave to forward speed).
    """
    ws, etas = thrust_efficiency_nodes(P)
    V_ref = _reference_heave_velocity(P)
    V = ca.sqrt(V2 + 1e-12)
    w_e = ca.sqrt(V2 / (A2 + 1e-12))
    scale = V2 * (V / V_ref) ** (P.thrust_height_exponent - 2)
    return interp_clamped(ws, etas, w_e) * scale * _speed_factor(P, V, u_r)
