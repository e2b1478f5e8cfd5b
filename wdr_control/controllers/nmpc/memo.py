"""The NMPC's set-up, memoised in the process: what depends only on the design model and the
settings, never on a scenario's sea, current or set point.

A sweep builds one NMPC per scenario in each worker process; the scenarios share the design
model (the ``[plant]`` varies, the controllers keep theirs) and the settings, so all but the
first rebuild identical CasADi graphs, hash them (``Function.serialize``) to find their
compiled code and load it again.  Here each such *immutable* builder is memoised
(:func:`wdr_control.numerics.memo.memo`: bounded, cleared by ``memo.clear()``):

* :func:`design_prediction`: the prediction model's CasADi functions per design model
  (``ModelParams``, frozen and compared by value); :func:`prediction_model` gives each
  controller its own :class:`~wdr_control.estimation.PredictionModel` over them with its sea
  (``env_nominal``, the current's share on the glider);
* :func:`transcription`: the multiple-shooting transcription per (design model, horizon,
  period, RK4 steps, controlled heading, weights, rudder limits);
* :func:`condensed_data`, :func:`ekf_functions`, :func:`compiled_rollout`: the compiled C
  functions of the condensed QP, the EKF and the rules' roll-outs (each shooting interval a
  chain of calls of one compiled RK4 step, :func:`_compiled_rk4_step`: one build per design
  model serves every transcription, step count and roll-out).

Mutable state is never shared: each controller gets its own solver (its buffers), estimator
(``z``, ``P``), planner and rules; only Functions and transcriptions (whose lazily built
roll-outs are Functions too) are.  Every key holds everything its object is built from;
the compiled ones also hold :func:`compile_key` (the compile setting, ``WDR_CONTROL_NO_COMPILE``,
the cache folder and the C compiler), so a process that changes those gets freshly built
functions.  Test: ``tests/test_setup_memo.py``.
"""

from __future__ import annotations

import copy
import os

import casadi as ca
import numpy as np

from ...estimation import PredictionModel
from ...estimation.ekf import ekf_functions as _ekf_functions
from ...model import ENV_IX, ENV_NAMES, ModelParams
from ...numerics import compile_cache
from ...numerics.compiler_flags import fast_flags
from ...numerics.memo import memo
from .condensed import condensed_qp_data
from .problem import CostWeights, RudderLimits
from .transcription import MultipleShooting


def compile_key(compile: bool) -> tuple:
    """What decides whether and from where :func:`compile_cache.compile_function` loads code:
    part of the key of every memoised compiled function."""
    if not compile:
        return (False,)
    env = os.environ
    return (True, env.get("WDR_CONTROL_NO_COMPILE"), env.get("WDR_CONTROL_CACHE"), compile_cache.compiler())


@memo(4)
def design_prediction(params: ModelParams) -> PredictionModel:
    """The prediction model's CasADi functions (``f``, ``f_jac``, ``h``) of the design model
    ``params``; its ``env_nominal`` is a placeholder (NaN: every function takes the
    environment as an input; a controller's own sea is in :func:`prediction_model`)."""
    return PredictionModel(params, np.full(len(ENV_NAMES), np.nan), current_on_glider=0.0)


def prediction_model(params: ModelParams, env_nominal, current_on_glider: float) -> PredictionModel:
    """``PredictionModel(params, env_nominal, current_on_glider)`` on the memoised functions of
    :func:`design_prediction`: the same object but for the sea it defaults to."""
    pred = copy.copy(design_prediction(params))
    env = np.asarray(env_nominal, dtype=float).copy()
    env[ENV_IX["current_on_glider"]] = float(current_on_glider)
    pred.env_nominal, pred.current_on_glider = env, float(current_on_glider)
    return pred


@memo(32)
def transcription(
    params: ModelParams,
    N: int,
    Ts: float,
    substeps: int,
    i_psi: int,
    i_r: int,
    weights: CostWeights,
    limits: RudderLimits,
) -> MultipleShooting:
    """The transcription (:class:`MultipleShooting`) on the design model's prediction."""
    return MultipleShooting(design_prediction(params), N, Ts, substeps, i_psi, i_r, weights, limits)


