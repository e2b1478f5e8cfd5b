"""Discrete LQI design on the linearised lateral model (the model-based linear baseline).

Plant: :func:`~wdr_control.linear.lateral_model` at the nominal trim, sampled
with a zero-order hold at the controller period T (exact, matrix exponential).  Augmented
with the integral of the controlled heading error z_{k+1} = z_k + T (psi_c,k - psi_set)
(``psi_c`` = psi_F or psi_G).
Gains: ``dlqr`` on the augmented system, weights Q = diag over (psi_c error,
psi_G - psi_F, r_F, r_G, z) and R on the rudder.  State estimate: steady-state Kalman
filter (current-estimator form) from the four yaw measurements psi_F, psi_G, r_F, r_G.
All in SI/rad.

Wave filter (``LQIWeights.wave_yaw_std_rad`` > 0 in waves): the filter's model carries two
wave-frequency yaw oscillators (:mod:`~wdr_control.estimation.wave_model`, one per body) on
top of the lateral model: the compasses measure ``psi + x_w``, the gyros ``r + x_w'``, and the
gains act on the low-frequency states only (the oscillators are neither controllable nor
weighted), so the LQI does not steer the wave yaw.

Preview (:meth:`LQIDesign.preview_gains`): the LQI regulates the state relative to the set
point, so a set-point change ``dr`` between two samples enters that state as the known
disturbance ``-E dr`` (``E``: 1 on both headings).  The LQ-optimal answer to a known future
disturbance sequence adds ``sum_j G_j dr[k+j+1]`` to the command, ``G_j = (R + B'SB)^-1 B'
(A_c')^j S E`` with ``S`` the Riccati solution and ``A_c = A - BK`` (preview control of
Tomizuka; the same cost, so without a change ahead nothing changes).
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg as sla

from ..estimation.wave_model import WaveYawModel, for_sea
from ..linear.linearize import LATERAL_STATES, OUTPUTS, lateral_model
from ..linear.trim import Trim, trim
from ..model import ModelParams
from ..numerics.memo import memo


@dataclass(frozen=True)
class LQIWeights:
    """LQR weights and Kalman-filter noise of the LQI (SI, rad); read from the controller
    file by :class:`~wdr_control.controllers.lqi.LQI` (``controllers/lqi.toml``)."""

    q_heading: float  # 1/rad^2 on psi_F - psi_set
    q_difference: float  # 1/rad^2 on psi_G - psi_F
    q_rate: float  # s^2/rad^2 on r_F and r_G
    q_integral: float  # 1/(rad s)^2 on the error integral
    r_rudder: float  # 1/rad^2 on the rudder
    meas_heading_std_rad: float  # compass noise assumed by the filter
    meas_rate_std_rads: float  # gyro noise assumed by the filter
    process_std: float  # rudder-equivalent process noise (rad)
    wave_yaw_std_rad: float = 0.0  # stationary std of the wave yaw the filter expects (0: no wave filter)
    wave_damping: float = 0.2  # zeta of the wave yaw oscillator


@dataclass(frozen=True)
class LQIDesign:
    period_s: float
    Ad: np.ndarray  # the filter's model: the lateral states, then any wave oscillators
    Bd: np.ndarray
    C: np.ndarray  # y = C x (psi_F, psi_G, r_F, r_G)
    Kx: np.ndarray  # u = -Kx (x - x_ref) - Kz z, on the filter's state (0 on the wave oscillators)
    Kz: float
    M: np.ndarray  # Kalman filter gain (current estimator)
    states: tuple[str, ...]
    trim: Trim
    controlled: str = "psi_F"  # the integrated heading (psi_F or psi_G)
    #: the augmented (with the error integral) sampled model, its LQ weights and Riccati solution
    Aa: np.ndarray | None = None
    Ba: np.ndarray | None = None
    Qa: np.ndarray | None = None
    S: np.ndarray | None = None
    r_rudder: float = 1.0
    #: the wave yaw model of the filter (None: no wave filter)
    wave: WaveYawModel | None = None

    @property
    def n_lateral(self) -> int:
        """Number of lateral (low-frequency) states at the front of the filter's state."""
        return len(self.states)

    def preview_gains(self, steps: int) -> np.ndarray:
        """``G_j`` (rad of rudder per rad of set-point change ``j + 1`` periods ahead, ``j =
        0 .. steps - 1``) of the LQ-optimal set-point feed-forward (module docstring)."""
        Aa, Ba, S = self.Aa, self.Ba, self.S
        K = np.hstack([self.Kx[:, : self.n_lateral], [[self.Kz]]])
        Ac = Aa - Ba @ K
        E = np.zeros(Aa.shape[0])
        E[[self.states.index("psi_F"), self.states.index("psi_G")]] = 1.0
        scale = 1.0 / float(self.r_rudder + (Ba.T @ S @ Ba)[0, 0])
        out = np.zeros(steps)
        v = S @ E  # (A_c')^j S E
        for j in range(steps):
            out[j] = scale * float(Ba[:, 0] @ v)
            v = Ac.T @ v
        return out

    def compensator(self) -> control.StateSpace:
        """Discrete compensator y -> u (reference 0), state [x_hat_pred; z]."""
        n = self.Ad.shape[0]
        I_MC = np.eye(n) - self.M @ self.C
        AK = self.Ad - self.Bd @ self.Kx
        cF = np.zeros((1, self.C.shape[0]))
        cF[0, 0 if self.controlled == "psi_F" else 1] = 1.0  # y = (psi_F, psi_G, r_F, r_G)
        Ac = np.block([[AK @ I_MC, -self.Bd * self.Kz], [np.zeros((1, n)), np.ones((1, 1))]])
        Bc = np.vstack([AK @ self.M, self.period_s * cF])
        Cc = np.hstack([-self.Kx @ I_MC, [[-self.Kz]]])
        Dc = -self.Kx @ self.M
        return control.ss(Ac, Bc, Cc, Dc, self.period_s, inputs=list(OUTPUTS), outputs=["rudder"], name="lqi")

    def loop(self, plant: control.StateSpace | None = None) -> control.StateSpace:
        """Loop transfer function broken at the rudder (negative-feedback convention),
        L = -K(z) G(z), with G the ZOH-sampled ``plant`` (default: the design model)."""
        if plant is None:
            G = control.ss(self.Ad, self.Bd, self.C, np.zeros((self.C.shape[0], 1)), self.period_s)
        else:
            G = control.c2d(plant, self.period_s, "zoh")
        L = control.series(G, self.compensator())
        return control.ss(L.A, L.B, -L.C, -L.D, self.period_s, name="L_lqi")


