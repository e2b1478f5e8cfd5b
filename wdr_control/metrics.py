"""Closed-loop heading metrics (the metrics.json contract), computed from recorded time series (degrees).

- iae_deg_s: integral of |error| over the run (deg s)
- settling_time_s: time after the last set-point change from which |error| <= band (2 deg)
  to the end of the run, measured from that change (None if never)
- overshoot_deg: largest excursion beyond the last set point, in the direction of the
  last step (0 if none)
- steady_error_deg: mean error (set point - heading) over the last 100 s
- oscillation_pp_deg: max - min error over the last 100 s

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

SETTLE_BAND_DEG = 2.0
TAIL_S = 100.0


def wrap_deg(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def unwrap_deg(a):
    """A heading series (deg) without its 360-deg jumps (continuous, in degrees)."""
    return np.degrees(np.unwrap(np.radians(np.asarray(a, float))))


def heading_metrics(
    t, psi_deg, setpoint_deg, change_times=(0.0,), band_deg: float = SETTLE_BAND_DEG, tail_s: float = TAIL_S
) -> dict:
    t = np.asarray(t, float)
    err = wrap_deg(np.asarray(setpoint_deg) - np.asarray(psi_deg))
    dt = np.diff(t, prepend=t[0])
    iae = float(np.sum(np.abs(err) * dt))
    t_last = max([c for c in change_times if c <= t[-1]] or [t[0]])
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
        psi_u = unwrap_deg(np.asarray(psi_deg, float)[after])
        target = psi_u[-1] + float(wrap_deg(np.asarray(setpoint_deg, float)[after][-1] - psi_u[-1]))
        e_u = target - psi_u
        sign = np.sign(e_u[0]) if e_u[0] != 0 else 1.0
        overshoot = float(max(0.0, np.max(-sign * e_u)))
    tail = t >= t[-1] - tail_s
    out = {
        "iae_deg_s": iae,
        "settling_time_s": settling,
        "overshoot_deg": overshoot,
        "steady_error_deg": float(np.mean(err[tail])),
        "oscillation_pp_deg": float(np.max(err[tail]) - np.min(err[tail])),
    }
    reason = steady_state_reason(float(t[-1]) - t_last, tail_s)
    if reason:
        out["steady_error_deg"] = out["oscillation_pp_deg"] = float("nan")
        out["not_judged"] = dict.fromkeys(STEADY_STATE_METRICS, reason)
    return out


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


def step_metrics(t, psi_deg, setpoint_deg, change_times=(0.0,), preview_s: float = 0.0) -> list[dict]:
    """:func:`heading_metrics` of every set-point step over its :func:`step_windows` window
    (settling and overshoot from the change, steady error and oscillation over the last
    ``TAIL_S`` of the window); each dict also holds ``start_s``, ``change_s``, ``end_s``."""
    t = np.asarray(t, float)
    psi, sp = np.asarray(psi_deg, float), np.asarray(setpoint_deg, float)
    out = []
    windows = step_windows(change_times, float(t[-1]), preview_s)
    for k, (start, change, end) in enumerate(windows):
        last = k + 1 == len(windows)
        # the same 1e-9 s tolerance as Setpoint.at: a sample at a change time belongs to the new step
        seg = (t >= start - 1e-9) & ((t <= end + 1e-9) if last else (t < end - 1e-9))
        if not np.any(seg):
            continue
        m = heading_metrics(t[seg], psi[seg], sp[seg], (change,))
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
    out = {k: bool(v) for k, v in out.items()}
    out["lost_control"] = bool(lost)
    out["pass"] = all(out[k] for k in criteria.NAMES) and not lost
    # a steady-state criterion no measured step fails, but some step could not measure
    unjudged = {
        k: why for k, why in _not_judged(steps).items() if all(ok(m.get(k), *limits[k]) for m in _measured(steps, k))
    }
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


def rudder_metrics(t, rudder_deg) -> dict:
    r = np.asarray(rudder_deg, float)
    steps = np.diff(r)
    dts = np.diff(np.asarray(t, float))
    return {
        "max_abs_deg": float(np.max(np.abs(r))),
        "max_rate_deg_s": float(np.max(np.abs(steps) / dts)) if len(steps) else 0.0,
        "travel_deg": float(np.sum(np.abs(steps))),
    }


def result_metrics(res) -> dict:
    """metrics.json entry of one SimResult."""
    c = res.columns
    closed = res.target is not None
    ch = res.change_times or (0.0,)
    out = {"target": res.target, "preview_s": res.preview_s}
    for body, col in (("float", "psi_float_deg"), ("glider", "psi_glider_deg")):
        out[body] = heading_metrics(c["t_s"], c[col], c["setpoint_deg"], ch) if closed else None
        if closed and len(ch) > 1:
            out[body]["steps"] = step_metrics(c["t_s"], c[col], c["setpoint_deg"], ch, res.window_preview_s)
    out["rudder"] = rudder_metrics(c["t_s"], c["rudder_deg"])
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
