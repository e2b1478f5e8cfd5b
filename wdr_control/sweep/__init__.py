"""Robustness sweeps: Monte Carlo (and grids) over a base study's sea state, current, sensor
noise, set point and plant mismatch, on a local process pool or a Dask cluster
(``wdr-control sweep``, ``docs/sweep.md``)."""

from .run import SweepResult, known_reach, read_runs, run_sweep, summarise
from .scenarios import scenario_values
from .worker import run_case

__all__ = ["run_sweep", "SweepResult", "known_reach", "read_runs", "summarise", "scenario_values", "run_case"]
