"""What the plant allows a heading controller in a study: the constant-rudder reach times.

The study's true plant (its ``[plant]`` vehicle, current, waves and wind) is run from the
study's start with the rudder commanded to a constant angle (:data:`RUDDER_FRACTIONS` of the
model's limit, to either side; the actuator's rate limit applies), and the controlled heading
(the set point's ``target`` body) is followed until it first comes within a band of the set
point.  The earliest over these roll-outs is the **reach time** for that band.

The reach time estimates how soon any controller can bring the heading into the band; it is
a bound only where the turn is monotone in the rudder, which the multi-body plant is not
everywhere: in a strong current full rudder can stall the turn where a smaller angle gets
through (hence several angles; with full rudder alone one sweep scenario looked unreachable
that the NMPC settled).  Two consequences judged with the study's ``[criteria]``:

- ``settling_unreachable``: the reach time for the settling band (2 deg) exceeds
  ``settling_time_s``, so the settling criterion is out of reach for every controller;
- ``lost_control_forced``: the reach time for the lost-control band (``lost_control_error_deg``)
  exceeds ``lost_control_grace_s + lost_control_duration_s``, so every controller is flagged.
- ``overshoot_unreachable``: with the rudder held at full deflection *away* from the set point
  from t = 0, the heading still goes past the set point by more than ``overshoot_deg`` within
  :data:`OVERSHOOT_WINDOW_S` (a current or the waves turn the vehicle past it before it has
  steerage way).  That peak (``overshoot_bound_deg``) bounds the overshoot of every controller
  as far as the heading response is monotone in the rudder; it is assessed for steps of up to
  :data:`OVERSHOOT_STEP_MAX_DEG` (a near-half turn has no "away" side).

Only studies with one set point from t = 0 are assessed (a schedule gives ``None``, and so
does a roll-out that leaves the model's range of validity).
Headings in degrees, times in seconds.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .errors import SimulationError
from .metrics import SETTLE_BAND_DEG, unwrap_deg, wrap_deg
from .settings.study import ControllerSpec, Study
from .simulation import simulate

#: constant rudder angles of the roll-outs, as fractions of the model's limit (either side)
RUDDER_FRACTIONS = (0.25, 0.5, 0.75, 1.0)
#: the overshoot bound looks this long (s) at the full-rudder-away roll-out
OVERSHOOT_WINDOW_S = 60.0
#: the overshoot bound is assessed for steps up to this size (deg)
OVERSHOOT_STEP_MAX_DEG = 150.0


def first_within(t, heading_deg, setpoint_deg, band_deg: float) -> float | None:
    """First time (s) at which |set point - heading| <= ``band_deg`` (None if never)."""
    err = np.abs(wrap_deg(np.asarray(setpoint_deg, float) - np.asarray(heading_deg, float)))
    idx = np.nonzero(err <= band_deg)[0]
    return round(float(np.asarray(t)[idx[0]]), 6) if len(idx) else None


def past_setpoint_deg(t, heading_deg, setpoint_deg, window_s: float) -> float:
    """Largest excursion (deg) of the unwrapped heading past the set point within ``window_s``
    of the start, on the far side from the start (the short way round; negative: never past)."""
    t = np.asarray(t, float)
    psi = unwrap_deg(heading_deg)
    step = float(wrap_deg(float(np.asarray(setpoint_deg, float)[0]) - psi[0]))
    target = psi[0] + step
    side = 1.0 if step >= 0 else -1.0
    return float(np.max(side * (psi[t <= t[0] + window_s] - target)))


def constant_rudder_reach(study: Study) -> dict[str, float | bool | None] | None:
    """Reach times of a study (see the module docstring), or None for a study without a
    single set point from t = 0.

    Returns
    -------
    dict
        ``settle_band_s`` and ``lost_band_s``: reach times (s; None: not within the roll-outs,
        which last until the later of the two criteria's deadlines) for
        the settling band and the lost-control band; ``settling_unreachable`` and
        ``lost_control_forced`` against the study's ``[criteria]``; ``overshoot_bound_deg``
        (None for a step above :data:`OVERSHOOT_STEP_MAX_DEG`) and ``overshoot_unreachable``.
    """
    sp = study.setpoint
    if sp is None or len(sp.change_times()) > 1 or (sp.change_times() and sp.change_times()[0] > 0):
        return None
    crit = study.criteria
    limit_deg = math.degrees(study.plant_model.rudder_max)
    body = sp.target
    forced_after = crit.lost_control_grace_s + crit.lost_control_duration_s
    horizon = min(study.duration_s, max(crit.settling_time_s, forced_after) + 1.0)
    rollout = replace(study, sensors=None, duration_s=horizon)
    reach = {"settle_band_s": None, "lost_band_s": None}
    psi0 = study.initial.heading_float_rad if body == "float" else study.initial.heading_glider_rad
    step_deg = float(wrap_deg(math.degrees(sp.at(0.0) - psi0)))
    away = -1.0 if step_deg >= 0 else 1.0  # the rudder side that turns the heading away
    bound = None
    for fraction in RUDDER_FRACTIONS:
        for sign in (1.0, -1.0):
            rudder = [[0.0, sign * fraction * limit_deg]]
            spec = ControllerSpec("constant-rudder", "open-loop", {"rudder_deg": rudder, "period_s": 0.5}, study.path)
            try:
                c = simulate(rollout, spec).columns
            except SimulationError:  # a roll-out left the model's range: no estimate
                return None
            for key, band in (("settle_band_s", SETTLE_BAND_DEG), ("lost_band_s", crit.lost_control_error_deg)):
                t = first_within(c["t_s"], c[f"psi_{body}_deg"], c["setpoint_deg"], band)
                if t is not None and (reach[key] is None or t < reach[key]):
                    reach[key] = t
            if fraction == 1.0 and sign == away and abs(step_deg) <= OVERSHOOT_STEP_MAX_DEG:
                bound = past_setpoint_deg(c["t_s"], c[f"psi_{body}_deg"], c["setpoint_deg"], OVERSHOOT_WINDOW_S)
    never = math.inf
    settle = reach["settle_band_s"] if reach["settle_band_s"] is not None else never
    lost = reach["lost_band_s"] if reach["lost_band_s"] is not None else never
    return {
        **reach,
        "settling_unreachable": settle > crit.settling_time_s,
        "lost_control_forced": lost > forced_after and study.duration_s > forced_after,
        "overshoot_bound_deg": bound,
        "overshoot_unreachable": bound is not None and bound > crit.overshoot_deg,
    }
