"""The EKF's CasADi functions: the prediction with its covariance, the innovation, the update.

All work on the augmented state ``z`` (:data:`~wdr_control.estimation.augmented_state.Z`,
``NZ`` entries: the reduced state ``xr`` and the disturbance entries ``w`` = current, yaw
biases, ``m``, ``k``, ``j``) and its covariance ``P`` (NZ x NZ, column-major in the buffers).

Prediction (:func:`predict_function`), over one control period ``Ts`` in ``substeps`` RK4
steps with the plant's actuator (the rudder moves from its measured angle toward the command
at the maximum rate, :func:`~wdr_control.plant.actuator.rudder_after_step`, independently of
``z``); the disturbances are random walks (their block of the transition is the identity).
The transition Jacobian ``F = d z_next / d z`` comes from forward sensitivities: RK4
(:func:`~wdr_control.numerics.rk4.rk4`) of the variational equation
``S' = G_x S + [0 | G_w]`` with ``S = d xr / d z`` (10 x NZ, ``S(0) = [I 0]``) and
``G = [G_x | G_w] = d xr_dot / d z`` the augmented right-hand side's Jacobian
(:func:`stage_function`: one SX function, the right-hand side and ``S_dot``, called per RK4
stage), integrated alongside ``xr``.  That is exactly the derivative of the discretised
prediction (the same numbers, to round-off, as AD of the whole period), with generated code
the size of one right-hand-side Jacobian (11 000 operations; AD through the period's chain
of sub-steps generated 1.78 MB of C).  The covariance ``P_pred = F P F' + Qd`` is formed in the same function, so no
Jacobian leaves C.

Measurement update (:func:`innovation_function`, :func:`update_function`): ``nu = y - h(z)``,
``H = dh/dz`` and ``diag(H P H')`` first (the noise adaptation needs them before the noise
covariance ``R`` is formed), then ``S = H P H' + R``, ``K = P H' S^-1``, ``z + K nu`` and the
Joseph form ``(I - K H) P (I - K H)' + K R K'``, symmetrised.
"""

from __future__ import annotations

import casadi as ca

from ..numerics.rk4 import rk4
from ..plant.actuator import rudder_after_step
from .augmented_state import Z
from .disturbances import model_inputs
from .prediction import RIX, PredictionModel

NZ = Z.size
IX = Z.xr  # the reduced state in z
NX = IX.stop - IX.start
NW = NZ - NX  # disturbance entries (after xr)
#: number of measured channels (y = [psi_F, psi_G, r_F, r_G, float_vn, float_ve])
NY = 6


def augmented_inputs(z, env):
    """The prediction model's disturbance inputs of the augmented state ``z`` (symbolic)."""
    return model_inputs(
        z[Z.current],
        z[Z.yaw_bias],
        z[Z.index("float_yaw_error")],
        z[Z.index("rudder_gain_error")],
        env,
        z[Z.index("current_share")],
    )


def augmented_rhs(pred: PredictionModel, z, rudder, env):
    """``xr_dot`` (10) of the augmented state ``z`` with the rudder at ``rudder`` (rad): the
    model sees ``(1 + k)`` times it, ``r_F_dot`` is ``(1 + j)`` times the model's (as in
    :meth:`PredictionModel.step_actuator`)."""
    q = augmented_inputs(z, env)
    xdot = pred.f(z[IX], q.gain * rudder, q.current, q.yaw_bias, q.env)
    iF = RIX["r_F"]
    return ca.vertcat(xdot[:iF], xdot[iF] * q.float_yaw_gain, xdot[iF + 1 :])


def stage_function(pred: PredictionModel) -> ca.Function:
    """SX ``(z, rudder, env, S) -> (xr_dot, S_dot)``: :func:`augmented_rhs` and the
    variational equation ``S_dot = G_x S + [0 | G_w]`` of the sensitivity ``S = d xr / d z``
    (10 x NZ), ``G = [G_x | G_w] = d xr_dot / d z`` (sparse), common subexpressions merged
    (``ca.cse``: the same operations, fewer of them)."""
    z, d, e = ca.SX.sym("z", NZ), ca.SX.sym("rudder"), ca.SX.sym("env", len(pred.env_nominal))
    S = ca.SX.sym("S", NX, NZ)
    f = augmented_rhs(pred, z, d, e)
    G = ca.jacobian(f, z)
    S_dot = ca.mtimes(G[:, :NX], S) + ca.horzcat(ca.SX(NX, NX), G[:, NX:])
    return ca.Function("ekf_stage", [z, d, e, S], ca.cse([f, S_dot]), ["z", "rudder", "env", "S"], ["xr_dot", "S_dot"])


