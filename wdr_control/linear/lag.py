"""Float-lag analysis: how far the float heading lags the glider heading (paper Sec. 5:
"about 5 s"), from the linearised model.

Transfer functions (rad/rad): G_G = rudder -> psi_G, G_F = rudder -> psi_F and the ratio
H = G_F / G_G ("psi_G -> psi_F").  Phase lag of psi_F behind psi_G: -arg H(j w), unwrapped;
equivalent delay tau(w) = -arg H(j w) / w (s).  The low-frequency delay is the limit
w -> 0, which equals the group delay at DC: tau_0 = d1/d0 - n1/n0 for
H = (n0 + n1 s + ...)/(d0 + d1 s + ...) when H(0) is finite and non-zero; otherwise (a
current acting on the float gives the heading a weathervane stiffness) tau at ``omega_low``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np

from .linearize import yaw_subsystem

DEFAULT_OMEGA = np.logspace(-3, 1, 400)  # rad/s
OMEGA_LOW = 1e-3  # rad/s


@dataclass(frozen=True)
class FloatLag:
    G_glider: control.TransferFunction  # rudder -> psi_G (rad/rad)
    G_float: control.TransferFunction  # rudder -> psi_F (rad/rad)
    H: control.TransferFunction  # psi_G -> psi_F (rad/rad)
    omega: np.ndarray = field(repr=False)  # rad/s
    phase_lag_rad: np.ndarray = field(repr=False)  # lag of psi_F behind psi_G (>0 = lags)
    delay_s: np.ndarray = field(repr=False)  # tau(omega)
    delay0_s: float  # low-frequency delay

    def phase_deg_at(self, omega: float) -> float:
        """Phase of psi_F relative to psi_G (deg, negative = lag) at ``omega`` (rad/s)."""
        return -math.degrees(float(np.interp(np.log(omega), np.log(self.omega), self.phase_lag_rad)))

    def delay_at(self, omega: float) -> float:
        return float(np.interp(np.log(omega), np.log(self.omega), self.delay_s))

    def as_dict(self) -> dict:
        return {
            "delay_s": self.delay0_s,
            "phase_deg_at_0p05_rad_s": self.phase_deg_at(0.05),
            "delay_s_at_0p05_rad_s": self.delay_at(0.05),
            "phase_deg_at_0p1_rad_s": self.phase_deg_at(0.1),
            "poles": pole_table(self.G_float),
            "zeros_H": pole_table(self.H, zeros=True),
        }


def _siso_tf(sys, output: str) -> control.TransferFunction:
    i = list(sys.output_labels).index(output)
    sub = yaw_subsystem(sys[i, 0])
    tf = control.ss2tf(sub)
    return _clean(tf)


def _clean(tf: control.TransferFunction, tol: float = 1e-10) -> control.TransferFunction:
    """Drop negligible leading coefficients and cancel common pole/zero pairs."""
    num = np.atleast_1d(np.squeeze(tf.num[0][0])).astype(float)
    den = np.atleast_1d(np.squeeze(tf.den[0][0])).astype(float)
    num[np.abs(num) < tol * np.max(np.abs(num))] = 0.0
    num = np.trim_zeros(num, "f")
    den[np.abs(den) < tol * 1e-2 * np.max(np.abs(den))] = 0.0
    z, p = list(np.roots(num)), list(np.roots(den))
    k = num[0] / den[0]
    zz = []
    for zi in z:
        j = int(np.argmin([abs(zi - pi) for pi in p])) if p else -1
        if j >= 0 and abs(z[0] * 0 + zi - p[j]) < 1e-6 * max(1.0, abs(zi)):
            p.pop(j)
        else:
            zz.append(zi)
    return control.tf(k * np.real(np.poly(zz)) if zz else [k], np.real(np.poly(p)))


def pole_table(tf, zeros: bool = False) -> list[dict]:
    """Poles (or zeros) with natural frequency (rad/s), damping ratio and time constant (s)."""
    vals = tf.zeros() if zeros else tf.poles()
    out = []
    for s in sorted(vals, key=lambda c: (abs(c), c.imag)):
        if s.imag < -1e-12:
            continue
        wn = abs(s)
        out.append(
            {
                "re": float(s.real),
                "im": float(s.imag),
                "wn_rad_s": float(wn),
                "damping": float(-s.real / wn) if wn > 1e-12 else None,
                "time_constant_s": float(-1 / s.real) if abs(s.real) > 1e-12 else None,
            }
        )
    return out


def dc_group_delay(tf: control.TransferFunction) -> float | None:
    """Limit of -arg H(jw)/w as w -> 0 (s), or None when H(0) is 0 or infinite."""
    num = np.atleast_1d(np.squeeze(tf.num[0][0]))[::-1]
    den = np.atleast_1d(np.squeeze(tf.den[0][0]))[::-1]
    tiny = 1e-12 * max(np.max(np.abs(num)), np.max(np.abs(den)))
    if abs(num[0]) < tiny or abs(den[0]) < tiny or len(num) < 1:
        return None
    n1 = num[1] if len(num) > 1 else 0.0
    d1 = den[1] if len(den) > 1 else 0.0
    return float(d1 / den[0] - n1 / num[0])


def float_lag(lin: control.StateSpace, omega: np.ndarray | None = None) -> FloatLag:
    """Float-lag analysis of a linearised model.

    Parameters
    ----------
    lin : control.StateSpace
        From :func:`~wdr_control.linear.linearize` (outputs ``psi_float``, ``psi_glider``).
    omega : array, optional
        Frequencies (rad/s) for the phase and delay curves.

    Returns
    -------
    FloatLag
        Transfer functions (rad/rad), phase lag (rad) and equivalent delay (s) over ``omega``,
        and the low-frequency delay ``delay0_s`` (s).
    """
    omega = DEFAULT_OMEGA if omega is None else np.asarray(omega, float)
    GG = _siso_tf(lin, "psi_glider")
    GF = _siso_tf(lin, "psi_float")
    H = _clean(control.tf(np.polymul(GF.num[0][0], GG.den[0][0]), np.polymul(GF.den[0][0], GG.num[0][0])))
    resp = control.frequency_response(H, omega)
    ph = np.unwrap(np.angle(resp.complex.ravel()))
    # anchor the unwrapped phase so that it starts within (-pi, pi] at the lowest frequency
    ph -= 2 * math.pi * np.round(ph[0] / (2 * math.pi))
    lag = -ph
    tau = lag / omega
    d0 = dc_group_delay(H)
    if d0 is None:
        d0 = float(-np.angle(control.frequency_response(H, [OMEGA_LOW]).complex.ravel()[0]) / OMEGA_LOW)
    return FloatLag(GG, GF, H, omega, lag, tau, d0)
