"""The wave-frequency yaw model of the wave filters (estimation/wave_model.py)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from wdr_control.estimation.wave_model import WaveYawModel, for_sea
from wdr_control.model import ENV_IX, ENV_NAMES


@pytest.mark.parametrize("period_s", [0.1, 0.5, 1.0])
def test_sampled_oscillator_keeps_the_stated_stationary_spread(period_s):
    m = WaveYawModel(omega_rad_s=2.5, damping=0.2, std_rad=0.02)
    Phi, Q = m.discrete(period_s)
    P = sla.solve_discrete_lyapunov(Phi, Q)
    assert np.sqrt(P[0, 0]) == pytest.approx(0.02, rel=1e-9)
    assert np.sqrt(P[1, 1]) == pytest.approx(0.02 * 2.5, rel=1e-9)  # rate std = omega_0 sigma
    np.testing.assert_allclose(Phi, sla.expm(m.continuous() * period_s), rtol=1e-12, atol=1e-14)


def test_free_oscillation_rings_at_the_sea_frequency():
    m = WaveYawModel(omega_rad_s=2.0, damping=0.05, std_rad=0.01)
    Phi, _ = m.discrete(0.05)
    x = np.array([1.0, 0.0])
    xs = []
    for _ in range(2000):
        x = Phi @ x
        xs.append(x[0])
    xs = np.array(xs)
    crossings = np.flatnonzero(np.diff(np.sign(xs)) != 0)
    period = 2 * np.mean(np.diff(crossings)) * 0.05
    assert period == pytest.approx(2 * np.pi / (2.0 * np.sqrt(1 - 0.05**2)), rel=0.01)


def test_centred_on_the_environment_none_in_calm_water():
    env = np.zeros(len(ENV_NAMES))
    assert for_sea(env, 0.2, 0.01) is None
    env[ENV_IX["wave_amp_m"]], env[ENV_IX["wave_freq_rads"]] = 0.1, 2.77
    m = for_sea(env, 0.2, 0.01)
    assert m is not None and m.omega_rad_s == 2.77 and m.damping == 0.2
