"""The NMPC's wave filter (wdr_control/estimation/wave_states.py, docs/nmpc.md): off, the
commands are those of the filter-less EKF to the last bit; on, the low-frequency heading
estimate carries little of the wave-frequency yaw and still tracks the heading."""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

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
RECORDED = Path(__file__).parent / "data" / "nmpc_short_rudder_cmd_9f37e85.txt"


def _recorded() -> np.ndarray:
    lines = [ln for ln in RECORDED.read_text().splitlines() if ln and not ln.startswith("#")]
    return np.array([float.fromhex(ln) for ln in lines])


@pytest.mark.compile
def test_filter_off_commands_are_those_before_the_filter(tmp_path):
    """``wave_filter = false``: the short NMPC run (waves, current, noisy sensors) sends the
    commands recorded on the commit before the wave filter, bit for bit, and its EKF has no
    wave states.  (The recording holds while the design model and nmpc.toml's other keys are
    as then: re-record it with the study below when they change.)"""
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
