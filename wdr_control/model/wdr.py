"""The WDR model, written once as CasADi SX expressions: Eq. (16) solved for the
accelerations with the full configuration-dependent mass matrix (rigid body, Eq. 49 float
term through Eq. 13, and added mass).  One builder serves simulation, linearisation and the
MPC prediction model.

State (Eq. 1), SI units and radians:
    x = [xi, eta, phi, theta, psi_F, psi_G, u, v, p, q, r_F, r_G]
and, in the wave-resolved variant only, the extra states :data:`~.signals.AUX_NAMES` (the
umbilical's extension and its rate, :mod:`.umbilical`; the low-passed float velocity that
carries the wave-mean point where the sea is sampled).
Input: rudder angle delta (rad, > 0 turns to starboard).
Environment vector (constant over a run): see :data:`ENV_NAMES` and :func:`make_env`.
Variants: ``"resolved"`` (float heave from a regular Airy wave, Sec. 4) and ``"averaged"``
(no heave, mean thrust) for trim, linearisation and prediction.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from ..numerics.memo import memo
from ..numerics.rk4 import rk4
from . import float_heave, sea
from . import kinematics as kin
from . import sea_phasors as phasors
from .foils import foil_forces, mean_foil_thrust
from .forces import assemble, control, restoring
from .hydrodynamics import (
    float_forces,
    foil_thrust,
    glider_forces,
    interp_clamped,
    rudder_forces,
    rudder_inflow_angle,
    wind_forces,
)
from .params import ModelParams
from .rigid_body import additional_forces, coriolis_forces, mass_matrix, rotation_entries
from .signals import AUX_IX, AUX_NAMES, ENV_IX, ENV_NAMES, IX, STATE_NAMES
from .umbilical import axial_acceleration, link_tension, thrust_transmission

GRAVITY = sea.GRAVITY


def make_sea(waves: Any) -> np.ndarray:
    """The components (:data:`~wdr_control.model.sea.SEA_FIELDS` x n) of a study's sea:
    one for a regular wave, ``waves.components`` for a spectrum (seeded synthesis)."""
    if getattr(waves, "spectrum", "regular") == "regular":
        return sea.regular(waves.height_m, waves.length_m, waves.direction_rad)
    return sea.synthesize(
        waves.significant_height_m,
        waves.peak_period_s,
        peak_enhancement(waves),
        waves.direction_rad,
        waves.spreading_rad,
        waves.components,
        waves.seed,
        n_max=waves.components,
    )


def peak_enhancement(waves: Any) -> float:
    """The JONSWAP peak enhancement of a study's spectrum (Pierson-Moskowitz: 1)."""
    return 1.0 if waves.spectrum == "pierson-moskowitz" else waves.gamma


def is_irregular(waves: Any) -> bool:
    """Whether a study's waves are a spectrum (the plant then takes the sea input)."""
    return waves is not None and getattr(waves, "spectrum", "regular") != "regular"


def sea_input(waves: Any, n_max: int = sea.SEA_MAX) -> np.ndarray:
    """The plant's sea input: the components of an irregular sea, zero-padded to ``n_max``
    (flattened row by row, :data:`~wdr_control.model.sea.SEA_INPUT_FIELDS`)."""
    out = np.zeros((len(sea.SEA_INPUT_FIELDS), n_max))
    a, w, k, b, ph = make_sea(waves)
    n = len(a)
    out[:, :n] = [a, w, k, np.cos(b), np.sin(b), ph]
    return out.ravel()