def design_lqi(
    trim: Trim, period_s: float, w: LQIWeights, controlled: str = "psi_F", wave: WaveYawModel | None = None
) -> LQIDesign:
    """Discrete LQI with a steady-state Kalman filter at a trim point.

    Parameters
    ----------
    trim : Trim
        The operating point (the nominal, current-free trim for the controller).
    period_s : float
        Sample period (s).
    w : LQIWeights
        Weights and noise levels.
    controlled : str
        The controlled heading, "psi_F" or "psi_G" (error weight and integral).
    wave : WaveYawModel, optional
        The wave yaw model of the filter (module docstring); None: no wave filter.

    Returns
    -------
    LQIDesign
        Gains ``Kx``, ``Kz``, filter gain ``M`` and the sampled model.
    """
    lin = lateral_model(trim)
    A, B, C = np.asarray(lin.A), np.asarray(lin.B), np.asarray(lin.C)
    n = A.shape[0]
    E = sla.expm(np.block([[A, B], [np.zeros((1, n + 1))]]) * period_s)
    Ad, Bd = E[:n, :n], E[:n, n:]
    iF, iG = LATERAL_STATES.index("psi_F"), LATERAL_STATES.index("psi_G")
    irF, irG = LATERAL_STATES.index("r_F"), LATERAL_STATES.index("r_G")
    ic = LATERAL_STATES.index(controlled)
    Aa = np.block([[Ad, np.zeros((n, 1))], [period_s * np.eye(1, n, ic), np.ones((1, 1))]])
    Ba = np.vstack([Bd, [[0.0]]])
    Q = np.zeros((n + 1, n + 1))
    Q[ic, ic] += w.q_heading
    dvec = np.zeros(n + 1)
    dvec[iG], dvec[iF] = 1.0, -1.0
    Q += w.q_difference * np.outer(dvec, dvec)
    Q[irF, irF] += w.q_rate
    Q[irG, irG] += w.q_rate
    Q[n, n] += w.q_integral
    K, S, _ = control.dlqr(Aa, Ba, Q, np.array([[w.r_rudder]]))
    K = np.asarray(K)
    Qn = (w.process_std**2) * (Bd @ Bd.T) + 1e-8 * np.eye(n)
    Kx = np.asarray(K[:, :n])
    if wave is not None:  # two wave yaw oscillators, float then glider: [x_w, x_w'] each
        Phi, Qw = wave.discrete(period_s)
        Ad, Qn = sla.block_diag(Ad, Phi, Phi), sla.block_diag(Qn, Qw, Qw)
        Bd = np.vstack([Bd, np.zeros((4, 1))])
        Cw = np.zeros((4, 4))  # rows psi_F, psi_G, r_F, r_G
        Cw[0, 0], Cw[1, 2], Cw[2, 1], Cw[3, 3] = 1.0, 1.0, 1.0, 1.0
        C = np.hstack([C, Cw])
        Kx = np.hstack([Kx, np.zeros((1, 4))])
    Rn = np.diag([w.meas_heading_std_rad**2] * 2 + [w.meas_rate_std_rads**2] * 2)
    Pn = sla.solve_discrete_are(Ad.T, C.T, Qn, Rn)
    M = Pn @ C.T @ np.linalg.inv(C @ Pn @ C.T + Rn)
    return LQIDesign(
        period_s,
        Ad,
        Bd,
        C,
        Kx,
        float(K[0, n]),
        M,
        LATERAL_STATES,
        trim,
        controlled,
        Aa=Aa,
        Ba=Ba,
        Qa=Q,
        S=np.asarray(S),
        r_rudder=w.r_rudder,
        wave=wave,
    )


@memo(16)
def _nominal_design(
    params: ModelParams, env_nominal: tuple[float, ...], period_s: float, w: LQIWeights, controlled: str
) -> LQIDesign:
    env = np.array(env_nominal)
    wave = for_sea(env, w.wave_damping, w.wave_yaw_std_rad) if w.wave_yaw_std_rad > 0 else None
    design = design_lqi(trim(params, env, 0.0), period_s, w, controlled, wave)
    for v in vars(design).values():  # shared by every controller of this key: read-only
        if isinstance(v, np.ndarray):
            v.flags.writeable = False
    return design


def nominal_design(params: ModelParams, env_nominal, period_s: float, w: LQIWeights, controlled: str) -> LQIDesign:
    """:func:`design_lqi` at the straight-running, current-free trim of the design model
    ``params`` in the environment ``env_nominal`` (ENV_NAMES: the trim depends on the waves'
    thrust), memoised in the process (its arrays read-only)."""
    env = tuple(float(x) for x in np.asarray(env_nominal, dtype=float).ravel())
    return _nominal_design(params, env, float(period_s), w, controlled)
