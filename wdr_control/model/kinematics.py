"""Frames and kinematics of the WDR, Eqs. (2)-(15) of Li et al. (2019).

All functions take and return CasADi expressions (SX or MX) and work on numbers too.
Angles in rad, lengths in m, speeds in m/s.  Frames: float F and glider G are level,
yaw-only frames at the hinges; the system frame O sits at the WDR CG with z_0 along the
umbilical towards the glider, oriented by zyx Euler angles (psi_G, theta, phi).
"""

from __future__ import annotations

import casadi as ca


def rot_x(a):
    """Elementary rotation about x (frame B -> A components)."""
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def rot_y(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def rot_z(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def R_FO(phi, theta, psi):
    """Eq. (2): system frame -> float frame, psi = psi_G - psi_F.
    Entries: alpha=[0,0], beta=[0,1], varpi=[0,2], gamma=[1,0], chi=[1,1], partial=[1,2],
    kappa=[2,1], mu=[2,2]."""
    return rot_z(psi) @ rot_y(theta) @ rot_x(phi)


def R_GO(phi, theta):
    """Eq. (3): system frame -> glider frame (lambda12=[0,1], lambda13=[0,2])."""
    return rot_y(theta) @ rot_x(phi)


def R_NO(phi, theta, psi_G):
    """Eq. (4): system frame -> NED (Fossen zyx with yaw psi_0 = psi_G, Eq. 9)."""
    return rot_z(psi_G) @ rot_y(theta) @ rot_x(phi)


def system_yaw_rate(phi, theta, q, r_G):
    """Eq. (11): yaw rate r of the system frame from psi_0 = psi_G (Eqs. 8-10)."""
    return (ca.cos(theta) * r_G - ca.sin(phi) * q) / ca.cos(phi)


def hinge_velocities_O(u, v, w, p, q, d_F, d_G):
    """Eqs. (6)-(7): velocities of the float and glider hinges, system-frame components."""
    vF = ca.vertcat(u - q * d_F, v + p * d_F, w)
    vG = ca.vertcat(u + q * d_G, v - p * d_G, w)
    return vF, vG


def hinge_accelerations_O(du, dv, dw, dp, dq, p, q, r, d_F, d_G):
    """Eq. (6): a + alpha x r + omega x (omega x r) at the hinges (paper's form, no omega x v term)."""
    aF = ca.vertcat(du - d_F * (dq + r * p), dv + d_F * (dp - r * q), dw + d_F * (p**2 + q**2))
    aG = ca.vertcat(du + d_G * (dq + r * p), dv - d_G * (dp - r * q), dw - d_G * (p**2 + q**2))
    return aF, aG


def heave_velocity(w_F, u, v, p, q, phi, theta, d_F):
    """Eq. (12): CG heave w along z_0 from the prescribed float heave velocity w_F."""
    kappa = ca.cos(theta) * ca.sin(phi)
    mu = ca.cos(theta) * ca.cos(phi)
    return (w_F + ca.sin(theta) * (u - q * d_F) - kappa * (v + p * d_F)) / mu


def heave_acceleration(dw_F, du, dv, dp, dq, p, q, r, phi, theta, d_F):
    """Eq. (13): CG heave acceleration from the float heave acceleration (paper's form)."""
    kappa = ca.cos(theta) * ca.sin(phi)
    mu = ca.cos(theta) * ca.cos(phi)
    return (dw_F + ca.sin(theta) * (du - d_F * (dq + r * p)) - kappa * (dv + d_F * (dp - r * q))) / mu - d_F * (
        p**2 + q**2
    )


def attitude_rates(phi, theta, p, q, r):
    """Eq. (14): Euler-angle rates of the umbilical (phi_dot, theta_dot)."""
    dphi = p + ca.tan(theta) * ca.sin(phi) * q + ca.tan(theta) * ca.cos(phi) * r
    dtheta = ca.cos(phi) * q - ca.sin(phi) * r
    return dphi, dtheta


def position_rates(phi, theta, psi_G, u, v, w):
    """Eq. (15): NED velocity of the system origin (north, east, down)."""
    return R_NO(phi, theta, psi_G) @ ca.vertcat(u, v, w)
