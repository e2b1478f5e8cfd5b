"""EKF on the prediction model: recovers an unknown current from compass, gyro and GPS."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from wdr_control.controllers.base import Measurement
from wdr_control.estimation import CurrentEKF, EKFSettings, OracleEstimator, PredictionModel
from wdr_control.estimation.prediction import reduce_state
from wdr_control.model import make_env

from .conftest import shipped_model


@pytest.fixture(scope="module")
def pred():
    P = shipped_model()
    env = make_env(P, SimpleNamespace(height_m=0.2, length_m=8.0, direction_rad=0.0), None)
    return PredictionModel(P, env)


def _truth_run(pred, current, cmd, seconds, Ts=1.0, noise=None, seed=0):
    """Integrate the prediction model itself (averaged plant) and measure it."""
    import casadi as ca

    x = ca.SX.sym("x", 10)
    d = ca.SX.sym("d")
    u = ca.SX.sym("u")
    c = ca.SX.sym("c", 2)
    xn, dn = pred.step_actuator(x, d, u, c, Ts, 4)
    step = ca.Function("s", [x, d, u, c], [xn, dn])
    rng = np.random.default_rng(seed)
    xr = np.zeros(10)
    xr[4] = 0.3
    xr[1] = 0.066
    dl = 0.0
    out = []
    for k in range(int(seconds / Ts)):
        y = np.array(pred.h(xr, dl, current, pred.env_nominal)).ravel()
        if noise is not None:
            y = y + rng.normal(0, noise)
        full = np.zeros(12)
        full[2:] = xr
        out.append((Measurement(k * Ts, *y[:4], y[4], y[5], dl, full, np.zeros(8)), xr.copy()))
        xn_, dn_ = step(xr, dl, cmd, current)
        xr, dl = np.array(xn_).ravel(), float(dn_)
    return out


@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.parametrize("current", [(0.05, 0.08), (-0.1, 0.0), (0.0, 0.0)])
def test_ekf_recovers_current(pred, current):
    ekf = CurrentEKF(pred, 1.0)
    run = _truth_run(pred, np.array(current), math.radians(5.0), 300.0)
    ekf.reset(run[0][0])
    for meas, _ in run[1:]:
        est = ekf.step(meas, math.radians(5.0))
    assert est.current_ne == pytest.approx(current, abs=0.005)
    # no unmodelled yaw moment in this truth: the yaw biases stay below the yaw acceleration
    # of a 0.3 deg rudder offset (0.21 rad/s^2 per 30 deg at cruise speed)
    assert np.all(np.abs(est.yaw_bias) < 0.21 * 0.3 / 30.0)
    assert est.xr[2] == pytest.approx(run[-1][1][2], abs=math.radians(0.2))


@pytest.mark.compile
def test_ekf_with_noisy_sensors(pred):
    # the filter's noise is the controller's assumption (EKFSettings), not the study's sensors
    assumed = EKFSettings(heading_std=math.radians(0.5), yaw_rate_std=math.radians(0.2), gps_velocity_std=0.02)
    ekf = CurrentEKF(pred, 1.0, assumed)
    noise = np.array([math.radians(0.5)] * 2 + [math.radians(0.2)] * 2 + [0.02] * 2)
    run = _truth_run(pred, np.array([0.0, 0.1]), 0.0, 400.0, noise=noise)
    ekf.reset(run[0][0])
    for meas, _ in run[1:]:
        est = ekf.step(meas, 0.0)
    assert est.current_ne == pytest.approx([0.0, 0.1], abs=0.02)
    assert np.allclose(ekf.R.diagonal()[:2], math.radians(0.5) ** 2)


def test_oracle_returns_truth():
    env = np.zeros(8)
    env[4], env[5] = 0.1, math.radians(90)
    x = np.arange(12.0)
    m = Measurement(0.0, 0, 0, 0, 0, 0, 0, 0, x, env)
    o = OracleEstimator()
    o.reset(m)
    est = o.step(m, 0.0)
    assert est.current_ne == pytest.approx([0.0, 0.1], abs=1e-12)
    assert np.array_equal(est.xr, reduce_state(x))


@pytest.mark.slow
@pytest.mark.compile
def test_ekf_estimates_its_measurement_noise(pred):
    """Sensors 3x noisier than the filter assumes (compass 1.5 deg, gyro 0.6 deg/s, GPS
    0.06 m/s): the innovation-based noise estimate finds them (within 30 %), and the heading
    estimate is closer to the truth than with the assumed noise."""
    noise = np.array([math.radians(1.5)] * 2 + [math.radians(0.6)] * 2 + [0.06] * 2)
    run = _truth_run(pred, np.array([0.0, 0.1]), math.radians(3.0), 400.0, noise=noise, seed=3)
    errors = {}
    for adapt in (True, False):
        ekf = CurrentEKF(pred, 1.0, EKFSettings(adapt_noise=adapt))
        ekf.reset(run[0][0])
        err = []
        for meas, truth in run[1:]:
            est = ekf.step(meas, math.radians(3.0))
            err.append(est.xr[2] - truth[2])
        errors[adapt] = float(np.sqrt(np.mean(np.square(err[200:]))))
        if adapt:
            assert np.sqrt(ekf.R_used.diagonal()) == pytest.approx(noise, rel=0.3)
        else:
            assert np.allclose(ekf.R_used, ekf.R)
    assert errors[True] < 0.8 * errors[False], errors


@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.parametrize("gain, float_yaw_gain", [(0.75, 1.0), (1.0, 0.7), (0.8, 0.75)])
def test_ekf_estimates_rudder_and_float_yaw_response(pred, gain, float_yaw_gain):
    """A vehicle whose rudder turns it with ``gain`` times the model's effect and whose float
    yaw acceleration is ``float_yaw_gain`` times the model's (a heavier float), steered through
    +-10 deg rudder: the rudder-effectiveness error k and the float yaw-response error j are
    each estimated within 0.08, so the yaw biases need not stand in for them (they stay below
    a quarter of what a 25 % weaker rudder's yaw acceleration would need)."""
    import casadi as ca

    x, d, u, c = ca.SX.sym("x", 10), ca.SX.sym("d"), ca.SX.sym("u"), ca.SX.sym("c", 2)
    truth = pred.step_actuator(x, d, u, c, 1.0, 4, gain=gain, float_yaw_gain=float_yaw_gain)
    step = ca.Function("s", [x, d, u, c], list(truth))
    xr, dl, current, cmd_prev = np.zeros(10), 0.0, np.array([0.0, 0.05]), 0.0
    xr[4], xr[1] = 0.3, 0.066
    ekf = CurrentEKF(pred, 1.0)
    for k in range(400):
        cmd = math.radians(10.0 if (k // 50) % 2 == 0 else -10.0)
        y = np.array(pred.h(xr, dl, current, pred.env_nominal)).ravel()
        full = np.zeros(12)
        full[2:] = xr
        meas = Measurement(float(k), *y[:4], y[4], y[5], dl, full, np.zeros(8))
        if k == 0:
            ekf.reset(meas)
        else:
            est = ekf.step(meas, cmd_prev)
        cmd_prev = cmd
        xn, dn = step(xr, dl, cmd, current)
        xr, dl = np.array(xn).ravel(), float(dn)
    assert est.rudder_gain_error == pytest.approx(gain - 1.0, abs=0.08)
    assert est.float_yaw_error == pytest.approx(float_yaw_gain - 1.0, abs=0.08)
    assert np.all(np.abs(est.yaw_bias) < 0.25 * 0.25 * 0.21 * 10.0 / 30.0)
