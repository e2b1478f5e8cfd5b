"""Anti-windup of a controller's integral: conditional integration and an error band.

An integrator winds up when it integrates an error that the loop cannot remove quickly: a
saturated rudder, or a large heading error during a turn, when the float lags the glider by
seconds.  What it accumulates there must be unwound by an error of the opposite sign, an
overshoot.  :class:`ConditionalIntegrator` integrates the error

- at its full value while the error is within ``band`` (rad) of zero (the integral's job is
  the small steady offset a current causes, not the turn); beyond the band either clipped to
  ``+-band`` (``beyond = "clip"``, the default: the integral still moves, at the band's rate, so
  an offset larger than the band is removed in the end) or not at all (``beyond = "hold"``: the
  integral freezes, and an offset the state feedback alone leaves beyond the band stays for
  good), and
- while the actuator is not saturated, or integrating would move the unsaturated command back
  toward the limits' inside (the classic clamp).

Why a band rather than back-calculation: back-calculation (a tracking term ``(cmd - u) / T_t``)
acts only while the command saturates; the windup in a heading turn mostly happens with the
rudder inside its limits (the glider turns quickly, the float follows seconds later, the error
stays large for tens of seconds), which only an error condition catches (docs/analysis.md,
"Anti-windup and reference prefilter").

The object is stateless (the integral belongs to its controller); SI units, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..settings.toml_reader import TableReader


@dataclass(frozen=True)
class ConditionalIntegrator:
    """Conditional integration.

    Attributes
    ----------
    band : float
        Error band (rad) within which the error is integrated; ``math.inf`` integrates any
        error (the saturation clamp only).
    beyond : str
        "clip": an error beyond the band is integrated as ``+-band``; "hold": not at all.
    """

    band: float = math.inf
    beyond: str = "clip"

    #: what the integral takes of an error beyond the band
    BEYOND = ("clip", "hold")

    #: a command within this (rad) of the unsaturated one is not saturated (round-off)
    SATURATION_TOL = 1e-9

    def __post_init__(self):
        if self.beyond not in self.BEYOND:
            raise ValueError(f"beyond must be one of {self.BEYOND}, not {self.beyond!r}")

    @classmethod
    def from_settings(cls, r: TableReader, band_deg: float) -> ConditionalIntegrator:
        """Read ``integrator_band_deg`` (deg, > 0, <= 180; default ``band_deg``; 180 = no band,
        the saturation clamp only) and ``integrator_beyond_band`` ("clip", the default, or
        "hold") from a controller file."""
        band = r.number("integrator_band_deg", band_deg, min=1e-3, max=180.0, unit="deg")
        beyond = r.string("integrator_beyond_band", "clip", choices=cls.BEYOND)
        return cls(math.inf if band >= 180.0 else math.radians(band), beyond)

    def integrand(self, error: float) -> float:
        """What the integral takes of ``error`` (rad) when it integrates: the error inside the
        band, beyond it ``+-band`` ("clip") or 0 ("hold")."""
        if abs(error) <= self.band:
            return error
        return math.copysign(self.band, error) if self.beyond == "clip" else 0.0

    def integrates(self, error: float, u: float, cmd: float, du_dz: float) -> bool:
        """Whether the integral moves this sample (by :meth:`integrand` of ``error``).

        Parameters
        ----------
        error : float
            The error integrated (rad).
        u : float
            The unsaturated command (rad).
        cmd : float
            The command sent, ``u`` clipped to the limits (rad).
        du_dz : float
            The sign (or gain) of the command's change per unit of integrated error
            (+ki for a PID ``u = ... + ki * z``, -Kz for an LQI ``u = ... - Kz * z``).
        """
        if self.integrand(error) == 0.0:
            return False
        if abs(cmd - u) <= self.SATURATION_TOL:
            return True
        return (du_dz * error > 0) != (u > 0)  # saturated: only an increment toward the inside

    def update(self, z: float, error: float, u: float, cmd: float, du_dz: float, dt_s: float) -> float:
        """The integral after this sample (rad s): ``z + dt_s * integrand(error)`` if
        :meth:`integrates`, else ``z``."""
        return z + dt_s * self.integrand(error) if self.integrates(error, u, cmd, du_dz) else z
