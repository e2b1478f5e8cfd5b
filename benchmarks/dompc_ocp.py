"""The NMPC's optimal-control problem written for do-mpc (the benchmark's independent
reference; ``pip install ".[bench]"``).

Same prediction (one shooting interval of the project's prediction model, the rudder ramping
from the previous to the new angle), same horizon, weights and limits as
``wdr_control.controllers.nmpc``; do-mpc transcribes it as a discrete-time model and solves the
full NLP with IPOPT at every step.  Cost (as in ``nmpc/problem.py``, with psi at k = 1..N)::

    w_h sum (psi_k - sp_k)^2 + w_dd sum (d_k - d_{k-1})^2 + w_hT (psi_N - sp_N)^2 + w_rT r_N^2
"""

from __future__ import annotations

import numpy as np


class DoMpcOCP:
    """do-mpc MPC of the same problem as an NMPC controller ``ctl`` (its transcription ``ctl.ms``)."""

    def __init__(self, ctl):
        import do_mpc

        ms = ctl.ms
        nx, N, ne = ms.nx, ms.N, len(ms.pred.env_nominal)
        self.ms, self.N, self.nx = ms, N, nx
        model = do_mpc.model.Model("discrete")
        x = model.set_variable("_x", "x", (nx, 1))
        d_prev = model.set_variable("_x", "d_prev")
        d = model.set_variable("_u", "d")
        sp = model.set_variable("_tvp", "sp")
        cur = model.set_variable("_tvp", "cur", (2, 1))
        yb = model.set_variable("_tvp", "yb", (3, 1))  # yaw biases (float, glider), float yaw-response error
        env = model.set_variable("_tvp", "env", (ne, 1))
        gain = model.set_variable("_tvp", "gain")  # rudder effectiveness 1 + k
        model.set_rhs("x", ms.interval(x, gain * d_prev, gain * d, cur, yb, env))
        model.set_rhs("d_prev", d)
        model.setup()
        mpc = do_mpc.controller.MPC(model)
        mpc.settings.n_horizon = N
        mpc.settings.t_step = ms.Ts
        mpc.settings.store_full_solution = False
        mpc.settings.supress_ipopt_output()
        psi, r = x[ctl._ipsi], x[ctl._ir]
        mpc.set_objective(
            lterm=ctl.w_h * (psi - sp) ** 2 + ctl.w_r * r**2 + ctl.w_d * d_prev**2,
            mterm=(ctl.w_h + ctl.w_hT) * (psi - sp) ** 2 + ctl.w_rT * r**2,
        )
        mpc.set_rterm(d=ctl.w_dd)
        mpc.bounds["lower", "_u", "d"] = -ms.angle
        mpc.bounds["upper", "_u", "d"] = ms.angle
        mpc.set_nl_cons("rate_up", d - d_prev, ub=ms.move)
        mpc.set_nl_cons("rate_down", d_prev - d, ub=ms.move)
        self._tvp = mpc.get_tvp_template()
        mpc.set_tvp_fun(lambda t_now: self._tvp)
        mpc.setup()
        self.mpc = mpc

    def solve(self, p: np.ndarray) -> float:
        """First planned rudder (rad) for the project's parameter vector ``p`` (same layout as
        ``MultipleShooting.params``)."""
        N = self.N
        q = self.ms.parts(p)
        x_hat, d_meas, sp = q.x_hat, q.d_meas, q.sp
        cur, yb, env, gain = q.inputs.current, q.inputs.dist, q.inputs.env, float(q.inputs.gain)
        for k in range(N + 1):
            # stage k weighs the state at k; the project's sp[j] belongs to the state at j + 1
            values = {"sp": sp[max(0, k - 1)], "cur": cur, "yb": yb, "env": env, "gain": gain}
            for name, value in values.items():
                self._tvp["_tvp", k, name] = value
        self.mpc.u0 = np.array([[d_meas]])
        u = self.mpc.make_step(np.concatenate([x_hat, [d_meas]]).reshape(-1, 1))
        return float(np.asarray(u).ravel()[0])


def available() -> bool:
    """Whether do-mpc is installed."""
    try:
        import do_mpc  # noqa: F401
    except ImportError:
        return False
    return True


__all__ = ["DoMpcOCP", "available"]
