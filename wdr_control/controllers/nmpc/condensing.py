"""The condensed QP data of the NMPC as two compiled pieces that every RK4 step count shares.

Gauss-Newton on the multiple-shooting transcription (``docs/nmpc.md``).  The linearised
dynamics of period ``k`` (rudder ramping from ``D_{k-1}`` to ``D_k``, the model sees the
rudder times the gain ``1 + k``) are ``dx[k+1] = A_k dx[k] + B0_k dd[k-1] + B1_k dd[k] +
defect_k``; with ``dx[0]`` = estimate minus guess they condense into ``dx = s + S dd`` and
the dense QP of the ``N`` rudder steps is ``H = J'J + levenberg I``, ``g = J'r0``, ``J = dr/dd``
(the residuals ``r`` of :func:`~.problem.residuals` are linear in the decision vector).

Two functions, neither of which depends on the number of RK4 steps per period:

* :func:`horizon_substep` -- ONE classical RK4 step (``h`` s, the rudder ramp at the
  fractions ``a0, am, a1`` of the period) of every interval's state and of its forward
  sensitivity ``S = d x / d (x_k, d0, d1)`` (nx x (nx + 2)).  Each stage is
  :func:`stage_sensitivity` mapped over the intervals: unrolled SX of the model's
  right-hand side and Jacobian ``pred.f_jac`` and the product ``A S`` over the 69 nonzeros
  of the 10 x 10 model Jacobian (CasADi's generic sparse ``mtimes`` on MX walked sparsity
  patterns and copied: 6.1 M of the earlier 14.1 M instructions), the RK4 sums folded in.
  The step length and ramp fractions are inputs, so ``n`` steps per period are ``n`` calls
  with ``h = Ts / n``, ``a = i/n, (i + 1/2)/n, (i + 1)/n``: the generated code holds the
  model once (one stage, ~10 k operations, 8 k of them the model Jacobian), and an NMPC
  that may switch between step counts compiles it once instead of one library per count.
  The stage is kept as one function called four times per step rather than one SX function
  of the whole step: that would be 4 x larger and gcc time grows faster than the code.
* :func:`condense` -- from the interval sensitivities to ``(H, g, X0, S)``: the recursion as
  one SX stage ``mapaccum``-ed over ``k`` (a loop, not ``N`` copies), ``S_k``'s columns
  kept by age so that the ``B`` terms have fixed places; ``S`` stacked is then viewed with
  its structural lower-triangular sparsity (``dd[j]`` acts from period ``j + 1`` on), so
  ``J = Jr_x S + Jr_d`` (``Jr`` the constant residual Jacobian split into its state and
  rudder columns) and ``J'J`` are sparse products that skip the zeros (the state part of
  ``J`` has only the rows of residuals on states); ``r0 = r(w) + Jr_x s``.  A row-blocked
  dense ``J'J`` was tried: no fewer instructions at -O1..-O3.

:func:`~.condensed.condensed_qp_function` chains them into ``(w, p) -> (H, g, X0, S)``: the
outputs of the earlier single MX function of each step count, equal to round-off (sums in
another order; ``tests/test_condensing.py`` keeps the earlier construction and compares;
default study: 8.5 M instructions per call instead of 14.1 M, ``benchmarks/bench_qp_data.py``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ...estimation import RIX, PredictionModel
from .transcription import MultipleShooting

#: entries of the ``step`` input of :func:`horizon_substep`: ramp fractions at the
#: start, middle and end of the RK4 step, and the step length h (s)
STEP_INPUTS = ("a0", "am", "a1", "h")


def stage_sensitivity(pred: PredictionModel) -> ca.Function:
    """``(x, S, k, K, c_k, acc, Acc, c_acc, d0, d1, a, c, b, env) -> (f, F, acc_next, Acc_next)``:
    one RK4 stage of the prediction model and of its forward sensitivity, at the stage point
    ``(x + c_k k, S + c_k K)`` (``k, K`` the previous stage's; ``c_k`` = 0, h/2 or h):

    * ``f`` the right-hand side at that state and the rudder ``d0 + (d1 - d0) a`` (rad; ``a``
      the ramp fraction), current ``c`` (m/s), ``b = [b_F, b_G, j]`` (``r_F_dot`` scaled by
      ``1 + j``), ``env`` (ENV_NAMES);
    * ``F = A S + B [0, 1 - a, a]`` with ``(A, B)`` the model Jacobian ``pred.f_jac`` and ``S``
      the sensitivity ``d x / d (x_k, d0, d1)`` (nx x (nx + 2)) -- unrolled SX, which
      multiplies only the nonzeros of ``A``;
    * the RK4 sums ``acc + c_acc f`` and ``Acc + c_acc F`` (``c_acc`` = 1, 2, 2, 1).
    """
    nx = pred.nx
    x, S = ca.SX.sym("x", nx), ca.SX.sym("S", nx, nx + 2)
    k, K, ck = ca.SX.sym("k", nx), ca.SX.sym("K", nx, nx + 2), ca.SX.sym("c_k")
    acc, Acc, cacc = ca.SX.sym("acc", nx), ca.SX.sym("Acc", nx, nx + 2), ca.SX.sym("c_acc")
    d0, d1, a = ca.SX.sym("d0"), ca.SX.sym("d1"), ca.SX.sym("a")
    c, b, e = ca.SX.sym("c", 2), ca.SX.sym("b", 3), ca.SX.sym("env", len(pred.env_nominal))
    iF = RIX["r_F"]
    xs, Ss = x + ck * k, S + ck * K
    f, A, B = pred.f_jac(xs, d0 + (d1 - d0) * a, c, b[:2], e)
    f[iF], B[iF] = f[iF] * (1.0 + b[2]), B[iF] * (1.0 + b[2])
    A[iF, :] = A[iF, :] * (1.0 + b[2])
    F = ca.mtimes(A, Ss) + ca.mtimes(B, ca.horzcat(ca.SX.zeros(1, nx), 1.0 - a, a))
    names = ["x", "S", "k", "K", "c_k", "acc", "Acc", "c_acc", "d0", "d1", "a", "c", "b", "env"]
    return ca.Function(
        "nmpc_stage_sens",
        [x, S, k, K, ck, acc, Acc, cacc, d0, d1, a, c, b, e],
        [f, F, acc + cacc * f, Acc + cacc * F],
        names,
        ["f", "F", "acc_next", "Acc_next"],
        {"cse": True},
    )


def substep_schedule(substeps: int, period_s: float) -> list[np.ndarray]:
    """The ``step`` inputs of :func:`horizon_substep` for ``substeps`` RK4 steps over one
    period of ``period_s`` s (the fractions and step length of the earlier code, to the bit)."""
    h = period_s / substeps
    return [np.array([i / substeps, (i + 0.5) / substeps, (i + 1) / substeps, h], float) for i in range(substeps)]


def horizon_substep(ms: MultipleShooting) -> ca.Function:
    """``(w, p, x, S, step) -> (x_next, S_next)``: one classical RK4 step (and its forward
    sensitivity) of every shooting interval of the horizon at once: ``x`` nx x N, ``S``
    nx x (nx + 2) N side by side, ``step = [a0, am, a1, h]`` (:data:`STEP_INPUTS`), the
    rudder ramps, current, disturbances and environment taken from ``(w, p)``.  Each RK4
    stage is :func:`stage_sensitivity` mapped over the intervals (a loop in the generated
    code); independent of the step count."""
    nx, N = ms.nx, ms.N
    x, S, st = ca.MX.sym("x", nx, N), ca.MX.sym("S", nx, (nx + 2) * N), ca.MX.sym("step", len(STEP_INPUTS))
    a0, am, a1, h = (st[i] for i in range(len(STEP_INPUTS)))
    _, d0, d1, c, b, e = ms._interval_args()
    F = stage_sensitivity(ms.pred).map(N, "serial")
    zx, zS = ca.DM.zeros(nx, N), ca.DM.zeros(nx, (nx + 2) * N)
    # k1 at (x, S); k2, k3 at + h/2 the previous stage; k4 at + h k3; sums k1 + 2 k2 + 2 k3 + k4
    k, K, acc, Acc = F(x, S, zx, zS, 0.0, zx, zS, 1.0, d0, d1, a0, c, b, e)
    for ck, a, cacc in ((h / 2, am, 2.0), (h / 2, am, 2.0), (h, a1, 1.0)):
        k, K, acc, Acc = F(x, S, k, K, ck, acc, Acc, cacc, d0, d1, a, c, b, e)
    xn, Sn = x + h / 6 * acc, S + h / 6 * Acc
    return ca.Function(
        f"nmpc_horizon_substep_{N}",
        [ms.w, ms.p, x, S, st],
        [xn, Sn],
        ["w", "p", "x", "S", "step"],
        ["x_next", "S_next"],
    )


def _condense_stage(nx: int, N: int) -> ca.Function:
    """``(S, s, J, x_end, x_next, gain) -> (S_next, s_next)``: one period ``k`` of the
    condensing recursion ``S_{k+1} = A S_k + gain B1 e_k' + gain B0 e_{k-1}'``,
    ``s_{k+1} = A s_k + x_end - x_next`` (``J = [A, B0, B1]`` the interval sensitivity;
    ``x_end`` the interval's end state, ``x_next`` the next node: their difference is the
    defect).  The columns of ``S`` are by age, column ``q`` holding ``dx / dd[k - 1 - q]``: the
    new step enters column 0 and the older ones move one column on, so the ``B`` terms have
    fixed places (no one-hot products) and ``N`` columns hold every period's."""
    S, s, J = ca.SX.sym("S", nx, N), ca.SX.sym("s", nx), ca.SX.sym("J", nx, nx + 2)
    xe, xn, gain = ca.SX.sym("x_end", nx), ca.SX.sym("x_next", nx), ca.SX.sym("gain")
    A = J[:, :nx]
    AS = ca.mtimes(A, S[:, : N - 1])
    Sn = ca.horzcat(gain * J[:, nx + 1], AS[:, 0] + gain * J[:, nx], AS[:, 1:]) if N > 1 else gain * J[:, nx + 1]
    sn = ca.mtimes(A, s) + xe - xn
    return ca.Function("nmpc_condense_stage", [S, s, J, xe, xn, gain], [Sn, sn], {"cse": True})


def condense(ms: MultipleShooting, levenberg: float) -> ca.Function:
    """``(w, p, x_end, J) -> (H, g, X0, S)`` from the interval end states ``x_end``
    (nx x N) and sensitivities ``J`` (nx x (nx + 2) N) at the guess ``w``: the dense QP in the
    rudder steps and the affine state update ``X = X0 + S dd`` (X stacked per period,
    nx (N + 1)); see the module docstring."""
    nx, N = ms.nx, ms.N
    w, p, X = ms.w, ms.p, ms.X
    xe, Jall = ca.MX.sym("x_end", nx, N), ca.MX.sym("J", nx, (nx + 2) * N)
    stages = _condense_stage(nx, N).mapaccum("nmpc_condense", N, [0, 1], [0, 1], {"base": N})
    s0 = ms.x_hat - X[:, 0]
    Sk, sk = stages(ca.MX(nx, N), s0, Jall, xe, X[:, 1:], ms.inputs.gain)
    # S_k (k = 1..N, columns by age) side by side -> stacked (nx (N + 1) x N, S_0 = 0) with
    # the structural sparsity of period k: the columns j < k
    rows, cols, src = [], [], []
    for k in range(1, N + 1):
        for j in range(k):
            for i in range(nx):
                rows.append(k * nx + i)
                cols.append(j)
                src.append(((k - 1) * N + (k - 1 - j)) * nx + i)
    sp = ca.Sparsity.triplet(nx * (N + 1), N, rows, cols)
    order = np.lexsort((np.array(rows), np.array(cols)))  # CasADi's column-major nonzero order
    S_all = ca.MX(sp, ca.vec(Sk)[np.array(src)[order].tolist()])
    s_all = ca.vertcat(s0, ca.vec(sk))
    # the residuals are linear: J = Jr_x S + Jr_d, and r0 (at the updated point) = r(w) + Jr_x s
    Jr = ms.residual_jacobian()
    Jr_x, Jr_d = Jr[:, ms.ix.ravel().tolist()], Jr[:, ms.id.tolist()]
    r0 = ms.residuals + ca.mtimes(Jr_x, s_all)
    Jx = ca.mtimes(Jr_x, S_all)
    JxT = Jx.T
    H = ca.mtimes(JxT, Jx) + ca.DM(ca.mtimes(Jr_d.T, Jr_d)) + levenberg * ca.DM.eye(N)
    if ca.sparsify(ca.mtimes(Jr_x.T, Jr_d)).nnz():  # residuals on both states and rudder
        cross = ca.mtimes(JxT, Jr_d)
        H = H + cross + cross.T
    g = ca.mtimes(JxT, r0) + ca.mtimes(Jr_d.T, r0)
    X0 = ca.vec(X) + s_all
    return ca.Function(
        f"nmpc_condense_{N}",
        [w, p, xe, Jall],
        [ca.densify(H), ca.densify(g), ca.densify(X0), ca.densify(S_all)],
        ["w", "p", "x_end", "J"],
        ["H", "g", "X0", "S"],
    )
