"""The irregular-sea plant's phasor evaluation (the sea's trigonometry once per RK4 step,
carried to the stages by exact time rotations and a displacement series) against the direct
evaluation of the same model."""

import math
from dataclasses import replace

import casadi as ca
import numpy as np

from wdr_control.model import build_model, sea_phasors
from wdr_control.model.sea import plant_size
from wdr_control.model.wdr import make_env, sea_input
from wdr_control.numerics.rk4 import rk4 as rk4_step
from wdr_control.plant.compiled_plant import Plant, initial_augmented, model_state
from wdr_control.settings import Current, Waves, default_study_path, load_study


def test_series_rotation_matches_trigonometry():
    n = 200
    rng = np.random.default_rng(0)
    k, cb_angle, ph = rng.uniform(0.1, 10, n), rng.uniform(0, 2 * math.pi, n), rng.uniform(0, 2 * math.pi, n)
    om = np.sqrt(9.81 * k)
    cb, sb = np.cos(cb_angle), np.sin(cb_angle)
    p_h, p_c, t = np.array([3.0, -2.0]), np.array([2.2, -2.5]), 17.3
    ref = np.array(ca.evalf(sea_phasors.exact(k, cb, sb, om, ph, p_h, p_c, t))).ravel()
    for scale in (0.25, 1.0):
        tol = scale**9 / math.factorial(9) * 1.01 + 1e-14  # the series' truncation bound
        # displacements whose phase change is up to `scale` rad for every component
        step = rng.uniform(-1, 1, 2)
        dp = scale * step / np.max(np.abs(k) * np.linalg.norm(step))
        got = np.array(ca.evalf(ca.vertcat(*sea_phasors.at_points(ref, k, cb, sb, p_h + dp, p_c + dp, n)))).reshape(
            4, n
        )
        want = np.array(ca.evalf(sea_phasors.exact(k, cb, sb, om, ph, p_h + dp, p_c + dp, t)))[: 4 * n]
        assert np.max(np.abs(got.ravel() - want.ravel())) < tol
    # time rotation is exact
    tau = 0.025
    moved = sea_phasors.advance_in_time(ref, np.cos(om * tau), np.sin(om * tau), n)
    want = np.array(ca.evalf(sea_phasors.exact(k, cb, sb, om, ph, p_h, p_c, t + tau))).ravel()
    assert np.max(np.abs(np.array(ca.evalf(moved)).ravel() - want)) < 1e-13


def _rotate_by_divisions(c, s, delta):
    """The series as first written (nested, dividing by the factorials' ratios): the reference
    for the Horner form with multiplied coefficients."""
    d2 = delta * delta
    sin_d = delta * (1 - d2 / 6 * (1 - d2 / 20 * (1 - d2 / 42)))
    cos_d = 1 - d2 / 2 * (1 - d2 / 12 * (1 - d2 / 30 * (1 - d2 / 56)))
    return c * cos_d - s * sin_d, s * cos_d + c * sin_d


def test_horner_rotation_differs_from_the_divided_series_by_rounding_only():
    """Multiplying by the rounded coefficients instead of dividing changes a phasor by at most
    2 units of 1.0's last place for |delta| <= 1 rad (the series' own error there: 2.8e-6),
    and in the benchmark's range (|delta| <= 0.02) almost never."""
    rng = np.random.default_rng(1)
    chi = rng.uniform(0, 2 * math.pi, 200_000)
    c, s = np.cos(chi), np.sin(chi)
    for scale, most in ((1.0, 2.3e-16), (0.2, 1.2e-16), (0.02, 1e-17)):
        delta = scale * rng.uniform(-1, 1, chi.size)
        new = np.array(sea_phasors._rotate(c, s, delta))
        old = np.array(_rotate_by_divisions(c, s, delta))
        assert np.max(np.abs(new - old)) <= most
        if scale <= 0.02:
            assert np.mean(new != old) < 1e-4


def _local_errors(tp, hs, seconds=10.0):
    """Along 10 s of the compiled irregular-sea plant (rudder held at 0.1 rad): at every
    plant step, the largest state difference between the compiled step (phasors) and an RK4
    step of the directly evaluated model from the same state, and RK4's own local error
    (one step against two half steps of the direct model)."""
    study = load_study(default_study_path())
    waves = Waves(hs, 8.0, math.radians(200), spectrum="jonswap", significant_height_m=hs, peak_period_s=tp,
                  gamma=3.3, spreading_rad=math.radians(30), components=100, seed=3)  # fmt: skip
    current = Current(0.15, math.radians(110), "both")
    study = replace(study, waves=waves, current=current)
    P, dt, n = study.model, study.dt_s, plant_size(100)
    env = make_env(P, waves, current, None)
    sea = sea_input(waves, n)
    plant = Plant.get(P, "resolved", dt, n)
    plant.set_sea(sea)
    block = plant.block(10)
    f = build_model(P, "resolved", n).f

    def rhs(x_, t_):
        return np.array(f(x_, 0.1, t_, env, sea)).ravel()

    def rk4(x, t, h):  # the project's RK4 step on the directly evaluated model
        return rk4_step(rhs, x, h, t, t + h / 2, t + h)

    x0 = np.zeros(12)
    x0[6] = 0.3
    xa = initial_augmented(P, x0)
    xa[12] = 0.1
    phasor_error, rk4_error = [], []
    for _ in range(int(round(seconds / dt)) // 10):
        X = block(xa, 0.1, env)[0].copy()
        starts = np.column_stack([xa, X[:, :-1]])
        for j in range(10):
            x, t = model_state(starts[:, j]), starts[13, j]
            one = rk4(x, t, dt)
            phasor_error.append(np.max(np.abs(model_state(X[:, j]) - one)))
            rk4_error.append(np.max(np.abs(rk4(rk4(x, t, dt / 2), t + dt / 2, dt / 2) - one)))
        xa = X[:, -1]
    return np.array(phasor_error), np.array(rk4_error)


def test_plant_step_equals_direct_evaluation_in_a_moderate_sea():
    phasor_error, rk4_error = _local_errors(2.26, 0.25)
    assert phasor_error.max() < 1e-13 and rk4_error.max() > 1e3 * phasor_error.max()


def test_series_error_far_below_rk4_error_in_a_short_steep_sea():
    """Peak period 1.5 s, Hs 0.3 m (components down to 0.4 m long): the phasor evaluation
    adds much less than RK4's own local error at 0.05 s."""
    phasor_error, rk4_error = _local_errors(1.5, 0.3)
    assert np.all(phasor_error <= 1e-3 * rk4_error + 1e-13)
