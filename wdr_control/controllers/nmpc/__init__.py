"""Nonlinear MPC of the float (or glider) heading, kept apart as rockit and acados do:
:mod:`.problem` (cost, constraints) -> :mod:`.transcription` (multiple shooting) ->
:mod:`.solver` (RTI step, IPOPT) -> :mod:`.controller` (estimation, warm start, fallback)."""

from .controller import NMPC

__all__ = ["NMPC"]
