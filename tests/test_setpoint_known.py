"""``Setpoint.known`` and ``Setpoint.preview`` (one ``searchsorted``) equal their scalar
definition ``Setpoint.at`` entry by entry, bit for bit, on random schedules (sorted or not,
repeated start times, start times within the 1e-9 s tolerance of the query times)."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from wdr_control.settings.study import Setpoint

_times = st.floats(-50.0, 700.0, allow_nan=False)
_headings = st.floats(-60.0, 60.0, allow_nan=False)
_schedules = st.lists(st.tuples(_times, _headings), min_size=1, max_size=8)


def _known_scalar(sp: Setpoint, t_now: float, times) -> np.ndarray:
    """The definition: ``at`` of each time, held after ``t_now + preview_s``."""
    horizon = t_now + sp.preview_s
    return np.array([sp.at(min(t, horizon)) for t in times])


@settings(max_examples=300, deadline=None)
@given(
    _schedules,
    st.floats(0.0, 100.0, allow_nan=False),
    _times,
    st.lists(st.one_of(_times, st.just(math.nan)), min_size=0, max_size=50),
    st.booleans(),
)
def test_known_equals_at_entry_by_entry(schedule, preview_s, t_now, times, on_starts):
    if on_starts:  # query exactly at, and within 1e-9 s of, the start times
        times = times + [t for t, _ in schedule] + [t - 1e-9 for t, _ in schedule] + [t - 2e-9 for t, _ in schedule]
    sp = Setpoint("float", tuple(schedule), preview_s)
    got = sp.known(t_now, np.array(times, dtype=float))
    want = _known_scalar(sp, t_now, times)
    assert got.shape == want.shape and np.array_equal(got, want)
    assert np.array_equal(np.signbit(got), np.signbit(want))  # -0.0 stays -0.0
    got_preview = sp.preview(times)
    assert np.array_equal(got_preview, np.array([sp.at(t) for t in times]))


def test_known_of_the_nmpc_horizon_on_a_step_schedule():
    """The NMPC's call: a 40-s horizon across two changes, preview 15 s."""
    sp = Setpoint("float", ((0.0, 0.1), (100.0, 0.5), (110.0, -0.2)), preview_s=15.0)
    times = 90.0 + np.arange(1, 41)
    want = _known_scalar(sp, 90.0, times)
    assert np.array_equal(sp.known(90.0, times), want)
    assert set(want) == {0.1, 0.5}  # 110 s is beyond the preview at 90 s
