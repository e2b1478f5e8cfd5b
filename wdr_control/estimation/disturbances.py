"""The estimated disturbances and the one place where they become the prediction model's inputs.

The prediction model (:class:`~wdr_control.estimation.PredictionModel`) is offset-free
through five disturbance quantities (not physics: unknowns that make the averaged model agree
with the vehicle in steady state, ``docs/nmpc.md``):

* the current ``c = [c_north, c_east]`` (m/s, flowing toward);
* yaw-acceleration biases ``b = [b_F, b_G]`` (rad/s^2) added to ``r_F_dot`` and ``r_G_dot``;
* the share ``m`` (0..1) of the current that acts on the glider (an entry of the
  environment vector, ``ENV_NAMES``: ``current_on_glider``);
* the rudder-effectiveness error ``k``: the model sees ``(1 + k)`` times the rudder;
* the float yaw-response error ``j``: ``r_F_dot`` is ``(1 + j)`` times the model's.

:func:`model_inputs` turns them into what every prediction takes -- the EKF's (symbolic, from
its augmented state), the NMPC's transcription (symbolic, from its parameter vector), its
cold-start and turn roll-outs, the progress check and the stiffness check (numeric) -- so the
disturbance model is written once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..model import ENV_IX

_IE_SHARE = ENV_IX["current_on_glider"]


@dataclass(frozen=True)
class ModelInputs:
    """The disturbance inputs of one prediction (numeric or CasADi):

    ``current`` (2, m/s north/east), ``dist`` = ``[b_F, b_G, j]`` (rad/s^2, rad/s^2, 1) as the
    shooting interval takes it, ``env`` (ENV_NAMES, with the glider's share of the current),
    ``gain`` = ``1 + k`` (the factor on the rudder angle)."""

    current: Any
    dist: Any
    env: Any
    gain: Any

    @property
    def yaw_bias(self) -> Any:
        """``[b_F, b_G]`` (rad/s^2)."""
        return self.dist[:2]

    @property
    def float_yaw_gain(self) -> Any:
        """``1 + j``: the factor on the model's ``r_F_dot``."""
        return 1.0 + self.dist[2]


def _symbolic(*values) -> bool:
    return any(isinstance(v, (ca.SX, ca.MX, ca.DM)) for v in values)


def model_inputs(current, yaw_bias, j, k, env, share=None) -> ModelInputs:
    """The prediction model's disturbance inputs (:class:`ModelInputs`).

    Parameters
    ----------
    current : (2,) m/s (north, east)
    yaw_bias : (2,) rad/s^2 (float, glider)
    j, k : float yaw-response error, rudder-effectiveness error (dimensionless)
    env : ENV_NAMES vector (waves, mean thrust)
    share : share of the current on the glider (0..1), written into ``env``; None when
        ``env`` carries it already.

    Numeric (numpy) in, numeric out; any CasADi symbol in, CasADi out.
    """
    if _symbolic(current, yaw_bias, j, k, env, share):
        dist = ca.vertcat(yaw_bias, j)
        if share is not None:
            env = ca.vertcat(env[:_IE_SHARE], share, env[_IE_SHARE + 1 :])
        return ModelInputs(current, dist, env, 1.0 + k)
    dist = np.append(np.asarray(yaw_bias, float), float(j))
    env = np.asarray(env, float)
    if share is not None:
        env = env.copy()
        env[_IE_SHARE] = float(share)
    return ModelInputs(np.asarray(current, float), dist, env, 1.0 + float(k))


@dataclass(frozen=True)
class Disturbances:
    """The estimated disturbances (see the module docstring; SI units)."""

    #: m/s, the current (north, east), flowing toward
    current_ne: np.ndarray
    #: rad/s^2, yaw-acceleration biases of the float and the glider
    yaw_bias: np.ndarray
    #: share (0..1) of the current acting on the glider
    current_on_glider: float = 0.0
    #: k: the model sees ``(1 + k)`` times the rudder
    rudder_gain_error: float = 0.0
    #: j: ``r_F_dot`` is ``(1 + j)`` times the model's
    float_yaw_error: float = 0.0

    def inputs(self, env) -> ModelInputs:
        """The prediction model's inputs in the environment ``env`` (ENV_NAMES)."""
        return model_inputs(
            self.current_ne, self.yaw_bias, self.float_yaw_error, self.rudder_gain_error, env, self.current_on_glider
        )
