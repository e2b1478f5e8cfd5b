"""From logged runs to the model: :mod:`~wdr_control.identification.replay` drives a study's
plant with a log's rudder and compares the predicted headings and speed with the logged ones
(``wdr-control replay``; ``docs/logs.md``); :mod:`~wdr_control.identification.fit` fits model
parameters to logs by multiple-shooting least squares (``wdr-control identify``) and
:mod:`~wdr_control.identification.trial_design` designs the rudder sequence of a trial
(``wdr-control design-trial``; ``docs/identification.md``)."""

from .fit import FitOptions, FitResult, identify
from .keys import fittable_keys, parse_keys
from .replay import RUDDER_MODES, ReplayResult, replay

__all__ = [
    "FitOptions",
    "FitResult",
    "RUDDER_MODES",
    "ReplayResult",
    "fittable_keys",
    "identify",
    "parse_keys",
    "replay",
]
