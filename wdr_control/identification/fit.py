"""Fit model parameters to logged runs: multiple-shooting least squares on the wave-averaged
model, solved by a constrained Gauss-Newton method (``wdr-control identify``,
docs/identification.md).

Unknowns: the fitted parameters in relative units ``z`` (:mod:`.keys`), per log a constant
current (north, east; m/s) and the reduced state at the start of every shooting interval (the
first one is the log's initial state).  Residuals: every measured channel at every RK4 grid
point, predicted minus logged, divided by the channel's standard deviation; constraints: the
state at the end of each interval equals the next node.  Each iteration solves the KKT system
of the Gauss-Newton model ``[[J'J + mu D, A'], [A, 0]]`` (sparse) with a Levenberg damping
``mu`` adjusted on an exact-penalty merit function.

Weights: first the sensor noise (the study's ``[sensors]``, else :data:`DEFAULT_SIGMA`); the
fit is then repeated once with each channel's standard deviation raised to its RMS residual
(the averaged model does not describe the wave-frequency motion in a wave-resolved log: that
is model error, not sensor noise).  The covariance of the unknowns is the parameter block of
the inverse KKT matrix at the solution, scaled by the residual variance
``s^2 = r'r / (n_residuals - n_free)``; the standard errors, the correlation matrix and the
flags come from it:

* **not excited**: the parameter's own (conditional) relative standard error -- as if every
  other parameter were known -- exceeds :data:`NOT_EXCITED_REL`: the logs hardly depend on
  it.  It is held at its nominal value and the fit is repeated without it.
* **cannot separate**: a fitted parameter with ``|correlation| > CORR_LIMIT`` with another,
  or a relative standard error above :data:`REL_SE_LIMIT`: a warning names it.

Everything is SI and radians inside.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import ConfigError
from ..model import ENV_IX, FULL_FROM_REDUCED, IX, RIX, make_env
from ..model.params import ModelParams
from ..settings.log_file import TrialLog
from ..settings.study import Study
from .keys import FitParam
from .shooting import NR, ShootingData, interval_function, resample

#: standard deviations used when the study gives no sensor noise (rad, rad/s, m/s)
DEFAULT_SIGMA = {"heading": math.radians(0.5), "rate": math.radians(0.2), "speed": 0.02}
CORR_LIMIT = 0.95
REL_SE_LIMIT = 0.5
NOT_EXCITED_REL = 0.5
#: weak prior on the relative unknowns (standard deviation, relative units): keeps the KKT
#: matrix regular for a parameter the data do not determine; negligible otherwise
PRIOR_SD = 10.0


@dataclass
class FitOptions:
    """How to fit: RK4 step ``step_s``, shooting interval ``interval_s`` (s), iterations,
    whether the current is fitted (else the study's), threads for the interval evaluations."""

    step_s: float = 0.5
    interval_s: float = 10.0
    max_iter: int = 40
    tol: float = 1e-4
    cost_tol: float = 1e-7
    fit_current: bool = True
    threads: int = 1
    reweight: bool = True


@dataclass
class FitResult:
    """The fitted parameters (SI), their standard errors and correlations, the nuisances, the
    per-log predictions and the flags."""

    params: list[FitParam]
    fitted: list[bool]  # False: not excited, held at nominal
    values: np.ndarray
    std_errors: np.ndarray  # nan where not fitted
    conditional_se: np.ndarray  # each parameter's own standard error (others known)
    correlation: np.ndarray  # among the fitted ones (nan elsewhere)
    currents: list[tuple[float, float]]
    initial_states: list[np.ndarray]
    sigma: dict[str, float]
    residual_rms: dict[str, float]  # per channel, SI
    residual_variance: float
    iterations: int
    converged: bool
    data: list[ShootingData]
    predicted: list[np.ndarray]  # per log: the fitted model's channels on the grid (multiple shooting)
    warnings: list[str] = field(default_factory=list)

    def value(self, key: str) -> float:
        return float(self.values[[p.key for p in self.params].index(key)])

    def flags(self) -> dict[str, list[str]]:
        """``not_excited`` and ``cannot_separate`` key lists."""
        ne = [p.key for p, f in zip(self.params, self.fitted) if not f]
        bad = []
        idx = [i for i, f in enumerate(self.fitted) if f]
        for i in idx:
            p = self.params[i]
            rel = self.std_errors[i] / max(abs(self.values[i]), p.scale if p.nominal == 0 else 1e-300)
            corr = any(j != i and abs(self.correlation[i, j]) > CORR_LIMIT for j in idx)
            if corr or rel > REL_SE_LIMIT:
                bad.append(p.key)
        return {"not_excited": ne, "cannot_separate": bad}


def channel_sigma(channel: str, study: Study) -> float:
    """The sensor noise of a channel (SI) from the study's ``[sensors]``, else the default."""
    s = study.sensors
    if channel.startswith("psi"):
        v, d = (s.heading_std_rad if s else 0.0), DEFAULT_SIGMA["heading"]
    elif channel.startswith("r_"):
        v, d = (s.yaw_rate_std_rads if s else 0.0), DEFAULT_SIGMA["rate"]
    else:
        v, d = (s.gps_velocity_std_mps if s else 0.0), DEFAULT_SIGMA["speed"]
    return v if v > 0 else d


class Problem:
    """The least-squares problem of some logs: builds the residuals, constraints and their
    sparse Jacobians at a vector of unknowns ``w = [z, (c, X_0..X_{N-1}) per log]``."""

    def __init__(
        self, P: ModelParams, params: list[FitParam], data: list[ShootingData], study: Study, opts: FitOptions
    ):
        self.P, self.params, self.data, self.opts = P, params, data, opts
        self.nz = len(params)
        self.env = make_env(P, study.waves, None, study.wind)
        if study.current is not None:
            self.env[ENV_IX["current_on_glider"]] = 1.0 if study.current.acts_on == "both" else 0.0
        self._fns: dict = {}
        self.offsets = []  # per log: start of its block in w
        n = self.nz
        for dat in data:
            self.offsets.append(n)
            n += 2 + NR * dat.n_int
        self.nw = n
        self.sigma = {ch: channel_sigma(ch, study) for dat in data for ch in dat.channels}
        self.fixed_c = None if opts.fit_current else _study_current(study)
        self.mask = np.ones(self.nz, bool)  # parameters free to move
        # the model file's bounds in relative units (a fitted file must load)
        self.z_lo = np.array([-np.inf if p.bounds is None else (p.bounds[0] - p.nominal) / p.scale for p in params])
        self.z_hi = np.array([np.inf if p.bounds is None else (p.bounds[1] - p.nominal) / p.scale for p in params])

    def fn(self, dat: ShootingData, jac: bool = True):
        """The interval function of a log mapped over its intervals (with or without the
        Jacobian); :meth:`one` is the interval function alone, without the Jacobian."""
        key = (dat.channels, dat.m, dat.n_int)
        if key not in self._fns:
            f, f0 = interval_function(self.P, self.params, dat.channels, dat.m, dat.h)
            th = self.opts.threads
            self._fns[key] = tuple(g.map(dat.n_int, "thread", th) if th > 1 else g.map(dat.n_int) for g in (f0, f))
            self._fns[key + ("one",)] = f0
        return self._fns[key][int(jac)]

    def one(self, dat: ShootingData):
        self.fn(dat)
        return self._fns[(dat.channels, dat.m, dat.n_int, "one")]

    def split(self, w: np.ndarray, j: int) -> tuple[np.ndarray, np.ndarray]:
        o, dat = self.offsets[j], self.data[j]
        return w[o : o + 2], w[o + 2 : o + 2 + NR * dat.n_int].reshape(dat.n_int, NR)

    def evaluate(self, w: np.ndarray, jac: bool = True):
        """Residuals r, constraints g and (with ``jac``) their sparse Jacobians; also the
        predicted channels of each log."""
        z = w[: self.nz]
        r_parts, g_parts, preds = [], [], []
        Jr_rows, Jg_rows = [], []
        r_off = g_off = 0
        for j, dat in enumerate(self.data):
            c, X = self.split(w, j)
            if self.fixed_c is not None:
                c = self.fixed_c
            D = np.column_stack([dat.interval_rudder(k) for k in range(dat.n_int)])
            if jac:
                xe, y, J = (np.array(v) for v in self.fn(dat, True)(X.T, z, c, D, self.env))
            else:
                xe, y = (np.array(v) for v in self.fn(dat, False)(X.T, z, c, D, self.env))
            nch, m = len(dat.channels), dat.m
            ypred = y.T.reshape(dat.n_int * m, nch)  # time-major per interval
            preds.append(ypred)
            sig = np.array([self.sigma[ch] for ch in dat.channels])
            r_parts.append(((ypred - dat.y) / sig).ravel())
            gk = (X[1:] - xe.T[:-1]).ravel()
            g_parts.append(gk)
            if jac:
                ny = nch * m
                ncol = NR + self.nz + 2
                J = _blocks(J, NR + ny, ncol, dat.n_int)
                o = self.offsets[j]
                wsig = np.tile(1.0 / sig, m)
                for k in range(dat.n_int):
                    Jk = J[k]
                    Jx, Jy = Jk[:NR], Jk[NR:] * wsig[:, None]
                    cols = np.r_[o + 2 + NR * k + np.arange(NR), np.arange(self.nz), o + np.arange(2)]
                    Jr_rows.append(_coo(Jy, r_off + k * ny, cols, self))
                    if k < dat.n_int - 1:
                        Jg_rows.append(_coo(-Jx, g_off + NR * k, cols, self))
                        Jg_rows.append(_coo(np.eye(NR), g_off + NR * k, o + 2 + NR * (k + 1) + np.arange(NR), None))
                r_off += ny * dat.n_int
                g_off += NR * (dat.n_int - 1)
        prior = w[: self.nz] / PRIOR_SD
        r = np.concatenate(r_parts + [prior])
        g = np.concatenate(g_parts) if g_parts else np.zeros(0)
        if not jac:
            return r, g, preds
        Jr = _stack(Jr_rows, r_off, self.nw)
        Jr = sp.vstack([Jr, sp.hstack([sp.identity(self.nz) / PRIOR_SD, sp.csr_matrix((self.nz, self.nw - self.nz))])])
        Jg = _stack(Jg_rows, g_off, self.nw)
        return r, g, preds, Jr.tocsc(), Jg.tocsc()

    def frozen_columns(self) -> np.ndarray:
        """Indices of unknowns held fixed: parameters not free, a current not fitted."""
        out = [i for i in range(self.nz) if not self.mask[i]]
        if self.fixed_c is not None:
            for o in self.offsets:
                out += [o, o + 1]
        return np.array(out, int)


def _blocks(J: np.ndarray, nrow: int, ncol: int, n: int) -> list[np.ndarray]:
    """The mapped Jacobian (nrow x ncol*n, the intervals side by side) as n blocks."""
    return [J[:, k * ncol : (k + 1) * ncol] for k in range(n)]


def _coo(block: np.ndarray, row0: int, cols: np.ndarray, prob) -> tuple:
    rr, cc = np.nonzero(np.ones_like(block, bool))
    return (block[rr, cc], row0 + rr, np.asarray(cols)[cc])


def _stack(parts, nrows: int, ncols: int) -> sp.csr_matrix:
    if not parts:
        return sp.csr_matrix((nrows, ncols))
    v = np.concatenate([p[0] for p in parts])
    i = np.concatenate([p[1] for p in parts])
    j = np.concatenate([p[2] for p in parts])
    return sp.coo_matrix((v, (i, j)), shape=(nrows, ncols)).tocsr()


def _study_current(study: Study) -> np.ndarray:
    if study.current is None:
        return np.zeros(2)
    return study.current.speed_mps * np.array(
        [math.cos(study.current.direction_rad), math.sin(study.current.direction_rad)]
    )


def initial_guess(prob: Problem, study: Study) -> np.ndarray:
    """``z = 0``, the study's current (or a small one), and the nodes from a nominal simulation
    interval by interval, its headings, yaw rates and speed reset to the logged ones."""
    from .replay import initial_from_log

    w = np.zeros(prob.nw)
    c0 = _study_current(study)
    for j, dat in enumerate(prob.data):
        o = prob.offsets[j]
        w[o : o + 2] = c0 if np.any(c0) else np.array([0.01, 0.0])
        x0_full, _ = initial_from_log(dat.log, study)
        xr = x0_full[list(FULL_FROM_REDUCED)]
        f = prob.one(dat)
        for k in range(dat.n_int):
            xr = _reset_from_log(xr, dat, k)
            w[o + 2 + NR * k : o + 2 + NR * (k + 1)] = xr
            xe, _ = f(xr, np.zeros(prob.nz), w[o : o + 2], dat.interval_rudder(k), prob.env)
            xr = np.array(xe).ravel()
            if not np.all(np.isfinite(xr)):
                raise ConfigError(dat.path, None, "the nominal model diverges on this log's rudder (initial guess)")
    return w


def _reset_from_log(xr: np.ndarray, dat: ShootingData, k: int) -> np.ndarray:
    xr = xr.copy()
    i = k * dat.m
    y = dict(zip(dat.channels, dat.y[i]))
    for ch, st in (("psi_float", "psi_F"), ("psi_glider", "psi_G"), ("r_float", "r_F"), ("r_glider", "r_G")):
        if ch in y:
            xr[RIX[st]] = y[ch]
    if "psi_glider" not in y:
        xr[RIX["psi_G"]] = xr[RIX["psi_F"]] if k == 0 else xr[RIX["psi_G"]]
    return xr


def gauss_newton(prob: Problem, w: np.ndarray, progress: Callable[[str], None] | None = None, loose: bool = False):
    """Constrained Gauss-Newton with Levenberg damping on the merit ``0.5 |r|^2 + nu |g|_1``.
    ``loose``: stop at 100 x the tolerances (a first pass that only sets the weights).
    Returns (w, iterations, converged, last evaluation)."""
    tol, cost_tol = (
        (prob.opts.tol, prob.opts.cost_tol) if not loose else (100 * prob.opts.tol, 100 * prob.opts.cost_tol)
    )
    frozen = prob.frozen_columns()
    mu, nu = 1e-6, 1.0
    ev = prob.evaluate(w)
    it, converged = 0, False
    for it in range(1, prob.opts.max_iter + 1):
        r, g, _, Jr, Jg = ev
        H = (Jr.T @ Jr).tocsc()
        grad = Jr.T @ r
        dw, lam = _kkt_step(H, grad, Jg, g, mu, frozen)
        nu = max(nu, 2.0 * float(np.max(np.abs(lam))) if lam.size else 0.0)
        merit0 = 0.5 * r @ r + nu * np.abs(g).sum()
        accepted = False
        for _ in range(12):
            w_try = w + dw
            w_try[: prob.nz] = np.clip(w_try[: prob.nz], prob.z_lo, prob.z_hi)
            r2, g2, _ = prob.evaluate(w_try, jac=False)
            merit = (
                0.5 * r2 @ r2 + nu * np.abs(g2).sum() if np.all(np.isfinite(r2)) and np.all(np.isfinite(g2)) else np.inf
            )
            if merit <= merit0 - 1e-4 * abs(merit0) * 1e-6 or merit <= merit0:
                accepted = True
                break
            mu = max(mu * 10.0, 1e-4)
            dw, lam = _kkt_step(H, grad, Jg, g, mu, frozen)
        if not accepted:
            break
        w = w_try
        mu = max(mu / 3.0, 1e-9)
        step = float(np.max(np.abs(dw[: prob.nz]))) if prob.nz else 0.0
        ev = prob.evaluate(w)
        if progress:
            progress(
                f"iteration {it}: cost {0.5 * ev[0] @ ev[0]:.6g}, "
                f"|g| {np.max(np.abs(ev[1]), initial=0):.2e}, |dz| {step:.2e}"
            )
        small_g = np.max(np.abs(ev[1]), initial=0) < 1e-8
        # converged: the parameters stopped moving, or the cost did (a relative change far
        # below what one standard error of a parameter makes, 0.5 in cost)
        if small_g and (step < tol or abs(merit0 - merit) <= cost_tol * max(1.0, merit0)):
            converged = True
            break
    return w, it, converged, ev


def _kkt_matrix(H, Jg, mu: float, frozen: np.ndarray):
    n = H.shape[0]
    d = np.full(n, mu) * np.maximum(H.diagonal(), 1e-12)
    Hm = H + sp.diags(d)
    if frozen.size:  # a frozen unknown: a row/column that pins its step to 0
        keep = np.ones(n)
        keep[frozen] = 0.0
        K = sp.diags(keep) @ Hm @ sp.diags(keep) + sp.diags(1.0 - keep)
        Jg = Jg @ sp.diags(keep)
    else:
        K = Hm
    return sp.bmat([[K, Jg.T], [Jg, None]], format="csc")


def _kkt_step(H, grad, Jg, g, mu: float, frozen: np.ndarray):
    n = H.shape[0]
    rhs_g = -grad.copy()
    if frozen.size:
        rhs_g[frozen] = 0.0
    KKT = _kkt_matrix(H, Jg, mu, frozen)
    sol = spla.spsolve(KKT, np.concatenate([rhs_g, -g]))
    return sol[:n], sol[n:]


def covariance(prob: Problem, Jr, Jg, cols: np.ndarray) -> np.ndarray:
    """The unscaled covariance of the unknowns ``cols``: their block of the inverse KKT matrix
    ``[[J'J, A'], [A, 0]]`` (nothing damped; frozen unknowns pinned)."""
    H = (Jr.T @ Jr).tocsc()
    KKT = _kkt_matrix(H, Jg, 0.0, prob.frozen_columns())
    E = np.zeros((KKT.shape[0], len(cols)))
    E[cols, np.arange(len(cols))] = 1.0
    lu = spla.splu(KKT)
    X = lu.solve(E)
    return X[cols]


def prepare(logs: list[TrialLog], opts: FitOptions) -> list[ShootingData]:
    return [resample(log, opts.step_s, opts.interval_s) for log in logs]


def identify(
    logs: list[TrialLog],
    study: Study,
    params: list[FitParam],
    opts: FitOptions | None = None,
    progress: Callable[[str], None] | None = None,
) -> FitResult:
    """Fit ``params`` of the study's design model (``study.model``) to the logs.

    Raises
    ------
    ConfigError
        A log shorter than one interval, or one the nominal model cannot follow.
    """
    opts = opts or FitOptions()
    data = prepare(logs, opts)
    prob = Problem(study.model, params, data, study, opts)
    w = initial_guess(prob, study)
    say = progress or (lambda s: None)
    warnings: list[str] = []
    w, it_total, converged, ev = gauss_newton(prob, w, say, loose=opts.reweight)
    if opts.reweight:  # each channel's sigma at least its RMS residual, then fit again
        for ch, rms in _channel_rms(prob, ev[2]).items():
            prob.sigma[ch] = max(prob.sigma[ch], rms)
        w, it, converged, ev = gauss_newton(prob, w, say)
        it_total += it
    # excitation screen: a parameter whose own relative standard error is large is held
    r, g, preds, Jr, Jg = ev
    cov = covariance(prob, Jr, Jg, np.arange(prob.nz)) * _variance(prob, r)
    cond = _conditional_se(cov, prob.mask)
    held = [i for i in range(prob.nz) if cond[i] > NOT_EXCITED_REL * _size(params[i], w[i])]
    if held:
        for i in held:
            prob.mask[i] = False
            w[i] = 0.0
            say(f"{params[i].key}: not excited by these logs; held at its nominal value")
        w, it, converged, ev = gauss_newton(prob, w, say)
        it_total += it
    r, g, preds, Jr, Jg = ev
    s2 = _variance(prob, r)
    cov = covariance(prob, Jr, Jg, np.arange(prob.nz)) * s2
    cond = _conditional_se(cov, prob.mask)
    z = w[: prob.nz]
    values = np.array([p.value(z[i]) for i, p in enumerate(params)])
    se = np.where(prob.mask, np.sqrt(np.clip(np.diag(cov), 0, None)) * [p.scale for p in params], np.nan)
    corr = np.full((prob.nz, prob.nz), np.nan)
    idx = np.flatnonzero(prob.mask)
    if idx.size:
        sub = cov[np.ix_(idx, idx)]
        dd = np.sqrt(np.clip(np.diag(sub), 1e-300, None))
        corr[np.ix_(idx, idx)] = sub / np.outer(dd, dd)
    if not converged:
        warnings.append(f"the Gauss-Newton iteration did not converge in {opts.max_iter} iterations")
    currents = [
        tuple(float(v) for v in (prob.fixed_c if prob.fixed_c is not None else prob.split(w, j)[0]))
        for j in range(len(data))
    ]
    res = FitResult(
        params=params,
        fitted=[bool(v) for v in prob.mask],
        values=values,
        std_errors=se,
        conditional_se=cond * np.array([p.scale for p in params]),
        correlation=corr,
        currents=currents,
        initial_states=[_full_state(prob.split(w, j)[1][0]) for j in range(len(data))],
        sigma=dict(prob.sigma),
        residual_rms=_channel_rms(prob, preds),
        residual_variance=float(s2),
        iterations=it_total,
        converged=converged,
        data=data,
        predicted=preds,
        warnings=warnings,
    )
    fl = res.flags()
    if fl["not_excited"]:
        res.warnings.append("not excited by these logs (held at the nominal value): " + ", ".join(fl["not_excited"]))
    if fl["cannot_separate"]:
        res.warnings.append(
            "the logs cannot separate (|correlation| > "
            f"{CORR_LIMIT:g} or relative standard error > {REL_SE_LIMIT:.0%}): " + ", ".join(fl["cannot_separate"])
        )
    return res


def _size(p: FitParam, z: float) -> float:
    """The magnitude (relative units) against which a standard error is judged."""
    return abs(p.value(z)) / p.scale if p.nominal != 0 else 1.0


def _variance(prob: Problem, r: np.ndarray) -> float:
    n_res = r.size - prob.nz
    n_free = prob.nw - prob.frozen_columns().size - sum(NR * (d.n_int - 1) for d in prob.data)
    rr = r[:n_res]
    return float(rr @ rr / max(1, n_res - n_free))


def _conditional_se(cov: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Each free parameter's standard error if the other parameters were known:
    ``1 / sqrt(F_ii)`` of the information ``F = cov^-1`` of the free ones (relative units)."""
    out = np.full(len(mask), np.nan)
    idx = np.flatnonzero(mask)
    if idx.size:
        F = np.linalg.pinv(cov[np.ix_(idx, idx)])
        out[idx] = 1.0 / np.sqrt(np.clip(np.diag(F), 1e-300, None))
    return out


def _channel_rms(prob: Problem, preds: list[np.ndarray]) -> dict[str, float]:
    acc: dict[str, list] = {}
    for dat, yp in zip(prob.data, preds):
        for i, ch in enumerate(dat.channels):
            acc.setdefault(ch, []).append(yp[:, i] - dat.y[:, i])
    return {ch: float(np.sqrt(np.mean(np.concatenate(v) ** 2))) for ch, v in acc.items()}


def _full_state(xr: np.ndarray) -> np.ndarray:
    x = np.zeros(12)
    x[list(FULL_FROM_REDUCED)] = xr
    return x


__all__ = ["FitOptions", "FitResult", "identify", "IX"]
