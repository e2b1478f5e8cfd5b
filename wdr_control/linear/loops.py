"""Loop analysis of a heading controller closed on the float or on the glider heading.

The paper's PID (Sec. 5): rudder = kp e + ki int(e) dt - kd r, e = psi_set - psi (wrapped),
r the measured yaw rate of the controlled body; kp = 3 rad/rad, ki = 1e-4 1/s,
kd = 0.5 rad/(rad/s) (the paper's degree gains are the same numbers in SI), sampled every
0.5 s.  Linear analysis: rudder saturation and rate limit are ignored; the zero-order hold
of the sampled controller is modelled as a delay of half a sample (Pade approximation,
``sample_delay=True``).  The loop transfer function is broken at the rudder:
L(s) = [(kp + ki/s) G_psi(s) + kd G_r(s)] e^{-sT/2}, where G_r = s G_psi (psi' = r), with
negative feedback, closed loop 1 + L = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np

from .linearize import yaw_subsystem


@dataclass(frozen=True)
class PIDGains:
    """PID gains in SI (rad, s): kp rad/rad, ki 1/s (rad rudder per rad s), kd s, and the
    sample period (s).  The paper's values live in ``controllers/pid_paper.toml`` only."""

    kp: float
    ki: float
    kd: float
    period_s: float


_OUT = {"float": ("psi_float", "r_float"), "glider": ("psi_glider", "r_glider")}


def _plant(lin: control.StateSpace, target: str) -> control.StateSpace:
    if target not in _OUT:
        raise ValueError(f"target must be 'float' or 'glider', got {target!r}")
    labels = list(lin.output_labels)
    rows = [labels.index(o) for o in _OUT[target]]
    return yaw_subsystem(lin[rows, 0])  # rudder -> [psi, r]


def _pid_ss(kp: float, ki: float, kd: float) -> control.StateSpace:
    """[psi, r] -> rudder: kp psi + ki int(psi) + kd r (the sign of the loop is handled by
    the negative-feedback convention of L)."""
    return control.ss([[0.0]], [[1.0, 0.0]], [[ki]], [[kp, kd]])


def delay_approx(period_s: float, order: int = 2) -> control.StateSpace:
    """Pade approximation of the half-sample delay of a zero-order hold (T/2)."""
    if period_s <= 0:
        return control.ss([], [], [], [[1.0]])
    return control.tf2ss(control.tf(*control.pade(period_s / 2, order)))


def pid_loop(
    lin: control.StateSpace, target: str, gains: PIDGains, sample_delay: bool = True, kp: float | None = None
) -> control.StateSpace:
    """Loop transfer function L (SISO state space, rad -> rad) of the PID on ``target``."""
    G = _plant(lin, target)
    kp = gains.kp if kp is None else kp
    C = _pid_ss(kp, gains.ki, gains.kd)
    L = control.series(G, C)
    if sample_delay:
        L = control.series(L, delay_approx(gains.period_s))
    return control.ss(L.A, L.B, L.C, L.D, name=f"L_pid_{target}")


def kp_locus_system(
    lin: control.StateSpace, target: str, gains: PIDGains, sample_delay: bool = True
) -> control.StateSpace:
    """G_eq whose root locus over kp gives the closed-loop poles of the PID (ki, kd kept):
    1 + kp G_eq = 0 with G_eq = D G_psi / (1 + D (ki/s G_psi + kd G_r)), D the delay."""
    G = _plant(lin, target)
    if sample_delay:
        G = control.series(delay_approx(gains.period_s), G)
    K_rest = _pid_ss(0.0, gains.ki, gains.kd)
    cl = control.feedback(G, K_rest, sign=-1)  # w -> [D psi, D r]
    return control.ss(cl[0, 0], name=f"Geq_{target}")


@dataclass(frozen=True)
class LoopMargins:
    """Stability margins of a loop transfer function (negative feedback)."""

    gm: float  # gain margin (factor); inf when the phase never crosses -180 deg
    pm_deg: float  # phase margin (deg)
    sm: float  # stability margin (min |1 + L|)
    wpc_rad_s: float  # phase crossover frequency (rad/s), nan if none
    wgc_rad_s: float  # gain crossover frequency (rad/s), nan if none
    stable: bool  # closed loop stable
    closed_loop_poles: np.ndarray = field(repr=False)
    gm_lower: float = 0.0  # lower gain margin (factor < 1) of a conditionally stable loop

    @property
    def gm_db(self) -> float:
        return (
            20 * math.log10(self.gm)
            if self.gm > 0 and math.isfinite(self.gm)
            else (math.inf if not math.isfinite(self.gm) else -math.inf)
        )

    def as_dict(self) -> dict:
        def num(v):
            return None if v is None or not math.isfinite(v) else float(v)

        return {
            "gm_db": num(self.gm_db),
            "pm_deg": num(self.pm_deg),
            "wgc_rad_s": num(self.wgc_rad_s),
            "wpc_rad_s": num(self.wpc_rad_s),
            "stability_margin": num(self.sm),
            "stable": bool(self.stable),
            "gm_lower_db": num(20 * math.log10(self.gm_lower)) if self.gm_lower > 0 else None,
        }


def closed_loop_poles(L) -> np.ndarray:
    """Poles of L / (1 + L) (continuous: rad/s; discrete: z-plane), sorted by real part."""
    p = control.feedback(control.ss(L), 1).poles()
    return p[np.lexsort((p.imag, -p.real))]


