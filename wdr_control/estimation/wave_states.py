"""The EKF's wave-frequency states: two oscillators of :class:`~.wave_model.WaveYawModel`
appended to the augmented state (the wave filter, ``docs/nmpc.md``).

The filter's state becomes ``[z (NZ, :data:`~.augmented_state.Z`), x_wF, x_wF', x_wG, x_wG']``
(rad, rad/s, rad, rad/s): the float's and the glider's wave-frequency yaw and its rate.  They
are linear and independent of ``z``: over one period ``[x_w, x_w']`` goes to
``Phi [x_w, x_w']`` with the noise covariance ``Q`` (the oscillator's exact sampling,
:meth:`~.wave_model.WaveYawModel.discrete`), and they enter only the measurement:

    psi_F = psi_F_LF + x_wF,   r_F = r_F_LF + x_wF',   psi_G = psi_G_LF + x_wG,   r_G = r_G_LF + x_wG'

(the GPS velocity channels unchanged).  So the filter's transition is ``blkdiag(F, Phi_w)``
(``F`` the compiled prediction's Jacobian of ``z``) and its measurement Jacobian
``[H | H_w]`` with the constant ``H_w`` of ones above; this module does the wave block's part
of the prediction and of the innovation in numpy around the compiled functions (exact: the
same equations as one EKF on the longer state).  The controller plans from ``z`` only: the
low-frequency estimate.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from .wave_model import WaveYawModel

#: wave states appended to z: float (x_w, x_w'), glider (x_w, x_w')
NWAVE = 4
#: measured channel (y = [psi_F, psi_G, r_F, r_G, float_vn, float_ve]) -> the wave state it sees
_CHANNEL_STATE = {0: 0, 2: 1, 1: 2, 3: 3}


class WaveStates:
    """The wave block of the filter for one sea (``model``) at the period ``period_s`` (s),
    ``nz``: the length of the state before it, ``ny``: the number of measured channels."""

    def __init__(self, model: WaveYawModel, period_s: float, nz: int, ny: int):
        self.model = model
        self.nz = nz
        phi, q = model.discrete(period_s)
        #: transition and noise covariance of the four wave states (float and glider blocks)
        self.Phi = sla.block_diag(phi, phi)
        self.Q = sla.block_diag(q, q)
        #: d y / d (wave states): ny x NWAVE
        self.Hw = np.zeros((ny, NWAVE))
        for channel, state in _CHANNEL_STATE.items():
            self.Hw[channel, state] = 1.0

    @property
    def iw(self) -> slice:
        """Where the wave states lie in the filter's state."""
        return slice(self.nz, self.nz + NWAVE)

    def initial_covariance(self) -> np.ndarray:
        """The stationary covariance of the wave states (NWAVE x NWAVE): ``sigma_w^2`` for the
        yaw, ``(omega_0 sigma_w)^2`` for its rate, uncorrelated."""
        m = self.model
        return np.diag(np.tile([m.std_rad**2, (m.omega_rad_s * m.std_rad) ** 2], 2))

    def predict(self, z: np.ndarray, P: np.ndarray, z_pred: np.ndarray, P_pred: np.ndarray, F: np.ndarray):
        """The full state and covariance after one period, from the full ``z``, ``P`` before it
        and the compiled prediction of their low-frequency part (``z_pred``, ``P_pred`` =
        ``F P_zz F' + Qd``, ``F``: NZ x NZ)."""
        iw, n = self.iw, self.nz
        zn = np.empty_like(z)
        zn[:n], zn[iw] = z_pred, self.Phi @ z[iw]
        Pn = np.empty_like(P)
        Pn[:n, :n] = P_pred
        cross = F @ P[:n, iw] @ self.Phi.T
        Pn[:n, iw], Pn[iw, :n] = cross, cross.T
        Pn[iw, iw] = self.Phi @ P[iw, iw] @ self.Phi.T + self.Q
        return zn, Pn

    def innovation(self, z: np.ndarray, P: np.ndarray, nu_lf: np.ndarray, H_lf: np.ndarray):
        """``(nu, H, diag(H P H'))`` of the full state from the compiled innovation of its
        low-frequency part (``nu_lf = y - h(z_LF)``, ``H_lf``: ny x NZ)."""
        H = np.hstack((H_lf, self.Hw))
        nu = nu_lf - self.Hw @ z[self.iw]
        return nu, H, np.einsum("ij,ij->i", H @ P, H)
