"""Closed-loop heading metrics (the metrics.json contract), computed from recorded time series (degrees).

- iae_deg_s: integral of |error| over the run (deg s)
- settling_time_s: time after the last set-point change from which |error| <= band (2 deg)
  to the end of the run, measured from that change (None if never)
- overshoot_deg: largest excursion beyond the last set point, in the direction of the
  last step (0 if none)
- steady_error_deg: mean error (set point - heading) over the last 100 s
- oscillation_pp_deg: max - min error over the last 100 s

Heading accuracy -- settling, overshoot, steady error, oscillation -- is judged on the heading
low-passed below the study's wave band (:mod:`wdr_control.wave_band`, docs/sweep.md "Criteria"):
a zero-phase (forward-backward) Butterworth whose corner is half the sea's lowest significant
encounter frequency, derived from the study's sea only and the same for every controller (no lag
is added to settling); only samples at least ``edge_s`` from either end of the record are judged,
so the filter's padding neither invents nor hides an error.  Beside them: ``wave_yaw_std_deg``,
``wave_yaw_pp_deg`` (raw minus low-passed heading over the judged steady-state window) and the raw
heading's ``settling_time_raw_s``, ``overshoot_raw_deg``, ``steady_error_raw_deg``,
``oscillation_pp_raw_deg``.  Calm water (or no study given): the raw heading is judged.

Rudder activity (:func:`rudder_metrics`): travel per minute and the share of the time at the
actuator's rate limit, over the run and over the steps' steady-state windows; the latter are
judged against ``[criteria] rudder_travel_deg_per_min`` and ``rate_limited_fraction``.

The last two are the steady state: when the run ends less than ``TAIL_S`` (100 s) after the
last set-point change, the window would hold the transient, so both are NaN (``null`` in
metrics.json) and ``not_judged`` names them with the reason (:func:`steady_state_reason`);
:func:`judge` then counts their criteria as not judged, never as met.

Per-step metrics (:func:`step_metrics`, ``steps`` in a metrics entry): the same five figures
for each set-point step over its window (:func:`step_windows`): from the change to the next
change, or with the study's ``[setpoint] preview_s`` from ``preview_s`` before the change to
``preview_s`` before the next one -- the same windows for every controller, whatever it
knows of the schedule.

Pass/fail against a study's or sweep's ``[criteria]`` (:class:`~wdr_control.settings.Criteria`,
the same for every controller) is :func:`judge`; :func:`lost_control` is the flag of a run
whose heading is far off for long (docs/sweep.md).

Sensor faults (``sensor_faults``: invalid samples by reason, ``sensor_fault_fraction``: the
largest share of the samples in which one sensor was invalid) fail the run
(:func:`run_failed`) and the ``max_failure_fraction`` criterion when that share exceeds the
criterion's ``max_failure_fraction``.
"""

from __future__ import annotations

import numpy as np

from .controllers.sensor_gate import describe as describe_sensor
from .controllers.sensor_gate import failed_channels
from .wave_band import WaveFilter, study_wave_filter

SETTLE_BAND_DEG = 2.0
TAIL_S = 100.0


