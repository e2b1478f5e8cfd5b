"""What a worker does with one scenario: load its case file (a complete study), run each
controller, assess what the plant allows (constant-rudder reach, :mod:`~wdr_control.reach`), and
return one flat row of metrics per controller -- scalars only, no time series (memory stays
flat over a sweep).  The controllers are built afresh per scenario, but what their set-up
shares across scenarios (the NMPC's CasADi graphs and compiled functions: the design model and
settings are the sweep's, only the sea varies) is memoised in the worker process
(:mod:`wdr_control.controllers.nmpc.memo`): the worker's first scenario pays for it."""

from __future__ import annotations

import math
import os
import signal
from pathlib import Path
from typing import Any

from ..controllers.registry import stats_fields
from ..errors import ControllerError, SimulationError
from ..metrics import EXTRA_METRICS, judge, result_lost_control, result_metrics
from ..numerics import compile_cache
from ..reach import constant_rudder_reach
from ..settings import Criteria, load_study
from ..simulation import make_controller, simulate

BODY_METRICS = ("iae_deg_s", "settling_time_s", "overshoot_deg", "steady_error_deg", "oscillation_pp_deg")
RUDDER_METRICS = ("max_abs_deg", "max_rate_deg_s", "travel_deg")
#: every registered controller's run statistics (Controller.stats_fields): a new statistic
#: is a new column without a change here
_STATS = stats_fields()
SOLVER_STATS = tuple(f.name for f in _STATS)
#: the metrics.json entry flattened: one column each (missing: empty)
METRIC_COLUMNS = (
    ("target", "preview_s")
    + tuple(f"{b}.{m}" for b in ("float", "glider") for m in BODY_METRICS)
    + tuple(f"rudder.{m}" for m in RUDDER_METRICS)
    + tuple(f"solver.{m}" for m in SOLVER_STATS)
    + ("sensor_faults", "wall_s")
)
#: the umbilical's figures of the metrics.json entry (``min_tension_n``, ``slack_fraction``): one
#: column each, at the end of ``runs.csv`` (after every other column, so none moves)
UMBILICAL_COLUMNS = ("min_tension_n", "slack_fraction")
#: the heading criteria's companions (the wave-frequency yaw, the raw heading's figures, the wave
#: filter's corner), the rudder's activity and its criteria: one column each, after every other
#: column of ``runs.csv`` (appended, so none moves)
CRITERIA_EXTRA_COLUMNS = (
    tuple(f"{b}.{m}" for b in ("float", "glider") for m in EXTRA_METRICS)
    + ("wave_filter.corner_rads", "rudder.travel_deg_per_min", "rudder.rate_limited_fraction")
    + ("rudder.steady_travel_deg_per_min", "rudder.steady_rate_limited_fraction")
    + tuple(f"ok.{c}" for c in Criteria.ACTIVITY_NAMES)
)
#: columns that measure the machine, not the controller (left out when results are compared)
TIMING_COLUMNS = ("wall_s",) + tuple(f"solver.{f.name}" for f in _STATS if f.machine)
CRITERIA_COLUMNS = tuple(f"ok.{c}" for c in Criteria.NAMES)
#: columns about the machine: fresh C builds during the scenario, worker process id
MACHINE_COLUMNS = TIMING_COLUMNS + ("builds", "worker")
#: the scenario's constant-rudder reach (:func:`~wdr_control.reach.constant_rudder_reach`), the same
#: in every controller's row
REACH_COLUMNS = (
    "reach.settle_band_s",
    "reach.lost_band_s",
    "reach.settling_unreachable",
    "reach.lost_control_forced",
    "reach.overshoot_bound_deg",
    "reach.overshoot_unreachable",
)


#: the metrics.json figures :func:`flatten` reads (the ``ok.*`` columns come from the verdict)
FLAT_COLUMNS = METRIC_COLUMNS + UMBILICAL_COLUMNS + tuple(c for c in CRITERIA_EXTRA_COLUMNS if not c.startswith("ok."))


