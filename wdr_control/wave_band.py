"""The wave band of a study's sea, and the low-pass filter that judges heading accuracy below it
(docs/sweep.md "Criteria").

A heading controller on a wave glider cannot, and should not, remove the first-order wave yaw
(periods of 1.5-6 s; the rudder moves at most 10 deg/s and the float follows the glider ~5 s
later), so the heading criteria are judged on the heading low-passed below the sea's wave band,
and the wave-frequency yaw (raw minus low-passed) is reported beside them.  The filter is the
same for every controller: its corner depends only on the study's sea (its waves and current),
never on a recorded signal.

- **Lowest significant encounter frequency** (:func:`lowest_encounter_rads`): the components of
  the study's sea (:func:`~wdr_control.model.wdr.make_sea`: one for regular waves, the seeded
  synthesis of a spectrum) met by a vehicle moving with them at :data:`SPEED_BOUND_MPS` plus the
  current's speed (the worst case: a following sea lowers the encounter frequency to
  ``|w - k U|``, deep water ``k = w^2 / g``); the frequency below which
  :data:`LOW_VARIANCE_FRACTION` of the elevation (heave) variance lies.  Regular waves: their
  one encounter frequency.
- **Filter** (:class:`WaveFilter`): Butterworth of order :data:`ORDER` with corner
  :data:`CORNER_FRACTION` x that frequency, run forward and backward (``scipy.signal.sosfiltfilt``):
  zero phase (no lag is added to settling), magnitude ``1 / (1 + (w / w_c)^4)``: 1/17 at the
  lowest significant encounter frequency, 0.94 at half the corner.
- **Edges**: the series is padded by even reflection, and only samples at least
  :attr:`WaveFilter.edge_s` from either end of the record are *valid* (the padding's influence
  has decayed below :data:`EDGE_DECAY` of its size there, the slowest pole's envelope); the
  criteria are judged on valid samples only, so the padding neither invents nor hides an error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import signal

from .model.sea import GRAVITY
from .model.wdr import make_sea

#: m/s, a bound on the vehicle's speed through the water (the Ocean Rambler makes 0.3-0.5 m/s;
#: the current's speed is added for the speed over ground)
SPEED_BOUND_MPS = 1.0
#: share of the sea's elevation variance allowed below the lowest significant encounter frequency
LOW_VARIANCE_FRACTION = 0.05
#: the filter's corner as a fraction of the lowest significant encounter frequency
CORNER_FRACTION = 0.5
#: order of the Butterworth filter (run twice: the magnitude is that of order 2 x ORDER)
ORDER = 2
#: the padding's influence (fraction of its size) at the first and last valid sample
EDGE_DECAY = 0.01


def lowest_encounter_rads(waves: Any, current: Any = None, speed_bound_mps: float = SPEED_BOUND_MPS) -> float | None:
    """The lowest significant encounter frequency (rad/s) of a study's sea (module docstring);
    None for calm water.

    Parameters
    ----------
    waves : Waves or None
        The study's ``[waves]`` (:class:`~wdr_control.settings.Waves`).
    current : Current or None
        The study's ``[current]``; its speed (m/s) adds to ``speed_bound_mps``.
    speed_bound_mps : float
        Bound on the vehicle's speed through the water (m/s).
    """
    if waves is None:
        return None
    a, w = make_sea(waves)[:2]
    keep = a > 0
    a, w = a[keep], w[keep]
    if not len(a):
        return None
    u = speed_bound_mps + (float(current.speed_mps) if current is not None else 0.0)
    we = np.abs(w - w**2 / GRAVITY * u)
    order = np.argsort(we, kind="stable")
    cum = np.cumsum(a[order] ** 2)
    i = int(np.searchsorted(cum, LOW_VARIANCE_FRACTION * cum[-1], side="left"))
    return float(we[order][min(i, len(a) - 1)])


@dataclass(frozen=True)
class WaveFilter:
    """The zero-phase low-pass of the heading criteria (module docstring)."""

    corner_rads: float  #: rad/s, the Butterworth corner
    lowest_encounter_rads: float  #: rad/s, the sea's lowest significant encounter frequency

    @property
    def edge_s(self) -> float:
        """s from either end of a record before the filtered series is valid: the slowest pole's
        envelope ``exp(-w_c sin(pi / (2 ORDER)) t)`` falls to :data:`EDGE_DECAY`."""
        return math.log(1.0 / EDGE_DECAY) / (self.corner_rads * math.sin(math.pi / (2 * ORDER)))

    def gain(self, omega_rads) -> np.ndarray:
        """The forward-backward magnitude at ``omega_rads`` (rad/s), continuous time."""
        return 1.0 / (1.0 + (np.asarray(omega_rads, float) / self.corner_rads) ** (2 * ORDER))

    def low_pass(self, t, x) -> tuple[np.ndarray, np.ndarray]:
        """``(low-passed x, valid)`` of a uniformly sampled series ``x`` at times ``t`` (s):
        forward-backward Butterworth, even-reflection padding; ``valid`` marks the samples at
        least :attr:`edge_s` from both ends (none when the record is shorter than twice that)."""
        t, x = np.asarray(t, float), np.asarray(x, float)
        valid = (t >= t[0] + self.edge_s - 1e-9) & (t <= t[-1] - self.edge_s + 1e-9) if len(t) else t > 0
        if len(t) < 3:
            return x.copy(), np.zeros(len(t), bool)
        dt = float(np.median(np.diff(t)))
        nyquist = math.pi / dt
        if self.corner_rads >= 0.9 * nyquist:
            raise ValueError(
                f"wave filter corner {self.corner_rads:g} rad/s is not below the record's Nyquist "
                f"frequency {nyquist:g} rad/s (record every {dt:g} s)"
            )
        sos = signal.butter(ORDER, self.corner_rads / nyquist, output="sos")
        pad = min(len(x) - 1, int(math.ceil(self.edge_s / dt)))
        return signal.sosfiltfilt(sos, x, padtype="even", padlen=pad), valid

    def describe(self) -> dict:
        """The metrics.json ``wave_filter`` entry (rad/s, s)."""
        return {
            "corner_rads": self.corner_rads,
            "lowest_encounter_rads": self.lowest_encounter_rads,
            "edge_s": self.edge_s,
            "order": 2 * ORDER,
        }


def wave_filter(waves: Any, current: Any = None) -> WaveFilter | None:
    """The heading criteria's filter of a study's sea (None for calm water: the raw heading is
    judged); depends on the sea only."""
    lo = lowest_encounter_rads(waves, current)
    if lo is None or lo <= 0:
        return None
    return WaveFilter(CORNER_FRACTION * lo, lo)


def study_wave_filter(study: Any) -> WaveFilter | None:
    """:func:`wave_filter` of a study's ``waves`` and ``current``."""
    return wave_filter(study.waves, study.current)
