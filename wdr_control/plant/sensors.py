"""What the controller is given at one sample: :class:`Measurement` and the sensor model."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..model import OUT_IX


@dataclass(frozen=True)
class Measurement:
    """What a controller is given at one sample (SI units, radians; headings continuous).

    ``x_true`` and ``env`` are the true model state (``STATE_NAMES``) and environment
    (``ENV_NAMES``), there for an ``oracle`` estimator and for logging only.
    """

    t_s: float  #: s, sample time
    psi_float: float  #: rad, float compass
    psi_glider: float  #: rad, glider compass
    r_float: float  #: rad/s, float gyro
    r_glider: float  #: rad/s, glider gyro
    float_vn: float  #: m/s, float GPS velocity north
    float_ve: float  #: m/s, float GPS velocity east
    rudder: float  #: rad, actual rudder angle (actuator feedback)
    x_true: np.ndarray
    env: np.ndarray


#: the noisy channels in the order of the noise draws, with their output rows (``OUTPUT_NAMES``)
_CHANNELS = ("psi_float", "psi_glider", "r_float", "r_glider", "float_vn", "float_ve")
_ROWS = tuple(OUT_IX[k] for k in ("psi_F", "psi_G", "r_F", "r_G", "float_vn", "float_ve"))
_NO_NOISE = np.zeros(len(_CHANNELS))


def draw_noise(sensors: Any, rng, samples: int) -> np.ndarray:
    """Standard normal draws of every sample of a run (samples x 6, :func:`measure`'s order),
    at once: numpy's generators fill an array in order, so row k is what the k-th of
    ``samples`` successive ``rng.standard_normal(6)`` calls would give.  Zeros (and no draws)
    for perfect sensors (``sensors`` None)."""
    if not sensors:
        return np.zeros((samples, len(_CHANNELS)))
    return rng.standard_normal((samples, len(_CHANNELS)))


def measure(
    t: float, xa: np.ndarray, y: np.ndarray, env: np.ndarray, sensors: Any, rng=None, *, noise=None
) -> Measurement:
    """Sample the sensors.

    Parameters
    ----------
    t : float
        Time (s).
    xa : array (14,)
        Augmented plant state ``[x (12); rudder (rad); t (s)]``.
    y : array
        Model outputs (``OUTPUT_NAMES``) at ``xa``.
    env : array
        True environment vector.
    sensors : Sensors or None
        Noise standard deviations (rad, rad/s, m/s); None for perfect sensors.
    rng : numpy.random.Generator
        Noise source (seeded by the study): six draws when ``noise`` is not given.
    noise : array (6,), optional
        This sample's standard normal draws (a row of :func:`draw_noise`).

    Returns
    -------
    Measurement
    """
    hs = sensors.heading_std_rad if sensors else 0.0
    rs = sensors.yaw_rate_std_rads if sensors else 0.0
    vs = sensors.gps_velocity_std_mps if sensors else 0.0
    if noise is None:
        noise = rng.standard_normal(6) if sensors else _NO_NOISE
    i = _ROWS
    return Measurement(
        t_s=t,
        psi_float=y[i[0]] + hs * noise[0],
        psi_glider=y[i[1]] + hs * noise[1],
        r_float=y[i[2]] + rs * noise[2],
        r_glider=y[i[3]] + rs * noise[3],
        float_vn=y[i[4]] + vs * noise[4],
        float_ve=y[i[5]] + vs * noise[5],
        rudder=float(xa[12]),
        x_true=xa[:12].copy(),
        env=env,
    )
