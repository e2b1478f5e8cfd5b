"""RK4 step counts per sea state: the prediction model's fastest mode (the glider's yaw
rate, damped in proportion to its speed through the water) decides how many RK4 steps per
control period keep the NMPC's prediction and its EKF stable (docs/nmpc.md, "RK4 step
count per sea state")."""

import dataclasses
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wdr_control.estimation import PredictionModel
from wdr_control.estimation.stiffness import fastest_mode
from wdr_control.metrics import result_lost_control
from wdr_control.numerics.rk4 import rk4_amplification, rk4_stable_substeps
from wdr_control.settings import Waves, load_study
from wdr_control.simulation import make_controller, simulate, study_envs

from .conftest import study_file

#: H 0.50 m in 9.5-m waves drive the vehicle at up to ~0.85 m/s
FAST_SEA = Waves(0.50, 9.5, math.radians(206.0))


@pytest.mark.compile
def test_rk4_amplification_bounds_the_real_axis_at_minus_2_785():
    assert rk4_amplification(0.0) == 1.0
    assert rk4_amplification(-2.7) < 1.0 < rk4_amplification(-2.8)
    assert rk4_amplification(-1.0 + 2.0j) < 1.0  # damped oscillations are inside too


@pytest.mark.compile
def test_stable_substeps_of_a_known_mode():
    # lambda = -9 /s over 1 s: h = 1/3 s gives z = -3 (|R| = 1.375), h = 1/4 s z = -2.25
    assert rk4_stable_substeps([-9.0], 1.0) == 4
    assert rk4_stable_substeps([-9.0], 1.0, minimum=6) == 6
    assert rk4_stable_substeps([-9.0], 1.0, margin=1.25) == 5
    assert rk4_stable_substeps([-9.0], 1.0, maximum=3) == 3
    assert rk4_stable_substeps([0.5, 1j], 1.0) == 1  # modes that do not decay are left out


@pytest.mark.compile
@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(-60.0, -1e-3), st.floats(-30.0, 30.0)).map(lambda t: complex(*t)),
        min_size=1,
        max_size=6,
    ),
    st.floats(0.05, 5.0),
    st.integers(1, 4),
)
def test_stable_substeps_is_the_fewest_stable_count(lams, period, minimum):
    n = rk4_stable_substeps(lams, period, minimum=minimum, maximum=10_000)
    assert n >= minimum
    assert all(rk4_amplification(period / n * lam) <= 1.0 for lam in lams)
    if n > minimum:
        assert any(rk4_amplification(period / (n - 1) * lam) > 1.0 for lam in lams)


@pytest.fixture(scope="module")
def default():
    return load_study(study_file("default"))


def _prediction(study):
    _, env = study_envs(study, study.model)
    return PredictionModel(study.model, env, 0.5), env


@pytest.mark.compile
def test_a_faster_sea_has_a_faster_mode(default):
    pred, env_default = _prediction(default)
    _, env_fast = _prediction(dataclasses.replace(default, waves=FAST_SEA))
    slow = fastest_mode(pred, env_default, default.model.rudder_max)
    fast = fastest_mode(pred, env_fast, default.model.rudder_max)
    assert slow.real < 0.0 and fast.real < 0.0
    assert abs(fast) > 2.0 * abs(slow)


def _nmpc(study, **settings):
    spec = next(s for s in study.controllers if s.name == "nmpc")
    spec = dataclasses.replace(spec, settings={**spec.settings, "compile": False, **settings})
    return make_controller(spec, study)


@pytest.mark.slow
@pytest.mark.compile
def test_the_step_counts_follow_the_sea(default):
    ctl = _nmpc(default)
    assert (ctl.substeps, ctl.ekf_substeps) == (2, 4)  # the default sea keeps the configured counts
    fast = dataclasses.replace(default, waves=FAST_SEA)
    ctl = _nmpc(fast)
    h = ctl.period_s / ctl.substeps
    assert ctl.substeps >= 4 and ctl.ekf_substeps >= 4
    assert rk4_amplification(h * ctl.fastest_mode) <= 1.0
    assert ctl.stats()["substeps"] == ctl.substeps
    assert _nmpc(fast, stable_substeps=False).substeps == 2
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ctl = _nmpc(fast, max_substeps=3)
    assert ctl.substeps == 3
    assert any("max_substeps" in str(w.message) for w in caught)


FAST = """
name = "fast-sea"
duration_s = 200.0
[waves]
height_m = 0.50
length_m = 9.5
direction_deg = 206.0
[current]
speed_mps = 0.42
direction_deg = 209.0
acts_on = "float"
[setpoint]
heading_deg = 270.0
[sensors]
heading_std_deg = 1.1
yaw_rate_std_deg_s = 0.9
gps_velocity_std_mps = 0.006
seed = 186322
[plant.scale]
"hydro.float.surge_quadratic_nsspmm" = 1.02
"rudder.lift_slope_per_rad" = 0.91
"vehicle.yaw_inertia_float_kgm2" = 1.9
[[controllers]]
name = "nmpc"
config = "nmpc"
[[controllers]]
name = "nmpc-two-steps"
config = "nmpc"
stable_substeps = false
"""