def wrap_deg(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def unwrap_deg(a):
    """A heading series (deg) without its 360-deg jumps (continuous, in degrees)."""
    return np.degrees(np.unwrap(np.radians(np.asarray(a, float))))


def heading_metrics(
    t,
    psi_deg,
    setpoint_deg,
    change_times=(0.0,),
    band_deg: float = SETTLE_BAND_DEG,
    tail_s: float = TAIL_S,
    wave_filter: WaveFilter | None = None,
) -> dict:
    """The heading metrics of one run (module docstring), judged on the heading low-passed by
    ``wave_filter`` (None: on the raw heading, and the ``*_raw`` figures equal the judged ones).

    Parameters
    ----------
    t : array (s)
    psi_deg, setpoint_deg : arrays (deg)
        Heading and its set point.
    change_times : sequence of float (s)
        Set-point change times (the first is the start).
    band_deg : float
        Settling band (deg).
    tail_s : float
        Steady-state window (s).
    wave_filter : WaveFilter, optional
        The study's filter (:func:`~wdr_control.wave_band.study_wave_filter`).
    """
    t = np.asarray(t, float)
    psi = np.asarray(psi_deg, float)
    low, valid = _low_pass(t, psi, wave_filter)
    return _window_metrics(t, psi, low, valid, np.asarray(setpoint_deg, float), change_times, band_deg, tail_s)


def _low_pass(t, psi, wave_filter: WaveFilter | None) -> tuple[np.ndarray, np.ndarray]:
    """The low-passed heading (deg, unwrapped then filtered) and its valid samples; without a
    filter the raw heading, every sample valid."""
    if wave_filter is None:
        return psi, np.ones(len(psi), bool)
    return wave_filter.low_pass(t, unwrap_deg(psi))


def _window_metrics(t, psi, low, valid, sp, change_times, band_deg: float, tail_s: float) -> dict:
    """Raw figures from the raw heading ``psi`` (every sample), judged figures from the low-passed
    ``low`` on its ``valid`` samples, the wave-frequency yaw ``psi - low`` over the valid part of
    the steady-state window."""
    err = wrap_deg(sp - psi)
    dt = np.diff(t, prepend=t[0])
    iae = float(np.sum(np.abs(err) * dt))
    t_last = max([c for c in change_times if c <= t[-1]] or [t[0]])
    raw = _figures(t, psi, sp, t_last, float(t[-1]), band_deg, tail_s)
    judged = _figures(t[valid], low[valid], sp[valid], t_last, float(t[-1]), band_deg, tail_s) if valid.any() else {}
    out = {"iae_deg_s": iae}
    for key in JUDGED_METRICS:
        out[key] = judged.get(key)
    tail = valid & (t >= t[-1] - tail_s)
    wave = wrap_deg(psi - low)[tail]
    out["wave_yaw_std_deg"] = float(np.std(wave)) if len(wave) else None
    out["wave_yaw_pp_deg"] = float(np.max(wave) - np.min(wave)) if len(wave) else None
    for key in JUDGED_METRICS:
        out[RAW_METRICS[key]] = raw[key]
    reasons = {}
    reason = steady_state_reason(float(t[-1]) - t_last, tail_s)
    if reason:
        reasons = dict.fromkeys(STEADY_STATE_METRICS, reason)
        for key in STEADY_STATE_METRICS + ("wave_yaw_std_deg", "wave_yaw_pp_deg"):
            out[key] = float("nan")
        for key in STEADY_STATE_METRICS:
            out[RAW_METRICS[key]] = float("nan")
    if not (valid & (t >= t_last)).any():
        why = "no sample after the set-point change is far enough from the record's ends for the wave filter"
        reasons = {key: reasons.get(key, why) for key in JUDGED_METRICS}
    elif not tail.any() and not reason:
        why = "no sample of the steady-state window is far enough from the record's end for the wave filter"
        reasons.update(dict.fromkeys(STEADY_STATE_METRICS, why))
    if reasons:
        out["not_judged"] = reasons
    return out


def _figures(t, psi, sp, t_last: float, t_end: float, band_deg: float, tail_s: float) -> dict:
    """Settling, overshoot, steady error and oscillation of the heading samples ``psi`` (deg) at
    ``t`` (s) against ``sp`` (deg) after the change at ``t_last``, the steady state over
    ``[t_end - tail_s, t_end]``; NaN/None where no sample is left."""
    err = wrap_deg(sp - psi)
    after = t >= t_last
    outside = np.nonzero(after & (np.abs(err) > band_deg))[0]
    if not np.any(after):
        settling = None
    elif len(outside) == 0:
        settling = 0.0
    elif outside[-1] == len(t) - 1:
        settling = None
    else:
        settling = float(t[outside[-1] + 1] - t_last)
    # overshoot: how far the heading went past the set point it ends at, on the unwrapped
    # heading: the error to the copy of the last set point nearest the final heading, with the
    # sign it has at the change (a turn the long way round, or a step of about 180 deg taken
    # either way, approaches from that side and has no overshoot until it passes the set point)
    overshoot = 0.0
    if np.any(after):
        psi_u = unwrap_deg(psi[after])
        target = psi_u[-1] + float(wrap_deg(sp[after][-1] - psi_u[-1]))
        e_u = target - psi_u
        sign = np.sign(e_u[0]) if e_u[0] != 0 else 1.0
        overshoot = float(max(0.0, np.max(-sign * e_u)))
    tail = t >= t_end - tail_s
    has_tail = bool(np.any(tail))
    e_tail = err[tail]
    if has_tail and np.ptp(e_tail) > 180.0:  # the error crosses +-180 deg in the window: unwrapped
        e_tail = unwrap_deg(e_tail)
    return {
        "settling_time_s": settling,
        "overshoot_deg": overshoot,
        "steady_error_deg": float(wrap_deg(np.mean(e_tail))) if has_tail else float("nan"),
        "oscillation_pp_deg": float(np.max(e_tail) - np.min(e_tail)) if has_tail else float("nan"),
    }


#: the heading criteria's metrics, judged on the low-passed heading
JUDGED_METRICS = ("settling_time_s", "overshoot_deg", "steady_error_deg", "oscillation_pp_deg")
#: the same figures of the raw heading, reported beside them
RAW_METRICS = {
    "settling_time_s": "settling_time_raw_s",
    "overshoot_deg": "overshoot_raw_deg",
    "steady_error_deg": "steady_error_raw_deg",
    "oscillation_pp_deg": "oscillation_pp_raw_deg",
}
#: the figures a heading metrics entry adds to the judged ones (``runs.csv`` columns at the end)
EXTRA_METRICS = ("wave_yaw_std_deg", "wave_yaw_pp_deg") + tuple(RAW_METRICS.values())


#: the metrics measured over the steady-state window (the last ``TAIL_S`` of a run or step)
STEADY_STATE_METRICS = ("steady_error_deg", "oscillation_pp_deg")


def steady_state_reason(after_change_s: float, tail_s: float = TAIL_S) -> str | None:
    """Why the steady state cannot be measured (None: it can): the run ends ``after_change_s``
    (s) after the last set-point change, less than the ``tail_s`` (s) steady-state window, which
    would then hold the transient."""
    if after_change_s >= tail_s - 1e-9:
        return None
    return (
        f"only {after_change_s:.1f} s after the last set-point change, shorter than the {tail_s:g} s "
        "steady-state window"
    )


def step_windows(change_times, t_end: float, preview_s: float = 0.0) -> list[tuple[float, float, float]]:
    """``(start, change, end)`` (s) of each set-point step: the window of step ``i`` runs
    from ``preview_s`` before its change to ``preview_s`` before the next change (the first
    from the start, the last to ``t_end``).  The windows depend only on the schedule and the
    study's preview, never on the controller judged."""
    ch = sorted(float(c) for c in (change_times or (0.0,)) if c <= t_end)
    ch = ch or [0.0]
    out = []
    for i, c in enumerate(ch):
        start = ch[0] if i == 0 else max(ch[i - 1], c - preview_s)
        end = t_end if i + 1 == len(ch) else max(c, ch[i + 1] - preview_s)
        out.append((start, c, end))
    return out


def step_metrics(
    t, psi_deg, setpoint_deg, change_times=(0.0,), preview_s: float = 0.0, wave_filter: WaveFilter | None = None
) -> list[dict]:
    """:func:`heading_metrics` of every set-point step over its :func:`step_windows` window
    (settling and overshoot from the change, steady error and oscillation over the last
    ``TAIL_S`` of the window); each dict also holds ``start_s``, ``change_s``, ``end_s``.  The
    heading is low-passed once over the whole record (a step's window has no filter edge of its
    own: only the record's two ends do)."""
    t = np.asarray(t, float)
    psi, sp = np.asarray(psi_deg, float), np.asarray(setpoint_deg, float)
    low, valid = _low_pass(t, psi, wave_filter)
    out = []
    windows = step_windows(change_times, float(t[-1]), preview_s)
    for k, (start, change, end) in enumerate(windows):
        last = k + 1 == len(windows)
        # the same 1e-9 s tolerance as Setpoint.at: a sample at a change time belongs to the new step
        seg = (t >= start - 1e-9) & ((t <= end + 1e-9) if last else (t < end - 1e-9))
        if not np.any(seg):
            continue
        m = _window_metrics(t[seg], psi[seg], low[seg], valid[seg], sp[seg], (change,), SETTLE_BAND_DEG, TAIL_S)
        out.append({"start_s": start, "change_s": change, "end_s": end, **m})
    return out


def lost_control(
    t,
    psi_deg,
    setpoint_deg,
    change_times=(0.0,),
    error_deg: float = 20.0,
    duration_s: float = 60.0,
    grace_s: float = 120.0,
) -> bool:
    """True when the heading error exceeds ``error_deg`` without a break for more than
    ``duration_s``, counting only times at least ``grace_s`` after the most recent set-point
    change (a large error while a fresh turn is under way is not a loss of control).

    Parameters
    ----------
    t : array (s)
    psi_deg, setpoint_deg : arrays (deg)
        Controlled heading and its set point.
    change_times : sequence of float (s)
        Set-point change times (the first is the start).
    """
    t = np.asarray(t, float)
    err = np.abs(wrap_deg(np.asarray(setpoint_deg) - np.asarray(psi_deg)))
    ch = np.sort(np.asarray(list(change_times) or [0.0], float))
    last = ch[np.clip(np.searchsorted(ch, t + 1e-9, side="right") - 1, 0, None)]
    bad = (err > error_deg) & (t >= last + grace_s)
    if not np.any(bad):
        return False
    # longest run of consecutive bad samples, in seconds
    edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
    starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1
    return bool(np.max(t[ends] - t[starts]) > duration_s)


def judge(entry: dict, criteria, lost: bool = False) -> dict:
    """Pass/fail of one controller's metrics against the criteria: every set-point step
    (``steps``, :func:`step_metrics`) must meet each heading criterion.

    Parameters
    ----------
    entry : dict
        A ``metrics.json`` controller entry (:func:`result_metrics`); the controlled body's
        heading metrics (``entry["target"]``) are judged.
    criteria : Criteria
        ``[criteria]`` of the study or sweep.
    lost : bool
        The :func:`lost_control` flag of the run.

    Returns
    -------
    dict
        ``{criterion: bool, ..., "lost_control": bool, "pass": bool}``; ``pass`` is every
        criterion met and control not lost.  A missing metric (never settled, diverged) fails.
        A criterion whose metric could not be measured (a steady state on a run shorter than
        its window: ``not_judged`` of the heading metrics) is not met, and
        ``"not_judged": {criterion: reason}`` says so (present only then): a run is never
        passed on a criterion that was not judged.
    """
    h = entry.get(entry.get("target") or "float") or {}
    steps = h.get("steps") or [h]

    def ok(v, limit, absolute=False):
        return v is not None and np.isfinite(v) and (abs(v) if absolute else v) <= limit

    def every(key, limit, absolute=False):
        return all(ok(m.get(key), limit, absolute) for m in steps)

    s = entry.get("solver") or {}
    solves, fails = s.get("solves") or 0, s.get("failures") or 0
    frac = max(fails / solves if solves else 0.0, entry.get("sensor_fault_fraction") or 0.0)
    limits = {  # heading criterion: (limit, judged on the absolute value)
        "settling_time_s": (criteria.settling_time_s, False),
        "overshoot_deg": (criteria.overshoot_deg, False),
        "steady_error_deg": (criteria.steady_error_deg, True),
        "oscillation_pp_deg": (criteria.oscillation_pp_deg, False),
    }
    out = {k: every(k, *v) for k, v in limits.items()}
    out["max_failure_fraction"] = (
        bool(frac <= criteria.max_failure_fraction)
        and not entry.get("diverged", False)
        and not entry.get("controller_error", False)
    )
    rudder = entry.get("rudder") or {}
    for key in criteria.ACTIVITY_NAMES:  # rudder activity: the run's figure against its bound
        out[key] = ok(rudder.get(ACTIVITY_METRICS[key]), getattr(criteria, key))
    out = {k: bool(v) for k, v in out.items()}
    out["lost_control"] = bool(lost)
    out["pass"] = all(out[k] for k in criteria.NAMES + criteria.ACTIVITY_NAMES) and not lost
    # a steady-state criterion no measured step fails, but some step could not measure
    unjudged = {
        k: why for k, why in _not_judged(steps).items() if all(ok(m.get(k), *limits[k]) for m in _measured(steps, k))
    }
    for key, why in (rudder.get("not_judged") or {}).items():  # rudder activity without a steady state
        unjudged.setdefault(key, why)
    if unjudged:
        out["not_judged"] = unjudged
    return out


def _not_judged(steps: list[dict]) -> dict[str, str]:
    """``{metric: reason}`` of the steady-state metrics some step could not measure (its first reason)."""
    found: dict[str, str] = {}
    for m in steps:
        for key, why in (m.get("not_judged") or {}).items():
            found.setdefault(key, why)
    return found


def _measured(steps: list[dict], key: str) -> list[dict]:
    """The steps whose ``key`` metric was measured."""
    return [m for m in steps if key not in (m.get("not_judged") or {})]


def result_lost_control(res, criteria) -> bool:
    """:func:`lost_control` of a SimResult's controlled heading (open loop: False)."""
    if res.target is None:
        return False
    c = res.columns
    col = "psi_float_deg" if res.target == "float" else "psi_glider_deg"
    return lost_control(
        c["t_s"],
        c[col],
        c["setpoint_deg"],
        res.change_times or (0.0,),
        criteria.lost_control_error_deg,
        criteria.lost_control_duration_s,
        criteria.lost_control_grace_s,
    )


#: the rudder-activity criteria (:attr:`~wdr_control.settings.Criteria.ACTIVITY_NAMES`) and the
#: :func:`rudder_metrics` figure each bounds (measured over the steady-state windows)
ACTIVITY_METRICS = {
    "rudder_travel_deg_per_min": "steady_travel_deg_per_min",
    "rate_limited_fraction": "steady_rate_limited_fraction",
}

#: a record interval counts as rate-limited when the rudder moved at least this share of the
#: actuator's rate limit (:func:`rudder_metrics`)
RATE_LIMITED_SHARE = 0.99


def rudder_metrics(t, rudder_deg, rate_limit_deg_s: float | None = None, steady=None) -> dict:
    """Rudder activity (the servo runs on a solar budget) from the recorded rudder angle.

    Parameters
    ----------
    t : array (s)
    rudder_deg : array (deg)
        The rudder angle (the actuator's output, not the command).
    rate_limit_deg_s : float, optional
        The actuator's rate limit (deg/s; the plant model's ``[rudder] max_rate_deg_s``); None:
        the rate-limited fractions are None.
    steady : list of (start, end), optional
        The steady-state windows (s) the ``steady_*`` figures are measured over (default: the
        whole record).  An empty list: they are None and ``not_judged`` says why.

    Returns
    -------
    dict
        ``max_abs_deg``, ``max_rate_deg_s`` (largest |rate| between records, deg/s),
        ``travel_deg`` (sum of |change|, deg), ``travel_deg_per_min`` (over the record's
        duration, deg/min), ``rate_limited_fraction`` (share of the record intervals in which
        |rate| >= :data:`RATE_LIMITED_SHARE` x the limit), and the last two over the steady-state
        windows: ``steady_travel_deg_per_min``, ``steady_rate_limited_fraction``.
    """
    t = np.asarray(t, float)
    r = np.asarray(rudder_deg, float)
    steps = np.abs(np.diff(r))
    dts = np.diff(t)
    rates = steps / dts if len(steps) else np.zeros(0)

    def activity(mask):
        span = float(np.sum(dts[mask]))
        per_min = 60.0 * float(np.sum(steps[mask])) / span if span > 0 else None
        limited = None
        if rate_limit_deg_s is not None and np.any(mask):
            limited = float(np.mean(rates[mask] >= RATE_LIMITED_SHARE * rate_limit_deg_s))
        return per_min, limited

    every = np.ones(len(steps), bool)
    per_min, limited = activity(every)
    if steady is None:
        in_steady = every
    else:  # a record interval belongs to a window when both its ends do
        in_steady = np.zeros(len(steps), bool)
        for lo, hi in steady:
            in_steady |= (t[:-1] >= lo - 1e-9) & (t[1:] <= hi + 1e-9)
    steady_per_min, steady_limited = activity(in_steady)
    out = {
        "max_abs_deg": float(np.max(np.abs(r))),
        "max_rate_deg_s": float(np.max(rates)) if len(steps) else 0.0,
        "travel_deg": float(np.sum(steps)),
        "travel_deg_per_min": per_min if per_min is not None else 0.0,
        "rate_limited_fraction": limited,
        "steady_travel_deg_per_min": steady_per_min,
        "steady_rate_limited_fraction": steady_limited,
    }
    if not np.any(in_steady):
        why = "no step lasts the steady-state window"
        out["not_judged"] = dict.fromkeys(ACTIVITY_METRICS, why)
    return out


def steady_windows(change_times, t_end: float, preview_s: float = 0.0, tail_s: float = TAIL_S) -> list:
    """``(start, end)`` (s) of every step's steady-state window: the last ``tail_s`` of its
    :func:`step_windows` window, for the steps that last that long after their change."""
    return [
        (end - tail_s, end)
        for _, change, end in step_windows(change_times, t_end, preview_s)
        if end - change >= tail_s - 1e-9
    ]


def result_metrics(res, study=None) -> dict:
    """metrics.json entry of one SimResult.

    Parameters
    ----------
    res : SimResult
    study : Study, optional
        The study it ran: its sea gives the heading criteria's wave filter
        (:func:`~wdr_control.wave_band.study_wave_filter`) and its plant model the rudder's rate
        limit.  None: the raw heading is judged and ``rudder.rate_limited_fraction`` is None.
    """
    c = res.columns
    closed = res.target is not None
    ch = res.change_times or (0.0,)
    wf = study_wave_filter(study) if study is not None else None
    out = {"target": res.target, "preview_s": res.preview_s}
    for body, col in (("float", "psi_float_deg"), ("glider", "psi_glider_deg")):
        out[body] = heading_metrics(c["t_s"], c[col], c["setpoint_deg"], ch, wave_filter=wf) if closed else None
        if closed and len(ch) > 1:
            out[body]["steps"] = step_metrics(
                c["t_s"], c[col], c["setpoint_deg"], ch, res.window_preview_s, wave_filter=wf
            )
    rate = np.degrees(study.plant_model.rudder_rate_max) if study is not None else None
    t_end = float(c["t_s"][-1]) if len(c["t_s"]) else 0.0
    steady = steady_windows(ch, t_end, res.window_preview_s) if closed else None
    out["rudder"] = rudder_metrics(c["t_s"], c["rudder_deg"], rate, steady)
    out["solver"] = res.solver
    out["wall_s"] = res.wall_s
    out["faults"] = res.faults
    out["sensor_faults"] = dict(getattr(res, "sensor_faults", {}) or {})
    out["sensor_fault_fraction"] = sensor_fault_fraction(res)
    out["slack_fraction"] = slack_fraction(c["tension_n"]) if "tension_n" in c else None
    out["min_tension_n"] = min_tension(c["tension_n"]) if "tension_n" in c else None
    out["warnings"] = run_warnings(res)
    out["failed"] = run_failed(res)
    if res.messages:
        out["messages"] = list(res.messages)
    out["wave_filter"] = wf.describe() if wf is not None else None
    return out


#: A run in which more than this fraction of the solves failed is reported as failed.
FAILED_SOLVE_FRACTION = 0.5


def sensor_fault_fraction(res) -> float:
    """The largest share of a run's samples in which one sensor channel was invalid (0: none)."""
    channels = getattr(res, "sensor_channel_faults", {}) or {}
    return max(channels.values(), default=0) / res.samples if res.samples else 0.0


def failed_sensors(res) -> list[str]:
    """The sensor channels invalid in more than the run's ``max_failure_fraction`` of its samples."""
    channels = getattr(res, "sensor_channel_faults", {}) or {}
    return failed_channels(channels, res.samples, getattr(res, "max_failure_fraction", 0.01))


#: An umbilical tension (N) at or below this counts as slack (:func:`slack_fraction`): a link
#: that can go slack may carry a vanishing rather than an exactly zero tension when it is.
SLACK_TENSION_N = 1e-6


def slack_fraction(tension_n) -> float:
    """Fraction of the recorded samples in which the umbilical is slack: tension (N) at most
    :data:`SLACK_TENSION_N`."""
    t = np.asarray(tension_n, float)
    return float(np.mean(t <= SLACK_TENSION_N)) if len(t) else 0.0


def min_tension(tension_n) -> float | None:
    """Smallest recorded umbilical tension (N; negative: the rigid umbilical in compression),
    None for an empty or all-NaN series."""
    t = np.asarray(tension_n, float)
    t = t[np.isfinite(t)]
    return float(np.min(t)) if len(t) else None


def run_warnings(res) -> list[str]:
    """Short warnings of a run: a slack umbilical (outside the model's taut-umbilical range),
    a sea the plant step does not resolve, non-finite commands, solver failures."""
    out = []
    if "tension_n" in res.columns:
        frac = slack_fraction(res.columns["tension_n"])
        if frac > 0:
            out.append(
                f"umbilical slack {100 * frac:.1f} % of the time (tension <= {SLACK_TENSION_N:g} N): outside the "
                "model's taut-umbilical range (docs/model.md)"
            )
    out.extend(getattr(res, "plant_warnings", []))
    if res.faults:
        out.append(f"{res.faults} of {res.samples} commands not finite (previous command held)")
    faults = getattr(res, "sensor_faults", {}) or {}
    if faults:
        reasons = ", ".join(f"{n} x {why}" for why, n in sorted(faults.items(), key=lambda kv: -kv[1]))
        out.append(f"sensor faults: {reasons} (last valid sample used)")
    channels = getattr(res, "sensor_channel_faults", {}) or {}
    for c in failed_sensors(res):
        out.append(
            f"sensor {describe_sensor(c)} invalid in {channels[c]} of {res.samples} samples, more than "
            f"max_failure_fraction = {res.max_failure_fraction:g}"
        )
    s = res.solver or {}
    if s.get("failures"):
        n = max(1, s.get("solves", 0))
        out.append(f"{s['failures']} of {n} solves failed ({100 * s['failures'] / n:.1f} %)")
    return out


def run_failed(res) -> bool:
    """A run that must not look like a success: any non-finite command, more than
    :data:`FAILED_SOLVE_FRACTION` of the solves failed, or a sensor invalid in more than the
    study's ``max_failure_fraction`` of the samples (:func:`failed_sensors`)."""
    s = res.solver or {}
    return bool(
        res.faults or s.get("failures", 0) > FAILED_SOLVE_FRACTION * max(1, s.get("solves", 0)) or failed_sensors(res)
    )


def float_lag_s(
    t, r_float, r_glider, change_time: float, before_s: float = 10.0, after_s: float = 40.0, max_shift_s: float = 20.0
) -> float:
    """Time (s) by which the float yaw rate lags the glider's after a rudder change: the shift
    s that maximises the Pearson correlation of r_G(t) and r_F(t + s) over
    [change - before_s, change + after_s]."""
    t = np.asarray(t, float)
    dt = float(np.median(np.diff(t)))
    win = (t >= change_time - before_s) & (t < change_time + after_s)
    i0, n = int(np.argmax(win)), int(win.sum())
    a = np.asarray(r_glider, float)[i0 : i0 + n]
    best_c, best_s = -np.inf, 0.0
    for s in range(0, int(round(max_shift_s / dt)) + 1):
        b = np.asarray(r_float, float)[i0 + s : i0 + s + n]
        if len(b) < n:
            break
        c = np.corrcoef(a, b)[0, 1]
        if c > best_c:
            best_c, best_s = c, s * dt
    return best_s
