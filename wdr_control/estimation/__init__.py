"""State and current estimation for model-based heading controllers.

* :class:`PredictionModel` -- the wave-averaged WDR model reduced to the 10 states that
  matter for heading (positions dropped), with the current as a (north, east) vector and an
  optional rudder-offset disturbance, as CasADi Functions (shared by the EKF and the NMPC).
* :class:`CurrentEKF` -- extended Kalman filter on that model, augmented with the current
  (north, east, m/s) and a rudder offset (rad) as random walks: offset-free tracking when
  the current is unknown.  Measurements: float and glider compass and gyro, float GPS velocity.
* :class:`OracleEstimator` -- true state and current, for comparison.
"""

from .ekf import EKF_SUBSTEPS, MEAS_CHANNELS, CurrentEKF, EKFSettings, Estimate, OracleEstimator
from .estimators import make_estimator
from .prediction import MEAS_NAMES, REDUCED_NAMES, RIX, PredictionModel, reduce_state

__all__ = [
    "PredictionModel",
    "REDUCED_NAMES",
    "RIX",
    "MEAS_NAMES",
    "CurrentEKF",
    "OracleEstimator",
    "Estimate",
    "EKFSettings",
    "make_estimator",
    "EKF_SUBSTEPS",
    "MEAS_CHANNELS",
    "reduce_state",
]
