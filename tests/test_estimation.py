"""EKF on the prediction model: recovers an unknown current from compass, gyro and GPS."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from wdr_control.controllers.base import Measurement
from wdr_control.estimation import MEAS_CHANNELS, CurrentEKF, EKFSettings, OracleEstimator, PredictionModel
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
        # the filter-less EKF: with the wave filter the gyros' white noise is taken for wave-rate
        # motion (a 1-s sample cannot tell them apart near the sea frequency), docs/nmpc.md
        ekf = CurrentEKF(pred, 1.0, EKFSettings(adapt_noise=adapt, wave_filter=False))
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


# --- the compiled filter's functions against the construction they replaced ---------------


def _old_predict(pred, Ts, substeps):
    """The prediction as the filter built it before its functions were rewritten: an MX chain
    of SX RK4 actuator sub-steps of the augmented state, ``F`` by AD of the whole period."""
    import casadi as ca

    from wdr_control.estimation.ekf_functions import IX, NX, NZ, augmented_inputs

    ne = len(pred.env_nominal)
    zs, ds, cs, es = ca.SX.sym("z", NZ), ca.SX.sym("delta"), ca.SX.sym("cmd"), ca.SX.sym("env", ne)
    q = augmented_inputs(zs, es)
    xs1, ds1 = pred.step_actuator(
        zs[IX], ds, cs, q.current, Ts / substeps, 1, q.env, q.yaw_bias, q.gain, q.float_yaw_gain
    )
    sub = ca.Function("sub", [zs, ds, cs, es], [ca.vertcat(xs1, zs[NX:]), ds1])
    z, d, cmd, e = ca.MX.sym("z", NZ), ca.MX.sym("d"), ca.MX.sym("cmd"), ca.MX.sym("env", ne)
    zk, dk = z, d
    for _ in range(substeps):
        zk, dk = sub(zk, dk, cmd, e)
    return ca.Function("old_predict", [z, d, cmd, e], [zk, ca.jacobian(zk, z)])


def _old_meas(pred):
    """The measurement function as the filter built it before: ``(z, delta, env) -> (y, H)``."""
    import casadi as ca

    from wdr_control.estimation.ekf_functions import IX, NZ, augmented_inputs

    zh, dh, eh = ca.SX.sym("z", NZ), ca.SX.sym("delta"), ca.SX.sym("env", len(pred.env_nominal))
    q = augmented_inputs(zh, eh)
    y = pred.h(zh[IX], dh, q.current, q.env)
    return ca.Function("old_meas", [zh, dh, eh], [y, ca.jacobian(y, zh)])


def _random_point(rng, nz=17):
    """An augmented state, a rudder angle and command (rad) and an SPD covariance."""
    z = np.zeros(nz)
    z[:10] = rng.normal(0.0, 0.1, 10)
    z[2:4] = rng.uniform(-3.0, 3.0, 2)
    z[4] = 0.3 + 0.1 * rng.normal()
    z[10:12] = rng.normal(0.0, 0.1, 2)
    z[12:14] = rng.normal(0.0, 0.01, 2)
    z[14] = rng.uniform(0.0, 1.0)
    z[15:17] = rng.normal(0.0, 0.2, 2)
    A = rng.normal(size=(nz, nz))
    return z, rng.uniform(-0.5, 0.5), rng.uniform(-0.7, 0.7), A @ A.T * 1e-3


def _rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize("substeps", [1, 4])
def test_predict_equals_ad_of_the_expanded_period(pred, substeps):
    """The prediction with its covariance (forward sensitivities through the RK4 stages) gives
    the state and ``F P F' + Qd`` of AD through the whole period, to round-off, at random
    points (every disturbance entry nonzero, the rudder rate-limited or reaching the command)."""
    from wdr_control.estimation.ekf_functions import predict_function

    old, new = _old_predict(pred, 1.0, substeps), predict_function(pred, 1.0, substeps)
    rng = np.random.default_rng(4)
    for _ in range(10):
        z, d, cmd, P = _random_point(rng)
        Qd = np.diag(rng.uniform(1e-8, 1e-5, z.size))
        zo, F = old(z, d, cmd, pred.env_nominal)
        zo, F = np.array(zo).ravel(), np.array(F)
        assert np.abs(F[:10, :10] - np.eye(10)).max() > 1e-3  # a real transition, not the identity
        zn, Pn, Fn = new(z, d, cmd, pred.env_nominal, P, Qd)
        assert _rel(np.array(zn).ravel(), zo) < 1e-12
        assert _rel(Pn, F @ P @ F.T + Qd) < 1e-10
        assert _rel(Fn, F) < 1e-10  # the transition itself (the wave filter's cross-covariance uses it)


def test_update_equals_numpy_joseph_form(pred):
    """The compiled update (innovation, ``diag(H P H')``, gain, Joseph form) gives the numpy
    filter's numbers to round-off."""
    from wdr_control.estimation.ekf_functions import innovation_function, measurement_function, update_function

    innovation, update, meas = innovation_function(measurement_function(pred)), update_function(), _old_meas(pred)
    rng = np.random.default_rng(5)
    for _ in range(10):
        z, d, _, P = _random_point(rng)
        yh, H = (np.array(a) for a in meas(z, d, pred.env_nominal))
        y = yh.ravel() + rng.normal(0.0, 0.01, 6)
        R = np.diag(rng.uniform(1e-5, 1e-3, 6))
        nu, Hn, hph = (np.array(a) for a in innovation(z, P, y, d, pred.env_nominal))
        assert np.array_equal(nu.ravel(), y - yh.ravel()) and np.array_equal(Hn, H)
        assert _rel(hph.ravel(), np.diag(H @ P @ H.T)) < 1e-12
        K = np.linalg.solve(H @ P @ H.T + R, H @ P).T
        I_KH = np.eye(z.size) - K @ H
        P_ref = I_KH @ P @ I_KH.T + K @ R @ K.T
        zu, Pu = (np.array(a) for a in update(z, P, nu, H, R))
        assert _rel(zu.ravel(), z + K @ nu.ravel()) < 1e-12
        assert _rel(Pu, 0.5 * (P_ref + P_ref.T)) < 1e-10
        assert np.array_equal(Pu, Pu.T)


def test_prediction_code_is_small(pred):
    """The prediction's generated code holds one right-hand-side Jacobian with the sensitivity
    product (called per RK4 stage), not the expanded Jacobian of the period (1.78 MB of C
    before): at most 13 000 operations in the stage, 100 per sub-step in the period's MX
    function."""
    from wdr_control.estimation.ekf_functions import predict_function, stage_function

    assert stage_function(pred).n_instructions() < 13_000
    assert predict_function(pred, 1.0, 4).n_instructions() < 400
    assert predict_function(pred, 1.0, 8).n_instructions() < 800


@pytest.mark.parametrize("invalid", [(), ("psi_glider", "float_ve"), tuple(MEAS_CHANNELS)])
def test_step_equals_the_old_filter(pred, invalid):
    """Two steps of the (uncompiled) filter from a random state give the old filter's state,
    covariance and noise estimate: predict by AD of the period, ``F P F' + Qd``, the numpy
    update with the noise adaptation (all channels valid), or the valid channels only (the
    filter without wave states; with them: tests/test_wave_filter.py)."""
    off = EKFSettings(wave_filter=False)
    ekf, ref = CurrentEKF(pred, 1.0, off, compile=False), CurrentEKF(pred, 1.0, off, compile=False)
    old, meas_fn = _old_predict(pred, 1.0, 4), _old_meas(pred)
    rng = np.random.default_rng(6)
    z, d, cmd, P = _random_point(rng)
    for f in (ekf, ref):
        f.z, f.P, f._delta_prev = z.copy(), P.copy(), d
    for k in range(2):
        ym = np.array(meas_fn(ref.z, d, pred.env_nominal)[0]).ravel() + rng.normal(0.0, 0.01, 6)
        meas = Measurement(float(k), *ym[:4], ym[4], ym[5], d, np.zeros(12), np.zeros(8))
        ekf.step(meas, cmd, invalid)
        # the old filter, written out
        zp, F = old(ref.z, ref._delta_prev, cmd, ref.env)
        zr, Pr = np.array(zp).ravel(), np.array(F) @ ref.P @ np.array(F).T + ref._Qd
        keep = [i for i, c in enumerate(MEAS_CHANNELS) if c not in invalid]
        if invalid:
            ref._nu_prev = None
        if keep:
            yh, H = (np.array(a) for a in meas_fn(zr, d, ref.env))
            nu, H = (ym - yh.ravel())[keep], H[keep]
            if not invalid:
                ref._adapt(nu, np.diag(H @ Pr @ H.T))
            R = ref.R_used[np.ix_(keep, keep)]
            K = np.linalg.solve(H @ Pr @ H.T + R, H @ Pr).T
            I_KH = np.eye(zr.size) - K @ H
            zr, Pr = zr + K @ nu, I_KH @ Pr @ I_KH.T + K @ R @ K.T
            Pr = 0.5 * (Pr + Pr.T)
        ref.z, ref.P = zr, Pr
        if keep:
            ref._bound()
        ref._delta_prev = d
        assert _rel(ekf.z, ref.z) < 1e-10
        assert _rel(ekf.P, ref.P) < 1e-10
        assert _rel(ekf.R_used, ref.R_used) < 1e-10
    assert (ekf._nu_prev is None) == bool(invalid)
