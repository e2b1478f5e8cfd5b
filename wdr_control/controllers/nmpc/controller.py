"""The NMPC controller: estimation, warm start, solve, fallback (see ``docs/nmpc.md``).

* Prediction model: ``build_model(P, "averaged")`` -- the same CasADi equations as the
  plant -- reduced to the 10 heading states (:class:`~wdr_control.estimation.PredictionModel`),
  with the current (north, east, m/s) and a rudder offset (rad) from the estimator as
  parameters.
* Problem (:mod:`.problem`), multiple shooting (:mod:`.transcription`), solver (:mod:`.solver`).
* The set point ``sp[k]`` is the schedule at ``t + k Ts`` (known ahead), unwrapped to lie
  within pi of the current heading estimate (a wrapped error).
* Warm start from the shifted previous solution; the first sample starts cold from a
  roll-out with the measured rudder held.
* A failed, non-finite or slow (> ``max_solve_ms``) solve falls back to the shifted previous
  plan; failures are counted and reported in words.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from ...estimation import RIX, EKFSettings, PredictionModel, make_estimator
from ...model import ENV_NAMES
from ...numerics import compile_cache
from ...numerics.memo import memo
from ...settings.toml_reader import TableReader
from ..base import ControlContext, Controller, Measurement, Setpoint, wrap_pi
from .problem import CostWeights, RudderLimits
from .solver import IpoptSolver, RTISolver
from .transcription import MultipleShooting

SOLVERS = ("rti", "ipopt")
ESTIMATORS = ("ekf", "oracle")
_IGNORED_KEYS = ("type", "name", "file", "class", "label", "description")


def _problem(P, acts_on, N, period_s, substeps, i_psi, i_r, weights, limits):
    """Prediction model and transcription (environment-free: it is a runtime parameter)."""
    pred = PredictionModel(P, np.zeros(len(ENV_NAMES)), current_on_glider=(acts_on == "both"))
    return pred, MultipleShooting(pred, N, period_s, substeps, i_psi, i_r, weights, limits)


@memo(maxsize=4)
def _rti_problem(P, acts_on, N, period_s, substeps, i_psi, i_r, weights, limits, levenberg, compile):
    """The RTI problem of one design model and setting (memoised: a sweep sets it up once per worker)."""
    pred, ms = _problem(P, acts_on, N, period_s, substeps, i_psi, i_r, weights, limits)
    return pred, ms, RTISolver(ms, levenberg, compile)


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
        self.period_s = r.number("period_s", 1.0, positive=True, max=10.0, unit="s")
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
            warnings.warn(
                f"{context.source}: NMPC horizon {self.period_s * self.N:g} s is shorter than 30 s", stacklevel=2
            )
        sp = context.setpoint
        self.target = sp.target if sp is not None and sp.target in ("float", "glider") else "float"
        self._ipsi = RIX["psi_F"] if self.target == "float" else RIX["psi_G"]
        self._ir = RIX["r_F"] if self.target == "float" else RIX["r_G"]
        P = context.params
        self.P = P
        t0 = time.perf_counter()
        before = dict(compile_cache.LAST_BUILD_S)
        #: the environment the prediction assumes (waves, mean thrust; no current): a runtime
        #: parameter of the compiled functions, passed on every call
        self.env = np.asarray(context.env_nominal, float).copy()
        weights = CostWeights(self.w_h, self.w_dd, self.w_d, self.w_r, self.w_hT, self.w_rT)
        limits = RudderLimits(P.rudder_max, P.rudder_rate_max * self.period_s)
        key = (P, acts_on, self.N, self.period_s, self.substeps, self._ipsi, self._ir, weights, limits)
        if self.solver == "rti":  # stateless between samples: shared by every NMPC of these settings
            self.pred, self.ms, self.qp_solver = _rti_problem(*key, self.levenberg, self.use_compile)
        else:  # IPOPT keeps warm-start multipliers: one per controller
            self.pred, self.ms = _problem(*key)
            self.qp_solver = IpoptSolver(self.ms)
        self.estimator = make_estimator(
            self.estimator_kind, self.pred, self.period_s, ekf, compile=self.use_compile, env=self.env
        )
        #: seconds spent setting up (includes C compilation on a cold cache)
        self.setup_s = time.perf_counter() - t0
        #: seconds of fresh C compilation (0 when every artefact came from the cache)
        self.build_s = sum(v for k, v in compile_cache.LAST_BUILD_S.items() if before.get(k) != v)
        self.reset()

    # ----------------------------------------------------------------- running
    def reset(self) -> None:
        self._w = None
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
        return self.ms.params(est.xr, meas.rudder, est.current_ne, est.rudder_bias, sp, self.env)

    def step(self, meas: Measurement, setpoint: Setpoint | None) -> float:
        """Estimate, solve (warm-started), return the first planned rudder angle (rad)."""
        if self._first:
            self.estimator.reset(meas)
            est = self.estimator.estimate()
        else:
            est = self.estimator.step(meas, self._cmd_prev)
        p = self._params(est, meas, setpoint)
        if self._w is None:
            w0 = self.ms.rollout(est.xr, meas.rudder, meas.rudder + est.rudder_bias, est.current_ne, self.env)
            iters = self.initial_iterations
        else:
            w0, iters = self.ms.shift(self._w), self.sqp_iterations
        t0 = time.perf_counter()
        try:
            w, ok, why = self.qp_solver.solve(w0, p, iters)
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # a solver error is a failed sample, never a crash of the loop
            if "KeyboardInterrupt" in str(exc) or "interrupted" in str(exc).lower():
                raise KeyboardInterrupt from exc  # CasADi wraps Ctrl-C in a RuntimeError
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
            self._w = w0  # shifted previous plan (or the initial guess)
        cmd = float(np.clip(self.ms.rudder_plan(self._w)[0], -self.P.rudder_max, self.P.rudder_max))
        self._first = False
        self._cmd_prev = cmd
        self._k += 1
        self._log = {
            "current_north_est_mps": float(est.current_ne[0]),
            "current_east_est_mps": float(est.current_ne[1]),
            "rudder_bias_est_rad": float(est.rudder_bias),
            "solve_ms": ms,
        }
        return cmd

    def stats(self) -> dict:
        s = np.array(self._solve_ms) if self._solve_ms else np.array([np.nan])
        return {
            "median_ms": float(np.median(s)),
            "p95_ms": float(np.percentile(s, 95)),
            "max_ms": float(np.max(s)),
            "solves": len(self._solve_ms),
            "failures": self._failures,
            "build_s": float(self.build_s),
            "setup_s": float(self.setup_s),
        }

    def log(self) -> dict[str, float]:
        return dict(self._log)

    def messages(self) -> list[str]:
        out = []
        if self._failures:
            reasons = "; ".join(f"{n} x {why}" for why, n in self._fail_reasons.items())
            out.append(
                f"{self.name}: {self._failures} of {self._k} NMPC solves failed and fell back to "
                f"the shifted previous plan ({reasons})"
            )
        return out