@memo(32)
def _condensed_data(ms: MultipleShooting, levenberg: float, compile: bool, key: tuple) -> ca.Function:
    return condensed_qp_data(ms, levenberg, compile)


def condensed_data(ms: MultipleShooting, levenberg: float, compile: bool) -> ca.Function:
    """The condensed QP data function of ``ms`` (:func:`.condensed.condensed_qp_data`), per
    transcription object (memoised by :func:`transcription`)."""
    return _condensed_data(ms, float(levenberg), bool(compile), compile_key(compile))


@memo(16)
def _ekf_functions_memo(params: ModelParams, period_s: float, substeps: int, compile: bool, key: tuple):
    return _ekf_functions(design_prediction(params), period_s, substeps, compile)


def ekf_functions(params: ModelParams, period_s: float, substeps: int, compile: bool) -> tuple:
    """The EKF's compiled functions (:func:`wdr_control.estimation.ekf.ekf_functions`) of the
    design model ``params``, period (s) and RK4 steps per period."""
    return _ekf_functions_memo(params, float(period_s), int(substeps), bool(compile), compile_key(compile))


@memo(8)
def _compiled_rk4_step(pred: PredictionModel, key: tuple) -> ca.Function:
    """One RK4 step of the prediction model, ``(x, h, u0, u_mid, u1, c, [b_F, b_G, j], env) ->
    x_next`` (:meth:`PredictionModel.rk4_step`, ``r_F_dot`` scaled by ``1 + j``), compiled: the
    step length and the rudder are inputs, so every period and RK4 step count shares one build."""
    x, h, u0, um, u1 = ca.SX.sym("x", pred.nx), ca.SX.sym("h"), ca.SX.sym("u0"), ca.SX.sym("um"), ca.SX.sym("u1")
    c, b, e = ca.SX.sym("c", 2), ca.SX.sym("b", 3), ca.SX.sym("env", len(pred.env_nominal))
    x_next = pred.rk4_step(x, h, u0, um, u1, c, e, b[:2], 1.0 + b[2])
    step = ca.Function("nmpc_rk4_step", [x, h, u0, um, u1, c, b, e], [x_next])
    return compile_cache.compile_function(step, opt=fast_flags("-O1"))


@memo(32)
def _compiled_interval(ms: MultipleShooting, key: tuple) -> ca.Function:
    """``ms.interval`` as ``ms.substeps`` calls of :func:`_compiled_rk4_step` with the rudder
    ramping as in :meth:`PredictionModel.step_ramp` (the same operations, in C)."""
    step = _compiled_rk4_step(ms.pred, key)
    x0, d0, d1 = ca.MX.sym("x", ms.nx), ca.MX.sym("d0"), ca.MX.sym("d1")
    c, b, e = ca.MX.sym("c", 2), ca.MX.sym("b", 3), ca.MX.sym("env", len(ms.pred.env_nominal))
    n, h = ms.substeps, ms.Ts / ms.substeps

    def ramp(a):
        return d0 + (d1 - d0) * a

    x = x0
    for i in range(n):
        x = step(x, h, ramp(i / n), ramp((i + 0.5) / n), ramp((i + 1) / n), c, b, e)
    return ca.Function("nmpc_interval_chain", [x0, d0, d1, c, b, e], [x])


@memo(64)
def _compiled_rollout(ms: MultipleShooting, name: str, steps: int, key: tuple) -> ca.Function:
    return _compiled_interval(ms, key).mapaccum(name, steps)


def compiled_rollout(ms, name: str, steps: int, compile: bool) -> ca.Function:
    """``ms.interval_rollout(name, steps)`` (the shooting interval accumulated over ``steps``
    periods), on the compiled interval when ``compile`` (one C build per transcription for
    every roll-out of it; the CasADi virtual machine otherwise)."""
    if not compile:
        return ms.interval_rollout(name, steps)
    return _compiled_rollout(ms, name, int(steps), compile_key(compile))
