"""The NMPC's wave filter (wdr_control/estimation/wave_states.py, docs/nmpc.md): off, the
commands are those of the filter-less EKF to the last bit; on, the low-frequency heading
estimate carries little of the wave-frequency yaw and still tracks the heading."""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from wdr_control.controllers.base import Measurement
from wdr_control.estimation import CurrentEKF, EKFSettings
from wdr_control.estimation.ekf import NZ
from wdr_control.estimation.prediction import RIX
from wdr_control.estimation.wave_model import sea_frequency
from wdr_control.model import make_env
from wdr_control.settings import load_study
from wdr_control.simulation import make_controller, simulate

from .test_determinism import SHORT_NMPC
from .test_estimation import _truth_run

#: the short NMPC run's commands recorded before the wave filter existed (commit 9f37e85)
RECORDED = Path(__file__).parent / "data" / "nmpc_short_rudder_cmd.txt"


def _recorded() -> np.ndarray:
    lines = [ln for ln in RECORDED.read_text().splitlines() if ln and not ln.startswith("#")]
    return np.array([float.fromhex(ln) for ln in lines])


@pytest.mark.compile
def test_filter_off_commands_are_those_before_the_filter(tmp_path):
    """``wave_filter = false``: the short NMPC run (waves, current, noisy sensors) sends the
    recorded commands bit for bit, and its EKF has no wave states.  The recording was made on
    the commit before the wave filter and re-recorded once for the design model's re-measured
    orbital ratio table (the file's header); it holds while the design model and nmpc.toml's
    other keys are as then: re-record it with the study below when they change."""
    p = tmp_path / "short.toml"
    p.write_text(SHORT_NMPC.replace('config = "nmpc"', 'config = "nmpc"\nekf = {wave_filter = false}'))
    study = load_study(p)
    ctl = make_controller(study.controllers[0], study)
    assert ctl.estimator.wave is None and ctl.estimator.z.size == NZ
    res = simulate(study, ctl)
    np.testing.assert_array_equal(np.asarray(res.columns["rudder_cmd_deg"]), _recorded())


@pytest.fixture(scope="module")
def wavy_pred():
    from wdr_control.estimation import PredictionModel

    from .conftest import shipped_model

    P = shipped_model()
    env = make_env(P, type("W", (), {"height_m": 0.2, "length_m": 25.0, "direction_rad": 0.0})(), None)
    return PredictionModel(P, env)


def _with_waves(run, omega, amp_f, amp_g):
    """The measurements of ``run`` plus a wave yaw ``amp sin(omega t)`` (rad) on each compass and
    its rate on each gyro."""
    out = []
    for meas, xr in run:
        t = meas.t_s
        s, c = math.sin(omega * t), math.cos(omega * t)
        m = replace(
            meas,
            psi_float=meas.psi_float + amp_f * s,
            psi_glider=meas.psi_glider + amp_g * s,
            r_float=meas.r_float + amp_f * omega * c,
            r_glider=meas.r_glider + amp_g * omega * c,
        )
        out.append((m, xr))
    return out


def _amplitude_at(t, x, omega):
    """Amplitude of the component of ``x`` at ``omega`` (rad/s), least squares with a line."""
    A = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t), t])
    coef = np.linalg.lstsq(A, x, rcond=None)[0]
    return float(math.hypot(coef[0], coef[1]))


