"""The sensor gate: every measurement a controller uses is checked where it enters the controller.

A sample of a sensor is *invalid* when it is not a finite number or lies outside the range the
sensor can physically report (:class:`GateSettings`): a heading beyond 1e9 rad, a yaw
rate faster than 10 rad/s, a GPS velocity beyond 20 m/s, a rudder angle beyond the rudder's
limit plus a margin.  :meth:`SensorGate.check` counts each invalid sample as a *sensor fault*
by reason (``"psi_float not finite"``, ``"r_glider out of range"``) and hands the controller
the measurement with every invalid channel replaced by that sensor's last valid sample (before
the first valid one: the prior, the study's initial state at rest), together with the names of
the invalid channels.  The controller then holds what it must not learn from a bad sample: the
PID's integral and derivative, the LQI's Kalman correction and integral (predict only), the
EKF's update of those channels (:meth:`~wdr_control.estimation.CurrentEKF.step`).

Sensor channels are :class:`~wdr_control.plant.sensors.Measurement` fields (SI, rad):
``psi_float``, ``psi_glider`` (compasses, continuous headings), ``r_float``, ``r_glider``
(gyros), ``float_vn``, ``float_ve`` (float GPS velocity), ``rudder`` (actuator feedback).

The simulation reports the counts (``sensor_faults`` in ``metrics.json`` and ``runs.csv``) and
fails a run in which a sensor was invalid in more than ``[criteria] max_failure_fraction`` of
the samples (:func:`failed_channels`).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from ..model import IX
from ..plant.sensors import Measurement

#: every sensor channel a controller may use, in Measurement order
CHANNELS = ("psi_float", "psi_glider", "r_float", "r_glider", "float_vn", "float_ve", "rudder")

#: the number types whose in-range values :meth:`SensorGate.check` accepts at once
_FLOATS = (float, np.float64)

#: what each channel is, in words (for messages)
SENSOR_NAMES = {
    "psi_float": "float compass",
    "psi_glider": "glider compass",
    "r_float": "float gyro",
    "r_glider": "glider gyro",
    "float_vn": "float GPS velocity (north)",
    "float_ve": "float GPS velocity (east)",
    "rudder": "rudder angle feedback",
}

_KIND = {
    "psi_float": "heading",
    "psi_glider": "heading",
    "r_float": "yaw_rate",
    "r_glider": "yaw_rate",
    "float_vn": "velocity",
    "float_ve": "velocity",
    "rudder": "rudder",
}


@dataclass(frozen=True)
class GateSettings:
    """Physical range of each sensor (SI, rad); a sample outside it is a fault.

    ``max_heading_rad``: headings are continuous (unwrapped), so only a value no run can reach
    (10 rad/s for the longest run, 1e7 s, is 1e8 rad) is out of range: garbage such as 1e300;
    ``max_yaw_rate_rads``: 10 rad/s (a WDR turns at a few deg/s); ``max_velocity_mps``: 20 m/s
    per GPS component (a WDR makes about 1 m/s); ``rudder_margin``: the rudder feedback may
    exceed the design model's limit by this share of it (the vehicle's actuator may differ
    from the design model's, e.g. a sweep's ``[plant]`` mismatch).
    """

    max_heading_rad: float = 1e9
    max_yaw_rate_rads: float = 10.0
    max_velocity_mps: float = 20.0
    rudder_max_rad: float = math.radians(30.0)
    rudder_margin: float = 1.0

    def limit(self, channel: str) -> float:
        """The largest valid ``|sample|`` of ``channel`` (SI, rad)."""
        kind = _KIND[channel]
        if kind == "heading":
            return self.max_heading_rad
        if kind == "yaw_rate":
            return self.max_yaw_rate_rads
        if kind == "velocity":
            return self.max_velocity_mps
        return self.rudder_max_rad * (1.0 + self.rudder_margin)


@dataclass(frozen=True)
class GateResult:
    """One checked sample: the measurement to use (every invalid channel replaced by its last
    valid value; the very object given when every channel was valid) and the invalid channels."""

    meas: Measurement
    invalid: tuple[str, ...] = ()

    @property
    def valid(self) -> bool:
        return not self.invalid


class SensorGate:
    """Checks the channels one controller uses, counts the faults and keeps the last valid values.

    Parameters
    ----------
    channels : iterable of str
        The :data:`CHANNELS` this controller uses (others are passed through unchecked).
    settings : GateSettings, optional
    prior : mapping, optional
        The value of a channel before its first valid sample (default 0).
    """

    def __init__(
        self,
        channels: Iterable[str] = CHANNELS,
        settings: GateSettings | None = None,
        prior: Mapping[str, float] | None = None,
    ):
        self.channels = tuple(channels)
        unknown = [c for c in self.channels if c not in CHANNELS]
        if unknown:
            raise ValueError(f"unknown sensor channel(s) {', '.join(unknown)} (expected {', '.join(CHANNELS)})")
        self.settings = settings or GateSettings()
        self._limits = {c: self.settings.limit(c) for c in self.channels}
        self.prior = {c: float((prior or {}).get(c, 0.0)) for c in self.channels}
        self.reset()

    @classmethod
    def for_context(cls, context, channels: Iterable[str] = CHANNELS, settings: GateSettings | None = None):
        """A gate for a controller set up with ``context`` (:class:`~wdr_control.controllers.ControlContext`):
        the rudder range from the design model, the prior from the initial state (headings and
        speed; rates and rudder 0)."""
        if settings is None:
            settings = GateSettings(rudder_max_rad=float(context.params.rudder_max))
        x0 = context.x0
        psi_f, psi_g, u = float(x0[IX["psi_F"]]), float(x0[IX["psi_G"]]), float(x0[IX["u"]])
        prior = {
            "psi_float": psi_f,
            "psi_glider": psi_g,
            "float_vn": u * math.cos(psi_f),
            "float_ve": u * math.sin(psi_f),
        }
        return cls(channels, settings, prior)

    def reset(self) -> None:
        """Forget the last valid samples and the counts (before a run)."""
        self.last = dict(self.prior)
        #: sensor faults by reason ("psi_float not finite": count)
        self.faults: dict[str, int] = {}
        #: samples in which each channel was invalid
        self.channel_faults: dict[str, int] = {}
        #: samples checked
        self.samples = 0

    def reason(self, channel: str, value) -> str | None:
        """Why ``value`` is not a valid sample of ``channel`` (None: it is valid)."""
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
            return f"{channel} not a number"
        v = float(value)
        if not math.isfinite(v):
            return f"{channel} not finite"
        if abs(v) > self._limits[channel]:
            return f"{channel} out of range"
        return None

    def check(self, meas: Measurement) -> GateResult:
        """Check one sample; count its faults; the measurement to use and the invalid channels."""
        self.samples += 1
        bad: dict[str, float] = {}
        limits = self._limits
        for c in self.channels:
            value = getattr(meas, c)
            # a float within its range is valid (what :meth:`reason` finds, without its checks of
            # the type; NaN fails the comparison and goes there)
            why = None if value.__class__ in _FLOATS and -limits[c] <= value <= limits[c] else self.reason(c, value)
            if why is None:
                self.last[c] = value
                continue
            self.faults[why] = self.faults.get(why, 0) + 1
            self.channel_faults[c] = self.channel_faults.get(c, 0) + 1
            bad[c] = self.last[c]
        if not bad:
            return GateResult(meas)
        return GateResult(dataclasses.replace(meas, **bad), tuple(bad))


def failed_channels(channel_faults: Mapping[str, int], samples: int, limit: float) -> list[str]:
    """The channels invalid in more than ``limit`` (a share: ``[criteria] max_failure_fraction``)
    of ``samples``, the most often invalid first: a run with any of them has failed."""
    if samples <= 0:
        return []
    bad = [c for c, n in channel_faults.items() if n / samples > limit]
    return sorted(bad, key=lambda c: (-channel_faults[c], c))


def describe(channel: str) -> str:
    """``"float compass (psi_float)"``."""
    return f"{SENSOR_NAMES.get(channel, channel)} ({channel})"
