"""PNG plots of closed-loop runs (matplotlib, Agg backend).  Degrees and seconds on axes."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _colors(n):
    return [plt.cm.tab10(i % 10) for i in range(n)]


def plot_study(results, out: Path, title: str) -> list[Path]:
    """Headings (float and glider, every controller, with set point), rudder, yaw rates,
    umbilical pitch/roll, track; solve time and current estimate when logged."""
    out = Path(out)
    files = []
    cols = _colors(len(results))

    fig, ax = plt.subplots(figsize=(10, 5.5))
    sp_drawn = False
    for res, c in zip(results, cols):
        d = res.columns
        ax.plot(d["t_s"], d["psi_float_deg"], color=c, lw=1.4, label=f"{res.controller}: float")
        ax.plot(d["t_s"], d["psi_glider_deg"], color=c, lw=0.9, ls="--", label=f"{res.controller}: glider")
        if not sp_drawn and np.any(np.isfinite(d["setpoint_deg"])):
            ax.plot(d["t_s"], d["setpoint_deg"], color="k", lw=1.0, ls=":", label="set point")
            sp_drawn = True
    ax.set(xlabel="time (s)", ylabel="heading (deg, clockwise from north)", title=f"{title}: headings")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2, loc="best")
    files.append(save_figure(fig, out / "headings.png"))

    fig, axs = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for res, c in zip(results, cols):
        d = res.columns
        axs[0].plot(d["t_s"], d["rudder_deg"], color=c, lw=1.0, label=res.controller)
        axs[1].plot(d["t_s"], d["r_float_deg_s"], color=c, lw=1.2, label=f"{res.controller}: float")
        axs[1].plot(d["t_s"], d["r_glider_deg_s"], color=c, lw=0.8, ls="--", label=f"{res.controller}: glider")
    axs[0].set(ylabel="rudder angle (deg)", title=f"{title}: rudder and yaw rates")
    axs[1].set(xlabel="time (s)", ylabel="yaw rate (deg/s)")
    decorate(axs, ncol=2)
    files.append(save_figure(fig, out / "rudder_yaw_rates.png"))

    fig, axs = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for res, c in zip(results, cols):
        d = res.columns
        axs[0].plot(d["t_s"], d["theta_deg"], color=c, lw=0.8, label=res.controller)
        axs[1].plot(d["t_s"], d["phi_deg"], color=c, lw=0.8, label=res.controller)
    axs[0].set(ylabel="umbilical pitch θ (deg)", title=f"{title}: umbilical attitude")
    axs[1].set(xlabel="time (s)", ylabel="umbilical roll φ (deg)")
    decorate(axs)
    files.append(save_figure(fig, out / "umbilical.png"))

    fig, ax = plt.subplots(figsize=(7, 7))
    for res, c in zip(results, cols):
        d = res.columns
        ax.plot(d["east_m"], d["north_m"], color=c, lw=1.2, label=res.controller)
        ax.plot(d["east_m"][-1], d["north_m"][-1], "o", color=c, ms=4)
    ax.plot([0], [0], "k+", ms=10, label="start")
    ax.set(xlabel="east (m)", ylabel="north (m)", title=f"{title}: track of the WDR centre of gravity")
    ax.set_aspect("equal", adjustable="datalim")
    decorate(ax)
    files.append(save_figure(fig, out / "track.png"))

    solv = [(r, c) for r, c in zip(results, cols) if "solve_ms" in r.columns]
    if solv:
        fig, ax = plt.subplots(figsize=(10, 4))
        for res, c in solv:
            ax.plot(res.columns["t_s"], res.columns["solve_ms"], color=c, lw=0.8, label=res.controller)
        ax.set(xlabel="time (s)", ylabel="solve time per step (ms)", title=f"{title}: controller solve time")
        decorate(ax)
        files.append(save_figure(fig, out / "solve_time.png"))
    est = [(r, c) for r, c in zip(results, cols) if "current_north_est_mps" in r.columns]
    if est:
        fig, axs = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
        for res, c in est:
            d = res.columns
            axs[0].plot(d["t_s"], d["current_north_est_mps"], color=c, lw=1.0, label=f"{res.controller}: estimate")
            axs[1].plot(d["t_s"], d["current_east_est_mps"], color=c, lw=1.0, label=f"{res.controller}: estimate")
            if "current_north_true_mps" in d:
                axs[0].plot(d["t_s"], d["current_north_true_mps"], color="k", ls=":", label="true")
                axs[1].plot(d["t_s"], d["current_east_true_mps"], color="k", ls=":", label="true")
        axs[0].set(ylabel="current north (m/s)", title=f"{title}: estimated vs true current")
        axs[1].set(xlabel="time (s)", ylabel="current east (m/s)")
        decorate(axs)
        files.append(save_figure(fig, out / "current_estimate.png"))
    return files


def decorate(axes, **legend_kw) -> None:
    """Grid and legend on one or several axes."""
    for a in np.atleast_1d(axes):
        a.grid(alpha=0.3)
        a.legend(fontsize=8, **legend_kw)


def save_figure(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