def flatten(entry: dict) -> dict[str, Any]:
    """A metrics.json controller entry as ``{column: scalar}`` (:data:`FLAT_COLUMNS`: the
    :data:`METRIC_COLUMNS`, :data:`UMBILICAL_COLUMNS` and the figures of
    :data:`CRITERIA_EXTRA_COLUMNS`)."""
    row: dict[str, Any] = {}
    for col in FLAT_COLUMNS:
        head, _, tail = col.partition(".")
        v = entry.get(head)
        if tail:
            v = v.get(tail) if isinstance(v, dict) else None
        elif col == "sensor_faults":  # by reason, as one cell: "2 x psi_float not finite; ..." ('': none)
            v = "; ".join(f"{n} x {why}" for why, n in sorted((v or {}).items(), key=lambda kv: (-kv[1], kv[0])))
        if isinstance(v, float) and not math.isfinite(v):
            v = None
        row[col] = v
    return row


def run_case(
    path: str | Path, text: str | None = None, allow_plugins: bool = True, reach: dict[str, Any] | None = None
) -> list[dict[str, Any]]:
    """Run every controller of one case study; one row (dict of scalars) per controller.

    Parameters
    ----------
    path : path
        The case file (``cases/<index>.toml``).
    text : str, optional
        Its content, for a worker that may not see the sweep's folder (a Dask worker on another
        machine): written to a private temporary file and read from there.
    allow_plugins : bool
        False refuses ``type = "python"`` controllers (``sweep --no-plugins``; the command also
        refuses them in the base study before any scenario runs,
        :func:`~wdr_control.settings.sweep_file.refuse_plugins`).
    reach : dict, optional
        The scenario's constant-rudder reach (the :data:`REACH_COLUMNS` without their
        ``reach.`` prefix) when it is known already: it depends on the scenario only (plant,
        sea, set point, criteria), not on the controllers, so ``tune`` computes it in its first
        trial and passes it to the others.  None: computed here.
    """
    if text is not None and not Path(path).is_file():
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            p = Path(tmp) / Path(path).name
            p.write_text(text)
            return _run(p, allow_plugins, reach)
    return _run(Path(path), allow_plugins, reach)


def _run(path: Path, allow_plugins: bool = True, known: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    with compile_cache.recording_builds() as builds:
        rows, study = _run_controllers(path, allow_plugins)
        reach = known if known is not None else (constant_rudder_reach(study) or {})
    for r in rows:
        r.update({col: reach.get(col.partition(".")[2]) for col in REACH_COLUMNS})
        r["builds"] = " ".join(builds.names)
        r["worker"] = os.getpid()
    return rows


def _run_controllers(path: Path, allow_plugins: bool) -> tuple[list[dict[str, Any]], Any]:
    """One row per controller of the case study at ``path`` (without the reach columns), and
    the study."""
    study = load_study(path)
    rows = []
    for spec in study.controllers:
        ctl = make_controller(spec, study, allow_plugins)
        try:
            res = simulate(study, ctl)  # its time series do not outlive this loop
            entry = result_metrics(res, study)
            lost = result_lost_control(res, study.criteria)
            error = ""
        except ControllerError as exc:  # the controller raised: a failed run, not a lost vehicle
            entry = {"target": ctl.target, "controller_error": True}
            lost, error = False, str(exc)
        except SimulationError as exc:  # the plant diverged: control is lost
            entry = {"target": ctl.target, "diverged": True}
            lost, error = True, str(exc)
        row = {"controller": spec.name, **flatten(entry)}
        verdict = judge(entry, study.criteria, lost)
        row.update({f"ok.{c}": verdict[c] for c in Criteria.NAMES + Criteria.ACTIVITY_NAMES})
        row["pass"] = verdict["pass"]
        row["lost_control"] = verdict["lost_control"]
        row["error"] = error
        rows.append(row)
    return rows, study


def init_worker() -> None:
    """Process-pool initialiser: leave Ctrl-C to the parent (it stops the pool itself)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
