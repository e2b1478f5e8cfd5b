"""The NMPC's progress check (controllers/nmpc/progress_check.py) on a scripted model."""

import math
from types import SimpleNamespace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from wdr_control.controllers.nmpc.progress_check import ProgressCheck, Snapshot

I_PSI = 0


def _ms(rate_per_rad: float = 0.05):
    """A stand-in transcription: the heading turns at ``rate_per_rad`` rad/s per rad of rudder."""

    def mapaccum(_name, steps):
        def roll(x0, d0, d1, current, dist, env):
            psi = float(x0[I_PSI]) + rate_per_rad * np.cumsum(np.asarray(d1, float))
            return np.vstack([psi, np.zeros((1, steps))])

        return roll

    return SimpleNamespace(Ts=1.0, interval_rollout=mapaccum)


def _snap(psi: float, rudder: float) -> Snapshot:
    return Snapshot(np.array([psi, 0.0]), rudder, np.zeros(2), np.zeros(3), 1.0, 0.0, np.zeros(8))


def _run(observed_rate: float, seconds: int = 60, target: float = math.radians(30.0)):
    """Steer with +10 deg of rudder (the model: toward the target) while the observed heading
    moves at ``observed_rate`` (rad/s); return the times (s) of the verdicts."""
    check = ProgressCheck(_ms(), I_PSI, window_s=20.0, every_s=5.0, tolerance=math.radians(3.0))
    d = math.radians(10.0)
    verdicts = []
    for k in range(seconds):
        psi = observed_rate * k
        check.push(_snap(psi, d))
        if check.check(target, psi):
            verdicts.append(k)
        check.sent(d)
    return verdicts


def test_a_heading_moving_away_while_the_model_promises_progress_is_a_verdict():
    # the model says +10 deg of rudder turns toward +30 deg; the heading moves away at 0.5 deg/s
    verdicts = _run(observed_rate=math.radians(-0.5))
    assert verdicts, "no verdict"
    assert verdicts[0] == 25  # window full at 20 s, checks at 20 and 25 s: two in a row


def test_progress_as_predicted_or_a_slow_drift_is_no_verdict():
    assert _run(observed_rate=math.radians(0.5)) == []  # progress, as the model says
    assert _run(observed_rate=math.radians(-0.1)) == []  # away by 2 deg in 20 s: within tolerance


def test_the_history_restarts_with_a_new_set_point():
    check = ProgressCheck(_ms(), I_PSI, window_s=20.0, every_s=5.0, tolerance=math.radians(3.0))
    for k in range(19):
        check.push(_snap(-0.01 * k, 0.1))
        check.sent(0.1)
    check.reset()
    check.push(_snap(-0.2, 0.1))
    assert not check.check(math.radians(30.0), -0.2)  # window not full again


@settings(max_examples=60, deadline=None)
@given(
    rudders=st.lists(st.floats(-0.52, 0.52), min_size=30, max_size=80),
    target=st.floats(-math.pi, math.pi),
    psi0=st.floats(-math.pi, math.pi),
)
def test_a_model_that_is_right_never_gives_a_verdict(rudders, target, psi0):
    """Whatever the rudder does and wherever the set point is: when the heading moves
    exactly as the prediction model says, the check never finds it steering the wrong way."""
    rate = 0.05
    check = ProgressCheck(_ms(rate), I_PSI, window_s=20.0, every_s=5.0, tolerance=math.radians(3.0))
    psi, d_prev = psi0, 0.0
    for d in rudders:
        check.push(_snap(psi, d_prev))
        assert not check.check(target, psi)
        check.sent(d)
        psi, d_prev = psi + rate * d, d
