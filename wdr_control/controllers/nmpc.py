"""Nonlinear MPC of the float (or glider) heading on the wave-averaged WDR model.

Scheme (see ``docs/nmpc.md``)
-----------------------------
* Prediction model: ``build_model(P, "averaged")`` -- the same CasADi equations as the
  plant -- reduced to the 10 heading states (:class:`~wdr_control.estimation.PredictionModel`),
  with the current (north, east, m/s) and a rudder offset (rad) from the estimator as
  parameters.
* Multiple shooting over ``N = horizon_steps`` periods of ``Ts = period_s``; RK4 with
  ``substeps`` per period; within period ``k`` the rudder ramps linearly from ``d[k-1]`` to
  ``d[k]`` (``d[-1]`` = measured rudder), matching the rate-limited actuator.
* Cost (least squares, rad and rad/s)::

      sum_k  w_h (psi[k] - sp[k])^2 + w_dd (d[k] - d[k-1])^2 + w_r r[k]^2 + w_d d[k]^2
      + w_hT (psi[N] - sp[N])^2 + w_rT r[N]^2

  with ``sp[k]`` the set-point schedule at ``t + k Ts`` (known ahead), unwrapped to lie
  within pi of the current heading estimate (wrapped error).
* Hard constraints: ``|d[k]| <= rudder_max``, ``|d[k] - d[k-1]| <= rudder_rate_max * Ts``
  (model file).
* Solver ``"rti"`` (default): real-time iteration -- ``sqp_iterations`` (default 1) SQP steps
  per sample with a Gauss-Newton Hessian, QP by CasADi's ``qrqp``; the Jacobians and the QP
  data are one CasADi Function compiled to C and cached on disk (keyed by the serialized
  graph = model + settings).  Warm start from the shifted previous solution.  ``"ipopt"``:
  full NLP with exact Hessian (slow; for comparison).
* A failed, non-finite or slow (> ``max_solve_ms``) solve falls back to the shifted previous
  plan; failures are counted and reported in words.
"""
from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np

from wdr_control import compiled
from wdr_control.estimation import PredictionModel, RIX, make_estimator
from wdr_control.estimation.ekf import EKFSettings
from wdr_control.tomlcheck import TableReader

from .base import ControlContext, Controller, Measurement, Setpoint, wrap_pi

SOLVERS = ("rti", "ipopt")
ESTIMATORS = ("ekf", "oracle")
_IGNORED_KEYS = ("type", "name", "file", "class", "label", "description")


