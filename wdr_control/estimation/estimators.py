"""The estimator a model-based controller asks for by name (``estimator = ...`` in its file)."""

from __future__ import annotations

import casadi as ca

from .current_oracle import CurrentOracle
from .ekf import EKF_SUBSTEPS, CurrentEKF, EKFSettings, OracleEstimator
from .prediction import PredictionModel


def make_estimator(
    kind: str,
    pred: PredictionModel,
    period_s: float,
    settings: EKFSettings | None = None,
    compile: bool = True,
    substeps: int = EKF_SUBSTEPS,
    functions: tuple[ca.Function, ca.Function, ca.Function, ca.Function] | None = None,
):
    """``"ekf"`` -> :class:`~.ekf.CurrentEKF` (``substeps`` RK4 steps per period; ``functions``: its
    :func:`~.ekf_functions.ekf_functions` when the caller has them already), ``"oracle"`` ->
    :class:`~.ekf.OracleEstimator`, ``"current-oracle"`` ->
    :class:`~.current_oracle.CurrentOracle` (the EKF told the true current: a ceiling, not a
    controller a WDR can have)."""
    if kind == "ekf":
        return CurrentEKF(pred, period_s, settings, substeps=substeps, compile=compile, functions=functions)
    if kind == "oracle":
        return OracleEstimator()
    if kind == "current-oracle":
        return CurrentOracle(pred, period_s, settings, substeps=substeps, compile=compile, functions=functions)
    raise ValueError(f"unknown estimator {kind!r} (expected 'ekf', 'oracle' or 'current-oracle')")
