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


def measure(t: float, xa: np.ndarray, y: np.ndarray, env: np.ndarray, sensors: Any, rng) -> Measurement:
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
        Noise source (seeded by the study).
    """
    hs = sensors.heading_std_rad if sensors else 0.0
    rs = sensors.yaw_rate_std_rads if sensors else 0.0
    vs = sensors.gps_velocity_std_mps if sensors else 0.0
    noise = rng.standard_normal(6) if sensors else np.zeros(6)
    return Measurement(
        t_s=t,
        psi_float=y[OUT_IX["psi_F"]] + hs * noise[0],
        psi_glider=y[OUT_IX["psi_G"]] + hs * noise[1],
        r_float=y[OUT_IX["r_F"]] + rs * noise[2],
        r_glider=y[OUT_IX["r_G"]] + rs * noise[3],
        float_vn=y[OUT_IX["float_vn"]] + vs * noise[4],
        float_ve=y[OUT_IX["float_ve"]] + vs * noise[5],
        rudder=float(xa[12]),
        x_true=xa[:12].copy(),
        env=env,
    )
