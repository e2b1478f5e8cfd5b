"""The WDR model, written once as CasADi SX expressions: Eq. (16) solved for the
accelerations with the full configuration-dependent mass matrix (rigid body, Eq. 49 float
term through Eq. 13, and added mass).  One builder serves simulation, linearisation and the
MPC prediction model.

State (Eq. 1), SI units and radians:
    x = [xi, eta, phi, theta, psi_F, psi_G, u, v, p, q, r_F, r_G]
Input: rudder angle delta (rad, > 0 turns to starboard).
Environment vector (constant over a run): see :data:`ENV_NAMES` and :func:`make_env`.
Variants: ``"resolved"`` (float heave from a regular Airy wave, Sec. 4) and ``"averaged"``
(no heave, mean thrust) for trim, linearisation and prediction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from ..numerics.memo import memo
from ..numerics.rk4 import rk4
from . import kinematics as kin
from .forces import assemble, control, restoring
from .hydrodynamics import float_forces, glider_forces, rudder_forces, thrust
from .params import ModelParams
from .rigid_body import additional_forces, coriolis_forces, mass_matrix, rotation_entries
from .signals import ENV_IX, ENV_NAMES, IX, STATE_NAMES

GRAVITY = 9.81


def make_env(P: ModelParams, waves: Any = None, current: Any = None) -> np.ndarray:
    """Environment vector from the study's waves and current (SI, rad).

    ``waves``: object with height_m, length_m, direction_rad (direction travelled toward,
    clockwise from north) or None for calm water (no heave, no thrust).
    ``current``: object with speed_mps, direction_rad (flowing toward), acts_on
    ('float' | 'both') or None.  Deep-water dispersion omega = sqrt(g k) [assumption].
    """
    env = np.zeros(len(ENV_NAMES))
    if waves is not None and waves.height_m > 0:
        k = 2 * math.pi / waves.length_m
        env[ENV_IX["wave_amp_m"]] = waves.height_m / 2
        env[ENV_IX["wave_number_radpm"]] = k
        env[ENV_IX["wave_freq_rads"]] = math.sqrt(GRAVITY * k)
        env[ENV_IX["wave_dir_rad"]] = waves.direction_rad
        env[ENV_IX["thrust_ref_n"]] = P.mean_thrust_reference(waves.height_m, waves.length_m)
    if current is not None:
        env[ENV_IX["current_speed_mps"]] = current.speed_mps
        env[ENV_IX["current_dir_rad"]] = current.direction_rad
        env[ENV_IX["current_on_glider"]] = 1.0 if current.acts_on == "both" else 0.0
    return env


@dataclass
class WDRModel:
    """Symbolic WDR model for one vehicle and variant; build with :func:`build_model`."""

    params: ModelParams
    variant: str
    x: ca.SX
    delta: ca.SX
    t: ca.SX
    env: ca.SX
    xdot: ca.SX
    outputs: ca.SX
    mass_matrix_eff: ca.SX

    nx = 12

    @cached_property
    def f(self) -> ca.Function:
        """xdot = f(x, delta, t, env)."""
        return ca.Function(
            "wdr_f", [self.x, self.delta, self.t, self.env], [self.xdot], ["x", "delta", "t", "env"], ["xdot"]
        )

    @cached_property
    def output_fn(self) -> ca.Function:
        """Named outputs (OUTPUT_NAMES) as a column, from (x, delta, t, env)."""
        return ca.Function(
            "wdr_y", [self.x, self.delta, self.t, self.env], [self.outputs], ["x", "delta", "t", "env"], ["y"]
        )

    def rk4_expr(self, x, delta, t, env, dt):
        """One classical Runge-Kutta step of the model with the rudder held (any CasADi type)."""
        return rk4(lambda x_, tt: self.f(x_, delta, tt, env), x, dt, t, t + dt / 2, t + dt)


@memo(maxsize=16)
def build_model(P: ModelParams, variant: str = "resolved") -> WDRModel:
    """Build (once per vehicle and variant) the symbolic model of Eqs. (1)-(49) with the
    closure of :mod:`~wdr_control.model.hydrodynamics`.

    Parameters
    ----------
    P : ModelParams
        The vehicle (SI units, radians).
    variant : str
        ``"resolved"`` (float heave from a regular Airy wave, Sec. 4) or ``"averaged"``
        (no heave, mean thrust: trim, linearisation, prediction).

    Returns
    -------
    WDRModel
        Symbolic state, input, time, environment, ``xdot`` and outputs.
    """
    if variant not in ("resolved", "averaged"):
        raise ValueError(f"variant must be 'resolved' or 'averaged', got {variant!r}")
    x = ca.SX.sym("x", 12)
    delta = ca.SX.sym("delta")
    t = ca.SX.sym("t")
    env = ca.SX.sym("env", len(ENV_NAMES))
    acc = ca.SX.sym("a", 6)  # Eq. (1): a = [du, dv, dp, dq, drF, drG]
    xi, eta, phi, theta, psi_F, psi_G, u, v, p, q, r_F, r_G = (x[IX[n]] for n in STATE_NAMES)
    A, k, om, beta_w, Vc, beta_c, c_on_G, T_ref = (env[ENV_IX[n]] for n in ENV_NAMES)
    dF, dG = P.d_F, P.d_G

    RFO = kin.R_FO(phi, theta, psi_G - psi_F)  # Eq. (2)
    RGO = kin.R_GO(phi, theta)  # Eq. (3)
    RNO = kin.R_NO(phi, theta, psi_G)  # Eq. (4)
    e = rotation_entries(RFO, RGO)
    r = kin.system_yaw_rate(phi, theta, q, r_G)  # Eq. (11)

    # Float heave from a regular Airy wave at the float hinge [assumption, docs/model.md]
    pF_ned = ca.vertcat(xi, eta, 0) + RNO @ ca.vertcat(0, 0, -dF)  # Eq. (15)
    vF_ned_h = RNO @ ca.vertcat(u - q * dF, v + p * dF, 0)  # Eq. (6), w-part omitted
    if variant == "resolved":
        chi = k * (pF_ned[0] * ca.cos(beta_w) + pF_ned[1] * ca.sin(beta_w)) - om * t
        chi_dot = k * (vF_ned_h[0] * ca.cos(beta_w) + vF_ned_h[1] * ca.sin(beta_w)) - om
        zeta_F = -A * ca.cos(chi)  # NED down: elevation A cos(chi)
        w_F = A * ca.sin(chi) * chi_dot  # d zeta_F / dt along the float's path
        dw_F = A * ca.cos(chi) * chi_dot**2  # slowly varying encounter frequency
    else:
        chi, zeta_F, w_F, dw_F = None, 0 * A, 0 * A, 0 * A

    w = kin.heave_velocity(w_F, u, v, p, q, phi, theta, dF)  # Eq. (12)
    vF_O, vG_O = kin.hinge_velocities_O(u, v, w, p, q, dF, dG)  # Eq. (6)
    vF = RFO @ vF_O
    vG = RGO @ vG_O
    du, dv, dp, dq, drF, drG = [acc[i] for i in range(6)]
    dw = kin.heave_acceleration(dw_F, du, dv, dp, dq, p, q, r, phi, theta, dF)  # Eq. (13)
    aF_O, aG_O = kin.hinge_accelerations_O(du, dv, dw, dp, dq, p, q, r, dF, dG)  # Eq. (6)
    aF = RFO @ aF_O
    aG = RGO @ aG_O

    # Velocities relative to the current (Eq. 16 text), current flowing toward beta_c
    c_ned = ca.vertcat(Vc * ca.cos(beta_c), Vc * ca.sin(beta_c), 0)
    vFr = vF - kin.rot_z(psi_F).T @ c_ned
    vGr = vG - c_on_G * (kin.rot_z(psi_G).T @ c_ned)

    F_f, N_f = float_forces(P, vFr, r_F, aF)
    N_f = N_f - P.added_yaw * P.Iz_F * drF
    F_g, N_g = glider_forces(P, vGr, r_G, aG)
    N_g = N_g - P.added_yaw * P.Iz_G * drG
    f_hyd = assemble(P, RFO, RGO, F_f, N_f, F_g, N_g)  # Eqs. (37)-(39)
    f_g = restoring(P, RFO, RGO)  # Eqs. (40)-(43)
    X_r, Y_r, N_r = rudder_forces(P, delta, vGr[0])  # Eq. (45)
    T = thrust(P, T_ref, vGr[0], chi)
    tau = control(P, RFO, RGO, T + X_r, Y_r, N_r)  # Eq. (44)

    nu = ca.vertcat(u, v, p, q, r_F, r_G)
    hv = dict(u_F=vF[0], v_F=vF[1], u_G=vG[0], v_G=vG[1], theta=theta, phi=phi)
    M = mass_matrix(P, e)  # Eqs. (17)-(31), (46)-(48)
    C = coriolis_forces(P, e, nu, w, hv)  # Eqs. (33)-(36)
    Mbar = additional_forces(P, e, dw, p, q, r)  # Eq. (49)
    # Eq. (16) in the implementable form of docs/model.md R4.1 (physical forces on the right)
    residual = M @ acc + C + Mbar - (f_hyd + f_g + tau)
    M_eff = ca.jacobian(residual, acc)  # affine in a: exact elimination of the
    b = ca.substitute(residual, acc, ca.DM.zeros(6))  # dw loop and of added mass (docs/model.md R6.2-11)
    M_eff = ca.substitute(M_eff, acc, ca.DM.zeros(6))
    accel = ca.solve(M_eff, -b)

    dphi, dtheta = kin.attitude_rates(phi, theta, p, q, r)  # Eq. (14)
    dpos = kin.position_rates(phi, theta, psi_G, u, v, w)  # Eq. (15)
    xdot = ca.vertcat(dpos[0], dpos[1], dphi, dtheta, r_F, r_G, accel)

    vF_ned = kin.rot_z(psi_F) @ vF
    outputs = ca.vertcat(
        psi_F,
        psi_G,
        r_F,
        r_G,
        vF[0],
        vF[1],
        vG[0],
        vG[1],
        theta,
        phi,
        xi,
        eta,
        pF_ned[0],
        pF_ned[1],
        zeta_F,
        T,
        vF_ned[0],
        vF_ned[1],
        w,
        vFr[0],
        vGr[0],
    )
    return WDRModel(P, variant, x, delta, t, env, xdot, outputs, M_eff)