def _adapted(tmp_path, text: str):
    """Run a study's first NMPC entry (step counts adapted; the second entry, held at 2, is
    what ``benchmarks/rule_ablation.py`` compares with); assert at most 1 % of its samples
    have no valid plan and that it keeps control.  Returns the run."""
    p = tmp_path / "study.toml"
    p.write_text(text)
    study = load_study(p)
    adapted = simulate(study, study.controllers[0])
    assert adapted.solver["failures"] <= 0.01 * adapted.solver["solves"], adapted.messages
    assert not result_lost_control(adapted, study.criteria)
    assert np.isfinite(adapted.columns["rudder_deg"]).all()
    return adapted


@pytest.mark.slow
@pytest.mark.compile
def test_in_a_fast_sea_the_prediction_stays_valid(tmp_path):
    """H 0.50 m (above the robustness sweep's 0.3 m), a 0.42 m/s current on the float and a
    heavier float than the model's: with two RK4 steps per second the prediction diverges
    and more than 1 % of the plans are rejected; with the counts chosen for the sea, none."""
    assert _adapted(tmp_path, FAST).solver["substeps"] >= 4


#: Seed-13 scenario 52 of the robustness sweep, on the plant with the slack umbilical and the
#: Stokes drift counted once (the former seed-13 75 no longer loses a start-up plan there)
CURRENT_AT_START = """
name = "current-at-start"
duration_s = 300.0
[waves]
height_m = 0.1777
length_m = 5.336
direction_deg = 125.45
[current]
speed_mps = 0.2224
direction_deg = 143.39
acts_on = "both"
[setpoint]
heading_deg = 90.0
[sensors]
heading_std_deg = 0.737
yaw_rate_std_deg_s = 0.440
gps_velocity_std_mps = 0.0197
seed = 153321
[plant.scale]
"hydro.float.surge_quadratic_nsspmm" = 0.8953
"rudder.lift_slope_per_rad" = 0.7150
"vehicle.yaw_inertia_float_kgm2" = 1.4807
[[controllers]]
name = "nmpc"
config = "nmpc"
ekf = {wave_filter = false}
[[controllers]]
name = "nmpc-set-up-count"
config = "nmpc"
ekf = {wave_filter = false}
stable_substeps = false
"""
# (the filter-less EKF: with the wave filter the start-up plan at 2 s is found by a cold restart
# and the count is never raised -- docs/experiments/2026-12-21-wave-filter.md)


@pytest.mark.slow
@pytest.mark.compile
def test_the_step_count_follows_the_plans(tmp_path):
    """Seed-13 scenario 52 of the robustness sweep (inside its ranges; 0.22 m/s current on
    both bodies, short waves): the sea alone needs 2 steps, but at 2 s the start-up plan has
    no valid solution (the predicted roll leaves its envelope).  The count is raised after that
    first failed plan (to 4: the mode at the failed guess) and lowered again once the plans
    allow it (3 at 12 s, 2 at 22 s), and the run keeps its failed plans to 1.  On this plant the
    count held at 2 also loses only that one plan (``benchmarks/rule_ablation.py``): the test
    checks the mechanism; the value of the raised count shows in the fast sea above."""
    adapted = _adapted(tmp_path, CURRENT_AT_START)
    text = " ".join(adapted.messages)
    assert "RK4 steps per period of the prediction changed" in text and "(set-up 2): 4 at t = 2 s" in text
    assert adapted.solver["substeps"] == 2  # back to the set-up count once the plans allow it


def _written_out_rollout(pred, env, rudder, seconds):
    """The fastest-mode roll-out as one expanded SX interval per second (the former form)."""
    import casadi as ca

    from wdr_control.estimation import stiffness

    x, d = ca.SX.sym("x", pred.nx), ca.SX.sym("d")
    e = ca.SX.sym("env", len(env))
    steps = stiffness._ROLLOUT_STEPS_PER_S
    x_next = pred.step_ramp(x, d, d, ca.DM(stiffness._NO_CURRENT), 1.0, steps, e)
    roll = ca.Function("written_out", [x, d, e], [x_next]).mapaccum(seconds)
    return np.array(roll(np.zeros(pred.nx), rudder, np.repeat(np.reshape(env, (-1, 1)), seconds, 1)))


@pytest.mark.compile
def test_the_compiled_rollout_step_chains_to_the_written_out_rollout(default):
    """The roll-out of :func:`fastest_mode` chains one compiled RK4 step: the same numbers as the
    interval written out in the CasADi virtual machine, bit for bit, in seas of every kind."""
    from wdr_control.estimation import stiffness

    rng = np.random.default_rng(3)
    seconds = 20
    for _ in range(4):
        waves = Waves(
            height_m=float(rng.uniform(0.05, 0.5)),
            length_m=float(rng.uniform(3.0, 30.0)),
            direction_rad=float(rng.uniform(0.0, 2 * np.pi)),
        )
        pred, env = _prediction(dataclasses.replace(default, waves=waves))
        rudder = float(rng.uniform(-1.0, 1.0)) * default.model.rudder_max
        chained = np.array(
            stiffness._rollout(pred, seconds)(np.zeros(pred.nx), rudder, np.repeat(env.reshape(-1, 1), seconds * 16, 1))
        )
        every_second = chained[:, stiffness._ROLLOUT_STEPS_PER_S - 1 :: stiffness._ROLLOUT_STEPS_PER_S]
        assert np.array_equal(every_second, _written_out_rollout(pred, env, rudder, seconds), equal_nan=True)
