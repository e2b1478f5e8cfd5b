"""The NMPC's set-up memo (``controllers/nmpc/memo.py``): a second NMPC in the process shares
the immutable builders (transcriptions, compiled functions) and nothing mutable; a different
model parameter, setting or compile environment never gets a stale object; the compiled
roll-outs of the rules equal the CasADi virtual machine's bit for bit."""

import dataclasses

import numpy as np
import pytest

from wdr_control.controllers.lqi_design import LQIWeights, nominal_design
from wdr_control.controllers.nmpc import memo
from wdr_control.controllers.nmpc.problem import CostWeights, RudderLimits
from wdr_control.estimation import PredictionModel
from wdr_control.model import ENV_IX
from wdr_control.simulation import make_controller, study_envs

from .conftest import shipped_study

W = CostWeights(1.0, 2.0, 0.0, 0.0, 10.0, 100.0)


def _nmpc(study):
    return make_controller(next(s for s in study.controllers if s.type == "nmpc"), study)


@pytest.fixture(scope="module")
def study():
    return shipped_study("default")


@pytest.fixture(scope="module")
def pair(study):
    """Two NMPCs of the default study built one after the other (the cache is warm: the tests
    using this are marked ``compile``; another module may have cleared the memo before)."""
    return _nmpc(study), _nmpc(study)


@pytest.mark.compile
def test_a_second_nmpc_shares_the_builders_and_no_state(pair):
    first, second = pair
    assert second.build_s == 0.0
    for n, (ms, qp) in first._predictions.items():
        ms2, qp2 = second._predictions[n]
        assert ms2 is ms and qp2.qp_data is qp.qp_data  # the transcription and its compiled QP data
        assert qp2 is not qp and qp2._H is not qp._H  # each controller its own solver buffers
    assert second.rules.turn.rollouts._roll is first.rules.turn.rollouts._roll
    assert second.estimator is not first.estimator and second.estimator.P is not first.estimator.P
    assert second.planner is not first.planner and second.rules is not first.rules
    assert second.pred is not first.pred and second.pred.f is first.pred.f
    assert second.backup is not first.backup and second.backup.design is first.backup.design


def test_the_prediction_model_over_memoised_functions_equals_a_fresh_one(study):
    P, env = study.model, np.linspace(0.1, 0.8, len(ENV_IX))
    fresh, shared = PredictionModel(P, env, current_on_glider=0.3), memo.prediction_model(P, env, 0.3)
    assert vars(fresh).keys() == vars(shared).keys()
    assert np.array_equal(fresh.env_nominal, shared.env_nominal) and shared.current_on_glider == 0.3
    assert shared.env_nominal[ENV_IX["current_on_glider"]] == 0.3 and env[ENV_IX["current_on_glider"]] != 0.3
    args = (np.full(10, 0.05), 0.1, [0.1, 0.05], [0.0, 0.0], np.abs(env))
    assert np.array_equal(np.array(fresh.f(*args)), np.array(shared.f(*args)))
    a, b = fresh.f_jac(*args), shared.f_jac(*args)
    assert all(np.array_equal(np.array(u), np.array(v)) for u, v in zip(a, b, strict=True))


def test_another_model_parameter_gets_other_functions(study):
    P = study.model
    P2 = dataclasses.replace(P, rudder_arm=P.rudder_arm * 1.1)
    assert memo.design_prediction(P2) is not memo.design_prediction(P)
    assert memo.design_prediction(dataclasses.replace(P)) is memo.design_prediction(P)  # equal values: shared
    lim = RudderLimits(P.rudder_max, P.rudder_rate_max)
    ms, ms2 = (memo.transcription(p, 5, 1.0, 2, 2, 8, W, lim) for p in (P, P2))
    assert ms2 is not ms
    args = (np.full(10, 0.05) + np.eye(10)[4] * 0.5, 0.2, 0.3, [0.1, 0.0], [0.0, 0.0, 0.0], np.zeros(len(ENV_IX)))
    assert not np.array_equal(np.array(ms.interval(*args)), np.array(ms2.interval(*args)))
    f1, f2 = (memo.ekf_functions(p, 1.0, 4, compile=False)[0] for p in (P, P2))
    z = np.zeros(17)
    z[4] = 0.5
    assert f1 is not f2 and not np.array_equal(
        np.array(f1(z, 0.2, 0.3, args[-1], np.eye(17), np.zeros((17, 17)))[0]),
        np.array(f2(z, 0.2, 0.3, args[-1], np.eye(17), np.zeros((17, 17)))[0]),
    )