def make_env(P: ModelParams, waves: Any = None, current: Any = None, wind: Any = None) -> np.ndarray:
    """Environment vector from the study's waves, current and wind (SI, rad).

    ``waves``: object with height_m, length_m, direction_rad (direction travelled toward,
    clockwise from north) and optionally ``spectrum`` and the spectrum's settings
    (:class:`~wdr_control.settings.Waves`), or None for calm water (no heave, no thrust).
    An irregular sea enters as its equivalent regular wave (same mean square elevation and
    heave velocity, :func:`~wdr_control.model.sea.equivalent_regular`) and its Stokes drift.
    ``current``: object with speed_mps, direction_rad (flowing toward), acts_on
    ('float' | 'both') or None.  ``wind``: speed_mps, direction_rad (blowing toward) or None.
    Deep-water dispersion omega = sqrt(g k) [assumption].
    """
    env = np.zeros(len(ENV_NAMES))
    has_waves = waves is not None and (
        getattr(waves, "significant_height_m", 0.0) > 0 if is_irregular(waves) else waves.height_m > 0
    )
    if has_waves:
        comp = make_sea(waves)
        A, om, beta = sea.equivalent_regular(comp)
        env[ENV_IX["wave_amp_m"]] = A
        env[ENV_IX["wave_number_radpm"]] = om**2 / GRAVITY
        env[ENV_IX["wave_freq_rads"]] = om
        env[ENV_IX["wave_dir_rad"]] = beta
        if is_irregular(waves):  # the whole requested spectrum (the components hold only sea.BAND)
            hs, tp, spread = waves.significant_height_m, waves.peak_period_s, waves.spreading_rad
            drift = sea.spectral_stokes_drift(hs, tp, peak_enhancement(waves), waves.direction_rad, spread)
        else:
            drift = sea.stokes_drift(comp)  # a^2 w k along the wave
        env[ENV_IX["stokes_north_mps"]], env[ENV_IX["stokes_east_mps"]] = drift
    if current is not None:
        env[ENV_IX["current_speed_mps"]] = current.speed_mps
        env[ENV_IX["current_dir_rad"]] = current.direction_rad
        env[ENV_IX["current_on_glider"]] = 1.0 if current.acts_on == "both" else 0.0
    if wind is not None:
        env[ENV_IX["wind_speed_mps"]] = wind.speed_mps
        env[ENV_IX["wind_dir_rad"]] = wind.direction_rad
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
    #: the sea input (SEA_INPUT_FIELDS x n_sea, flattened; empty for n_sea = 0)
    sea: ca.SX = None  # type: ignore[assignment]
    n_sea: int = 0
    #: irregular seas only: the phasor reference (:mod:`~wdr_control.model.sea_phasors`), its
    #: exact value at (x, t, sea) and xdot with the phasors taken from the symbolic reference
    sea_ref: ca.SX = None  # type: ignore[assignment]
    sea_ref_expr: ca.SX = None  # type: ignore[assignment]
    xdot_ref: ca.SX = None  # type: ignore[assignment]

    @property
    def nx(self) -> int:
        """Length of the state: 12 (Eq. 1), plus :data:`~.signals.AUX_NAMES` when resolved."""
        return self.x.shape[0]

    @property
    def inputs(self) -> list:
        """The symbolic inputs of :attr:`f` and :attr:`output_fn`."""
        return [self.x, self.delta, self.t, self.env] + ([self.sea] if self.n_sea else [])

    @property
    def input_names(self) -> list[str]:
        return ["x", "delta", "t", "env"] + (["sea"] if self.n_sea else [])

    @cached_property
    def f(self) -> ca.Function:
        """xdot = f(x, delta, t, env[, sea])."""
        return ca.Function("wdr_f", self.inputs, [self.xdot], self.input_names, ["xdot"])

    @cached_property
    def output_fn(self) -> ca.Function:
        """Named outputs (OUTPUT_NAMES) as a column, from (x, delta, t, env[, sea])."""
        return ca.Function("wdr_y", self.inputs, [self.outputs], self.input_names, ["y"])

    def rk4_expr(self, x, delta, t, env, dt, sea_in=None):
        """One classical Runge-Kutta step of the model with the rudder held (any CasADi type)."""
        extra = [sea_in] if self.n_sea else []
        return rk4(lambda x_, tt: self.f(x_, delta, tt, env, *extra), x, dt, t, t + dt / 2, t + dt)


def _components(sea_vec, n: int):
    """Rows (a, omega, k, cos beta, sin beta, phase) of a flattened sea input of n components."""
    return [sea_vec[i * n : (i + 1) * n] for i in range(len(sea.SEA_INPUT_FIELDS))]


