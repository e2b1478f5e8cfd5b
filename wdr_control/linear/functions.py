"""CasADi Functions of the linear analysis, built once per vehicle (memoised on the frozen
:class:`~wdr_control.model.ModelParams`)."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..model import ENV_NAMES, ModelParams, WDRModel, build_model
from ..numerics.memo import memo

#: Trim unknowns (the body-frame steady state; headings are free, positions drift).
TRIM_UNKNOWNS = ("phi", "theta", "psi_diff", "u", "v", "p", "q", "delta")


@dataclass(frozen=True)
class ModelFunctions:
    model: WDRModel
    residual: ca.Function  # (z[8], psi_F, env) -> 8 steady-state residuals
    rootfinder: ca.Function  # (z0, [psi_F; env]) -> z
    state_of: ca.Function  # (z, psi_F) -> x (12)
    jacobians: ca.Function  # (x, delta, env) -> (A 12x12, B 12x1), exact (AD)
    outputs: ca.Function  # model.output_fn


@memo(maxsize=8)
def model_functions(P: ModelParams) -> ModelFunctions:
    """Build (once per model) the trim residual, its Newton root finder and the Jacobians of
    the wave-averaged model's ``xdot`` (``build_model(P, "averaged")``)."""
    M = build_model(P, "averaged")
    z = ca.SX.sym("z", len(TRIM_UNKNOWNS))
    psi_F = ca.SX.sym("psi_F")
    phi, theta, dpsi, u, v, p, q, delta = [z[i] for i in range(8)]
    x = ca.vertcat(0, 0, phi, theta, psi_F, psi_F + dpsi, u, v, p, q, 0, 0)
    xd = M.f(x, delta, 0, M.env)
    # xdot[2:4] (attitude rates) and xdot[6:12] (accelerations) vanish; with r_F = r_G = 0
    # the heading rates vanish identically, the position rates are free (drift).
    res = ca.vertcat(xd[2:4], xd[6:12])
    residual = ca.Function("wdr_trim_residual", [z, psi_F, M.env], [res], ["z", "psi_F", "env"], ["res"])
    pp = ca.SX.sym("pp", 1 + len(ENV_NAMES))
    g = ca.Function("wdr_trim_g", [z, pp], [residual(z, pp[0], pp[1:])])
    rf = ca.rootfinder("wdr_trim", "newton", g, {"error_on_fail": False, "abstol": 1e-12, "max_iter": 50})
    state_of = ca.Function("wdr_trim_state", [z, psi_F], [x])
    jac = ca.Function(
        "wdr_jac",
        [M.x, M.delta, M.env],
        [ca.jacobian(M.xdot, M.x), ca.jacobian(M.xdot, M.delta)],
        ["x", "delta", "env"],
        ["A", "B"],
    )
    return ModelFunctions(M, residual, rf, state_of, jac, M.output_fn)
