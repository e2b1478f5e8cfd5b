"""From logged runs to the model: :mod:`~wdr_control.identification.replay` drives a study's
plant with a log's rudder and compares the predicted headings and speed with the logged ones
(``wdr-control replay``; ``docs/logs.md``)."""

from .replay import RUDDER_MODES, ReplayResult, replay

__all__ = ["RUDDER_MODES", "ReplayResult", "replay"]
