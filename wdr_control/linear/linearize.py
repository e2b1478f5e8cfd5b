"""Linearisation of the wave-averaged WDR model at a trim point, by CasADi's exact
Jacobians of the model's ``xdot`` (Eqs. 14-16), no finite differences.

Returned as a :class:`control.StateSpace` with named signals.  North/east (xi, eta) do not
feed back into the dynamics and are removed.  States (SI, rad, deviations from trim):
``phi, theta, psi_F, psi_G, u, v, p, q, r_F, r_G``; input ``rudder`` (rad); outputs
``psi_float, psi_glider`` (rad) and ``r_float, r_glider`` (rad/s).
"""

from __future__ import annotations

import control
import numpy as np

from ..model import IX, STATE_NAMES
from ..model.signals import signal_name
from .functions import model_functions
from .trim import Trim

LIN_STATES = STATE_NAMES[2:]
_OUT_STATES = ("psi_F", "psi_G", "r_F", "r_G")
#: output labels of the linear models (spelled-out signal names, SI units)
OUTPUTS = tuple(signal_name(s) for s in _OUT_STATES)
#: lateral/yaw states (the rudder-driven part at a symmetric trim)
LATERAL_STATES = ("phi", "psi_F", "psi_G", "v", "p", "r_F", "r_G")


def jacobians(trim: Trim) -> tuple[np.ndarray, np.ndarray]:
    """Full 12x12 A and 12x1 B of the averaged model at ``trim`` (exact AD)."""
    A, B = model_functions(trim.params).jacobians(trim.x, trim.delta, trim.env)
    return np.array(A), np.array(B)


def linearize(trim: Trim, states: tuple[str, ...] = LIN_STATES, name: str = "wdr") -> control.StateSpace:
    """Linear model d(dx)/dt = A dx + B d(delta), y = C dx at ``trim`` on the chosen
    ``states`` (default: all but north/east).  Dropping states other than positions is only
    exact when they are decoupled (check with :func:`coupling`)."""
    A, B = jacobians(trim)
    idx = [IX[s] for s in states]
    C = np.zeros((len(OUTPUTS), len(idx)))
    for i, s in enumerate(_OUT_STATES):
        if s in states:
            C[i, states.index(s)] = 1.0
    return control.ss(
        A[np.ix_(idx, idx)],
        B[idx, :],
        C,
        np.zeros((len(OUTPUTS), 1)),
        name=name,
        states=list(states),
        inputs=["rudder"],
        outputs=list(OUTPUTS),
    )


def coupling(trim: Trim, keep: tuple[str, ...] = LATERAL_STATES) -> float:
    """Largest |A| entry from the dropped states (other than north/east) into ``keep``:
    zero when the kept subsystem is exact."""
    A, _ = jacobians(trim)
    k = [IX[s] for s in keep]
    d = [IX[s] for s in LIN_STATES if s not in keep]
    return float(np.max(np.abs(A[np.ix_(k, d)]))) if d else 0.0


def lateral_model(trim: Trim) -> control.StateSpace:
    """The lateral/yaw subsystem (LATERAL_STATES): surge, pitch and pitch rate are removed;
    exact at a trim without current (surge is decoupled from the rudder to first order)."""
    return linearize(trim, LATERAL_STATES, name="wdr_lateral")


def yaw_subsystem(sys: control.StateSpace, tol: float = 1e-9) -> control.StateSpace:
    """Minimal realisation (rudder -> the four yaw outputs): the modes that the rudder does
    not excite or the yaw outputs do not see are removed (``control.minreal``)."""
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
    # controllable subspace (Krylov basis, orthonormalised), then the observable part of it;
    # done here because control.minreal needs slycot
    T = _krylov_basis(A, B, tol)
    A, B, C = T.T @ A @ T, T.T @ B, C @ T
    S = _krylov_basis(A.T, C.T, tol)
    A, B, C = S.T @ A @ S, S.T @ B, C @ S
    return control.ss(A, B, C, D, name=sys.name + "_yaw", inputs=sys.input_labels, outputs=sys.output_labels)


def _krylov_basis(A: np.ndarray, B: np.ndarray, tol: float) -> np.ndarray:
    """Orthonormal basis of span[B, AB, A^2B, ...] (block Arnoldi with re-orthogonalisation)."""
    n = A.shape[0]
    scale = max(1.0, np.linalg.norm(A, 2))
    Q = np.zeros((n, 0))
    V = B / max(np.linalg.norm(B), 1e-300)
    for _ in range(n):
        for _ in range(2):
            V = V - Q @ (Q.T @ V)
        U, s, _ = np.linalg.svd(V, full_matrices=False)
        keep = s > tol * scale
        if not np.any(keep):
            break
        Qn = U[:, keep]
        Q = np.hstack([Q, Qn])
        if Q.shape[1] >= n:
            break
        V = A @ Qn
    return Q
