"""The NMPC controller: estimation, safe solve loop, safe controller (see ``docs/nmpc.md``).

* Prediction model: ``build_model(P, "averaged")`` -- the same CasADi equations as the
  plant -- reduced to the 10 heading states (:class:`~wdr_control.estimation.PredictionModel`),
  with the current (north, east, m/s), the yaw-acceleration biases of float and glider
  (rad/s^2), the rudder-effectiveness error (the model sees ``1 + k`` times the rudder) and
  the float yaw-response error (``r_F_dot`` is ``1 + j`` times the model's) from the
  estimator as parameters (an observable disturbance model: offset-free).
* Problem (:mod:`.problem`), multiple shooting (:mod:`.transcription`), solver
  (:mod:`.condensed` by default).
* The set point ``sp[k]`` is the schedule at ``t + k Ts`` as far as the study's
  ``[setpoint] preview_s`` lets a controller know it (held after that; 0 = no preview),
  unwrapped to lie within pi of the current heading estimate (a wrapped error), except that
  near +-pi the previous sample's way round is kept (``wrap_hysteresis_deg``) and a way
  committed by the turn rule (5.) is kept until the error is below ``turn_release_deg``.
* Safe solve loop, every sample:

  1. warm start from the shifted previous plan (cold start, see 3., when there is none);
  2. the solution is checked (:meth:`NMPC.plan_problem`): finite, planned rudder within
     the angle and move limits (tolerance ``limit_tolerance_rad``), predicted states
     within a physical envelope; a solver failure, a failed check or an exception
     discards the plan;
  3. a discarded warm start is retried at once from a cold start: a roll-out of the safe
     controller's feedback law with ``initial_iterations`` SQP steps;
  4. a sample without a valid plan is a *failure* (counted, reason in words) and the safe
     controller's command is sent; after ``fallback_after`` failures in a row the safe
     controller keeps control until ``healthy_after`` solves in a row are valid again.
     The wall-clock time of a solve never changes a command: it is measured and reported
     (``solve_ms``), and with a real-time deadline ``deadline_ms`` (0, the default: none)
     the solves slower than it are counted (``deadline_misses``) -- a simulation is a pure
     function of its inputs, whatever the machine is doing.

  5. turn direction (:mod:`.turn_direction`): while the error is large (> ``turn_check_deg``),
     every ``turn_check_every_s`` the prediction model is rolled out over
     ``turn_lookahead_s`` at full rudder to either side; when the other way round arrives
     (within ``turn_check_deg``) more than ``turn_margin_s`` earlier than the way the plan
     turns now (or the present way does not arrive at all: a weather-vaning barrier), the
     NMPC commits to the other way (cold start) until the error is below ``turn_release_deg``.
     A turn whose |error| fell by less than ``turn_stall_deg`` since the previous check is
     stalled: if the roll-out with the rudder side in use does not arrive and the other
     side's does (the same way round, by a detour), that roll-out is flown (full rudder, no
     plan) until a check says it no longer arrives; after two stalled checks in a row the
     other way round is tried once per set point.
  6. progress check (:mod:`.progress_check`): every ``model_check_every_s`` the prediction
     model is rolled out from the estimate of ``model_check_s`` ago with the rudder sent
     since; when it says the error fell by more than ``model_check_deg`` while the heading
     moved away by more, at two checks in a row, the model has the rudder's effect wrong:
     the EKF's model-error states (share, rudder and float-response errors) go back to
     their priors and the plan starts cold.
  7. holding: while the estimated heading error has stayed within 2 deg for
     ``hold_after_s``, the EKF's disturbance random walks (current, yaw biases, share,
     rudder and float-response errors) run at ``hold_walk_scale`` of their intensity; above
     3 deg of error or at a set-point change they run as set again.

  The safe controller is the LQI (:class:`~wdr_control.controllers.lqi.LQI`) at the
  NMPC's period on the same design model, run every sample and kept bumpless
  (:meth:`~wdr_control.controllers.lqi.LQI.follow`).  ``KeyboardInterrupt`` (also as
  CasADi's wrapped RuntimeError) always ends the run and is never counted.
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from ...estimation import EKF_SUBSTEPS, RIX, EKFSettings, PredictionModel, make_estimator
from ...estimation.stiffness import fastest_mode, fastest_mode_along
from ...model import ENV_IX
from ...numerics import compile_cache
from ...numerics.rk4 import rk4_stable_substeps
from ...settings.toml_reader import TableReader
from ..base import ControlContext, Controller, Measurement, Setpoint, wrap_pi
from ..lqi import LQI
from ..sensor_gate import SensorGate
from .condensed import CondensedRTI
from .problem import CostWeights, RudderLimits
from .progress_check import ProgressCheck, Snapshot
from .solver import IpoptSolver, RTISolver
from .transcription import MultipleShooting
from .turn_direction import TurnDirection

SOLVERS = ("rti", "rti-qrqp", "ipopt")
QP_SOLVERS = ("daqp", "qpoases")
ESTIMATORS = ("ekf", "oracle")
#: holding (deg): the estimated error within HOLD_BAND_DEG for hold_after_s slows the EKF's
#: disturbance random walks, above RELEASE_BAND_DEG they run as set again
HOLD_BAND_DEG = 2.0
RELEASE_BAND_DEG = 3.0
#: the fastest mode is taken this many times faster than found (the roll-outs from rest
#: without current do not visit every state a plan does) when the step counts are chosen
SUBSTEP_MARGIN = 1.25
#: while raised, the step count is checked against the plan every this many seconds and
#: lowered when the plan's fastest mode, this many times faster, is stable with fewer
SUBSTEP_RECHECK_S = 10.0
SUBSTEP_LOWER_MARGIN = 1.6
_IGNORED_KEYS = ("type", "name", "file", "class", "label", "description")
#: physical envelope of a predicted state (reduced names; SI, rad): a plan outside it is invalid
STATE_ENVELOPE = {"phi": 1.4, "theta": 1.4, "u": 3.0, "v": 3.0, "p": 3.0, "q": 3.0, "r_F": 1.0, "r_G": 1.0}


def _deadline_ms(r: TableReader) -> float:
    """``deadline_ms`` (ms, 0: none), or its former name ``max_solve_ms`` (not both)."""
    if r.has("max_solve_ms") and r.has("deadline_ms"):
        raise r.error("max_solve_ms", "give deadline_ms only (max_solve_ms is its former name)")
    key = "max_solve_ms" if r.has("max_solve_ms") else "deadline_ms"
    return r.number(key, 0.0, nonnegative=True, max=3.6e6, unit="ms")


def _is_interrupt(exc: BaseException) -> bool:
    """Ctrl-C, possibly wrapped by CasADi in a RuntimeError."""
    text = str(exc)
    return isinstance(exc, KeyboardInterrupt) or "KeyboardInterrupt" in text or "interrupted" in text.lower()


class NMPC(Controller):
    """Nonlinear MPC of the float or glider heading (settings: ``controllers/nmpc.toml``).

    Settings (all optional; SI units, rad):
      period_s (1.0 s), horizon_steps (40), substeps (2; the fewest RK4 steps per period),
      stable_substeps (true: more steps, up to max_substeps (8), where the sea makes the
      model's fastest mode outrun RK4; estimation.stiffness), solver ("rti" condensed + dense QP
      | "rti-qrqp" sparse QP by qrqp | "ipopt"), qp_solver ("daqp" | "qpoases"),
      sqp_iterations (1), initial_iterations (10), weight_heading (1/rad^2),
      weight_rudder_rate (1/rad^2), weight_rudder (1/rad^2), weight_yaw_rate (s^2/rad^2),
      weight_terminal_heading, weight_terminal_yaw_rate, levenberg (QP regularisation),
      deadline_ms (ms; 0: none; a slower solve is counted, never acted on; the old key
      ``max_solve_ms`` is read as it), fallback_after (failures in a row), healthy_after (valid solves in a
      row), limit_tolerance_rad, estimator ("ekf" | "oracle"), current_on_glider (0..1: the
      prior share of the current on the glider; the EKF estimates it), compile (true),
      turn_check_deg, turn_check_every_s (s), turn_lookahead_s (s), turn_margin_s (s),
      turn_release_deg, wrap_hysteresis_deg (the way round, see above), turn_first_check_s
      (a near-half turn from the first sample is decided after this long, s), turn_stall_deg
      (stalled turns, see above; 0: off), model_check_s, model_check_every_s (s),
      model_check_deg (the progress check, see above; 0: off), hold_walk_scale (0.3) and
      hold_after_s (30 s; the EKF's disturbance random walks while the heading holds its set
      point; 1: off), and the EKF settings in an ``[ekf]`` table (see EKFSettings).
    """

    target = "float"

    def __init__(self, name: str, settings: dict, context: ControlContext):
        super().__init__(name, settings, context)
        r = TableReader(settings or {}, context.source)
        self.period_s = r.number("period_s", 1.0, positive=True, max=10.0, unit="s")
        self.N = r.integer("horizon_steps", 40, min=1, max=500)
        self.substeps = r.integer("substeps", 2, min=1, max=50)
        #: raise the RK4 step counts of the prediction and of the EKF until RK4 is stable on
        #: the prediction model's fastest mode in this sea (estimation.stiffness)
        self.stable_substeps = r.boolean("stable_substeps", True)
        self.max_substeps = r.integer("max_substeps", 8, min=1, max=50)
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
        #: real-time deadline of one sample's solve (ms; 0: none): slower solves are counted
        #: and reported, never acted on (``max_solve_ms`` is its former name)
        self.deadline_ms = _deadline_ms(r)
        self.fallback_after = r.integer("fallback_after", 3, min=1, max=1000)
        self.healthy_after = r.integer("healthy_after", 5, min=1, max=1000)
        self.limit_tol = r.number("limit_tolerance_rad", 1e-3, nonnegative=True, max=0.1, unit="rad")
        self.estimator_kind = r.string("estimator", "ekf", choices=ESTIMATORS)
        self.current_on_glider = r.number("current_on_glider", 0.5, min=0.0, max=1.0)
        self.use_compile = r.boolean("compile", True)
        #: while |error| > turn_check (rad), every turn_check_every_s (s) the full-rudder
        #: roll-outs over turn_lookahead_s (s) to either side decide the way round: the other
        #: way is taken when it arrives (within turn_check) more than turn_margin_s earlier
        self.turn_check = math.radians(r.number("turn_check_deg", 30.0, nonnegative=True, max=180.0, unit="deg"))
        self.turn_check_every_s = r.number("turn_check_every_s", 10.0, positive=True, unit="s")
        self.turn_lookahead_s = r.number("turn_lookahead_s", 200.0, positive=True, max=3600.0, unit="s")
        self.turn_margin_s = r.number("turn_margin_s", 20.0, nonnegative=True, unit="s")
        #: a near-half turn set at the first sample is first checked after this long (s): the
        #: estimator's first current estimate
        self.turn_first_check_s = r.number("turn_first_check_s", 3.0, nonnegative=True, unit="s")
        #: a committed direction is kept until the error is below turn_release (rad)
        self.turn_release = math.radians(r.number("turn_release_deg", 90.0, positive=True, max=180, unit="deg"))
        #: near +-180 deg of error the way round of the previous sample is kept while the error
        #: that way is below 180 deg + wrap_hysteresis (rad): heading noise does not flip the turn
        self.wrap_hysteresis = math.radians(r.number("wrap_hysteresis_deg", 30.0, nonnegative=True, max=90, unit="deg"))
        #: a turn whose |error| fell by less than turn_stall (rad) since the previous check is
        #: stalled: a roll-out with the other rudder side that arrives this way round is then
        #: flown (a detour), and after two stalled checks the other way round is tried once
        #: (0 turns both stall rules off)
        self.turn_stall = math.radians(r.number("turn_stall_deg", 2.0, nonnegative=True, max=90, unit="deg"))
        #: progress check: window and period (s), tolerance (rad; 0 turns it off)
        self.model_check_s = r.number("model_check_s", 20.0, positive=True, max=600.0, unit="s")
        self.model_check_every_s = r.number("model_check_every_s", 5.0, positive=True, max=600.0, unit="s")
        self.model_check = math.radians(r.number("model_check_deg", 3.0, nonnegative=True, max=90, unit="deg"))
        #: while the heading holds its set point (estimate within 2 deg for hold_after_s; released
        #: above 3 deg or at a set-point change) the EKF's disturbance random walks run at
        #: hold_walk_scale times their intensity (1: always as set; docs/nmpc.md, holding)
        self.hold_walk_scale = r.number("hold_walk_scale", 0.3, positive=True, max=1.0)
        self.hold_after_s = r.number("hold_after_s", 30.0, nonnegative=True, unit="s")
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
        #: how far ahead this controller knows the schedule (s): the study's preview
        self.preview_s = float(sp.preview_s) if sp is not None else 0.0
        self._ipsi = RIX["psi_F"] if self.target == "float" else RIX["psi_G"]
        self._ir = RIX["r_F"] if self.target == "float" else RIX["r_G"]
        P = context.params
        self.P = P
        t0 = time.perf_counter()
        before = dict(compile_cache.LAST_BUILD_S)
        self.pred = PredictionModel(P, context.env_nominal, current_on_glider=self.current_on_glider)
        #: RK4 steps per period of the prediction and of the EKF (raised in a fast sea)
        self.ekf_substeps = EKF_SUBSTEPS
        #: the prediction model's fastest decaying mode in this sea (1/s; 0 when not sought)
        self.fastest_mode = 0j
        if self.stable_substeps:
            self.substeps, self.ekf_substeps, self.fastest_mode = self._stable_substeps(P)
        #: RK4 steps per period chosen at set-up (a run may raise ``substeps``, reset restores it)
        self._substeps_setup = self.substeps
        self.estimator = make_estimator(
            self.estimator_kind, self.pred, self.period_s, ekf, compile=self.use_compile, substeps=self.ekf_substeps
        )
        self._weights = CostWeights(self.w_h, self.w_dd, self.w_d, self.w_r, self.w_hT, self.w_rT)
        self._limits = RudderLimits(P.rudder_max, P.rudder_rate_max * self.period_s)
        #: the transcription and its solver for every RK4 step count a run may use, built (and
        #: on a cold cache compiled) here, before the first sample
        self._predictions = {n: self._make_prediction(n) for n in self._step_counts()}
        self.ms, self.qp_solver = self._predictions[self.substeps]
        #: the full-rudder roll-outs that choose the way round
        self.turn = TurnDirection(self.ms, self._ipsi, self.turn_lookahead_s)
        #: predicted against observed progress toward the set point
        self.progress = ProgressCheck(
            self.ms, self._ipsi, self.model_check_s, self.model_check_every_s, self.model_check
        )
        for n in self._predictions:  # their roll-outs too
            self._use_prediction(n)
        self._use_prediction(self._substeps_setup)
        self._env = self.pred.env_nominal.copy()
        self._ie_share = ENV_IX["current_on_glider"]
        #: the safe controller (LQI at this period on the same design model)
        self.backup = LQI(f"{name}-safe", {"period_s": self.period_s, "target": self.target}, context)
        #: every sensor checked: an invalid channel is held at its last valid sample and the
        #: EKF does not update from it (counted as a sensor fault)
        self.sensor_gate = SensorGate.for_context(context)
        #: seconds spent setting up (includes C compilation on a cold cache)
        self.setup_s = time.perf_counter() - t0
        #: seconds of fresh C compilation (0 when every artefact came from the cache)
        self.build_s = sum(v for k, v in compile_cache.LAST_BUILD_S.items() if before.get(k) != v)
        self.reset()

    def _step_counts(self) -> range:
        """The RK4 step counts per period a run may use: the set-up count, and with
        ``stable_substeps`` every count up to ``max_substeps`` that :meth:`_adapt_substeps`
        may choose."""
        top = max(self.substeps, self.max_substeps) if self.stable_substeps else self.substeps
        return range(self.substeps, top + 1)

    def _make_prediction(self, substeps: int) -> tuple[MultipleShooting, object]:
        """The transcription with ``substeps`` RK4 steps per period and its solver (compiled
        on first use, cached on disk)."""
        ms = MultipleShooting(
            self.pred, self.N, self.period_s, substeps, self._ipsi, self._ir, self._weights, self._limits
        )
        if self.solver == "rti":
            qp = CondensedRTI(ms, self.levenberg, self.use_compile, self.qp_solver_name)
            qp.feasibility_tol = self.limit_tol
        elif self.solver == "rti-qrqp":
            qp = RTISolver(ms, self.levenberg, self.use_compile)
        else:
            qp = IpoptSolver(ms)
        return ms, qp

    def _use_prediction(self, substeps: int) -> None:
        """Predict with ``substeps`` RK4 steps per period from now on (one of the set-up's
        prebuilt transcriptions: nothing is built during a run); the turn and progress
        roll-outs follow."""
        self.substeps = substeps
        #: the transcribed problem (multiple shooting) and its solver
        self.ms, self.qp_solver = self._predictions[substeps]
        self.turn.use(self.ms)
        self.progress.use(self.ms)

    def _fastest_along(self, w: np.ndarray, p: np.ndarray) -> complex:
        """The prediction model's fastest decaying mode (1/s) at the states of the plan ``w``
        with its rudder and the disturbances of the parameters ``p`` (the float
        yaw-response error ``j`` is left out: it scales the float's yaw row, not the
        glider's fast mode)."""
        ms, q = self.ms, self.ms.parts(p)
        rudder = (1.0 + float(q.k)) * (ms.rudder_plan(w) + float(q.bias))
        return fastest_mode_along(self.pred, w[ms.ix[:-1]].T, rudder, q.current, q.yaw_bias, q.env)

    def _adapt_substeps(self, w: np.ndarray, p: np.ndarray, failed: bool, t_s: float) -> None:
        """The step count follows the plans (docs/nmpc.md, RK4 step count per sea state).
        After a sample without a valid plan, when the model's fastest mode at the states of
        the guess ``w`` outruns RK4 with the present count, raise it (at most
        ``max_substeps``) for the samples that follow; while it is above the set-up count,
        every ``SUBSTEP_RECHECK_S`` lower it again (not below the set-up count) when the
        valid plan ``w`` needs fewer, with a wider margin (hysteresis).  Every count was built
        at set-up (:meth:`_step_counts`): a change costs nothing and builds nothing."""
        if not self.stable_substeps:
            return
        if failed:
            if self.substeps >= self.max_substeps or not np.isfinite(w).all():
                return
            lam = self._fastest_along(w, p)
            n = rk4_stable_substeps([lam], self.period_s, SUBSTEP_MARGIN, self.substeps, self.max_substeps)
        else:
            if self.substeps == self._substeps_setup or t_s < self._substeps_since + SUBSTEP_RECHECK_S:
                return  # the common case: nothing to check this sample
            if not np.isfinite(w).all():
                return
            self._substeps_since = t_s
            lam = self._fastest_along(w, p)
            n = rk4_stable_substeps([lam], self.period_s, SUBSTEP_LOWER_MARGIN, self._substeps_setup, self.substeps)
        if n == self.substeps or n not in self._predictions:
            return
        self._use_prediction(n)
        self._substep_changes.append((t_s, n, lam))
        self._substeps_since = t_s
        if failed:
            self._w = None

    def _stable_substeps(self, P) -> tuple[int, int, complex]:
        """(prediction RK4 steps, EKF RK4 steps, fastest mode): the configured counts raised
        until RK4 is stable on the prediction model's fastest mode in this sea, made
        ``SUBSTEP_MARGIN`` times faster, at most ``max_substeps`` (docs/nmpc.md, RK4 step
        count per sea state)."""
        lam = fastest_mode(self.pred, self.pred.env_nominal, P.rudder_max)
        need = rk4_stable_substeps([lam], self.period_s, SUBSTEP_MARGIN, self.substeps, 1000)
        if need > self.max_substeps:
            warnings.warn(
                f"{self.context.source}: key 'max_substeps': RK4 needs {need} steps per {self.period_s:g}-s "
                f"period to stay stable on the prediction model's fastest mode in this sea ({lam.real:.1f} /s), "
                f"more than max_substeps = {self.max_substeps}; the prediction may diverge",
                stacklevel=3,
            )
        n_ekf = rk4_stable_substeps([lam], self.period_s, SUBSTEP_MARGIN, EKF_SUBSTEPS, 1000)
        return min(need, self.max_substeps), n_ekf, lam

    # ----------------------------------------------------------------- running
    def reset(self) -> None:
        self._w = None
        self._cmd_prev = 0.0
        self._solve_ms: list[float] = []
        self._deadline_misses = 0
        self._failures = 0
        self._retries = 0
        self._fail_reasons: dict[str, int] = {}
        self._retry_reasons: dict[str, int] = {}
        self._first = True
        self._log: dict[str, float] = {}
        self._k = 0
        self._fails_in_row = 0
        self._healthy_in_row = 0
        self._safe_active = False
        self._safe_samples = 0
        self._turn = 0
        self._way = 0
        self._hold_since, self._hold_target, self._holding = math.nan, math.nan, False
        self.estimator.scale_disturbance_walks(1.0)
        self._turn_switches = 0
        self._next_turn_check = 0
        self._target = math.nan
        self._detour = 0  # rudder side (+-1) of a detour being flown, 0: none
        self._hold_start = False  # next solve starts from the held rudder (a detour handed over)
        self._detours = 0
        self._check_err = math.inf  # |error| (rad) at the previous turn check
        self._stalled_checks = 0  # turn checks in a row at which the turn was stalled
        self._stall_switched = False  # the way round was changed for a stall (once per set point)
        self._model_reset_times: list[float] = []  # s, the progress check's verdicts
        self._substep_changes: list[tuple[float, int, complex]] = []  # (s, new count, mode 1/s)
        self._substeps_since = 0.0  # s, the last change or check of the step count
        if self.substeps != self._substeps_setup:  # a run that raised them: back to the set-up count
            self._use_prediction(self._substeps_setup)
        self.progress.reset()
        self.backup.reset()
        self.sensor_gate.reset()

    def _setpoints(self, est, meas: Measurement, setpoint: Setpoint | None) -> np.ndarray:
        psi_now = est.xr[self._ipsi]
        if setpoint is None:
            return np.full(self.N, psi_now)
        times = meas.t_s + self.period_s * np.arange(1, self.N + 1)
        err = wrap_pi(setpoint.known(meas.t_s, times) - psi_now)
        if self._turn:
            # a committed turn direction: the long way round while it is within the hysteresis
            long_way = float(err[0]) * self._turn < 0
            if abs(float(err[0]) + (self._turn * 2 * math.pi if long_way else 0.0)) < self.turn_release:
                self._turn = 0
            elif long_way:
                err = err + self._turn * 2 * math.pi
        elif self._way and float(err[0]) * self._way < 0:
            # the wrapped error changed sign: across +-180 deg, keep the previous way round
            kept = err + self._way * 2 * math.pi
            if abs(float(kept[0])) < math.pi + self.wrap_hysteresis:
                err = kept
        self._way = 1 if err[0] > 0 else -1
        return psi_now + err

    def _turn_check(self, est, meas: Measurement, sp: np.ndarray) -> bool:
        """Choose the way round and whether to fly a detour (step 5 of the safe solve loop);
        True when the way round changed."""
        e0 = float(sp[0] - est.xr[self._ipsi])
        if abs(e0) < self.turn_check:
            self._hold_start = self._hold_start or bool(self._detour)
            self._detour, self._check_err, self._stalled_checks = 0, math.inf, 0
            return False
        if self._k < self._next_turn_check:
            return False
        self._next_turn_check = self._k + round(self.turn_check_every_s / self.period_s)
        ro = self.turn.rollouts(
            est.xr,
            meas.rudder,
            float(sp[0]),
            self.turn_check,
            est.current_ne,
            np.append(est.yaw_bias, est.float_yaw_error),
            self._env,
            1.0 + est.rudder_gain_error,
        )
        stalled = self.turn_stall > 0 and self._check_err - abs(e0) < self.turn_stall
        self._stalled_checks = self._stalled_checks + 1 if stalled else 0
        self._check_err = abs(e0)
        arrive = self.turn.by_way(ro)
        way = 1 if e0 > 0 else -1
        # the other way round when it arrives sooner by the margin, or (once per set point) when
        # this way has stalled at two checks in a row although the prediction says it arrives:
        # the prediction model is wrong about this way, so the other is tried
        retry = self._stalled_checks >= 2 and not self._stall_switched and math.isfinite(arrive[-way])
        if arrive[-way] + self.turn_margin_s < arrive[way] or retry:
            self._turn, self._detour = -way, 0
            self._stall_switched = self._stall_switched or retry
            self._check_err, self._stalled_checks = math.inf, 0
            self._turn_switches += 1
            return True
        # a stalled turn: the rudder side in use does not arrive, the other side does, this way
        # round (first away from the set point, then back past the start): fly that roll-out
        side = self._detour or (1 if self._cmd_prev > 0 else -1)
        if self._detour:
            # checked every sample while flown; handed to the plan once the arrival is inside its
            # horizon with turn_check_every_s to spare (the plan then brakes), warm-started from
            # the roll-out itself (the held rudder)
            self._next_turn_check = self._k + 1
            arrival = ro[side][0]
            if not math.isfinite(arrival) or arrival <= self.N * self.period_s - self.turn_check_every_s:
                self._hold_start = math.isfinite(arrival)
                self._detour = 0
                self._next_turn_check = self._k + round(self.turn_check_every_s / self.period_s)
        elif stalled and not math.isfinite(ro[side][0]) and math.isfinite(ro[-side][0]) and ro[-side][1] == way:
            self._detour = -side
            self._detours += 1
        elif self._stalled_checks >= 2:
            # stalled twice in a row, and every roll-out that arrives this way round arrives
            # beyond the plan's horizon (less the check period): the plan cannot see that
            # holding full rudder gets there, so the soonest such roll-out is flown
            soonest = min(((ro[s][0], s) for s in (1, -1) if ro[s][1] == way and math.isfinite(ro[s][0])), default=None)
            if soonest and soonest[0] > self.N * self.period_s - self.turn_check_every_s:
                self._detour = soonest[1]
                self._detours += 1
        return False

    def _hold_walks(self, est, target: float, t_s: float) -> None:
        """Slow the EKF's disturbance random walks while the heading holds its set point: the
        estimated error within ``HOLD_BAND_DEG`` for ``hold_after_s``, released when it exceeds
        ``RELEASE_BAND_DEG`` or the set point changes (docs/nmpc.md, holding)."""
        if self.hold_walk_scale >= 1.0:
            return
        e = abs(wrap_pi(target - float(est.xr[self._ipsi]))) if math.isfinite(target) else math.inf
        if e > math.radians(RELEASE_BAND_DEG) or target != self._hold_target:
            self._hold_since, self._hold_target = math.nan, target
        elif e < math.radians(HOLD_BAND_DEG) and not math.isfinite(self._hold_since):
            self._hold_since = t_s
        holding = math.isfinite(self._hold_since) and t_s - self._hold_since >= self.hold_after_s
        if holding != self._holding:
            self.estimator.scale_disturbance_walks(self.hold_walk_scale if holding else 1.0)
            self._holding = holding

    def _progress_wrong(self, est, meas: Measurement, target: float) -> bool:
        """Record this sample for the progress check (step 6) and return its verdict."""
        env = self._env.copy()
        env[self._ie_share] = est.current_on_glider
        self.progress.push(
            Snapshot(
                est.xr.copy(),
                meas.rudder,
                np.asarray(est.current_ne, float).copy(),
                np.append(est.yaw_bias, est.float_yaw_error),
                1.0 + est.rudder_gain_error,
                est.rudder_bias,
                env,
            )
        )
        return self.progress.check(target, float(est.xr[self._ipsi]))

    def _cold_start(self, p: np.ndarray) -> np.ndarray:
        """Roll-out of the safe controller's feedback law on the prediction model."""
        sp = self.ms.parts(p).sp
        names = list(RIX)

        def law(x, d_prev, k):
            return self.backup.feedback(dict(zip(names, x)), float(sp[k]))

        return self.ms.rollout(p, law)

    def plan_problem(self, w: np.ndarray, d_meas: float) -> str:
        """Why the plan ``w`` must not be used ("" when it may): non-finite values, a planned
        rudder outside the angle or move limits (plus ``limit_tolerance_rad``), or predicted
        states outside :data:`STATE_ENVELOPE`."""
        if not np.isfinite(w).all():
            return "plan not finite"
        ms, tol = self.ms, self.limit_tol
        D = ms.rudder_plan(w)
        worst = float(np.max(np.abs(D)))
        if worst > ms.angle + tol:
            return f"planned rudder outside +-{math.degrees(ms.angle):.0f} deg"
        moves = np.abs(np.diff(D, prepend=d_meas))
        if float(np.max(moves)) > ms.move + tol:
            return f"planned rudder move above {math.degrees(ms.move):.0f} deg per period"
        X = w[ms.ix]
        for n, lim in STATE_ENVELOPE.items():
            if float(np.max(np.abs(X[:, RIX[n]]))) > lim:
                return f"predicted {n} outside the physical envelope (|{n}| > {lim:g})"
        return ""

    def _solve(self, w0: np.ndarray, p: np.ndarray, iters: int, d_meas: float) -> tuple[np.ndarray | None, str]:
        """One checked solve: (plan or None, failure reason)."""
        try:
            w, ok, why = self.qp_solver.solve(w0, p, iters)
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # a solver error is a failed solve, never a crash of the loop
            if _is_interrupt(exc):
                raise KeyboardInterrupt from exc
            return None, f"exception {type(exc).__name__}: {exc}"
        if not ok:
            return None, why
        why = self.plan_problem(w, d_meas)
        return (None, why) if why else (w, "")

    def step(self, meas: Measurement, setpoint: Setpoint | None) -> float:
        """Estimate, solve (checked; cold restart; safe controller), return the rudder (rad)."""
        checked = self.sensor_gate.check(meas)  # invalid channels: their last valid samples
        raw, meas = meas, checked.meas
        if self._first:
            self.estimator.reset(meas, invalid=checked.invalid)
            est = self.estimator.estimate()
        else:
            est = self.estimator.step(meas, self._cmd_prev, checked.invalid)
        safe_cmd = self.backup.step(raw, setpoint)  # the LQI checks the samples itself
        target = float(setpoint.at(meas.t_s)) if setpoint is not None else math.nan
        if target != self._target:  # a new set point: its turn is judged afresh
            ambiguous = abs(wrap_pi(target - est.xr[self._ipsi])) > math.pi - self.wrap_hysteresis
            self._target, self._turn, self._way = target, 0, 0
            self._detour, self._check_err, self._stalled_checks, self._stall_switched = 0, math.inf, 0, False
            # the first check waits turn_check_every_s for a first current estimate, except for a
            # near-half turn: which way round is decided at once when the estimator has run, and
            # after turn_first_check_s when the set point comes with the first sample
            wait = round(self.turn_check_every_s / self.period_s)
            if ambiguous:
                wait = round(self.turn_first_check_s / self.period_s) if self._first else 0
            self._next_turn_check = self._k + wait
            self.progress.reset()
        self._hold_walks(est, target, meas.t_s)
        t0 = time.perf_counter()
        if self.model_check > 0 and setpoint is not None and self._progress_wrong(est, meas, target):
            self.estimator.reset_model_errors()
            est = self.estimator.estimate()
            self._w = None
            self._model_reset_times.append(meas.t_s)
        self._env[self._ie_share] = est.current_on_glider
        sp = self._setpoints(est, meas, setpoint)
        turned = self._turn_check(est, meas, sp)
        if turned:
            sp = self._setpoints(est, meas, setpoint)
        if self._detour:  # flying a detour: full rudder to its side, no plan (cold start after)
            self._w = None
            cmd = self._detour * self.P.rudder_max
            self.backup.follow(meas, cmd)
            return self._sent(cmd, est, solve_ms=math.nan, safe=False, detour=True)
        p = self.ms.params(
            est.xr,
            meas.rudder,
            est.current_ne,
            est.rudder_bias,
            est.yaw_bias,
            sp,
            self._env,
            est.rudder_gain_error,
            est.float_yaw_error,
        )
        cold = self._w is None or turned or not np.isfinite(p).all()
        if self._hold_start and not turned:  # a detour handed over: its roll-out is the guess
            w0 = self.ms.rollout(p)
        else:
            w0 = self._cold_start(p) if cold else self.ms.shift(self._w)
        self._hold_start = False
        w, why = self._solve(w0, p, self.initial_iterations if cold else self.sqp_iterations, meas.rudder)
        if w is None and not cold:
            self._retries += 1
            self._retry_reasons[why] = self._retry_reasons.get(why, 0) + 1
            w, why = self._solve(self._cold_start(p), p, self.initial_iterations, meas.rudder)
        ms = (time.perf_counter() - t0) * 1e3
        if not self._first:
            self._solve_ms.append(ms)
        valid = w is not None
        self._w = w
        if self.deadline_ms > 0 and not self._first and ms > self.deadline_ms:
            self._deadline_misses += 1  # timing is reported, never acted on
        if valid:
            self._fails_in_row, self._healthy_in_row = 0, self._healthy_in_row + 1
            if self._safe_active and self._healthy_in_row >= self.healthy_after:
                self._safe_active = False
        else:
            self._failures += 1
            self._fail_reasons[why] = self._fail_reasons.get(why, 0) + 1
            self._fails_in_row, self._healthy_in_row = self._fails_in_row + 1, 0
            if self._fails_in_row >= self.fallback_after:
                self._safe_active = True
        self._adapt_substeps(w0 if w is None else w, p, not valid, meas.t_s)
        use_safe = self._safe_active or not valid
        if use_safe:
            cmd = safe_cmd
            self._safe_samples += 1
        else:
            cmd = float(np.clip(self.ms.rudder_plan(w)[0], -self.P.rudder_max, self.P.rudder_max))
            self.backup.follow(meas, cmd)
        return self._sent(cmd, est, solve_ms=ms, safe=use_safe, detour=False)

    def _sent(self, cmd: float, est, solve_ms: float, safe: bool, detour: bool) -> float:
        """Book the command sent this sample (rad) and its log row; returns ``cmd``."""
        self._first = False
        self._cmd_prev = cmd
        self.progress.sent(cmd)
        self._k += 1
        self._log = {
            **self._estimate_log(est),
            "solve_ms": solve_ms,
            "safe_controller": 1.0 if safe else 0.0,
            "detour": 1.0 if detour else 0.0,
            "disturbance_walks_slowed": 1.0 if self._holding else 0.0,
        }
        return cmd

    @staticmethod
    def _estimate_log(est) -> dict[str, float]:
        """The estimator's disturbance estimates as CSV columns (SI units)."""
        return {
            "current_north_est_mps": float(est.current_ne[0]),
            "current_east_est_mps": float(est.current_ne[1]),
            "yaw_bias_float_est_rads2": float(est.yaw_bias[0]),
            "yaw_bias_glider_est_rads2": float(est.yaw_bias[1]),
            "current_on_glider_est": float(est.current_on_glider),
            "rudder_gain_error_est": float(est.rudder_gain_error),
            "float_yaw_error_est": float(est.float_yaw_error),
        }

    def stats(self) -> dict:
        s = np.array(self._solve_ms) if self._solve_ms else np.array([np.nan])
        return {
            "median_ms": float(np.median(s)),
            "p95_ms": float(np.percentile(s, 95)),
            "p99_ms": float(np.percentile(s, 99)),
            "max_ms": float(np.max(s)),
            "solves": len(self._solve_ms),
            "failures": self._failures,
            "cold_restarts": self._retries,
            "turn_switches": self._turn_switches,
            "detours": self._detours,
            "model_resets": len(self._model_reset_times),
            "substeps": self.substeps,
            "safe_controller_samples": self._safe_samples,
            "deadline_misses": self._deadline_misses,
            "build_s": float(self.build_s),
            "setup_s": float(self.setup_s),
        }

    def log(self) -> dict[str, float]:
        return dict(self._log)

    def messages(self) -> list[str]:
        out = []
        if self._retries:
            reasons = "; ".join(f"{n} x {why}" for why, n in self._retry_reasons.items())
            out.append(
                f"{self.name}: {self._retries} of {self._k} warm-started NMPC solves were discarded and "
                f"solved again from a cold start ({reasons})"
            )
        if self._failures:
            reasons = "; ".join(f"{n} x {why}" for why, n in self._fail_reasons.items())
            out.append(
                f"{self.name}: {self._failures} of {self._k} samples had no valid NMPC plan ({reasons}); "
                f"the safe controller (LQI) steered in {self._safe_samples} samples"
            )
        if self._deadline_misses:
            out.append(
                f"{self.name}: {self._deadline_misses} of {len(self._solve_ms)} solves took longer than the "
                f"real-time deadline deadline_ms = {self.deadline_ms:g} ms (timing only: the commands are unchanged)"
            )
        if self._substep_changes:
            changes = ", ".join(f"{n} at t = {t:.0f} s ({lam.real:.1f} /s)" for t, n, lam in self._substep_changes)
            out.append(
                f"{self.name}: RK4 steps per period of the prediction changed with the model's fastest "
                f"mode along the plans (set-up {self._substeps_setup}): {changes}"
            )
        if self._model_reset_times:
            times = ", ".join(f"{t:.0f}" for t in self._model_reset_times)
            out.append(
                f"{self.name}: the progress check found the prediction model steering away from the set point "
                f"and reset the EKF's model errors {len(self._model_reset_times)} x (at t = {times} s)"
            )
        return out
