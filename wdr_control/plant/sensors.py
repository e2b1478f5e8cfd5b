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
_ROW_INDEX = np.array(_ROWS)
_NO_NOISE = np.zeros(len(_CHANNELS))


def draw_noise(sensors: Any, rng, samples: int) -> np.ndarray:
    """Standard normal draws of every sample of a run (samples x 6, :func:`measure`'s order),
    at once: numpy's generators fill an array in order, so row k is what the k-th of
    ``samples`` successive ``rng.standard_normal(6)`` calls would give.  Zeros (and no draws)
    for perfect sensors (``sensors`` None)."""
    if not sensors:
        return np.zeros((samples, len(_CHANNELS)))
    return rng.standard_normal((samples, len(_CHANNELS)))


def noise_scales(sensors: Any) -> np.ndarray:
    """The standard deviations of the six noisy channels in :func:`measure`'s order (rad,
    rad/s, m/s; zeros for perfect sensors ``None``)."""
    hs = sensors.heading_std_rad if sensors else 0.0
    rs = sensors.yaw_rate_std_rads if sensors else 0.0
    vs = sensors.gps_velocity_std_mps if sensors else 0.0
    return np.array([hs, hs, rs, rs, vs, vs])


def measure(
    t: float, xa: np.ndarray, y: np.ndarray, env: np.ndarray, sensors: Any, rng=None, *, noise=None, offsets=None
) -> Measurement:
    """Sample the sensors.

    Parameters
    ----------
    t : float
        Time (s).
    xa : array (NXA,)
        Augmented plant state ``[x (12); rudder (rad); t (s)]``.
    y : array
        Model outputs (``OUTPUT_NAMES``) at ``xa``.
    env : array
        True environment vector.
    sensors : Sensors or None
        Noise standard deviations (rad, rad/s, m/s); None for perfect sensors.
    rng : numpy.random.Generator
        Noise source (seeded by the study): six draws when neither ``noise`` nor ``offsets``
        is given.
    noise : array (6,), optional
        This sample's standard normal draws (a row of :func:`draw_noise`).
    offsets : array (6,), optional
        This sample's noise in the channels' units, ``noise_scales(sensors) * noise`` (a row
        of that product over a whole run's draws, which is the same numbers).

    Returns
    -------
    Measurement
        Channel ``j`` is ``y[row j] + std_j * noise_j`` (numpy doubles, element by element
        as one array expression).
    """
    if offsets is None:
        if noise is None:
            noise = rng.standard_normal(6) if sensors else _NO_NOISE
        offsets = noise_scales(sensors) * noise
    psi_f, psi_g, r_f, r_g, vn, ve = y[_ROW_INDEX] + offsets
    return Measurement(
        t_s=t,
        psi_float=psi_f,
        psi_glider=psi_g,
        r_float=r_f,
        r_glider=r_g,
        float_vn=vn,
        float_ve=ve,
        rudder=float(xa[12]),
        x_true=xa[:12].copy(),
        env=env,
    )
