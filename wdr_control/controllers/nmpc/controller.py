"""The NMPC controller: an estimator, a planner and a supervisor of small rules (``docs/nmpc.md``).

* Prediction model: ``build_model(P, "averaged")`` -- the same CasADi equations as the
  plant -- reduced to the 10 heading states (:class:`~wdr_control.estimation.PredictionModel`),
  with the estimator's disturbances (current, yaw biases, the glider's share of the current,
  rudder and float-response errors: :class:`~wdr_control.estimation.disturbances.Disturbances`)
  as its inputs, formed in one place (:func:`~wdr_control.estimation.disturbances.model_inputs`).
* Problem (:mod:`.problem`), multiple shooting (:mod:`.transcription`), solver
  (:mod:`.condensed` by default), one checked plan per sample (:mod:`.planner`).
* The rules (:mod:`.rules`), run by the :mod:`.supervisor` in the order its docstring gives.
* The safe controller (any object with ``step``, ``follow``, ``feedback`` and ``reset``:
  :class:`SafeController`; the LQI at the NMPC's period on the same design model) runs every
  sample and is kept bumpless.  ``KeyboardInterrupt`` (also as CasADi's wrapped
  RuntimeError) always ends the run and is never counted.
* The set point ``sp[k]`` is the schedule at ``t + k Ts`` as far as the study's
  ``[setpoint] preview_s`` lets a controller know it (held after that; 0 = no preview).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import asdict, dataclass, field, fields
from typing import Protocol

import numpy as np

from ...estimation import RIX, make_estimator
from ...estimation.stiffness import fastest_mode_along
from ...numerics import compile_cache
from ...settings.toml_reader import TableReader
from ..base import ControlContext, Controller, Measurement, Setpoint, StatField
from ..lqi import LQI
from ..sensor_gate import SensorGate
from . import memo
from .condensed import CondensedRTI
from .ekf_settings import read_ekf_settings
from .planner import STATE_ENVELOPE, Planner, PlanStatus
from .problem import CostWeights, RudderLimits
from .rules.deadline import DeadlineMonitor, DeadlineSettings
from .rules.handover import HandoverSettings, SafeHandover
from .rules.holding import HoldingRule, HoldingSettings
from .rules.progress import ProgressRule, ProgressSettings
from .rules.step_count import StepCountRule, StepCountSettings, setup_counts
from .rules.turns import TurnRule, TurnSettings
from .solver import IpoptSolver, RTISolver
from .supervisor import Supervisor
from .transcription import MultipleShooting

__all__ = ["NMPC", "NMPCStats", "SafeController", "PlanStatus", "STATE_ENVELOPE"]

SOLVERS = ("rti", "rti-qrqp", "ipopt")
QP_SOLVERS = ("daqp", "qpoases")
ESTIMATORS = ("ekf", "oracle", "current-oracle")
SAFE_CONTROLLERS = {"lqi": LQI}
#: the safe LQI's structure settings (docs/nmpc.md, "Safe controller")
SAFE_STRUCTURE = {"integrator_band_deg": 180.0, "reference_bandwidth_rad_s": 0.0}
_IGNORED_KEYS = ("type", "name", "file", "class", "label", "description")


class SafeController(Protocol):
    """What the NMPC needs of its safe controller (rad, SI)."""

    def reset(self) -> None: ...

    def step(self, meas: Measurement, setpoint: Setpoint | None) -> float: ...

    def follow(self, meas: Measurement, applied: float) -> None: ...

    def feedback(self, x_named: dict[str, float], ref: float) -> float: ...


def _machine():
    return field(metadata={"machine": True})


@dataclass
class NMPCStats:
    """The NMPC's run statistics (``SimResult.solver``; the sweep writes each as a column;
    the timings measure the machine, ``_machine()``)."""

    median_ms: float = _machine()
    p95_ms: float = _machine()
    p99_ms: float = _machine()
    max_ms: float = _machine()
    solves: int = field()
    failures: int = field()
    cold_restarts: int = field()
    turn_switches: int = field()
    detours: int = field()
    model_resets: int = field()
    substeps: int = field()
    safe_controller_samples: int = field()
    deadline_misses: int = field()
    build_s: float = _machine()
    setup_s: float = _machine()


class NMPC(Controller):
    """Nonlinear MPC of the float or glider heading (settings: ``controllers/nmpc.toml``;
    the table of every key with its unit and rule is in ``docs/nmpc.md``)."""

    target = "float"

    def __init__(self, name: str, settings: dict, context: ControlContext):
        super().__init__(name, settings, context)
        r = TableReader(settings or {}, context.source)
        self._read_settings(r)
        sp = context.setpoint
        self.target = sp.target if sp is not None and sp.target in ("float", "glider") else "float"
        #: how far ahead this controller knows the schedule (s): the study's preview
        self.preview_s = float(sp.preview_s) if sp is not None else 0.0
        self.i_psi = RIX["psi_F"] if self.target == "float" else RIX["psi_G"]
        self._i_r = RIX["r_F"] if self.target == "float" else RIX["r_G"]
        self.P = context.params
        t0 = time.perf_counter()
        with compile_cache.recording_builds() as builds:
            self._build(name, context)
        #: seconds spent setting up (includes C compilation on a cold cache)
        self.setup_s = time.perf_counter() - t0
        #: seconds of fresh C compilation (0 when every artefact came from the cache)
        self.build_s = builds.seconds
        self.reset()

    def _build(self, name: str, context: ControlContext) -> None:
        """The prediction model, the estimator, every transcription a run may use, the safe
        controller, the planner and the rules (compiled on a cold cache)."""
        P = self.P
        #: the safe controller (at this period on the same design model), built first: a sea
        #: without a straight-running trim (calm water) is refused before anything is compiled.
        #: It has the structure the NMPC's hand-over rules were designed and tested with: it
        #: takes over mid-manoeuvre from the vehicle's state (``follow``), so it regulates to the
        #: set point directly (no reference prefilter) and integrates whenever the rudder is
        #: free (no error band)
        self.backup: SafeController = SAFE_CONTROLLERS[self.safe_kind](
            f"{name}-safe", {"period_s": self.period_s, "target": self.target, **SAFE_STRUCTURE}, context
        )
        # the CasADi graphs and compiled functions come from the process's memo (.memo): they
        # depend on the design model and the settings only; this controller's sea is its own
        self.pred = memo.prediction_model(P, context.env_nominal, self.current_on_glider)
        #: RK4 steps per period of the prediction and of the EKF, and the model's fastest mode
        #: in this sea (1/s; 0 when not sought)
        self.substeps, self.ekf_substeps, self.fastest_mode = setup_counts(
            self.pred, self.period_s, self.substeps, self.step_count_settings, P.rudder_max, context.source
        )
        self.estimator = make_estimator(
            self.estimator_kind,
            self.pred,
            self.period_s,
            self.ekf,
            compile=self.use_compile,
            substeps=self.ekf_substeps,
            functions=(
                memo.ekf_functions(P, self.period_s, self.ekf_substeps, self.use_compile)
                if self.estimator_kind in ("ekf", "current-oracle")
                else None
            ),
        )
        self._weights = CostWeights(self.w_h, self.w_dd, self.w_d, self.w_r, self.w_hT, self.w_rT)
        self._limits = RudderLimits(P.rudder_max, P.rudder_rate_max * self.period_s)
        step_count = StepCountRule(self.step_count_settings, self.period_s, self.substeps, self._fastest_along)
        #: the transcription and its solver for every RK4 step count a run may use, built (and
        #: on a cold cache compiled) here, before the first sample
        self._predictions = {n: self._make_prediction(n) for n in step_count.counts()}
        ms, qp = self._predictions[self.substeps]
        #: every sensor checked: an invalid channel is held at its last valid sample and the
        #: EKF does not update from it (counted as a sensor fault)
        self.sensor_gate = SensorGate.for_context(context)
        self.planner = Planner(
            ms, qp, self.initial_iterations, self.sqp_iterations, self.limit_tol, self.backup.feedback
        )
        self.rules = Supervisor(
            TurnRule(self.turn_settings, ms, self.i_psi, compile=self.use_compile),
            ProgressRule(self.progress_settings, ms, self.i_psi, compile=self.use_compile),
            HoldingRule(self.holding_settings),
            SafeHandover(self.handover_settings),
            step_count,
            DeadlineMonitor(self.deadline_settings),
        )
        for n in self._predictions:  # the rules' roll-outs of every count, built now too
            self._use_prediction(n)
        self._use_prediction(self._setup_substeps)

    # ------------------------------------------------------------------ settings
    def _read_settings(self, r: TableReader) -> None:
        """Every key of the NMPC's file (units and bounds in the names; docs/nmpc.md)."""
        self.period_s = r.number("period_s", 1.0, positive=True, max=10.0, unit="s")
        self.N = r.integer("horizon_steps", 40, min=1, max=500)
        self.substeps = r.integer("substeps", 2, min=1, max=50)
        self.step_count_settings = StepCountSettings.read(r)
        self.max_substeps = self.step_count_settings.max_substeps
        self.solver = r.string("solver", "rti", choices=SOLVERS)
        self.qp_solver_name = r.string("qp_solver", "daqp", choices=QP_SOLVERS)
        self.sqp_iterations = r.integer("sqp_iterations", 1, min=1, max=100)
        self.initial_iterations = r.integer("initial_iterations", 10, min=1, max=200)
        self.w_h = r.number("weight_heading", 1.0, positive=True, unit="1/rad^2")
        self.w_dd = r.number("weight_rudder_rate", 2.0, nonnegative=True, unit="1/rad^2")
        self.w_d = r.number("weight_rudder", 0.0, nonnegative=True, unit="1/rad^2")
        self.w_r = r.number("weight_yaw_rate", 0.0, nonnegative=True, unit="s^2/rad^2")
        self.w_hT = r.number("weight_terminal_heading", 10.0, nonnegative=True, unit="1/rad^2")
        self.w_rT = r.number("weight_terminal_yaw_rate", 100.0, nonnegative=True, unit="s^2/rad^2")
        self.levenberg = r.number("levenberg", 1e-6, nonnegative=True)
        self.deadline_settings = DeadlineSettings.read(r)
        self.handover_settings = HandoverSettings.read(r)
        self.limit_tol = r.number("limit_tolerance_rad", 1e-3, nonnegative=True, max=0.1, unit="rad")
        self.estimator_kind = r.string("estimator", "ekf", choices=ESTIMATORS)
        self.safe_kind = r.string("safe_controller", "lqi", choices=tuple(SAFE_CONTROLLERS))
        self.current_on_glider = r.number("current_on_glider", 0.5, min=0.0, max=1.0)
        self.use_compile = r.boolean("compile", True)
        self.turn_settings = TurnSettings.read(r)
        self.progress_settings = ProgressSettings.read(r)
        self.holding_settings = HoldingSettings.read(r)
        self.ekf = read_ekf_settings(r)
        r.finish(allowed_extra=_IGNORED_KEYS)
        if self.period_s * self.N < 30.0 - 1e-9:
            warnings.warn(
                f"{self.context.source}: NMPC horizon {self.period_s * self.N:g} s is shorter than 30 s", stacklevel=3
            )

    # --------------------------------------------------------------- predictions
    def _make_prediction(self, substeps: int) -> tuple[MultipleShooting, object]:
        """The transcription with ``substeps`` RK4 steps per period (shared within the
        process, :func:`.memo.transcription`) and this controller's own solver on it (its
        compiled QP data memoised too; compiled on first use, cached on disk)."""
        ms = memo.transcription(
            self.P, self.N, self.period_s, substeps, self.i_psi, self._i_r, self._weights, self._limits
        )
        if self.solver == "rti":
            data = memo.condensed_data(ms, self.levenberg, self.use_compile)
            qp = CondensedRTI(ms, self.levenberg, self.use_compile, self.qp_solver_name, qp_data=data)
            qp.feasibility_tol = self.limit_tol
        elif self.solver == "rti-qrqp":
            qp = RTISolver(ms, self.levenberg, self.use_compile)
        else:
            qp = IpoptSolver(ms)
        return ms, qp

    def _use_prediction(self, substeps: int) -> None:
        """Predict with ``substeps`` RK4 steps per period from now on (one of the set-up's
        prebuilt transcriptions: nothing is built during a run)."""
        self.substeps = substeps
        ms, qp = self._predictions[substeps]
        self.planner.use(ms, qp)
        # the rules' roll-outs on compiled C at every count (one compiled RK4 step serves all:
        # memo.compiled_rollout)
        compiled = self.use_compile
        self.rules.turn.use(ms, compiled)
        self.rules.progress.use(ms, compiled)

    @property
    def _setup_substeps(self) -> int:
        return self.rules.step_count.setup

    @property
    def ms(self) -> MultipleShooting:
        """The transcription in use."""
        return self.planner.ms

    @property
    def qp_solver(self):
        """The solver in use."""
        return self.planner.qp_solver

    def _fastest_along(self, w: np.ndarray, p: np.ndarray) -> complex:
        """The prediction model's fastest decaying mode (1/s) at the states of the plan ``w``
        with its rudder and the disturbance inputs of the parameters ``p`` (the float
        yaw-response error ``j`` is left out: it scales the float's yaw row, not the glider's
        fast mode)."""
        ms = self.ms
        q = ms.parts(p).inputs
        rudder = float(q.gain) * ms.rudder_plan(w)
        return fastest_mode_along(self.pred, w[ms.ix[:-1]].T, rudder, q.current, q.yaw_bias, q.env)

    def plan_problem(self, w: np.ndarray, d_meas: float) -> str:
        """Why the plan ``w`` must not be used ("" when it may): :meth:`Planner.problem`."""
        return self.planner.problem(w, d_meas)

    # ------------------------------------------------------------------- running
    def reset(self) -> None:
        self.k, self.cmd_prev, self._first = 0, 0.0, True
        self._solve_ms: list[float] = []
        self._log: dict[str, float] = {}
        self.planner.reset()
        self.rules.reset(self.estimator)
        if self.substeps != self._setup_substeps:  # a run that raised them: back to the set-up count
            self._use_prediction(self._setup_substeps)
        self.backup.reset()
        self.sensor_gate.reset()

    def setpoints(self, way, psi: float, t_s: float, setpoint: Setpoint | None) -> np.ndarray:
        """The horizon's set points (rad) from the estimated heading ``psi`` (rad) at ``t_s``:
        the schedule as far as the preview lets this controller know it, the way round
        chosen by ``way`` (:class:`~.rules.way_round.WayRound`)."""
        if setpoint is None:
            return np.full(self.N, psi)
        return way.setpoints(psi, setpoint.known(t_s, t_s + self.period_s * np.arange(1, self.N + 1)))

    def step(self, meas: Measurement, setpoint: Setpoint | None) -> float:
        """One sample, in the supervisor's order (:mod:`.supervisor`); the rudder (rad)."""
        raw, checked = meas, self.sensor_gate.check(meas)  # invalid channels: their last valid samples
        meas, est = checked.meas, self._estimate(checked.meas, checked.invalid)
        safe_cmd = self.backup.step(raw, setpoint)  # the safe controller checks the samples itself
        target = float(setpoint.at(meas.t_s)) if setpoint is not None else math.nan
        self.rules.prepare(self.estimator, est, target, float(est.xr[self.i_psi]), meas.t_s, self.k, self._first)
        t0 = time.perf_counter()
        s = self.rules.shape(self, self.estimator, est, meas, setpoint, target)
        if s.detour:  # flying a detour: full rudder to its side, no plan (cold start after)
            self.planner.reset_plan()
            return self._sent(meas, s.detour * self.P.rudder_max, s.est, math.nan, safe=False, detour=True)
        p = self.ms.params(s.est.xr, meas.rudder, s.sp, s.inputs)
        held, self.rules.turn.hold_start = self.rules.turn.hold_start and not s.turned, False
        outcome = self.planner.plan(p, meas.rudder, s.turned, held)
        solve_ms = (time.perf_counter() - t0) * 1e3
        use_safe, steps = self.rules.settle(outcome, solve_ms, p, meas.t_s, self._first)
        if steps:
            self._use_prediction(steps)
        cmd = safe_cmd if use_safe else self._planned_rudder(outcome.w)
        return self._sent(meas, cmd, s.est, solve_ms, safe=use_safe, detour=False)

    def _planned_rudder(self, w: np.ndarray) -> float:
        """The plan's first rudder (rad), within the angle limit."""
        return float(np.clip(self.ms.rudder_plan(w)[0], -self.P.rudder_max, self.P.rudder_max))

    def _estimate(self, meas: Measurement, invalid):
        """The estimator started from the first measurement, then updated with each (not
        with the ``invalid`` channels)."""
        if not self._first:
            return self.estimator.step(meas, self.cmd_prev, invalid)
        self.estimator.reset(meas, invalid=invalid)
        return self.estimator.estimate()

    def _sent(self, meas: Measurement, cmd: float, est, solve_ms: float, safe: bool, detour: bool) -> float:
        """Book the command sent this sample (rad) and its log row; returns ``cmd``."""
        if not safe:
            self.backup.follow(meas, cmd)
        if not self._first and math.isfinite(solve_ms):
            self._solve_ms.append(solve_ms)
        self._first = False
        self.cmd_prev = cmd
        self.rules.progress.sent(cmd)
        self.k += 1
        self._log = {
            **_estimate_log(est),
            "solve_ms": solve_ms,
            "safe_controller": 1.0 if safe else 0.0,
            "detour": 1.0 if detour else 0.0,
            "disturbance_walks_slowed": 1.0 if self.rules.holding.holding else 0.0,
        }
        return cmd

    # --------------------------------------------------------------- reporting
    def stats(self) -> dict:
        s = np.array(self._solve_ms) if self._solve_ms else np.array([np.nan])
        rules = self.rules
        return asdict(
            NMPCStats(
                median_ms=float(np.median(s)),
                p95_ms=float(np.percentile(s, 95)),
                p99_ms=float(np.percentile(s, 99)),
                max_ms=float(np.max(s)),
                solves=len(self._solve_ms),
                failures=rules.handover.counts.failures,
                cold_restarts=sum(self.planner.retries.values()),
                turn_switches=rules.turn.switches,
                detours=rules.turn.detours,
                model_resets=len(rules.progress.verdict_times),
                substeps=self.substeps,
                safe_controller_samples=rules.handover.counts.safe_samples,
                deadline_misses=rules.deadline.misses,
                build_s=float(self.build_s),
                setup_s=float(self.setup_s),
            )
        )

    @classmethod
    def stats_fields(cls) -> tuple[StatField, ...]:
        return tuple(StatField(f.name, f.metadata.get("machine", False)) for f in fields(NMPCStats))

    def log(self) -> dict[str, float]:
        return dict(self._log)

    def messages(self) -> list[str]:
        out, rules = [], self.rules
        retries = sum(self.planner.retries.values())
        if retries:
            reasons = "; ".join(f"{n} x {why}" for why, n in self.planner.retries.items())
            out.append(
                f"{self.name}: {retries} of {self.k} warm-started NMPC solves were discarded and "
                f"solved again from a cold start ({reasons})"
            )
        c = rules.handover.counts
        if c.failures:
            reasons = "; ".join(f"{n} x {why}" for why, n in c.reasons.items())
            out.append(
                f"{self.name}: {c.failures} of {self.k} samples had no valid NMPC plan ({reasons}); "
                f"the safe controller ({self.safe_kind.upper()}) steered in {c.safe_samples} samples"
            )
        out += rules.deadline.message(self.name, len(self._solve_ms))
        out += rules.step_count.message(self.name)
        times = rules.progress.verdict_times
        if times:
            out.append(
                f"{self.name}: the progress check found the prediction model steering away from the set point "
                f"and reset the EKF's model errors {len(times)} x (at t = {', '.join(f'{t:.0f}' for t in times)} s)"
            )
        return out


def _estimate_log(est) -> dict[str, float]:
    """The estimator's disturbance estimates as CSV columns (SI units)."""
    d = est.disturbances
    return {
        "current_north_est_mps": float(d.current_ne[0]),
        "current_east_est_mps": float(d.current_ne[1]),
        "yaw_bias_float_est_rads2": float(d.yaw_bias[0]),
        "yaw_bias_glider_est_rads2": float(d.yaw_bias[1]),
        "current_on_glider_est": float(d.current_on_glider),
        "rudder_gain_error_est": float(d.rudder_gain_error),
        "float_yaw_error_est": float(d.float_yaw_error),
    }
