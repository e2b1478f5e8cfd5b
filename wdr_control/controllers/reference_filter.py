"""Reference prefilter: the heading set point as a turn the vehicle can follow.

A step of the set point asks for an infinite turn rate.  A loop with integral action on a
plant that integrates (the heading) must then overshoot: the integral of the error over the
response is what the integrator holds at the end, about zero without a current, so an error of
one sign during the rise is paid back by an error of the other sign.  Filtering the reference
into a smooth turn the closed loop can track removes most of that area, and the loop's
feedback gains (its disturbance rejection) stay as designed: a two-degree-of-freedom design.

:class:`ReferenceFilter` is a critically damped second-order filter (natural frequency
``omega``, rad/s) with a turn-rate limit ``rate_max`` (rad/s), advanced every sample by the
semi-implicit Euler step; it gives the filtered heading and its rate (the turn the state
reference asks for).  Headings are unwrapped: the target is taken the short way round from the
filter's own heading.  SI units, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..settings.toml_reader import TableReader
from .base import wrap_pi


@dataclass
class ReferenceFilter:
    """Second-order, rate-limited reference filter.

    Attributes
    ----------
    omega : float
        Natural frequency (rad/s); 0 switches the filter off (the set point passes unchanged).
    rate_max : float
        Largest turn rate of the filtered heading (rad/s).
    period_s : float
        Sample period (s).
    """

    omega: float
    rate_max: float
    period_s: float
    heading: float | None = field(default=None, init=False)  # rad, unwrapped
    rate: float = field(default=0.0, init=False)  # rad/s

    #: largest omega * period_s accepted (the semi-implicit Euler step is accurate well below 2)
    MAX_OMEGA_T = 0.5

    @classmethod
    def from_settings(
        cls, r: TableReader, period_s: float, omega_rad_s: float, rate_max_deg_s: float
    ) -> ReferenceFilter:
        """Read ``reference_bandwidth_rad_s`` (rad/s, >= 0, 0 = off, at most 0.5 / period_s)
        and ``reference_rate_max_deg_s`` (deg/s, > 0) from a controller file."""
        omega = r.number("reference_bandwidth_rad_s", omega_rad_s, min=0.0, max=100.0, unit="rad/s")
        if omega * period_s > cls.MAX_OMEGA_T:
            raise r.error(
                "reference_bandwidth_rad_s",
                f"must be <= {cls.MAX_OMEGA_T / period_s:g} rad/s at period_s = {period_s:g} s "
                f"(omega * period <= {cls.MAX_OMEGA_T}), got {omega:g}",
            )
        rate = r.number("reference_rate_max_deg_s", rate_max_deg_s, min=1e-3, max=90.0, unit="deg/s")
        return cls(omega, math.radians(rate), period_s)

    @property
    def active(self) -> bool:
        return self.omega > 0.0

    def reset(self, heading: float | None = None, rate: float = 0.0) -> None:
        """Start (again) from ``heading`` (rad) turning at ``rate`` (rad/s); None: from the
        first target given to :meth:`step`."""
        self.heading = heading
        self.rate = rate if heading is not None else 0.0

    def step(self, target: float) -> tuple[float, float]:
        """Advance one period toward ``target`` (rad, any wrap); return the filtered heading
        (rad, unwrapped near the filter's previous heading) and rate (rad/s).  Off: the target
        and 0."""
        if self.heading is None:
            self.heading = target
        goal = self.heading + wrap_pi(target - self.heading)
        if not self.active:
            self.heading, self.rate = goal, 0.0
            return self.heading, self.rate
        w, T = self.omega, self.period_s
        accel = w * w * (goal - self.heading) - 2.0 * w * self.rate
        self.rate = max(-self.rate_max, min(self.rate_max, self.rate + T * accel))
        self.heading += T * self.rate
        return self.heading, self.rate
