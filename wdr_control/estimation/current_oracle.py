"""The current oracle: the EKF told the true current, the rest still estimated.

A ceiling for what a better current estimate could give the NMPC. It is not a controller a
WDR can have. :class:`~wdr_control.estimation.ekf.OracleEstimator` hands the controller the
whole true state and current and sets the yaw biases and model errors to zero. Its
prediction model is then wrong by exactly what those states absorb: the plant mismatch, and
the current's yaw moment on a body the design model gets wrong. It loses the offset-free
property and fails steady-error criteria that the real EKF meets.

This estimator runs the EKF as usual. After every reset and update it replaces what it is
told:

- the current (north, east), from the environment;
- the current's share on the glider, from the environment;
- their covariance rows and columns, set to zero (known exactly).

The state, the yaw biases and the rudder and float-response errors keep being estimated, so
the filter stays offset-free. Imposing the true *state* as well, with or without its
covariance, broke that: steady errors of 1.7–4.8° on the default study and on a sweep case.
SI units, radians.
"""

from __future__ import annotations

import math
from collections.abc import Collection

import numpy as np

from ..model import ENV_IX
from .ekf import IC, IM, CurrentEKF, Estimate

#: the entries of the EKF state the oracle knows: the current (north, east) and its share on the glider
_KNOWN = np.r_[np.arange(IC.start, IC.stop), IM]


class CurrentOracle(CurrentEKF):
    """:class:`CurrentEKF` with the true current imposed after every update (module docstring)."""

    def _impose_current(self, meas) -> None:
        env = np.asarray(meas.env, dtype=float)
        speed, direction = env[ENV_IX["current_speed_mps"]], env[ENV_IX["current_dir_rad"]]
        self.z[IC] = speed * np.array([math.cos(direction), math.sin(direction)])
        self.z[IM] = float(env[ENV_IX["current_on_glider"]])
        self.P[_KNOWN, :] = 0.0
        self.P[:, _KNOWN] = 0.0

    def reset(self, meas, keep_noise: bool = False, invalid: Collection[str] = ()) -> None:
        super().reset(meas, keep_noise=keep_noise, invalid=invalid)
        self._impose_current(meas)

    def step(self, meas, cmd_prev: float, invalid: Collection[str] = ()) -> Estimate:
        super().step(meas, cmd_prev, invalid)
        self._impose_current(meas)
        return self.estimate()
