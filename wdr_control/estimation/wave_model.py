"""The wave-frequency yaw model of a wave filter (the classic ship-autopilot technique; Fossen,
*Handbook of Marine Craft Hydrodynamics and Motion Control*, Sec. 10.4).

A compass or gyro on a WDR measures the low-frequency heading the controller should steer plus
a wave-frequency yaw it cannot and should not remove (first-order wave yaw at the encounter
period, 2-5 s).  A wave filter estimates both: the measured heading is ``psi = psi_LF + x_w``,
the measured yaw rate ``r = r_LF + dx_w/dt``, and ``x_w`` is a lightly damped second-order
oscillator driven by white noise,

    x_w'' + 2 zeta omega_0 x_w' + omega_0^2 x_w = w(t),

whose stationary standard deviation is ``sigma_w`` (rad): the intensity of ``w`` is
``q = 4 zeta omega_0^3 sigma_w^2`` (rad^2/s^3).  Its state ``[x_w, x_w']`` (rad, rad/s) is
sampled exactly at the filter's period (matrix exponential, Van Loan for the noise).  The
controller acts on the low-frequency estimate only.

``omega_0`` is the sea's frequency as the controller's design model knows it (the study's
regular wave, or the equivalent regular wave of an irregular sea: the ``wave_freq_rads`` entry
of the environment vector); ``zeta`` widens the band the filter attributes to the waves, so it
also covers the encounter shift ``k U cos(psi - beta)`` (about +-10 % at 0.3 m/s in 8-m waves)
and the spread of an irregular sea.  SI units, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..model import ENV_IX


@dataclass(frozen=True)
class WaveYawModel:
    """The oscillator of the module docstring: ``omega_rad_s`` (rad/s, > 0), ``damping`` (zeta,
    > 0) and the stationary standard deviation ``std_rad`` (rad) of the wave yaw."""

    omega_rad_s: float
    damping: float
    std_rad: float

    @property
    def intensity(self) -> float:
        """q (rad^2/s^3): white-noise intensity that gives the stationary std ``std_rad``."""
        return 4.0 * self.damping * self.omega_rad_s**3 * self.std_rad**2

    def continuous(self) -> np.ndarray:
        """A (2x2) of ``d/dt [x_w, x_w'] = A [x_w, x_w'] + [0, 1]' w``."""
        w0, z = self.omega_rad_s, self.damping
        return np.array([[0.0, 1.0], [-(w0**2), -2.0 * z * w0]])

    def discrete(self, period_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(Phi, Q) over ``period_s`` s: the exact transition and the exact covariance of the
        noise it accumulates (Van Loan), both 2x2."""
        A = self.continuous()
        G = np.array([[0.0], [1.0]])
        M = np.block([[-A, self.intensity * (G @ G.T)], [np.zeros((2, 2)), A.T]]) * period_s
        E = sla.expm(M)
        Phi = E[2:, 2:].T
        Q = Phi @ E[:2, 2:]
        return Phi, 0.5 * (Q + Q.T)


def sea_frequency(env) -> float:
    """rad/s: the wave frequency of the environment vector (0 in calm water)."""
    env = np.asarray(env, dtype=float).ravel()
    if env[ENV_IX["wave_amp_m"]] <= 0.0:
        return 0.0
    return float(env[ENV_IX["wave_freq_rads"]])


def for_sea(env, damping: float, std_rad: float) -> WaveYawModel | None:
    """The wave yaw model centred on the environment's wave frequency, or None in calm water
    (nothing to filter)."""
    w0 = sea_frequency(env)
    if not (w0 > 0.0 and math.isfinite(w0)):
        return None
    return WaveYawModel(w0, damping, std_rad)
