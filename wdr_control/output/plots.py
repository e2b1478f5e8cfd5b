"""Figures of closed-loop runs (matplotlib, Agg backend): PNG, PDF or SVG.  Degrees and
seconds on axes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .figures import FigureSet, plt, save_figure
from .heading_plots import headings_figure
from .style import BOUND_STYLE, colours, decorate
from .track_plots import track_figure

__all__ = ["plot_study", "save_figure", "decorate", "plt"]


def plot_study(
    results, out: Path, title: str, study=None, metrics=None, periods=None, fmt: str = "png", embed: bool = False
) -> FigureSet:
    """Headings (float and glider, every controller, with set point, settling band, overshoot
    bound and settling times, and a zoomed panel), rudder (with its limits) and yaw rates,
    umbilical pitch/roll, track (with current and wave directions); solve time (with the
    controller period) and current estimate when logged.

    Parameters
    ----------
    results : list of SimResult
    out : path
        Folder the figures are written into, as ``<name>.<fmt>``.
    title : str
    study : Study, optional
        Gives the criteria, the rudder limit (``study.plant_model``), current and waves.
    metrics : dict, optional
        metrics.json (each controller's settling time).
    periods : dict, optional
        Controller name -> sampling period (s), drawn on the solve-time plot.
    fmt : "png", "pdf" or "svg"
    embed : bool
        Keep each figure for the HTML report too.

    Returns
    -------
    FigureSet
        The figures written (``.paths``) with their captions.
    """
    figs = FigureSet(out, fmt, embed)
    cols = colours(len(results))
    criteria = study.criteria if study is not None else None
    figs.save(
        headings_figure(results, title, criteria, metrics),
        "headings",
        "Headings: set point, ±2° settling band, overshoot bound and settling times; zoom on the controlled heading.",
    )
    figs.save(
        _rudder_figure(results, cols, title, study), "rudder_yaw_rates", "Rudder angle with its limits; yaw rates."
    )
    figs.save(_umbilical_figure(results, cols, title), "umbilical", "Umbilical pitch and roll.")
    figs.save(
        track_figure(results, title, study), "track", "Track of the centre of gravity; current and wave directions."
    )
    solv = [(r, c) for r, c in zip(results, cols) if "solve_ms" in r.columns]
    if solv:
        figs.save(_solve_figure(solv, title, periods or {}), "solve_time", "Solve time per step and controller period.")
    est = [(r, c) for r, c in zip(results, cols) if "current_north_est_mps" in r.columns]
    if est:
        figs.save(_estimate_figure(est, title), "current_estimate", "Estimated and true current.")
    return figs


def _rudder_figure(results, cols, title, study):
    fig, axs = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True)
    for res, c in zip(results, cols):
        d = res.columns
        axs[0].plot(d["t_s"], d["rudder_deg"], color=c, lw=1.0, label=res.controller)
        axs[1].plot(d["t_s"], d["r_float_deg_s"], color=c, lw=1.2, label=f"{res.controller}: float")
        axs[1].plot(d["t_s"], d["r_glider_deg_s"], color=c, lw=0.8, ls="--", label=f"{res.controller}: glider")
    if study is not None:
        lim = math.degrees(study.plant_model.rudder_max)
        axs[0].axhline(lim, **BOUND_STYLE, label=f"rudder limit ±{lim:.0f}° (model file)")
        axs[0].axhline(-lim, **BOUND_STYLE)
        axs[0].set_ylim(-1.15 * lim, 1.15 * lim)
    axs[0].set(ylabel="rudder angle (deg)", title=f"{title}: rudder and yaw rates")
    axs[1].set(xlabel="time (s)", ylabel="yaw rate (deg/s)")
    decorate(axs)
    return fig


def _umbilical_figure(results, cols, title):
    fig, axs = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    for res, c in zip(results, cols):
        d = res.columns
        axs[0].plot(d["t_s"], d["theta_deg"], color=c, lw=0.8, label=res.controller)
        axs[1].plot(d["t_s"], d["phi_deg"], color=c, lw=0.8, label=res.controller)
    axs[0].set(ylabel="umbilical pitch θ (deg)", title=f"{title}: umbilical attitude")
    axs[1].set(xlabel="time (s)", ylabel="umbilical roll φ (deg)")
    decorate(axs)
    return fig


def _solve_figure(solv, title, periods):
    fig, ax = plt.subplots(figsize=(11, 4))
    for res, c in solv:
        ms = np.asarray(res.columns["solve_ms"], float)
        ax.plot(res.columns["t_s"], ms, color=c, lw=0.8, label=res.controller)
        p = periods.get(res.controller)
        if p:
            ax.axhline(1000.0 * p, color=c, lw=1.2, ls="--", label=f"{res.controller}: controller period {p:g} s")
    ax.set_yscale("log")
    ax.set(xlabel="time (s)", ylabel="solve time per step (ms, log scale)", title=f"{title}: controller solve time")
    decorate(ax)
    return fig


def _estimate_figure(est, title):
    fig, axs = plt.subplots(2, 1, figsize=(11, 5.5), sharex=True)
    true_drawn = False
    for res, c in est:
        d = res.columns
        axs[0].plot(d["t_s"], d["current_north_est_mps"], color=c, lw=1.0, label=f"{res.controller}: estimate")
        axs[1].plot(d["t_s"], d["current_east_est_mps"], color=c, lw=1.0, label=f"{res.controller}: estimate")
        if "current_north_true_mps" in d and not true_drawn:
            axs[0].plot(d["t_s"], d["current_north_true_mps"], color="k", ls=":", label="true")
            axs[1].plot(d["t_s"], d["current_east_true_mps"], color="k", ls=":", label="true")
            true_drawn = True
    axs[0].set(ylabel="current north (m/s)", title=f"{title}: estimated vs true current")
    axs[1].set(xlabel="time (s)", ylabel="current east (m/s)")
    decorate(axs)
    return fig