@pytest.mark.compile
def test_the_low_frequency_heading_carries_little_of_the_waves(wavy_pred):
    """A turning vehicle (a heading ramp from a constant 5-deg rudder) in 25-m waves (4-s
    period) whose compasses and gyros see a 1-deg wave yaw at the sea's frequency: with the
    filter, the low-frequency heading estimate's component at that frequency is under a fifth
    of the measurement's, and the estimate follows the true heading (the ramp) within a fifth
    of the wave amplitude.  (Measured: 0.16 deg either way; the filter-less EKF's low-pass
    leaves 0.37 deg at that frequency and errs by 0.32 deg, failing both.)"""
    omega = sea_frequency(wavy_pred.env_nominal)
    amp = math.radians(1.0)
    cmd = math.radians(5.0)
    run = _with_waves(_truth_run(wavy_pred, np.zeros(2), cmd, 240.0), omega, amp, 0.3 * amp)
    settings = EKFSettings(wave_filter=True, wave_yaw_std=math.radians(0.7))
    ekf = CurrentEKF(wavy_pred, 1.0, settings)
    assert ekf.wave is not None and ekf.z.size == NZ + 4
    ekf.reset(run[0][0])
    est = [ekf.step(meas, cmd).xr[RIX["psi_F"]] for meas, _ in run[1:]]
    t = np.array([m.t_s for m, _ in run[1:]])
    truth = np.array([xr[RIX["psi_F"]] for _, xr in run[1:]])
    measured = np.array([m.psi_float for m, _ in run[1:]])
    late = t >= 60.0  # after the filter's start-up
    raw = _amplitude_at(t[late], measured[late] - truth[late], omega)
    filtered = _amplitude_at(t[late], np.array(est)[late] - truth[late], omega)
    assert raw == pytest.approx(amp, rel=1e-6)
    assert filtered < raw / 5.0
    assert np.ptp(truth[late]) > math.radians(30.0)  # a ramp, not a hold
    assert np.max(np.abs(np.array(est)[late] - truth[late])) < amp / 5.0


def _wavy_run(pred, seconds=120.0):
    omega = sea_frequency(pred.env_nominal)
    cmd = math.radians(5.0)
    return _with_waves(_truth_run(pred, np.zeros(2), cmd, seconds), omega, math.radians(1.0), math.radians(0.3)), cmd


@pytest.mark.compile
def test_the_noise_adaptation_sees_less_wave_motion_with_the_filter(wavy_pred):
    """The innovations of the filter carry the wave yaw it does not model: without the filter
    the compass noise in use (variance) rises above the assumed, with it it stays there."""
    run, cmd = _wavy_run(wavy_pred)
    used = {}
    for on in (False, True):
        ekf = CurrentEKF(wavy_pred, 1.0, EKFSettings(wave_filter=on, wave_yaw_std=math.radians(0.7)))
        ekf.reset(run[0][0])
        for meas, _ in run[1:]:
            ekf.step(meas, cmd)
        used[on] = ekf.R_used[0, 0] / ekf.R[0, 0]
    assert used[False] > 1.5 and used[True] == pytest.approx(1.0)  # measured: 1.74 and 1 (the floor)


@pytest.mark.compile
def test_invalid_channels_are_not_used_by_the_wave_filter(wavy_pred):
    """A sample whose float compass and gyro are invalid: its values (here absurd) change
    nothing; with every channel invalid the wave states are only predicted (``Phi``)."""
    run, cmd = _wavy_run(wavy_pred, 30.0)
    settings = EKFSettings(wave_filter=True)
    a, b = CurrentEKF(wavy_pred, 1.0, settings), CurrentEKF(wavy_pred, 1.0, settings)
    for ekf in (a, b):
        ekf.reset(run[0][0])
        for meas, _ in run[1:-1]:
            ekf.step(meas, cmd)
    last = run[-1][0]
    bad = replace(last, psi_float=1e3, r_float=-1e3)
    invalid = ("psi_float", "r_float")
    a.step(last, cmd, invalid)
    b.step(bad, cmd, invalid)
    np.testing.assert_array_equal(a.z, b.z)
    w_before = a.z[a.wave.iw].copy()
    a.step(last, cmd, ("psi_float", "psi_glider", "r_float", "r_glider", "float_vn", "float_ve"))
    np.testing.assert_allclose(a.z[a.wave.iw], a.wave.Phi @ w_before, rtol=1e-12, atol=1e-15)