def test_another_setting_gets_another_object(study):
    P = study.model
    lim = RudderLimits(P.rudder_max, P.rudder_rate_max)
    ms = memo.transcription(P, 5, 1.0, 2, 2, 8, W, lim)
    assert memo.transcription(P, 5, 1.0, 2, 2, 8, W, lim) is ms
    for other in (
        memo.transcription(P, 6, 1.0, 2, 2, 8, W, lim),
        memo.transcription(P, 5, 0.5, 2, 2, 8, W, lim),
        memo.transcription(P, 5, 1.0, 3, 2, 8, W, lim),
        memo.transcription(P, 5, 1.0, 2, 3, 9, W, lim),
        memo.transcription(P, 5, 1.0, 2, 2, 8, dataclasses.replace(W, heading=2.0), lim),
        memo.transcription(P, 5, 1.0, 2, 2, 8, W, RudderLimits(lim.angle, lim.move / 2)),
    ):
        assert other is not ms
    a, b = memo.condensed_data(ms, 1e-6, False), memo.condensed_data(ms, 1e-3, False)
    assert a is not b and memo.condensed_data(ms, 1e-6, False) is a
    w, p = np.zeros(ms.nw), np.zeros(ms.npar)
    assert not np.array_equal(np.array(a(w, p)[0]), np.array(b(w, p)[0]))  # H carries the Levenberg term
    assert memo.ekf_functions(P, 1.0, 4, False) is not memo.ekf_functions(P, 1.0, 5, False)
    assert memo.ekf_functions(P, 1.0, 4, False) is not memo.ekf_functions(P, 0.5, 4, False)


def test_the_compile_environment_is_part_of_the_key(study, monkeypatch):
    P = study.model
    ms = memo.transcription(P, 5, 1.0, 2, 2, 8, W, RudderLimits(P.rudder_max, P.rudder_rate_max))
    monkeypatch.setenv("WDR_CONTROL_NO_COMPILE", "1")
    memo.compiled_rollout(ms, "nmpc_turn_rollout", 3, True)
    assert memo._compiled_rk4_step(ms.pred, memo.compile_key(True)).class_name() == "SXFunction"  # not compiled
    assert memo.compiled_rollout(ms, "nmpc_turn_rollout", 3, False) is ms.interval_rollout("nmpc_turn_rollout", 3)
    monkeypatch.delenv("WDR_CONTROL_NO_COMPILE")
    assert memo.compile_key(True) != ("1",) and memo.compile_key(False) == (False,)
    monkeypatch.setenv("WDR_CONTROL_CACHE", "/nonexistent-for-the-key-only")
    assert memo.compile_key(True)[2] == "/nonexistent-for-the-key-only"


