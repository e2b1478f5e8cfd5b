"""The controller interface every heading controller implements (PID, LQI, NMPC, a user's class).

A controller is sampled by the simulation every ``period_s`` seconds (a multiple of the
plant step).  It sees only :class:`Measurement` (what a real WDR measures, possibly noisy;
``x_true`` and ``env`` are there for an ``oracle`` estimator and for logging) and returns a
rudder *command* in radians; the plant's actuator applies the angle and rate limits of the
model file.  Units: SI and radians throughout; headings are continuous (unwrapped),
clockwise from north.

Minimal user controller (plug into a study with ``type = "python"``, ``class = "mymod:MyCtl"``)::

    from wdr_control.controllers import Controller, wrap_pi

    class MyCtl(Controller):
        def __init__(self, name, settings, context):
            super().__init__(name, settings, context)
            self.k = settings.get("gain", 2.0)
        def step(self, meas, setpoint):
            err = wrap_pi(setpoint.at(meas.t_s) - meas.psi_float)
            return self.k * err

Bad sensor samples (not finite, out of physical range) are the controller's to handle: the
shipped controllers pass every measurement through their :attr:`Controller.sensor_gate`
(:class:`~wdr_control.controllers.sensor_gate.SensorGate`), which counts the fault by reason
and substitutes the last valid sample; the simulation reports the counts of whatever gate a
controller sets (``sensor_faults``) and fails a run in which a sensor was invalid too often.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..model import ModelParams
from ..numerics.angles import wrap_pi
from ..plant.sensors import Measurement
from ..settings.study import Sensors, Setpoint
from .sensor_gate import SensorGate

__all__ = ["Controller", "ControlContext", "Measurement", "Setpoint", "StatField", "wrap_pi"]


@dataclass(frozen=True)
class StatField:
    """One key of :meth:`Controller.stats`; ``machine``: it measures the machine (a time), so
    results are compared without it."""

    name: str
    machine: bool = False


@dataclass
class ControlContext:
    """What a controller may use when it is set up (model, plant step, environment
    *as configured in the study*; an honest controller uses ``env`` only through its
    estimator's assumptions, e.g. the wave-averaged thrust, not the true current)."""

    params: ModelParams
    dt_s: float  # plant step
    duration_s: float
    env_nominal: np.ndarray  # environment without current (waves, thrust) for prediction
    env_true: np.ndarray  # true environment (oracle only)
    x0: np.ndarray  # initial true state
    setpoint: Setpoint | None
    sensors: Sensors | None = None  # sensor noise settings (or None)
    source: str = ""  # controller file, for error messages


class Controller:
    """Base class: override :meth:`step`; optionally :meth:`reset`, :meth:`stats`, :meth:`log`."""

    #: "float", "glider" or None (open loop)
    target: str | None = "float"
    #: sample period (s); must be a multiple of the plant step
    period_s: float = 0.5
    #: how far ahead (s) this controller uses the set-point schedule (0: it does not; a
    #: controller that uses ``Setpoint.known`` sets it to the study's ``[setpoint] preview_s``)
    preview_s: float = 0.0
    #: the check of the measurements this controller uses (None: it checks none, e.g. open
    #: loop); the simulation resets it before a run and reports its fault counts
    sensor_gate: SensorGate | None = None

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
        """Run statistics (``SimResult.solver``; keys: :meth:`stats_fields`) or None."""
        return None

    @classmethod
    def stats_fields(cls) -> tuple[StatField, ...]:
        """The keys :meth:`stats` returns, each marked when it measures the machine (timing),
        not the controller: a sweep writes one column per key (none by default)."""
        return ()

    def log(self) -> dict[str, float]:
        """Extra per-sample values to record (e.g. estimated current), SI units."""
        return {}

    def linear_loop(self, plant: Any) -> Any:
        """The loop transfer function broken at the rudder (negative-feedback convention)
        of this controller on a linearised plant, for the linear analysis.

        Parameters
        ----------
        plant : control.StateSpace
            The linearised WDR (:func:`wdr_control.linear.linearize`), input ``rudder``.

        Returns
        -------
        control.StateSpace or None
            None when the controller has no linear equivalent (the default).
        """
        return None

    def messages(self) -> list[str]:
        """Warnings in words (e.g. solver failures) reported after the run, each starting with
        the controller's name (``"nmpc: ..."``)."""
        return []
