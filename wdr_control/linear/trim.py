"""Trim: the steady straight-line operating point of the wave-averaged model.

Unknowns (SI, rad): umbilical roll phi and pitch theta, heading difference psi_G - psi_F,
surge u, sway v, roll/pitch rates p, q and the rudder angle delta.  Conditions: the
attitude rates (Eq. 14) and the six accelerations of Eq. (16) vanish with r_F = r_G = 0, so
both headings stay constant; positions (Eq. 15) drift and are not part of the trim.  The
float heading psi_F is given (it matters only when a current acts).  Solved by Newton's
method (CasADi ``rootfinder``) on the exact Jacobian.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import TrimError
from ..model import ENV_IX, IX, OUTPUT_NAMES, ModelParams
from .functions import model_functions

MIN_SPEED = 1e-3  # m/s: below this there is no steering way (calm water gives no thrust)


@dataclass(frozen=True)
class Trim:
    """A trim point.  ``x`` is the full 12-state vector (STATE_NAMES, north/east = 0)."""

    params: ModelParams = field(repr=False)
    env: np.ndarray = field(repr=False)
    x: np.ndarray
    delta: float  # rad, rudder holding the course
    heading_rad: float  # psi_F
    residual: float  # max |steady-state residual|

    @property
    def speed_mps(self) -> float:
        """Surge speed u of the system CG over ground (m/s)."""
        return float(self.x[IX["u"]])

    @property
    def pitch_rad(self) -> float:
        return float(self.x[IX["theta"]])

    @property
    def heading_difference_rad(self) -> float:
        """psi_G - psi_F (rad)."""
        return float(self.x[IX["psi_G"]] - self.x[IX["psi_F"]])

    def outputs(self) -> dict[str, float]:
        y = np.asarray(model_functions(self.params).outputs(self.x, self.delta, 0.0, self.env)).ravel()
        return dict(zip(OUTPUT_NAMES, map(float, y)))

    def as_dict(self) -> dict[str, float]:
        """JSON-friendly summary (degrees at the interface)."""
        y = self.outputs()
        return {
            "speed_mps": self.speed_mps,
            "speed_through_water_mps": y["u_F_rel"],
            "pitch_deg": math.degrees(self.pitch_rad),
            "roll_deg": math.degrees(float(self.x[IX["phi"]])),
            "rudder_deg": math.degrees(self.delta),
            "heading_deg": math.degrees(self.heading_rad),
            "heading_difference_deg": math.degrees(self.heading_difference_rad),
        }


def _refuse_calm_water(env: np.ndarray, heading_rad: float) -> None:
    """:class:`TrimError` for a sea without waves: no thrust, and Newton would only meet the
    model's NaNs at rest."""
    if not env[ENV_IX["wave_amp_m"]] > 0.0:
        raise TrimError(
            f"no steady straight running at heading {math.degrees(heading_rad):.1f} deg: calm water gives a wave "
            "glider no thrust (a model-based controller needs a [waves] table in the study)"
        )


def trim(P: ModelParams, env: np.ndarray, heading_rad: float = 0.0, *, tol: float = 1e-8) -> Trim:
    """Steady straight running at float heading ``heading_rad`` (rad) in environment ``env``
    (:func:`wdr_control.model.make_env`).

    Parameters
    ----------
    P : ModelParams
    env : array
        Environment vector (``ENV_NAMES``; SI, rad).
    heading_rad : float
        Float heading (rad, clockwise from north).

    Returns
    -------
    Trim
        The operating point (full state, rudder angle in rad, residual).

    Raises :class:`TrimError` with the reason when no
    trim exists within the rudder limit."""
    env = np.asarray(env, dtype=float).ravel()
    _refuse_calm_water(env, heading_rad)
    fn = model_functions(P)
    pp = np.concatenate([[heading_rad], env])
    best = None
    for u0 in (0.3, 0.5, 0.15):
        for d0 in (0.0, 0.1, -0.1):
            z0 = np.array([0.0, 0.06, 0.0, u0, 0.0, 0.0, 0.0, d0])
            z = np.asarray(fn.rootfinder(z0, pp)).ravel()
            if not np.all(np.isfinite(z)):
                continue
            res = float(np.max(np.abs(np.asarray(fn.residual(z, heading_rad, env)))))
            if best is None or res < best[1]:
                best = (z, res)
            if res < tol and abs(z[7]) <= P.rudder_max and z[3] > MIN_SPEED:
                break
        if best is not None and best[1] < tol and abs(best[0][7]) <= P.rudder_max and best[0][3] > 0:
            break
    if best is None or best[1] >= tol:
        res = "n/a" if best is None else f"{best[1]:.2e}"
        raise TrimError(
            f"no steady straight running found at heading {math.degrees(heading_rad):.1f} deg "
            f"(Newton did not converge; residual {res}); calm water gives no thrust, "
            f"or the current is too strong for the rudder"
        )
    z, res = best
    if z[3] <= MIN_SPEED:
        raise TrimError(
            f"no forward trim at heading {math.degrees(heading_rad):.1f} deg: the steady surge "
            f"speed is {z[3]:.3f} m/s (no wave thrust?)"
        )
    if abs(z[7]) > P.rudder_max:
        raise TrimError(
            f"no trim at heading {math.degrees(heading_rad):.1f} deg: holding course needs "
            f"{math.degrees(z[7]):.1f} deg of rudder, beyond the +-{math.degrees(P.rudder_max):.0f} deg limit"
        )
    x = np.asarray(fn.state_of(z, heading_rad)).ravel()
    return Trim(P, env, x, float(z[7]), float(heading_rad), res)
