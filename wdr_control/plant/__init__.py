"""The simulated WDR: compiled stepping of the wave-resolved model, the rudder actuator and
the sensors (what a controller is given)."""

from .actuator import rudder_after_step
from .compiled_plant import Plant
from .sensors import Measurement, measure

__all__ = ["Plant", "Measurement", "measure", "rudder_after_step"]
