"""Figures of the linear analysis (matplotlib, Agg).  Degrees and rad/s on the axes."""

from __future__ import annotations

import math
from pathlib import Path

import control
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..linear.loops import kp_locus_system  # noqa: E402


def _bode_data(sys, w):
    r = control.frequency_response(sys, w)
    c = r.complex.ravel()
    ph = np.unwrap(np.angle(c))
    ph -= 2 * math.pi * np.round(ph[0] / (2 * math.pi)) if abs(ph[0]) > math.pi else 0.0
    return 20 * np.log10(np.abs(c)), np.degrees(ph)


def bode_figure(A, path: Path, time_domain_lag_s: float | None = None) -> Path:
    """Bode plots of the three transfer functions and the equivalent delay; the float lag
    measured in the time domain on the nonlinear model is drawn when given."""
    lag = A.lag
    w = lag.omega
    fig, ax = plt.subplots(3, 1, figsize=(8, 10), sharex=True)
    for sys, lab in ((lag.G_glider, "rudder -> psi_G"), (lag.G_float, "rudder -> psi_F"), (lag.H, "psi_G -> psi_F")):
        m, p = _bode_data(sys, w)
        ax[0].semilogx(w, m, label=lab)
        ax[1].semilogx(w, p, label=lab)
    for k, style in (("pid_float", "C3"), ("pid_glider", "C2")):
        mg = A.margins[k]
        if math.isfinite(mg.wgc_rad_s):
            for a in ax[:2]:
                a.axvline(
                    mg.wgc_rad_s,
                    color=style,
                    ls=":",
                    lw=1.2,
                    label=f"{k} gain crossover {mg.wgc_rad_s:.2f} rad/s (PM {mg.pm_deg:.0f} deg)",
                )
    ax[0].set_ylabel("gain (dB, rad/rad)")
    ax[1].set_ylabel("phase (deg, unwrapped)")
    ax[0].set_title(
        f"Linearised WDR at trim: u = {A.trim.speed_mps:.2f} m/s, heading {math.degrees(A.trim.heading_rad):.0f} deg"
    )
    ax[2].semilogx(w, lag.delay_s, label="tau(w) = -phase(psi_F/psi_G)/w")
    ax[2].axhline(lag.delay0_s, color="k", ls="--", lw=1, label=f"low-frequency delay {lag.delay0_s:.2f} s")
    if time_domain_lag_s is not None:
        ax[2].axhline(
            time_domain_lag_s,
            color="C1",
            ls=":",
            lw=1.5,
            label=f"time-domain lag {time_domain_lag_s:.1f} s (nonlinear model, +-20 deg steering)",
        )
    ax[2].set_ylabel("equivalent delay (s)")
    ax[2].set_xlabel("frequency (rad/s)")
    ax[2].set_ylim(0, max(8.0, 1.2 * float(np.nanmax(lag.delay_s[w < 1]))))
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def loop_bode_figure(A, path: Path) -> Path:
    w = np.logspace(-3, math.log10(6.0), 800)
    fig, ax = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for i, (k, L) in enumerate(A.loops.items()):
        ww = w[w < math.pi / L.dt] if control.isdtime(L, strict=True) else w
        m, p = _bode_data(L, ww)
        mg = A.margins[k]
        lab = (
            f"{k}: PM {mg.pm_deg:.0f} deg, GM "
            + (f"{mg.gm_db:.1f} dB" if math.isfinite(mg.gm_db) else "inf")
            + ("" if mg.stable else " (unstable)")
        )
        ax[0].semilogx(ww, m, color=f"C{i}", label=lab)
        ax[1].semilogx(ww, p, color=f"C{i}", label=lab)
        if math.isfinite(mg.wgc_rad_s):
            ax[1].plot([mg.wgc_rad_s], [mg.pm_deg - 180], "o", color=f"C{i}")
        if math.isfinite(mg.wpc_rad_s):
            ax[0].plot([mg.wpc_rad_s], [-mg.gm_db], "s", color=f"C{i}")
    ax[0].axhline(0, color="k", lw=0.8)
    ax[1].axhline(-180, color="k", lw=0.8)
    ax[0].set_ylabel("|L| (dB)")
    ax[1].set_ylabel("phase of L (deg, unwrapped)")
    ax[1].set_xlabel("frequency (rad/s)")
    ax[0].set_ylim(-60, 60)
    ax[1].set_ylim(-540, 0)
    ax[0].set_title(
        f"Loops at the rudder, paper PID kp = {A.gains.kp:g}\no: gain crossover (PM), s: phase crossover (GM)",
        fontsize=10,
    )
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def rlocus_figure(A, path: Path) -> Path:
    fig, axs = plt.subplots(1, 2, figsize=(12, 5.5))
    gains = np.concatenate([np.logspace(-3, math.log10(30), 400)])
    for ax, tg in zip(axs, ("float", "glider")):
        G = kp_locus_system(A.lin, tg, A.gains)
        rl = control.root_locus_map(G, gains=gains)
        loci = np.asarray(rl.loci)
        for j in range(loci.shape[1]):
            ax.plot(
                loci[:, j].real, loci[:, j].imag, "-", color="C0", lw=1, label="kp from 0.001 to 30" if j == 0 else None
            )
        ol = G.poles()
        ax.plot(ol.real, ol.imag, "x", color="k", label="open loop (kp = 0)")
        cl = np.asarray(control.root_locus_map(G, gains=[A.gains.kp]).loci)[0]
        ax.plot(cl.real, cl.imag, "o", color="C3", ms=7, label=f"paper gain kp = {A.gains.kp:g}")
        lo, hi = A.critical[f"pid_{tg}"]
        if hi is not None:
            ch = np.asarray(control.root_locus_map(G, gains=[hi]).loci)[0]
            ax.plot(ch.real, ch.imag, "d", color="C1", ms=7, label=f"stability limit kp = {hi:.2f}")
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlim(-2.5, 0.6)
        ax.set_ylim(-2.0, 2.0)
        ax.set_xlabel("real part (1/s)")
        ax.set_ylabel("imaginary part (rad/s)")
        ax.set_title(f"PID on the {tg} heading: root locus over kp (ki, kd fixed)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