class NMPC(Controller):
    """Nonlinear MPC of the float heading (settings: ``controllers/nmpc.toml``).

    Settings (all optional; SI units, rad):
      period_s (1.0 s), horizon_steps (40), substeps (2), solver ("rti" | "ipopt"),
      sqp_iterations (1), initial_iterations (10), weight_heading (1/rad^2),
      weight_rudder_rate (1/rad^2), weight_rudder (1/rad^2), weight_yaw_rate (s^2/rad^2),
      weight_terminal_heading, weight_terminal_yaw_rate, levenberg (QP regularisation),
      max_solve_ms (ms), estimator ("ekf" | "oracle"), current_acts_on ("float" | "both"),
      compile (true), and the EKF noise settings in an ``[ekf]`` table (see EKFSettings).
    """

    target = "float"

    def __init__(self, name: str, settings: dict, context: ControlContext):
        super().__init__(name, settings, context)
        r = TableReader(settings or {}, context.source)
        self.period_s = r.number("period_s", 1.0, positive=True, unit="s")
        self.N = r.integer("horizon_steps", 40, min=1, max=500)
        self.substeps = r.integer("substeps", 2, min=1, max=50)
        self.solver = r.string("solver", "rti", choices=SOLVERS)
        self.sqp_iterations = r.integer("sqp_iterations", 1, min=1, max=100)
        self.initial_iterations = r.integer("initial_iterations", 10, min=1, max=200)
        self.w_h = r.number("weight_heading", 1.0, positive=True, unit="1/rad^2")
        self.w_dd = r.number("weight_rudder_rate", 2.0, nonnegative=True, unit="1/rad^2")
        self.w_d = r.number("weight_rudder", 0.0, nonnegative=True, unit="1/rad^2")
        self.w_r = r.number("weight_yaw_rate", 0.0, nonnegative=True, unit="s^2/rad^2")
        self.w_hT = r.number("weight_terminal_heading", 10.0, nonnegative=True, unit="1/rad^2")
        self.w_rT = r.number("weight_terminal_yaw_rate", 100.0, nonnegative=True, unit="s^2/rad^2")
        self.levenberg = r.number("levenberg", 1e-6, nonnegative=True)
        self.max_solve_ms = r.number("max_solve_ms", 500.0, positive=True, unit="ms")
        self.estimator_kind = r.string("estimator", "ekf", choices=ESTIMATORS)
        acts_on = r.string("current_acts_on", "float", choices=("float", "both"))
        self.use_compile = r.boolean("compile", True)
        ekf = EKFSettings()
        er = r.table("ekf")
        if er is not None:
            for key, default in vars(EKFSettings()).items():
                if isinstance(default, bool):
                    setattr(ekf, key, er.boolean(key, default))
                else:
                    setattr(ekf, key, er.number(key, default, nonnegative=True))
            er.finish()
        r.finish(allowed_extra=_IGNORED_KEYS)
        if self.period_s * self.N < 30.0 - 1e-9:
            import warnings
            warnings.warn(f"{context.source}: NMPC horizon {self.period_s * self.N:g} s is shorter than 30 s")
        sp = context.setpoint
        self.target = sp.target if sp is not None and sp.target in ("float", "glider") else "float"
        self._ipsi = RIX["psi_F"] if self.target == "float" else RIX["psi_G"]
        self._ir = RIX["r_F"] if self.target == "float" else RIX["r_G"]
        P = context.params
        self.P = P
        t0 = time.perf_counter()
        before = dict(compiled.LAST_BUILD_S)
        self.pred = PredictionModel(P, context.env_nominal, current_on_glider=(acts_on == "both"))
        self.estimator = make_estimator(self.estimator_kind, self.pred, self.period_s, context.sensors,
                                        ekf, x0=context.x0, compile=self.use_compile)
        self._build()
        #: seconds spent setting up (includes C compilation on a cold cache)
        self.setup_s = time.perf_counter() - t0
        #: seconds of fresh C compilation (0 when every artefact came from the cache)
        self.build_s = sum(v for k, v in compiled.LAST_BUILD_S.items() if before.get(k) != v)
        self.reset()

    # ----------------------------------------------------------------- building
    def _build(self) -> None:
        nx, N, Ts = self.pred.nx, self.N, self.period_s
        P = self.P
        # one shooting interval as an SX Function, mapped over the horizon
        xs, d0, d1, c = ca.SX.sym("x", nx), ca.SX.sym("d0"), ca.SX.sym("d1"), ca.SX.sym("c", 2)
        Fk = ca.Function("nmpc_interval", [xs, d0, d1, c],
                         [self.pred.step_ramp(xs, d0, d1, c, Ts, self.substeps)])
        self._interval = Fk
        Fmap = Fk.map(N)
        nw = nx * (N + 1) + N
        w = ca.MX.sym("w", nw)
        npar = nx + 1 + 2 + 1 + N
        p = ca.MX.sym("p", npar)
        # interleaved layout [X0, D0, X1, D1, ..., X_{N-1}, D_{N-1}, X_N] (banded KKT)
        blk = nx + 1
        ix = np.array([[k * blk + i for i in range(nx)] for k in range(N + 1)])
        idd = np.array([k * blk + nx for k in range(N)])
        self._ix, self._id = ix, idd
        X = ca.horzcat(*[w[ix[k].tolist()] for k in range(N + 1)])       # nx x (N+1)
        D = ca.vertcat(*[w[int(i)] for i in idd])                          # N
        x_hat, d_meas, cur, bias = p[:nx], p[nx], p[nx + 1:nx + 3], p[nx + 3]
        spv = p[nx + 4:nx + 4 + N]
        Dprev = ca.vertcat(d_meas, D[:-1])
        Xn = Fmap(X[:, :N], (Dprev + bias).T, (D + bias).T, ca.repmat(cur, 1, N))
        g_dyn = ca.vec(X[:, 1:] - Xn)
        g = ca.vertcat(X[:, 0] - x_hat, g_dyn, D - Dprev)
        ng_eq = nx * (N + 1)
        rate = P.rudder_rate_max * Ts
        self._lbg = np.concatenate([np.zeros(ng_eq), -rate * np.ones(N)])
        self._ubg = np.concatenate([np.zeros(ng_eq), rate * np.ones(N)])
        psi = X[self._ipsi, 1:].T
        rr = X[self._ir, 1:].T
        res = [math.sqrt(self.w_h) * (psi - spv), math.sqrt(self.w_dd) * (D - Dprev)]
        if self.w_d > 0:
            res.append(math.sqrt(self.w_d) * D)
        if self.w_r > 0:
            res.append(math.sqrt(self.w_r) * rr)
        res += [math.sqrt(self.w_hT) * (psi[-1] - spv[-1]), math.sqrt(self.w_rT) * rr[-1]]
        resv = ca.vertcat(*res)
        lbw = -np.inf * np.ones(nw)
        ubw = np.inf * np.ones(nw)
        lbw[idd], ubw[idd] = -P.rudder_max, P.rudder_max
        self._lbw, self._ubw = lbw, ubw
        self.nw, self.npar = nw, npar
        if self.solver == "rti":
            # Gauss-Newton data.  The residuals are linear in w, so Jr and H = Jr'Jr are
            # constant; the dynamics Jacobian comes from an SX Jacobian of one interval,
            # mapped over the horizon and placed into A through a linear stand-in of g.
            xn_s = Fk(xs, d0, d1, c)
            FJ = ca.Function("nmpc_interval_jac", [xs, d0, d1, c],
                             [xn_s, ca.jacobian(xn_s, ca.vertcat(xs, d0, d1))])
            Xn2, Jall = FJ.map(N)(X[:, :N], (Dprev + bias).T, (D + bias).T, ca.repmat(cur, 1, N))
            wl = ca.MX.sym("wl", nw)
            Xl = ca.horzcat(*[wl[ix[k].tolist()] for k in range(N + 1)])
            Dl = ca.vertcat(*[wl[int(i)] for i in idd])
            Dlp = ca.vertcat(0, Dl[:-1])
            gl = [Xl[:, 0]]
            for k in range(N):
                Jk = Jall[:, 12 * k:12 * (k + 1)]
                gl.append(Xl[:, k + 1] - ca.mtimes(Jk[:, :nx], Xl[:, k]) - Jk[:, nx] * Dlp[k] - Jk[:, nx + 1] * Dl[k])
            gl.append(Dl - Dlp)
            Jg = ca.jacobian(ca.vertcat(*gl), wl)
            gval = ca.vertcat(X[:, 0] - x_hat, ca.vec(X[:, 1:] - Xn2), D - Dprev)
            Jr = ca.jacobian(resv, w)
            jr_fn = ca.Function("nmpc_jr", [w, p], [Jr])
            Jr_num = ca.sparsify(jr_fn(np.zeros(nw), np.zeros(npar)))
            H = ca.mtimes(Jr_num.T, Jr_num) + self.levenberg * ca.DM.eye(nw)
            self._H = ca.sparsify(H)
            gr = ca.mtimes(Jr_num.T, resv)
            cost = 0.5 * ca.sumsqr(resv)
            qp_fn = ca.Function(f"nmpc_qp_{N}", [w, p], [gr, Jg, gval, cost], ["w", "p"],
                                ["g", "A", "gval", "cost"])
            # -O1: half the first-build time of -O2 (77 s vs 150 s) for the same solve time (11.5 vs 10.9 ms)
            self._qp_data = compiled.compile_function(qp_fn, opt="-O1") if self.use_compile else qp_fn
            self._qp = ca.conic("nmpc_qrqp", "qrqp", {"h": self._H.sparsity(), "a": Jg.sparsity()},
                                {"print_iter": False, "print_header": False, "print_info": False,
                                 "error_on_fail": False})
        else:
            nlp = {"x": w, "p": p, "f": 0.5 * ca.sumsqr(resv), "g": g}
            self._nlp = ca.nlpsol("nmpc_ipopt", "ipopt", nlp,
                                  {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                                   "ipopt.max_iter": 100, "error_on_fail": False,
                                   "ipopt.warm_start_init_point": "yes"})

    # ----------------------------------------------------------------- running
    def reset(self) -> None:
        self._w = None
        self._lam_g = None
        self._cmd_prev = 0.0
        self._solve_ms: list[float] = []
        self._failures = 0
        self._fail_reasons: dict[str, int] = {}
        self._first = True
        self._log: dict[str, float] = {}
        self._k = 0

    def _params(self, est, meas: Measurement, setpoint: Setpoint | None) -> np.ndarray:
        psi_now = est.xr[self._ipsi]
        if setpoint is None:
            sp = np.full(self.N, psi_now)
        else:
            times = meas.t_s + self.period_s * np.arange(1, self.N + 1)
            sp = psi_now + wrap_pi(setpoint.preview(times) - psi_now)
        return np.concatenate([est.xr, [meas.rudder], est.current_ne, [est.rudder_bias], sp])

    def _initial_guess(self, est, meas) -> np.ndarray:
        """Cold start: roll the prediction model out with the measured rudder held (no gaps)."""
        w = np.zeros(self.nw)
        x = np.asarray(est.xr, float)
        d = meas.rudder + est.rudder_bias
        w[self._ix[0]] = x
        for k in range(self.N):
            x = np.array(self._interval(x, d, d, est.current_ne)).ravel()
            if not np.all(np.isfinite(x)):
                x = w[self._ix[k]]
            w[self._ix[k + 1]] = x
        w[self._id] = meas.rudder
        return w

    def _shift(self, w: np.ndarray) -> np.ndarray:
        """Shift the plan one period: X_k <- X_{k+1}, D_k <- D_{k+1} (last repeated)."""
        ws = w.copy()
        X = w[self._ix]
        D = w[self._id]
        ws[self._ix[:-1].ravel()] = X[1:].ravel()
        ws[self._id[:-1]] = D[1:]
        return ws

    def _solve_rti(self, w, p, iters):
        ok = True
        for _ in range(iters):
            g, A, gval, _cost = self._qp_data(w, p)
            H = self._H
            gval = np.array(gval).ravel()
            if not (np.all(np.isfinite(gval))
                    and np.all(np.isfinite(A.nonzeros()))):
                return w, False, "prediction model not finite at the linearisation point"
            sol = self._qp(h=H, g=g, a=A, lba=self._lbg - gval, uba=self._ubg - gval,
                           lbx=self._lbw - w, ubx=self._ubw - w)
            st = self._qp.stats()
            dw = np.array(sol["x"]).ravel()
            if not st.get("success", False) or not np.all(np.isfinite(dw)):
                return w, False, f"QP {st.get('return_status', 'failed')}"
            w = w + dw
            if np.max(np.abs(dw)) < 1e-8:
                break
        return w, ok, ""

    def _solve_ipopt(self, w, p, iters):
        args = dict(x0=w, p=p, lbx=self._lbw, ubx=self._ubw, lbg=self._lbg, ubg=self._ubg)
        if self._lam_g is not None:
            args["lam_g0"] = self._lam_g
        sol = self._nlp(**args)
        st = self._nlp.stats()
        wn = np.array(sol["x"]).ravel()
        if not st.get("success", False) or not np.all(np.isfinite(wn)):
            return w, False, f"IPOPT {st.get('return_status', 'failed')}"
        self._lam_g = np.array(sol["lam_g"]).ravel()
        return wn, True, ""

    def step(self, meas: Measurement, setpoint: Setpoint | None) -> float:
        """Estimate, solve (warm-started), return the first planned rudder angle (rad)."""
        if self._first:
            self.estimator.reset(meas)
            est = self.estimator.estimate()
        else:
            est = self.estimator.step(meas, self._cmd_prev)
        p = self._params(est, meas, setpoint)
        if self._w is None:
            w0, iters = self._initial_guess(est, meas), self.initial_iterations
        else:
            w0, iters = self._shift(self._w), self.sqp_iterations
        t0 = time.perf_counter()
        try:
            solve = self._solve_rti if self.solver == "rti" else self._solve_ipopt
            w, ok, why = solve(w0, p, iters)
        except Exception as exc:  # never crash the loop
            w, ok, why = w0, False, f"exception {type(exc).__name__}: {exc}"
        ms = (time.perf_counter() - t0) * 1e3
        if not self._first:
            self._solve_ms.append(ms)
        if ok and not self._first and ms > self.max_solve_ms:
            ok, why = False, f"slow solve (> {self.max_solve_ms:g} ms)"
        if ok:
            self._w = w
        else:
            self._failures += 1
            self._fail_reasons[why] = self._fail_reasons.get(why, 0) + 1
            self._w = w0   # shifted previous plan (or the initial guess)
        cmd = float(np.clip(self._w[self._id[0]], -self.P.rudder_max, self.P.rudder_max))
        self._first = False
        self._cmd_prev = cmd
        self._k += 1
        self._log = {"current_north_est_mps": float(est.current_ne[0]),
                     "current_east_est_mps": float(est.current_ne[1]),
                     "rudder_bias_est_rad": float(est.rudder_bias),
                     "solve_ms": ms}
        return cmd

    def stats(self) -> dict:
        s = np.array(self._solve_ms) if self._solve_ms else np.array([np.nan])
        return {"median_ms": float(np.median(s)), "p95_ms": float(np.percentile(s, 95)),
                "max_ms": float(np.max(s)), "solves": len(self._solve_ms), "failures": self._failures,
                "build_s": float(self.build_s), "setup_s": float(self.setup_s)}

    def log(self) -> dict[str, float]:
        return dict(self._log)

    def messages(self) -> list[str]:
        out = []
        if self._failures:
            reasons = "; ".join(f"{n} x {why}" for why, n in self._fail_reasons.items())
            out.append(f"{self.name}: {self._failures} of {self._k} NMPC solves failed and fell back to "
                       f"the shifted previous plan ({reasons})")
        return out