@pytest.mark.compile
def test_in_calm_water_the_filter_has_no_states():
    """for_sea is None in calm water: the shipped filter (on) is the filter-less EKF."""
    from wdr_control.estimation import PredictionModel

    from .conftest import shipped_model

    P = shipped_model()
    ekf = CurrentEKF(PredictionModel(P, make_env(P, None, None)), 1.0, EKFSettings(wave_filter=True))
    assert ekf.wave is None and ekf.z.size == NZ


@pytest.mark.parametrize("invalid", [(), ("psi_float", "r_glider")])
def test_the_wave_filter_is_one_ekf_on_the_longer_state(wavy_pred, invalid):
    """Two steps from a random 21-state point give the numbers of one EKF written out on
    ``[z, x_wF, x_wF', x_wG, x_wG']``: transition ``blkdiag(F, Phi)`` (``F`` by AD of the
    period), noise ``blkdiag(Qd, Q)``, measurement ``h(z) + H_w w`` with ``H_w`` the ones of
    psi_F, r_F, psi_G, r_G, the Joseph update with the noise adaptation (or the valid channels)."""
    import scipy.linalg as sla

    from wdr_control.estimation import MEAS_CHANNELS
    from wdr_control.estimation.wave_model import for_sea

    from .test_estimation import _old_meas, _old_predict, _random_point

    pred = wavy_pred
    settings = EKFSettings(wave_filter=True, wave_yaw_std=math.radians(0.5))
    ekf, ref = CurrentEKF(pred, 1.0, settings, compile=False), CurrentEKF(pred, 1.0, settings, compile=False)
    old, meas_fn = _old_predict(pred, 1.0, 4), _old_meas(pred)
    Phi, Q = for_sea(pred.env_nominal, 0.2, math.radians(0.5)).discrete(1.0)
    Phi4, Q4 = sla.block_diag(Phi, Phi), sla.block_diag(Q, Q)
    Hw = np.zeros((6, 4))
    Hw[0, 0] = Hw[2, 1] = Hw[1, 2] = Hw[3, 3] = 1.0  # psi_F, r_F, psi_G, r_G
    rng = np.random.default_rng(7)
    z17, d, cmd, P = _random_point(rng, 21)
    z = np.concatenate([z17[:17], rng.normal(0.0, 0.01, 4)])
    for f in (ekf, ref):
        f.z, f.P, f._delta_prev = z.copy(), P.copy(), d
    for k in range(2):
        y = np.array(meas_fn(ref.z[:17], d, pred.env_nominal)[0]).ravel() + Hw @ ref.z[17:]
        y = y + rng.normal(0.0, 0.01, 6)
        ekf.step(Measurement(float(k), *y[:4], y[4], y[5], d, np.zeros(12), np.zeros(8)), cmd, invalid)
        zp, F = old(ref.z[:17], d, cmd, ref.env)
        Ff = sla.block_diag(np.array(F), Phi4)
        zr = np.concatenate([np.array(zp).ravel(), Phi4 @ ref.z[17:]])
        Pr = Ff @ ref.P @ Ff.T + sla.block_diag(ref._Qd, Q4)
        keep = [i for i, c in enumerate(MEAS_CHANNELS) if c not in invalid]
        yh, H = (np.array(a) for a in meas_fn(zr[:17], d, ref.env))
        H = np.hstack([H, Hw])
        nu = y - yh.ravel() - Hw @ zr[17:]
        if invalid:
            ref._nu_prev = None
        else:
            ref._adapt(nu, np.diag(H @ Pr @ H.T))
        nu, H, R = nu[keep], H[keep], ref.R_used[np.ix_(keep, keep)]
        K = np.linalg.solve(H @ Pr @ H.T + R, H @ Pr).T
        I_KH = np.eye(21) - K @ H
        ref.z, ref.P = zr + K @ nu, I_KH @ Pr @ I_KH.T + K @ R @ K.T
        ref.P = 0.5 * (ref.P + ref.P.T)
        ref._bound()
        for a, b in ((ekf.z, ref.z), (ekf.P, ref.P), (ekf.R_used, ref.R_used)):
            assert np.max(np.abs(a - b)) / np.max(np.abs(b)) < 1e-10
