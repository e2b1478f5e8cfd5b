"""The controller interface every heading controller implements (PID, LQI, NMPC, a user's class).

A controller is sampled by the simulation every ``period_s`` seconds (a multiple of the
plant step).  It sees only :class:`Measurement` (what a real WDR measures, possibly noisy;
``x_true`` and ``env`` are there for an ``oracle`` estimator and for logging) and returns a
rudder *command* in radians; the plant's actuator applies the angle and rate limits of the
model file.  Units: SI and radians throughout; headings are continuous (unwrapped),
clockwise from north.

Minimal user controller (plug into a study with ``type = "python"``, ``class = "mymod:MyCtl"``)::

    from wdr_control.controllers import Controller

    class MyCtl(Controller):
        def __init__(self, name, settings, context):
            super().__init__(name, settings, context)
            self.k = settings.get("gain", 2.0)
        def step(self, meas, setpoint):
            err = wrap_pi(setpoint.at(meas.t_s) - meas.psi_float)
            return self.k * err
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np


def wrap_pi(a):
    """Smallest signed angle (rad) in [-pi, pi) (Fossen's ssa)."""
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi if isinstance(a, np.ndarray) \
        else (a + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class Measurement:
    """What the controller is given at one sample (SI, rad)."""
    t_s: float
    psi_float: float        # rad, float compass (continuous)
    psi_glider: float       # rad, glider compass (continuous)
    r_float: float          # rad/s, float gyro
    r_glider: float         # rad/s, glider gyro
    float_vn: float         # m/s, float GPS velocity north
    float_ve: float         # m/s, float GPS velocity east
    rudder: float           # rad, actual rudder angle (actuator feedback)
    x_true: np.ndarray      # true model state (STATE_NAMES), for oracle estimators and logs
    env: np.ndarray         # true environment vector (ENV_NAMES), for oracle estimators


@dataclass(frozen=True)
class Setpoint:
    """Piecewise-constant heading schedule: ``schedule[i] = (t_s, heading_rad)``."""
    target: str                                  # "float" or "glider"
    schedule: tuple[tuple[float, float], ...]

    def at(self, t_s: float) -> float:
        """Heading set point (rad) in force at time t_s."""
        value = self.schedule[0][1]
        for t0, h in self.schedule:
            if t_s + 1e-9 >= t0:
                value = h
            else:
                break
        return value

    def preview(self, times_s: Sequence[float]) -> np.ndarray:
        """Set points over future times (rad), for predictive controllers."""
        return np.array([self.at(t) for t in times_s])

    def change_times(self) -> list[float]:
        return [t for t, _ in self.schedule]


@dataclass
class ControlContext:
    """What a controller may use when it is set up (model, plant step, environment
    *as configured in the study*; an honest controller uses ``env`` only through its
    estimator's assumptions, e.g. the wave-averaged thrust, not the true current)."""
    params: Any                  # wdr_control.model.ModelParams
    dt_s: float                  # plant step
    duration_s: float
    env_nominal: np.ndarray      # environment without current (waves, thrust) for prediction
    env_true: np.ndarray         # true environment (oracle only)
    x0: np.ndarray               # initial true state
    setpoint: Setpoint | None
    sensors: Any = None          # sensor noise settings (or None)
    source: str = ""             # controller file, for error messages


class Controller:
    """Base class: override :meth:`step`; optionally :meth:`reset`, :meth:`stats`, :meth:`log`."""

    #: "float", "glider" or None (open loop)
    target: str | None = "float"
    #: sample period (s); must be a multiple of the plant step
    period_s: float = 0.5

    def __init__(self, name: str, settings: dict[str, Any], context: ControlContext):
        self.name = name
        self.settings = settings
        self.context = context

    def reset(self) -> None:
        """Called once before a run."""

    def step(self, meas: Measurement, setpoint: Setpoint | None) -> float:
        """Return the rudder command (rad) for this sample."""
        raise NotImplementedError

    def stats(self) -> dict | None:
        """Solver statistics {median_ms, p95_ms, max_ms, solves, failures} or None."""
        return None

    def log(self) -> dict[str, float]:
        """Extra per-sample values to record (e.g. estimated current), SI units."""
        return {}

    def messages(self) -> list[str]:
        """Warnings in words (e.g. solver failures) reported after the run."""
        return []