W_MIN = 1e-6  # rad/s


def _grid_margins(L, n: int = 6000):
    """Margins of a discrete loop from its frequency response on a dense log grid up to
    the Nyquist frequency (python-control's polynomial method is ill-conditioned for the
    19-state LQI loop and its FRD fallback is slow and noisy)."""
    w = np.logspace(-5, math.log10(math.pi / L.dt) - 1e-9, n)
    Lj = control.frequency_response(L, w).complex.ravel()
    mag, ph = np.abs(Lj), np.unwrap(np.angle(Lj))
    gms, wpcs, pms, wgcs = [], [], [], []
    k180 = (ph + math.pi) / (2 * math.pi)
    for i in np.nonzero(np.diff(np.floor(k180)))[0]:
        f = (np.round(k180[i + 1]) - k180[i]) / (k180[i + 1] - k180[i])
        wpcs.append(w[i] * (w[i + 1] / w[i]) ** f)
        gms.append(1 / (mag[i] * (mag[i + 1] / mag[i]) ** f))
    lm = np.log(mag)
    for i in np.nonzero(np.diff(np.sign(lm)))[0]:
        f = -lm[i] / (lm[i + 1] - lm[i])
        wgcs.append(w[i] * (w[i + 1] / w[i]) ** f)
        p = ph[i] + f * (ph[i + 1] - ph[i])
        pms.append(math.degrees((p + 2 * math.pi) % (2 * math.pi) - math.pi))  # PM = 180 + phase, wrapped
    return np.array(gms), np.array(pms), np.abs(1 + Lj), np.array(wpcs), np.array(wgcs)


def loop_margins(L: control.StateSpace) -> LoopMargins:
    """Stability margins of a loop broken at the rudder (negative feedback).

    Parameters
    ----------
    L : control.StateSpace
        SISO loop transfer function, continuous or discrete.

    Returns
    -------
    LoopMargins
        Gain margin (factor), phase margin (deg), crossovers (rad/s), stability of the
        closed loop and its poles.
    """
    if control.isdtime(L, strict=True):
        gms, pms, sms, wpcs, wgcs = _grid_margins(L)
    else:
        gms, pms, sms, wpcs, wgcs, _ = control.stability_margins(L, returnall=True, method="poly")
    pms, wgcs = np.atleast_1d(pms), np.atleast_1d(wgcs)
    j = int(np.argmin(np.abs(pms))) if len(pms) else -1
    pm, wgc = (pms[j], wgcs[j]) if j >= 0 else (math.inf, math.nan)
    sm = float(np.min(sms)) if len(np.atleast_1d(sms)) else math.nan
    poles = closed_loop_poles(L)
    if control.isdtime(L, strict=True):
        stable = bool(np.all(np.abs(poles) < 1 - 1e-9))
    else:
        stable = bool(np.all(poles.real < -1e-9))
    cross = [
        (float(g), float(w))
        for g, w in zip(np.atleast_1d(gms), np.atleast_1d(wpcs))
        if w is not None and math.isfinite(w) and w >= W_MIN and g is not None and g > 0
    ]
    if stable:
        # upper gain margin: the factor by which the gain may grow (crossings below W_MIN
        # or with |L| > 1 come from the integrators: a lower gain margin, reported apart)
        up = [c for c in cross if c[0] > 1]
        low = [c for c in cross if c[0] < 1]
        gm, wpc = min(up) if up else (math.inf, math.nan)
        gm_low = max(low)[0] if low else 0.0
    else:
        gm, wpc = min(cross, key=lambda c: abs(math.log(c[0]))) if cross else (math.inf, math.nan)
        gm_low = math.nan
    gm = float(gm) if gm is not None else math.inf
    return LoopMargins(gm, float(pm), float(sm), float(wpc), float(wgc), stable, poles, gm_low)


def critical_gain(
    lin: control.StateSpace, target: str, gains: PIDGains, sample_delay: bool = True, kp_max: float = 1000.0
) -> tuple[float | None, float | None]:
    """(kp_lo, kp_hi): the closed loop is stable for kp_lo < kp < kp_hi (ki, kd fixed);
    kp_lo None if stable down to 1e-4, kp_hi None if stable up to ``kp_max``; (None, None)
    if never stable.  Uses 1 + kp G_eq = 0, i.e. eig(A - kp B C) of G_eq."""
    G = kp_locus_system(lin, target, gains, sample_delay)
    A, B, C = np.asarray(G.A), np.asarray(G.B), np.asarray(G.C)
    d = float(np.asarray(G.D)[0, 0])

    def stable(kp):
        return bool(np.all(np.linalg.eigvals(A - kp / (1 + kp * d) * B @ C).real < -1e-9))

    ks = np.logspace(-4, math.log10(kp_max), 60)
    st = np.array([stable(k) for k in ks])
    if not st.any():
        return None, None
    i0 = int(np.argmax(st))
    lo = None if i0 == 0 else _bisect(stable, ks[i0 - 1], ks[i0])
    after = np.where(~st[i0:])[0]
    hi = None if len(after) == 0 else _bisect(stable, ks[i0 + after[0] - 1], ks[i0 + after[0]])
    return lo, hi


def _bisect(stable, a, b, n=40):
    sa = stable(a)
    for _ in range(n):
        m = math.sqrt(a * b)
        if stable(m) == sa:
            a = m
        else:
            b = m
    return math.sqrt(a * b)
