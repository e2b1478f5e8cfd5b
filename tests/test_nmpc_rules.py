"""The NMPC's rules one by one, on synthetic samples (no model, no solver: milliseconds each)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from wdr_control.controllers.nmpc.planner import Planner, PlanStatus
from wdr_control.controllers.nmpc.rules.deadline import DeadlineMonitor, DeadlineSettings
from wdr_control.controllers.nmpc.rules.handover import HandoverSettings, SafeHandover
from wdr_control.controllers.nmpc.rules.holding import HoldingRule, HoldingSettings
from wdr_control.controllers.nmpc.rules.step_count import StepCountRule, StepCountSettings
from wdr_control.controllers.nmpc.rules.turns import TurnRule, TurnSettings
from wdr_control.controllers.nmpc.rules.way_round import WayRound, WayRoundSettings
from wdr_control.controllers.nmpc.turn_direction import TurnDirection
from wdr_control.errors import ConfigError
from wdr_control.estimation.disturbances import Disturbances, ModelInputs, model_inputs
from wdr_control.model import ENV_IX
from wdr_control.settings.toml_reader import TableReader

DEG = math.radians


def test_holding_starts_after_the_band_is_kept_and_ends_above_the_release_band():
    rule = HoldingRule(HoldingSettings(walk_scale=0.3, after_s=30.0))
    target = DEG(30.0)
    # the first sample registers the set point; the band is kept from t = 1 s
    scales = {t: rule.update(target + DEG(1.0), target, float(t)) for t in range(0, 40)}
    assert [t for t, s in scales.items() if s is not None] == [31] and scales[31] == 0.3 and rule.holding
    assert rule.update(target + DEG(2.5), target, 41.0) is None  # between the bands: still holding
    assert rule.update(target + DEG(3.5), target, 42.0) == 1.0 and not rule.holding


def test_holding_ends_at_a_set_point_change_and_is_off_at_scale_one():
    rule = HoldingRule(HoldingSettings(walk_scale=0.5, after_s=0.0))
    assert rule.update(DEG(30.0), DEG(30.0), 0.0) is None  # the set point registered
    assert rule.update(DEG(30.0), DEG(30.0), 1.0) == 0.5
    assert rule.update(DEG(30.0), DEG(31.0), 2.0) == 1.0  # a new set point, though within the band
    off = HoldingRule(HoldingSettings(walk_scale=1.0, after_s=0.0))
    assert all(off.update(DEG(30.0), DEG(30.0), float(t)) is None for t in range(5)) and not off.holding


def test_handover_after_failures_in_a_row_and_back_after_healthy_solves():
    h = SafeHandover(HandoverSettings(fallback_after=2, healthy_after=3))
    sent_safe = [h.record(False, "a"), h.record(False, "b"), h.record(True), h.record(True), h.record(True)]
    # a failed sample always sends the safe command; after 2 in a row it keeps control for 3 valid ones
    assert sent_safe == [True, True, True, True, False]
    assert h.counts.failures == 2 and h.counts.reasons == {"a": 1, "b": 1} and h.counts.safe_samples == 4
    h.reset()
    assert h.record(False, "a") and not h.record(True) and not h.active


def test_deadline_counts_slow_solves_only_when_set():
    on, off = DeadlineMonitor(DeadlineSettings(10.0)), DeadlineMonitor(DeadlineSettings(0.0))
    for ms in (5.0, 11.0, 50.0):
        on.record(ms)
        off.record(ms)
    assert on.misses == 2 and off.misses == 0
    assert "2 of 3 solves" in on.message("nmpc", 3)[0] and off.message("nmpc", 3) == []


def test_way_round_keeps_the_previous_way_across_half_a_turn():
    way = WayRound(WayRoundSettings(wrap_hysteresis=DEG(30.0), release=DEG(90.0)))
    known = np.full(3, DEG(179.0))
    assert np.allclose(way.setpoints(0.0, known), DEG(179.0))  # positive way round
    # the wrapped error flips to -179 deg (heading noise): the positive way is kept
    assert np.allclose(way.setpoints(DEG(-2.0), known), DEG(179.0))
    # beyond the hysteresis (error 215 deg the positive way) the short way is taken
    assert np.allclose(way.setpoints(DEG(-36.0), known), DEG(-181.0))


def test_a_committed_way_is_kept_until_the_release_error():
    way = WayRound(WayRoundSettings(wrap_hysteresis=DEG(30.0), release=DEG(90.0)))
    way.committed = -1  # the long way round, downward
    assert np.allclose(way.setpoints(0.0, np.array([DEG(120.0)])), DEG(-240.0))
    assert np.allclose(way.setpoints(DEG(-50.0), np.array([DEG(120.0)])), DEG(-240.0)) and way.committed == -1
    way.setpoints(DEG(-170.0), np.array([DEG(120.0)]))  # 70 deg to go: below the release
    assert way.committed == 0


class _Rollouts:
    """A stand-in of TurnDirection: scripted arrivals ``{side: (s, way)}``."""

    def __init__(self, arrivals):
        self.arrivals, self.i_psi, self.calls = arrivals, 0, 0

    def rollouts(self, *args):
        self.calls += 1
        return dict(self.arrivals)

    by_way = staticmethod(TurnDirection.by_way)

    def use(self, ms):
        pass


def _turn_rule(arrivals, **over):
    ms = SimpleNamespace(Ts=1.0, N=40, interval_rollout=lambda name, steps: None)
    rule = TurnRule(TurnSettings(**over), ms, 0)
    rule.rollouts = _Rollouts(arrivals)
    return rule


def test_the_other_way_round_is_committed_when_it_arrives_sooner_by_the_margin():
    # the plan turns positive (error +100 deg); the negative way arrives 40 s sooner
    rule = _turn_rule({1: (120.0, 1), -1: (80.0, -1)})
    rule.new_setpoint(DEG(100.0), 0.0, k=0, first=False)
    x = np.zeros(10)
    assert not rule.check(5, x, DEG(100.0), 0.0, 0.0, None)  # the first check waits check_every_s
    assert rule.check(10, x, DEG(100.0), 0.0, 0.0, None) and rule.way.committed == -1 and rule.switches == 1
    again = _turn_rule({1: (120.0, 1), -1: (110.0, -1)})  # 10 s sooner: within the margin
    again.new_setpoint(DEG(100.0), 0.0, k=0, first=False)
    assert not again.check(10, x, DEG(100.0), 0.0, 0.0, None) and again.way.committed == 0


def _switched_rule(keep: bool):
    """A rule that switched to the negative way at its first check (sample 10) and whose
    roll-outs then say the positive way is sooner again: (rule, set point the long way round)."""
    rule = _turn_rule({1: (120.0, 1), -1: (80.0, -1)}, keep_switched=keep)
    rule.new_setpoint(DEG(100.0), 0.0, k=0, first=False)
    assert rule.check(10, np.zeros(10), DEG(100.0), 0.0, 0.0, None) and rule.way.committed == -1
    rule.rollouts.arrivals = {1: (60.0, 1), -1: (140.0, -1)}  # the current estimate swung back
    return rule, DEG(100.0 - 360.0)


def test_a_changed_way_round_is_reversed_only_after_this_way_stalls_too():
    """The arrival times swing with the current estimate: once switched, a check that says the
    first way is sooner again does not reverse the turn (keep_switched, the default) until this
    way has stalled at two checks in a row; with keep_switched off it reverses at once."""
    flip, sp = _switched_rule(keep=False)
    assert flip.check(20, np.zeros(10), sp, 0.0, 0.0, None)
    rule, sp = _switched_rule(keep=True)
    x = np.zeros(10)
    assert not rule.check(20, x, sp, 0.0, 0.0, None)  # the first check after the switch: kept
    x[0] = DEG(-1.0)  # 1 deg of progress in 10 s: stalled once
    assert not rule.check(30, x, sp, 0.0, 0.0, None)
    x[0] = DEG(-1.5)  # stalled twice in a row: now the arrival times may reverse it
    assert rule.check(40, x, sp, 0.0, 0.0, None) and rule.way.committed == 1


def test_a_near_half_turn_from_the_first_sample_is_checked_after_first_check_s():
    rule = _turn_rule({1: (50.0, 1), -1: (math.inf, 0)})
    rule.new_setpoint(DEG(175.0), 0.0, k=0, first=True)
    x = np.zeros(10)
    assert not rule.check(2, x, DEG(175.0), 0.0, 0.0, None) and rule.rollouts.calls == 0
    rule.check(3, x, DEG(175.0), 0.0, 0.0, None)
    assert rule.rollouts.calls == 1


def test_a_stalled_turn_flies_the_detour_of_the_other_side():
    # rudder in use positive; its roll-out never arrives, the negative side's arrives this way (+1)
    rule = _turn_rule({1: (math.inf, 0), -1: (150.0, 1)})
    rule.new_setpoint(DEG(100.0), 0.0, k=0, first=False)
    x = np.zeros(10)
    rule.check(10, x, DEG(100.0), 0.0, DEG(20.0), None)  # first check: not yet stalled
    assert rule.detour == 0
    x[0] = DEG(1.0)  # 1 deg of progress in 10 s: stalled
    rule.check(20, x, DEG(100.0), 0.0, DEG(20.0), None)
    assert rule.detour == -1 and rule.detours == 1
    x[0] = DEG(80.0)  # within check_deg of the set point: the detour ends, the plan starts held
    rule.check(21, x, DEG(100.0), 0.0, DEG(-30.0), None)
    assert rule.detour == 0 and rule.hold_start


def test_step_count_rises_after_a_failure_and_falls_back_with_hysteresis():
    modes = iter([-12.0, -3.0])
    rule = StepCountRule(StepCountSettings(stable=True, max_substeps=8), 1.0, 2, lambda w, p: next(modes))
    assert list(rule.counts()) == list(range(2, 9))
    w = np.zeros(3)
    assert rule.after_plan(w, None, failed=False, t_s=1.0) is None  # at the set-up count: nothing to do
    n = rule.after_plan(w, None, failed=True, t_s=2.0)
    assert n is not None and n > 2 and rule.current == n
    assert rule.after_plan(w, None, failed=False, t_s=5.0) is None  # rechecked only every RECHECK_S
    assert rule.after_plan(w, None, failed=False, t_s=12.0) == 2 and [c[1] for c in rule.changes] == [n, 2]


def test_step_count_off_builds_and_changes_nothing():
    rule = StepCountRule(StepCountSettings(stable=False, max_substeps=8), 1.0, 2, lambda w, p: -50.0)
    assert list(rule.counts()) == [2] and rule.after_plan(np.zeros(2), None, True, 1.0) is None


def test_rule_settings_from_a_sub_table_or_its_flat_alias_not_both():
    assert HoldingSettings.read(TableReader({"holding": {"after_s": 12.0}}, "f.toml")).after_s == 12.0
    assert HoldingSettings.read(TableReader({"hold_after_s": 13.0}, "f.toml")).after_s == 13.0
    with pytest.raises(ConfigError, match=r"f\.toml.*holding\.after_s.*twice"):
        HoldingSettings.read(TableReader({"hold_after_s": 1.0, "holding": {"after_s": 2.0}}, "f.toml"))
    with pytest.raises(ConfigError, match=r"holding\.walk_scale"):
        HoldingSettings.read(TableReader({"holding": {"walk_scale": 0.0}}, "f.toml"))
    with pytest.raises(ConfigError, match=r"holding\.typo"):
        HoldingSettings.read(TableReader({"holding": {"typo": 1.0}}, "f.toml"))


def test_model_inputs_numeric_and_symbolic_agree():
    import casadi as ca

    env = np.arange(8.0)
    d = Disturbances(np.array([0.1, -0.2]), np.array([1e-3, -2e-3]), 0.4, 0.1, -0.2)
    q = d.inputs(env)
    assert np.allclose(q.dist, [1e-3, -2e-3, -0.2]) and q.gain == pytest.approx(1.1)
    assert q.env[ENV_IX["current_on_glider"]] == 0.4 and env[ENV_IX["current_on_glider"]] == ENV_IX["current_on_glider"]
    z = ca.SX.sym("z", 8)
    qs = model_inputs(z[0:2], z[2:4], z[4], z[5], ca.SX(env), z[6])
    f = ca.Function("f", [z], [qs.current, qs.dist, qs.env, qs.gain])
    out = f(np.array([0.1, -0.2, 1e-3, -2e-3, -0.2, 0.1, 0.4, 0.0]))
    for a, b in zip(out, (q.current, q.dist, q.env, q.gain)):
        assert np.allclose(np.array(a).ravel(), np.ravel(b))
    assert isinstance(qs, ModelInputs) and float(ca.evalf(ca.substitute(qs.float_yaw_gain, z, ca.DM.zeros(8)))) == 1.0


class _Solver:
    """Scripted solver outcomes: ('ok' | 'fail' | 'raise' | 'wild')."""

    def __init__(self, script, ms):
        self.script, self.ms, self.iters = list(script), ms, []

    def solve(self, w0, p, iters):
        self.iters.append(iters)
        what = self.script.pop(0)
        if what == "raise":
            raise RuntimeError("boom")
        if what == "fail":
            return w0, False, "qp infeasible"
        w = w0.copy()
        if what == "wild":
            w[self.ms.id[0]] = 3.0
        return w, True, ""


def _planner(script):
    nx, N = 10, 3
    ms = SimpleNamespace(
        nx=nx, N=N, angle=DEG(30.0), move=DEG(10.0),
        ix=np.array([[k * (nx + 1) + i for i in range(nx)] for k in range(N + 1)]),
        id=np.array([k * (nx + 1) + nx for k in range(N)]),
    )  # fmt: skip
    ms.nw = nx * (N + 1) + N
    ms.rudder_plan = lambda w: w[ms.id]
    ms.shift = lambda w: w.copy()
    ms.rollout = lambda p, law=None: np.zeros(ms.nw)
    ms.parts = lambda p: SimpleNamespace(sp=np.zeros(N))
    solver = _Solver(script, ms)
    return Planner(ms, solver, 10, 1, 1e-3, lambda x, ref: 0.0), solver


def test_planner_status_codes_and_the_cold_retry():
    planner, solver = _planner(["ok", "fail", "ok", "wild", "raise", "raise"])
    p = np.zeros(4)
    first = planner.plan(p, 0.0, cold=False, from_held_rudder=False)
    assert first.status == PlanStatus.OK and first.cold and solver.iters == [10]  # no plan yet: cold
    retried = planner.plan(p, 0.0, cold=False, from_held_rudder=False)
    assert retried.status == PlanStatus.OK_AFTER_COLD_RETRY and solver.iters[1:] == [1, 10]
    assert planner.retries == {"qp infeasible": 1}
    rejected = planner.plan(p, 0.0, cold=False, from_held_rudder=False)  # wild, then raise on the retry
    assert rejected.status == PlanStatus.SOLVER_ERROR and rejected.w is None and "boom" in rejected.reason
    assert "planned rudder outside" in next(iter(k for k in planner.retries if k != "qp infeasible"))
    last = planner.plan(p, 0.0, cold=False, from_held_rudder=False)  # no plan: cold, no retry
    assert last.cold and not last.valid and planner.w is None
