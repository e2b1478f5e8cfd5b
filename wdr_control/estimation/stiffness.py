"""The prediction model's fastest mode in a sea state, and the RK4 step count it needs.

The glider's yaw rate is damped by its rudder (paper Eqs. (44)-(45), ``rudder_forces``) and
its hydrofoils and hull (the Ref. [26] closure, ``glider_forces``) in proportion to its
speed through the water: at 0.3 m/s the mode's eigenvalue is near -4 /s, at 0.9 m/s near
-14 /s.  RK4 is stable only while ``h lambda >= -2.785``, so a period of 1 s in 2 steps
(h = 0.5 s) is stable below about 0.4 m/s, and in a sea that drives the vehicle faster the
predicted state blows up (docs/nmpc.md, "RK4 step count per sea state and per plan").
:func:`fastest_mode` finds the model's fastest decaying mode in the sea state it will
predict: the wave-averaged model (docs/model.md, "Variants") is rolled out from rest
with the rudder at 0 and at +-its limit, without current, and the eigenvalues of its
Jacobian are taken along the way (:func:`fastest_mode_along`);
:func:`~wdr_control.numerics.rk4.rk4_stable_substeps` turns that into a step count."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..numerics.compile_cache import compile_function
from ..numerics.compiler_flags import fast_flags
from ..numerics.memo import memo
from .prediction import PredictionModel

#: roll-out length (s) and its own RK4 steps per second (stable to -44 /s)
ROLLOUT_S = 150
_ROLLOUT_STEPS_PER_S = 16


@memo(16)
def _jacobian_map(pred: PredictionModel, m: int) -> ca.Function:
    """``pred.f_jac`` mapped over ``m`` states (built once per model and length)."""
    return pred.f_jac.map(m)


def fastest_mode_along(pred: PredictionModel, X, rudder, current, yaw_bias, env) -> complex:
    """The eigenvalue (1/s) of largest magnitude among the decaying modes of the prediction
    model's Jacobian ``d xr_dot / d xr`` at the states ``X`` (nx x m; non-finite columns are
    left out) with the rudder ``rudder`` (rad, m values or one), the current (north, east,
    m/s), the yaw-acceleration biases (rad/s^2) and the environment ``env`` (ENV_NAMES);
    0 when none decays."""
    X = np.asarray(X, float)
    X = X[:, np.isfinite(X).all(axis=0)]
    nx, m = X.shape
    if m == 0:
        return 0j
    rudder = np.broadcast_to(np.asarray(rudder, float).ravel(), (m,)) if np.ndim(rudder) else float(rudder)
    args = (np.asarray(current, float), np.asarray(yaw_bias, float), np.asarray(env, float))
    A = np.array(_jacobian_map(pred, m)(X, rudder, *args)[1]).reshape(nx, m, nx).transpose(1, 0, 2)
    A = A[np.isfinite(A).all(axis=(1, 2))]  # a state where the model has no derivative (at rest in calm water)
    if len(A) == 0:
        return 0j
    eig = np.linalg.eigvals(A).ravel()
    eig = eig[np.isfinite(eig) & (eig.real < 0.0)]
    return complex(eig[np.argmax(abs(eig))]) if eig.size else 0j


#: the roll-outs' current (north, east, m/s): none (the smallest the prediction model takes)
_NO_CURRENT = np.array([1e-7, 0.0])


@memo(16)
def _rollout_step(pred: PredictionModel) -> ca.Function:
    """One RK4 step (``1 / _ROLLOUT_STEPS_PER_S`` s) of the prediction model at a held rudder,
    ``(x, d, env) -> x_next``, compiled: the roll-outs chain it (``mapaccum``), so the C code
    holds one step and builds in about a second, and the arithmetic is the step's own (the
    same operations as the roll-out written out step by step)."""
    x, d = ca.SX.sym("x", pred.nx), ca.SX.sym("d")
    e = ca.SX.sym("env", len(pred.env_nominal))
    x_next = pred.step_ramp(x, d, d, ca.DM(_NO_CURRENT), 1.0 / _ROLLOUT_STEPS_PER_S, 1, e)
    return compile_function(ca.Function("stiffness_step", [x, d, e], [x_next]), opt=fast_flags("-O1"))


@memo(16)
def _rollout(pred: PredictionModel, seconds: int) -> ca.Function:
    """:func:`_rollout_step` accumulated over ``seconds`` s (every step's state)."""
    return _rollout_step(pred).mapaccum(seconds * _ROLLOUT_STEPS_PER_S)


def fastest_mode(pred: PredictionModel, env, rudder_max: float, duration_s: float = ROLLOUT_S) -> complex:
    """The fastest decaying mode (1/s, :func:`fastest_mode_along`) along roll-outs from rest
    (every state 0) of ``duration_s`` s with the rudder held at 0, ``+rudder_max`` and
    ``-rudder_max`` (rad), no current and no biases, in the environment ``env`` (ENV_NAMES;
    waves, mean thrust)."""
    nx, n = pred.nx, int(duration_s)
    roll = _rollout(pred, n)
    env = np.asarray(env, float)
    envs = np.repeat(env.reshape(-1, 1), n * _ROLLOUT_STEPS_PER_S, 1)
    no_current = _NO_CURRENT
    fastest = 0j
    for rudder in (0.0, rudder_max, -rudder_max):
        steps = np.array(roll(np.zeros(nx), rudder, envs))[:, _ROLLOUT_STEPS_PER_S - 1 :: _ROLLOUT_STEPS_PER_S]
        xs = np.hstack([np.zeros((nx, 1)), steps])  # the state every second
        xs = xs[:, : np.cumprod(np.isfinite(xs).all(axis=0)).sum()]  # up to a first non-finite state
        lam = fastest_mode_along(pred, xs, rudder, no_current, np.zeros(2), env)
        if abs(lam) > abs(fastest):
            fastest = lam
    return fastest