def predict_function(pred: PredictionModel, period_s: float, substeps: int) -> ca.Function:
    """MX ``(z, delta, cmd, env, P, Qd) -> (z_next, P_next, F)``: the prediction over
    ``period_s`` (s) in ``substeps`` RK4 steps from the rudder angle ``delta`` toward the
    command ``cmd`` (rad), ``P_next = F P F' + Qd`` (see the module docstring) and the
    transition Jacobian ``F`` itself (the wave filter's cross-covariance needs it,
    :mod:`~wdr_control.estimation.wave_states`)."""
    stage = stage_function(pred)
    ne = len(pred.env_nominal)
    z0, delta, cmd = ca.MX.sym("z", NZ), ca.MX.sym("delta"), ca.MX.sym("cmd")
    env, P, Qd = ca.MX.sym("env", ne), ca.MX.sym("P", NZ, NZ), ca.MX.sym("Qd", NZ, NZ)
    w = z0[NX:]

    def rhs(X, rudder):
        """The state and its sensitivity side by side, ``X = [xr | S]`` (10 x (1 + NZ))."""
        f, S_dot = stage(ca.vertcat(X[:, 0], w), rudder, env, X[:, 1:])
        return ca.horzcat(f, S_dot)

    h = float(period_s) / substeps
    X = ca.horzcat(z0[IX], ca.MX.eye(NX), ca.MX(NX, NW))
    d = delta
    for _ in range(substeps):
        d_new = rudder_after_step(pred.params, d, cmd, h)
        X = rk4(rhs, X, h, d, 0.5 * (d + d_new), d_new)
        d = d_new
    F = ca.vertcat(X[:, 1:], ca.horzcat(ca.MX(NW, NX), ca.MX.eye(NW)))  # the random walks: identity
    P_next = ca.mtimes(ca.mtimes(F, P), F.T) + Qd
    return ca.Function(
        "ekf_predict",
        [z0, delta, cmd, env, P, Qd],
        [ca.vertcat(X[:, 0], w), ca.densify(P_next), ca.densify(F)],
        ["z", "delta", "cmd", "env", "P", "Qd"],
        ["z_next", "P_next", "F"],
    )


def measurement_function(pred: PredictionModel) -> ca.Function:
    """SX ``(z, delta, env) -> (y, H)``: the predicted measurement and ``H = dy/dz``."""
    z, d, e = ca.SX.sym("z", NZ), ca.SX.sym("delta"), ca.SX.sym("env", len(pred.env_nominal))
    q = augmented_inputs(z, e)
    y = pred.h(z[IX], d, q.current, q.env)
    return ca.Function("ekf_meas", [z, d, e], [y, ca.jacobian(y, z)])


def innovation_function(meas: ca.Function) -> ca.Function:
    """MX ``(z, P, y, delta, env) -> (nu, H, hph)`` from the measurement function ``meas``
    (:func:`measurement_function`): the innovation ``nu = y - h(z)``, ``H`` and
    ``hph = diag(H P H')`` (what the noise adaptation needs)."""
    ne = meas.size1_in(2)
    z, P, y = ca.MX.sym("z", NZ), ca.MX.sym("P", NZ, NZ), ca.MX.sym("y", NY)
    d, e = ca.MX.sym("delta"), ca.MX.sym("env", ne)
    yh, H = meas(z, d, e)
    hph = ca.sum2(ca.mtimes(H, P) * H)  # diag(H P H')
    return ca.Function(
        "ekf_innovation",
        [z, P, y, d, e],
        [y - yh, ca.densify(H), hph],
        ["z", "P", "y", "delta", "env"],
        ["nu", "H", "hph"],
    )


def update_function(nz: int = NZ, name: str = "ekf_update") -> ca.Function:
    """MX ``(z, P, nu, H, R) -> (z_new, P_new)``: the Kalman update with every channel, the
    Joseph form of the covariance, symmetrised (see the module docstring), of a state of
    ``nz`` entries (``NZ``; the wave filter's longer state: ``name`` ``ekf_update_wave``)."""
    z, P, nu = ca.MX.sym("z", nz), ca.MX.sym("P", nz, nz), ca.MX.sym("nu", NY)
    H, R = ca.MX.sym("H", NY, nz), ca.MX.sym("R", NY, NY)
    HP = ca.mtimes(H, P)
    S = ca.mtimes(HP, H.T) + R
    K = ca.solve(S, HP, "qr").T  # S is symmetric: K = P H' S^-1
    I_KH = ca.MX.eye(nz) - ca.mtimes(K, H)
    Pn = ca.mtimes(ca.mtimes(I_KH, P), I_KH.T) + ca.mtimes(ca.mtimes(K, R), K.T)
    return ca.Function(
        name,
        [z, P, nu, H, R],
        [z + ca.mtimes(K, nu), ca.densify(0.5 * (Pn + Pn.T))],
        ["z", "P", "nu", "H", "R"],
        ["z_new", "P_new"],
    )