@memo(maxsize=16)
def build_model(P: ModelParams, variant: str = "resolved", n_sea: int = 0) -> WDRModel:
    """Build (once per vehicle, variant and sea size) the symbolic model of Eqs. (1)-(49)
    with the closure of :mod:`~wdr_control.model.hydrodynamics`.

    Parameters
    ----------
    P : ModelParams
        The vehicle (SI units, radians).
    variant : str
        ``"resolved"`` (float heave, orbital flow and thrust from the sea) or ``"averaged"``
        (no heave or orbital flow; mean thrust, Stokes drift and wind: trim, linearisation,
        prediction).
    n_sea : int
        0: the sea is the regular wave of ``env``; n > 0 (resolved only): the sea is an input
        ``sea`` of n components (irregular seas, :mod:`~wdr_control.model.sea`).

    Returns
    -------
    WDRModel
        Symbolic state, input, time, environment, ``xdot`` and outputs.
    """
    if variant not in ("resolved", "averaged"):
        raise ValueError(f"variant must be 'resolved' or 'averaged', got {variant!r}")
    if n_sea and variant != "resolved":
        raise ValueError("a sea input needs the 'resolved' variant")
    resolved = variant == "resolved"
    x = ca.SX.sym("x", len(STATE_NAMES) + (len(AUX_NAMES) if resolved else 0))
    delta = ca.SX.sym("delta")
    t = ca.SX.sym("t")
    env = ca.SX.sym("env", len(ENV_NAMES))
    sea_vec = ca.SX.sym("sea", len(sea.SEA_INPUT_FIELDS) * n_sea)
    acc = ca.SX.sym("a", 6)  # Eq. (1): a = [du, dv, dp, dq, drF, drG]
    xi, eta, phi, theta, psi_F, psi_G, u, v, p, q, r_F, r_G = (x[IX[n]] for n in STATE_NAMES)
    E = {n: env[ENV_IX[n]] for n in ENV_NAMES}
    dF, dG = P.d_F, P.d_G

    RFO = kin.R_FO(phi, theta, psi_G - psi_F)  # Eq. (2)
    RGO = kin.R_GO(phi, theta)  # Eq. (3)
    RNO = kin.R_NO(phi, theta, psi_G)  # Eq. (4)
    e = rotation_entries(RFO, RGO)
    r = kin.system_yaw_rate(phi, theta, q, r_G)  # Eq. (11)
    RzF = kin.rot_z(psi_F)

    # The sea at the float hinge [assumption, docs/model.md]: Airy components, deep water
    pF_ned = ca.vertcat(xi, eta, 0) + RNO @ ca.vertcat(0, 0, -dF)  # Eq. (15)
    vF_ned_h = RNO @ ca.vertcat(u - q * dF, v + p * dF, 0)  # Eq. (6), w-part omitted
    l_c = P.float_hydro.lateral_center_aft
    pC_ned = pF_ned[:2] - l_c * ca.vertcat(ca.cos(psi_F), ca.sin(psi_F))  # centre of lateral resistance
    if resolved:
        # Stokes drift once (docs/model.md): the sea is sampled at the float's wave-mean point,
        # which moves with the low-passed float velocity v_mean (first-order Lagrangian
        # kinematics); the float's own orbital excursion then adds no drift of its own, and the
        # surface Stokes drift enters once, explicitly, below
        e_U, de_U = x[AUX_IX["e_U"]], x[AUX_IX["de_U"]]
        v_mean = ca.vertcat(x[AUX_IX["v_mean_n"]], x[AUX_IX["v_mean_e"]])
        p_h = pF_ned[:2] - P.wave_mean_time * v_mean
        p_c, v_sample = p_h + (pC_ned - pF_ned[:2]), v_mean
    else:
        p_h, p_c, v_sample = pF_ned[:2], pC_ned, vF_ned_h
    if n_sea:
        a_w, om_w, k_w, cb_w, sb_w, ph_w = _components(sea_vec, n_sea)
    else:
        a_w, om_w, k_w, b_w = (E[n] for n in ("wave_amp_m", "wave_freq_rads", "wave_number_radpm", "wave_dir_rad"))
        cb_w, sb_w, ph_w = ca.cos(b_w), ca.sin(b_w), 0
    n_ph = max(n_sea, 1)
    ref_exact = phasors.exact(k_w, cb_w, sb_w, om_w, ph_w, p_h, p_c, t)
    # irregular seas: the phasors come from a reference (the plant's RK4 step sets it once per
    # step, sea_phasors); elsewhere the reference is the exact one at the point itself
    sea_ref = ca.SX.sym("sea_ref", phasors.reference_size(n_sea)) if n_sea else ref_exact
    cos_chi, sin_chi, cos_chi_c, _ = phasors.at_points(sea_ref, k_w, cb_w, sb_w, p_h, p_c, n_ph)
    chi_dot = k_w * (v_sample[0] * cb_w + v_sample[1] * sb_w) - om_w  # -encounter frequency
    cb, sb = cb_w, sb_w
    V2 = ca.sum1(ca.vec((a_w * chi_dot) ** 2))  # squared heave-velocity amplitude at encounter
    A2 = ca.sum1(ca.vec(a_w**2))
    orb_h = ca.vertcat(0, 0, 0)  # orbital velocity at the hinge (NED)
    orb_G = ca.vertcat(0, 0, 0)  # orbital velocity at the glider (NED, down positive)
    v_orb_clr = 0
    # deep-water decay of the orbital flow at the glider's depth L cos(phi) cos(theta)
    decay = ca.exp(-k_w * P.L * ca.cos(phi) * ca.cos(theta))
    # averaged variant: squared amplitude of the surge flow relative to the float that the
    # orbital velocity causes (the mean effect on the float's relative-velocity drag of the
    # Eq. (16) text; closure in docs/model.md, the sea as the heading controller sees it): the
    # float follows part of the orbit with the waves, hardly any of it against them; the ratios
    # with and against the waves, per wave frequency, blend with c = cos(psi_F - beta)
    c_w = ca.cos(psi_F) * cb + ca.sin(psi_F) * sb
    if P.averaged_orbital_table is None:
        ratio = P.averaged_orbital_ratio
    else:
        ws, r_with, r_against = P.averaged_orbital_table
        ratio = interp_clamped(ws, r_with, om_w) * (1 + c_w) / 2 + interp_clamped(ws, r_against, om_w) * (1 - c_w) / 2
    u_orb = a_w * om_w * c_w * ratio
    u_orb_sq = ca.sum1(ca.vec(u_orb**2))
    if variant == "resolved":
        elevation = ca.sum1(ca.vec(a_w * cos_chi))
        zeta_F = -elevation  # NED down
        w_F = ca.sum1(ca.vec(a_w * sin_chi * chi_dot))  # d zeta_F / dt along the float's path
        dw_F = ca.sum1(ca.vec(a_w * cos_chi * chi_dot**2))  # slowly varying encounter frequency
        u_orb = a_w * om_w * cos_chi
        orb_h = ca.vertcat(ca.sum1(ca.vec(u_orb * cb)), ca.sum1(ca.vec(u_orb * sb)), 0)
        # first-order wave yaw moment: the sway orbital velocity differs between the hinge
        # and the centre of lateral resistance l behind it
        u_orb_c = a_w * om_w * cos_chi_c
        orb_c = ca.vertcat(ca.sum1(ca.vec(u_orb_c * cb)), ca.sum1(ca.vec(u_orb_c * sb)), 0)
        v_orb_clr = (RzF.T @ (orb_c - orb_h))[1]
        u_orb_G = a_w * om_w * decay * cos_chi
        w_orb_G = -ca.sum1(ca.vec(a_w * om_w * decay * sin_chi))
        orb_G = ca.vertcat(ca.sum1(ca.vec(u_orb_G * cb)), ca.sum1(ca.vec(u_orb_G * sb)), w_orb_G)
        u_orb_sq = 0
    else:
        elevation, zeta_F, w_F, dw_F = 0 * t, 0 * t, 0 * t, 0 * t
    if resolved:  # the link's tension and, if the float yields, its heave below the wave surface
        F_link = link_tension(P, e_U, de_U)
        if P.float_heave == "yielding":
            s_F, ds_F = x[AUX_IX["s_F"]], x[AUX_IX["ds_F"]]
            dds_F = float_heave.heave_acceleration(P, s_F, ds_F, F_link * ca.cos(phi) * ca.cos(theta))
            zeta_F, w_F, dw_F = zeta_F + s_F, w_F + ds_F, dw_F + dds_F
        else:
            ds_F, dds_F = 0 * t, 0 * t

    w = kin.heave_velocity(w_F, u, v, p, q, phi, theta, dF)  # Eq. (12)
    vF_O, vG_O = kin.hinge_velocities_O(u, v, w, p, q, dF, dG)  # Eq. (6)
    vF = RFO @ vF_O
    vG = RGO @ vG_O
    du, dv, dp, dq, drF, drG = [acc[i] for i in range(6)]
    dw = kin.heave_acceleration(dw_F, du, dv, dp, dq, p, q, r, phi, theta, dF)  # Eq. (13)
    aF_O, aG_O = kin.hinge_accelerations_O(du, dv, dw, dp, dq, p, q, r, dF, dG)  # Eq. (6)
    aF = RFO @ aF_O
    aG = RGO @ aG_O

    # Velocities relative to the water (Eq. 16 text): current flowing toward beta_c, on the
    # float also the surface Stokes drift and the orbital velocity of the waves
    Vc, beta_c = E["current_speed_mps"], E["current_dir_rad"]
    c_ned = ca.vertcat(Vc * ca.cos(beta_c), Vc * ca.sin(beta_c), 0)
    stokes = ca.vertcat(E["stokes_north_mps"], E["stokes_east_mps"], 0)
    vFr = vF - RzF.T @ (c_ned + stokes + orb_h)
    vGr = vG - E["current_on_glider"] * (kin.rot_z(psi_G).T @ c_ned)
    if resolved:  # the orbital flow at the glider and its motion along a slack/stretched umbilical
        vGr = vGr - kin.rot_z(psi_G).T @ orb_G + ca.vertcat(0, 0, de_U)
    Vw, beta_a = E["wind_speed_mps"], E["wind_dir_rad"]
    wind_rel = RzF.T @ ca.vertcat(Vw * ca.cos(beta_a), Vw * ca.sin(beta_a), 0) - vF

    X_f, Y_f, N_f = float_forces(P, vFr, r_F, aF, drF, v_orb_clr, u_orb_sq)
    X_a, Y_a, N_a = wind_forces(P, wind_rel, r_F)
    X_F, Y_F = X_f + X_a, Y_f + Y_a
    N_F = N_f + N_a - P.added_yaw * P.Iz_F * drF
    # with the foils modelled, the glider's own heave drag is that of its frame alone
    heave_qd = P.foil_body_heave_quadratic if P.thrust_closure == "foils" else P.glider_hydro.heave_quadratic
    F_g, N_g = glider_forces(P, vGr, r_G, aG, heave_qd)
    N_g = N_g - P.added_yaw * P.Iz_G * drG
    X_r, Y_r, N_r = rudder_forces(P, delta, vGr, r_G)  # Eq. (45)
    if P.thrust_closure == "foils":  # thrust and heave force of the foils (foils.py)
        if resolved:
            T, Z_foil = foil_forces(P, vGr[0], vGr[2])
            F_g = F_g + ca.vertcat(0, 0, Z_foil)
        else:  # the cycle mean of the thrust; the heave force averages out (odd in w_r)
            # inflow amplitude: the glider's heave relative to the water per component (the
            # float's heave at encounter minus the orbital heave at the glider's depth), as one
            # sinusoid of the same mean square (taut umbilical)
            W_rel = ca.sqrt(ca.sum1(ca.vec((a_w * (chi_dot + om_w * decay)) ** 2)) + 1e-12)
            T = mean_foil_thrust(P, vGr[0], W_rel, P.foil_phase_points)
    else:
        T = foil_thrust(P, V2, A2, vGr[0])
        if resolved and P.thrust_pulse == "heave_squared":
            T = T * 2 * w_F**2 / (V2 + 1e-12)  # same mean, pulsed with the heave velocity
    if resolved:  # the thrust reaches the robot only through the taut umbilical
        T = T * thrust_transmission(P, F_link)
    G_ctl = ca.vertcat(T + X_r, Y_r, 0)

    # Z^F: the vertical force that keeps the float on the prescribed surface, from the heave
    # row of the system (along z_0): m (dw - u q + v p) = sum of the z_0 components
    a_z = dw - u * q + v * p
    W_F, W_G = ca.vertcat(0, 0, -P.W), ca.vertcat(0, 0, P.W)  # Eqs. (40)-(41)
    zO_glider = (RGO.T @ (F_g + G_ctl + W_G))[2]
    zO_other = (RFO.T @ (ca.vertcat(X_F, Y_F, 0) + W_F))[2] + zO_glider
    Z_F = (P.m * a_z - zO_other) / RFO[2, 2]
    # umbilical tension: the z_0 row of the glider alone (particle at its hinge)
    tension = zO_glider - P.m_G * (a_z - dG * (p**2 + q**2))

    f_hyd = assemble(P, RFO, RGO, ca.vertcat(X_F, Y_F, Z_F), N_F, F_g, N_g)  # Eqs. (37)-(39)
    f_g = restoring(P, RFO, RGO)  # Eqs. (40)-(43)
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
    Z_F_sol, tension_sol = ca.substitute([Z_F, tension], [acc], [accel])
    slack, w_G_rel = 0 * t, 0 * t
    if resolved:
        e_ddot = axial_acceleration(P, tension_sol, F_link)
        dv_mean = (vF_ned_h[:2] - v_mean) / P.wave_mean_time
        xdot = ca.vertcat(xdot, de_U, e_ddot, dv_mean, ds_F, dds_F)
        tension_sol, slack, w_G_rel = F_link, ca.fmax(-e_U, 0), vGr[2]

    vF_ned = RzF @ vF
    inflow, _ = rudder_inflow_angle(P, vGr, r_G)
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
        elevation,
        tension_sol,
        inflow,
        Z_F_sol,
        slack,
        w_G_rel,
    )
    model = WDRModel(P, variant, x, delta, t, env, xdot, outputs, M_eff, sea_vec, n_sea)
    if n_sea:  # the general-purpose expressions evaluate the sea at the point itself
        model.sea_ref, model.sea_ref_expr, model.xdot_ref = sea_ref, ref_exact, xdot
        model.xdot, model.outputs, model.mass_matrix_eff = ca.substitute([xdot, outputs, M_eff], [sea_ref], [ref_exact])
    return model
