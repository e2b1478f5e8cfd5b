"""Excitation advice (``wdr-control design-trial``): a rudder sequence within the limits that
makes the chosen parameters identifiable, with the standard errors the identification would
give predicted from the Fisher information.

The sequence: a lead-in at rudder 0 (the vehicle settles at its cruise), then a multi-level
pseudo-random binary sequence -- levels ``+-A`` and ``+-A/2`` of alternating sign (two
amplitudes separate linear from quadratic damping), each held for a whole multiple (1, 2 or 4)
of a minimum switching time drawn by a seeded generator.  Candidates with minimum switching
times :data:`SWITCH_CANDIDATES_S` (the yaw dynamics' time scales: seconds to tens of seconds)
are compared, and the one with the smallest largest relative standard error is kept.

The prediction: the wave-averaged model at its nominal parameters (the study's design model)
simulated with the sequence (the rudder through the actuator's rate limit) on the study's
sea and current, and the Gauss-Newton information ``J'J`` of exactly the residuals
``identify`` uses (the same multiple shooting, current and initial state unknown), with the
study's sensor noise (else the defaults of :data:`~.fit.DEFAULT_SIGMA`): a lower bound -- the
wave-frequency motion a real log carries is not in it.  SI/rad inside, degrees in the schedule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model import FULL_FROM_REDUCED
from ..settings.log_file import TrialLog
from ..settings.study import Study
from .fit import FitOptions, Problem, covariance
from .keys import FitParam
from .replay import initial_from_log
from .shooting import NR, ShootingData

SWITCH_CANDIDATES_S = (5.0, 10.0, 20.0, 40.0)
LEAD_IN_S = 30.0
#: the logged channels assumed for the prediction
DESIGN_CHANNELS = ("psi_float", "psi_glider", "r_float", "r_glider")


@dataclass
class TrialDesign:
    """A designed sequence ``schedule`` ([t_s, rudder rad] steps), its minimum switching time,
    and the predicted standard errors (SI) and relative standard errors of the parameters."""

    schedule: list[tuple[float, float]]
    switch_s: float
    amplitude: float
    params: list[FitParam]
    std_errors: np.ndarray
    relative: np.ndarray
    candidates: list[dict]


def sequence(duration_s: float, amplitude: float, switch_s: float, seed: int) -> list[tuple[float, float]]:
    """The multi-level PRBS of the module docstring: (time s, rudder rad) steps."""
    rng = np.random.default_rng(seed)
    out = [(0.0, 0.0)]
    t, sign = LEAD_IN_S, 1.0
    while t < duration_s - 1e-9:
        level = amplitude * (1.0 if rng.random() < 0.5 else 0.5)
        out.append((t, sign * level))
        t += switch_s * float(rng.choice([1, 2, 4]))
        sign = -sign
    return out


def rate_limited(schedule, t: np.ndarray, rate: float, dt: float) -> np.ndarray:
    """The actuator's angle at times ``t`` (every ``dt``): the command of ``schedule`` through
    the rate limit ``rate`` (rad/s)."""
    ts = np.array([s[0] for s in schedule])
    vs = np.array([s[1] for s in schedule])
    cmd = vs[np.clip(np.searchsorted(ts, t + 1e-9, side="right") - 1, 0, None)]
    out = np.empty_like(t)
    a = 0.0
    for i, c in enumerate(cmd):
        a += float(np.clip(c - a, -rate * dt, rate * dt)) if i else 0.0
        out[i] = a
    return out


def simulate(study: Study, params: list[FitParam], z, schedule, duration_s: float, opts: FitOptions | None = None,
             channels: tuple[str, ...] = DESIGN_CHANNELS):  # fmt: skip
    """The wave-averaged model with the parameters ``z`` (relative units, :mod:`.keys`) driven by
    ``schedule`` through the actuator's rate limit on the study's sea and current, from the
    study's initial state, on the shooting grid of ``opts``.  Returns (problem, data with the
    simulated channels as ``y``, the unknowns ``w`` of that exact solution)."""
    opts = opts or FitOptions()
    h = opts.step_s
    m = max(1, round(opts.interval_s / h))
    n_int = max(1, int(duration_s / h + 1e-9) // m)
    n = n_int * m
    t = np.arange(n) * h
    tr = np.arange(2 * n + 1) * (h / 2)
    rudder = rate_limited(schedule, tr, study.model.rudder_rate_max, h / 2)
    log = TrialLog("design", t, np.full(n, study.initial.heading_float_rad), rudder[::2][:n], {})
    dat = ShootingData("design", h, m, n_int, t, rudder, channels, np.zeros((n, len(channels))), log)
    prob = Problem(study.model, params, [dat], study, opts)
    f = prob.one(dat)
    w = np.zeros(prob.nw)
    w[: prob.nz] = z
    c = np.zeros(2) if study.current is None else study.current.speed_mps * np.array(
        [math.cos(study.current.direction_rad), math.sin(study.current.direction_rad)])  # fmt: skip
    oc = prob.offsets[0]
    w[oc : oc + 2] = c if np.any(c) else [1e-3, 0.0]
    x0, _ = initial_from_log(log, study)
    xr = x0[list(FULL_FROM_REDUCED)]
    ys = []
    for k in range(n_int):
        o = oc + 2 + NR * k
        w[o : o + NR] = xr
        xe, y = f(xr, w[: prob.nz], w[oc : oc + 2], dat.interval_rudder(k), prob.env)
        ys.append(np.array(y).T.reshape(m, len(channels)))
        xr = np.array(xe).ravel()
    dat.y = np.vstack(ys)
    return prob, dat, w


def predict(study: Study, params: list[FitParam], schedule, duration_s: float, opts: FitOptions | None = None):
    """Predicted (standard errors SI, relative standard errors) of ``params`` for a schedule:
    the covariance of the noise-free fit at the nominal model (residuals 0, ``s^2 = 1``)."""
    prob, _, w = simulate(study, params, np.zeros(len(params)), schedule, duration_s, opts)
    _, _, _, Jr, Jg = prob.evaluate(w)
    cov = covariance(prob, Jr, Jg, np.arange(prob.nz))
    se = np.sqrt(np.clip(np.diag(cov), 0, None)) * np.array([p.scale for p in params])
    rel = np.array([s / abs(p.nominal) if p.nominal else s / p.scale for s, p in zip(se, params)])
    return se, rel


def design(study: Study, params: list[FitParam], duration_s: float, amplitude: float | None = None, seed: int = 1,
           opts: FitOptions | None = None) -> TrialDesign:  # fmt: skip
    """The candidate sequence (one per minimum switching time) with the smallest largest
    relative standard error."""
    amp = amplitude if amplitude is not None else 2.0 / 3.0 * study.model.rudder_max
    best, cands = None, []
    for sw in SWITCH_CANDIDATES_S:
        sched = sequence(duration_s, amp, sw, seed)
        se, rel = predict(study, params, sched, duration_s, opts)
        cands.append(
            {"switch_s": sw, "max_relative_std_error": float(np.max(rel)), "relative_std_errors": rel.tolist()}
        )
        if best is None or np.max(rel) < np.max(best[2]):
            best = (sw, sched, rel, se)
    sw, sched, rel, se = best
    return TrialDesign(sched, sw, amp, params, se, rel, cands)