@pytest.mark.compile
def test_compiled_rollouts_equal_the_virtual_machine_bit_for_bit(pair):
    """The turn (200 periods) and progress (20) roll-outs run compiled at the set-up count and at
    a raised one; compiled equals the virtual machine on random inputs."""
    ctl = pair[1]
    ctl.reset()
    key = memo.compile_key(True)
    setup_ms = ctl._predictions[ctl._setup_substeps][0]
    turn, progress = ctl.rules.turn.rollouts, ctl.rules.progress.check
    assert turn._roll is memo._compiled_rollout(setup_ms, "nmpc_turn_rollout", turn.steps, key)
    assert progress._roll is memo._compiled_rollout(setup_ms, "nmpc_progress_rollout", progress.steps, key)
    # one compiled RK4 step, shared by every step count, chained in the interval
    assert memo._compiled_rk4_step(setup_ms.pred, key).class_name() == "External"
    ctl._use_prediction(ctl._setup_substeps + 1)
    raised = ctl._predictions[ctl._setup_substeps + 1][0]
    assert turn._roll is memo._compiled_rollout(raised, "nmpc_turn_rollout", turn.steps, key)
    ctl.reset()
    rng = np.random.default_rng(7)
    env = ctl.pred.env_nominal
    cases = [
        (ms, n, k)
        for ms in (setup_ms, raised)
        for n, k in (("nmpc_turn_rollout", turn.steps), ("nmpc_progress_rollout", progress.steps))
    ]
    for ms, name, steps in cases:
        compiled, vm = memo.compiled_rollout(ms, name, steps, True), ms.interval_rollout(name, steps)
        for _ in range(5):
            x0 = rng.normal(size=10) * 0.05
            x0[4] = 0.4
            d1 = rng.uniform(-0.6, 0.6, steps)
            d0 = np.concatenate([[0.1], d1[:-1]])
            args = (x0, d0, d1, rng.normal(size=2) * 0.2, rng.normal(size=3) * [1e-3, 1e-3, 0.1], env)
            assert np.array_equal(np.array(compiled(*args)), np.array(vm(*args)), equal_nan=True)


def test_the_lqi_design_is_memoised_per_model_sea_and_setting(study):
    P, env = study.model, study_envs(study)[1]
    w = LQIWeights(1.0, 0.0, 1.0, 0.01, 1.0, 0.01, 0.005, 0.01)
    d = nominal_design(P, env, 1.0, w, "psi_F")
    assert nominal_design(P, env.copy(), 1.0, w, "psi_F") is d
    assert not d.Kx.flags.writeable and not d.Ad.flags.writeable  # shared: read-only
    assert nominal_design(P, env, 0.5, w, "psi_F") is not d
    rougher = env.copy()
    rougher[ENV_IX["wave_amp_m"]] *= 1.2  # another sea: another trim
    assert not np.array_equal(nominal_design(P, rougher, 1.0, w, "psi_F").Kx, d.Kx)
    assert nominal_design(P, env, 1.0, dataclasses.replace(w, q_heading=2.0), "psi_F") is not d
    assert nominal_design(P, env, 1.0, w, "psi_G") is not d
    P2 = dataclasses.replace(P, rudder_arm=P.rudder_arm * 1.1)
    d2 = nominal_design(P2, env, 1.0, w, "psi_F")
    assert d2 is not d and not np.array_equal(d2.Kx, d.Kx)


def test_the_remembered_fastest_mode_is_the_fresh_one(study):
    """The step-count rule's fastest mode from the memo (design model, sea) equals the roll-outs
    on a fresh prediction model; another sea is another entry."""
    from wdr_control.controllers.nmpc.rules.step_count import StepCountSettings, setup_counts
    from wdr_control.estimation.stiffness import fastest_mode

    P, env = study.model, study_envs(study)[1]
    fresh = PredictionModel(P, env, 0.5)
    counts = setup_counts(memo.prediction_model(P, env, 0.5), 1.0, 2, StepCountSettings(), P.rudder_max, "")
    assert counts[2] == fastest_mode(fresh, fresh.env_nominal, P.rudder_max)
    rougher = env.copy()
    rougher[ENV_IX["wave_amp_m"]] *= 1.5
    other = setup_counts(memo.prediction_model(P, rougher, 0.5), 1.0, 2, StepCountSettings(), P.rudder_max, "")
    assert other[2] != counts[2]
