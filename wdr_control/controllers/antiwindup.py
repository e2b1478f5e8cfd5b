"""Anti-windup of a controller's integral: conditional integration inside an error band.

An integrator winds up when it integrates an error that the loop cannot remove quickly: a
saturated rudder, or a large heading error during a turn, when the float lags the glider by
seconds.  What it accumulates there must be unwound by an error of the opposite sign, an
overshoot.  :class:`ConditionalIntegrator` integrates the error only

- while the error is within ``band`` (rad) of zero (the integral's job is the small steady
  offset a current causes, not the turn), and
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
    """

    band: float = math.inf

    #: a command within this (rad) of the unsaturated one is not saturated (round-off)
    SATURATION_TOL = 1e-9

    @classmethod
    def from_settings(cls, r: TableReader, band_deg: float) -> ConditionalIntegrator:
        """Read ``integrator_band_deg`` (deg, > 0, <= 180; default ``band_deg``; 180 = no band,
        the saturation clamp only) from a controller file."""
        band = r.number("integrator_band_deg", band_deg, min=1e-3, max=180.0, unit="deg")
        return cls(math.inf if band >= 180.0 else math.radians(band))

    def integrates(self, error: float, u: float, cmd: float, du_dz: float) -> bool:
        """Whether the integral takes this sample's error.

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
        if not abs(error) <= self.band:
            return False
        if abs(cmd - u) <= self.SATURATION_TOL:
            return True
        return (du_dz * error > 0) != (u > 0)  # saturated: only an increment toward the inside

    def update(self, z: float, error: float, u: float, cmd: float, du_dz: float, dt_s: float) -> float:
        """The integral after this sample (rad s): ``z + dt_s * error`` if :meth:`integrates`,
        else ``z``."""
        return z + dt_s * error if self.integrates(error, u, cmd, du_dz) else z
