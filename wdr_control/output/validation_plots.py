"""Figures of the validation run, laid out like the paper's Figs. 4-12 (degrees, seconds, metres),
with the paper's value and the accepted band of each checked quantity drawn where it is read
(:func:`wdr_control.validation.run_validation`'s checks: the numbers live there only)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .figures import FigureSet
from .plots import plt
from .style import BAND_COLOUR, legend_outside

#: the paper's value: a solid dark red line
PAPER_STYLE = {"color": "darkred", "lw": 1.3, "zorder": 6}


def _paper_number(check) -> float | None:
    try:
        return float(check.paper)
    except ValueError:
        return None


def draw_check(ax, checks, quantity: str, unit: str, mirror: bool = False, t_from: float | None = None) -> None:
    """Shade the accepted band of the check named ``quantity`` (and its mirror image for a
    quantity judged on |value| of alternating sign) and draw the paper's value; from
    ``t_from`` (s) on when it is judged on a window.  Nothing when the check is absent."""
    c = next((c for c in checks or () if c.quantity == quantity), None)
    if c is None:
        return
    lo, hi = c.lo, c.hi
    y0, y1 = ax.get_ylim()
    lo_d, hi_d = max(lo, min(y0, -abs(y1)) - 1e3), min(hi, max(y1, abs(y0)) + 1e3)  # finite for drawing
    label = f"tolerance {c.tolerance} {unit} ({'ok' if c.ok else 'FAIL'})"
    spans = [(lo_d, hi_d)] + ([(-hi_d, -lo_d)] if mirror else [])
    for k, (a, b) in enumerate(spans):
        if t_from is None:
            ax.axhspan(a, b, color=BAND_COLOUR, alpha=0.2, lw=0, label=label if k == 0 else None)
        else:
            ax.fill_between([t_from, ax.get_xlim()[1]], a, b, color=BAND_COLOUR, alpha=0.2, lw=0,
                            label=label if k == 0 else None)  # fmt: skip
    p = _paper_number(c)
    if p is not None:
        for k, v in enumerate([p, -p] if mirror else [p]):
            ax.axhline(v, **PAPER_STYLE, label=f"paper {c.paper} {unit}" if k == 0 else None)
    else:
        ax.plot([], [], " ", label=f"paper: {c.paper}")
    ax.set_ylim(y0, y1)


def plot_validation(out: Path, lon, lon_st, ste, pid_results, checks=(), fmt: str = "png", embed: bool = False):
    """The figures (:class:`~wdr_control.output.figures.FigureSet`); ``checks`` are the
    validation's :class:`~wdr_control.validation.Check` rows, drawn as bands."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figs = FigureSet(out, fmt, embed)
    c = lon.columns
    L = lon_st.model.L
    fig, axs = plt.subplots(2, 2, figsize=(12, 7.5))
    ax = axs[0, 0]
    glider_depth = c["heave_float_m"] + L * np.cos(np.radians(c["theta_deg"])) * np.cos(np.radians(c["phi_deg"]))
    ax.plot(c["float_north_m"], -c["heave_float_m"], lw=0.8, label="float hinge")
    glider_north = c["float_north_m"] + L * np.sin(np.radians(c["theta_deg"]))
    ax.plot(glider_north, -glider_depth, lw=0.8, label="glider hinge")
    ax.set(xlabel="distance north (m)", ylabel="elevation (m, up)", title="Fig. 4: longitudinal motion")
    ax.legend(fontsize=8)
    ax = axs[0, 1]
    ax.plot(c["t_s"], c["u_float_mps"], lw=0.8, label="float")
    ax.plot(c["t_s"], c["u_glider_mps"], lw=0.8, label="glider")
    ax.set(xlabel="time (s)", ylabel="surge speed (m/s)", title="Fig. 5: longitudinal velocities")
    draw_check(ax, checks, "longitudinal.mean_speed_float_mps", "m/s (mean)")
    ax.set_ylim(-0.12, None)  # room for the legend under the speeds
    ax.legend(fontsize=7, ncol=2, loc="lower right")
    ax = axs[1, 0]
    ax.plot(c["t_s"], c["theta_deg"], lw=0.8, label="umbilical pitch")
    ax.set(xlabel="time (s)", ylabel="umbilical pitch θ (deg)", title="Fig. 6: umbilical pitch")
    draw_check(ax, checks, "longitudinal.pitch_mean_deg", "deg (mean)")
    ax.legend(fontsize=7, loc="lower right")
    ax = axs[1, 1]
    sel = c["t_s"] <= 20
    ax.plot(c["t_s"][sel], -(c["heave_float_m"][sel] - c["heave_float_m"][0]), label="float")
    ax.plot(c["t_s"][sel], -(glider_depth[sel] - glider_depth[0]), ls="--", label="glider")
    ax.set(xlabel="time (s)", ylabel="vertical displacement (m, up)", title="Fig. 7: vertical displacements")
    ax.legend(fontsize=8)
    for a in axs.flat:
        a.grid(alpha=0.3)
    figs.save(fig, "fig04_07_longitudinal", "Figs. 4-7: longitudinal motion, speeds (paper 0.3 m/s), pitch.")

    s = ste.columns
    fig, axs = plt.subplots(3, 1, figsize=(11, 9), sharex=True)
    axs[0].plot(s["t_s"], s["r_float_deg_s"], label="float yaw rate")
    axs[0].plot(s["t_s"], s["r_glider_deg_s"], ls="--", label="glider yaw rate")
    ax2 = axs[0].twinx()
    ax2.plot(s["t_s"], s["rudder_deg"], color="grey", lw=0.7, label="rudder")
    ax2.set_ylabel("rudder (deg)", color="grey")
    axs[0].set(ylabel="yaw rate (deg/s)", title="Figs. 8-9: yaw rates of float and glider at ±20° rudder")
    draw_check(axs[0], checks, "steering.yaw_rate_float_deg_s", "deg/s (steady, either way)", mirror=True)
    h1, l1 = axs[0].get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    axs[0].legend(h1 + h2, l1 + l2, loc="upper left", bbox_to_anchor=(1.13, 1.0), borderaxespad=0.0, fontsize=8)
    axs[1].plot(s["t_s"], s["psi_float_deg"], label="float")
    axs[1].plot(s["t_s"], s["psi_glider_deg"], ls="--", label="glider")
    axs[1].set(ylabel="heading (deg)")
    legend_outside(axs[1])
    axs[2].plot(s["t_s"], s["psi_glider_deg"] - s["psi_float_deg"], label="ψ_G − ψ_F")
    axs[2].set(xlabel="time (s)", ylabel="ψ_G − ψ_F (deg)", title="Fig. 10: heading difference")
    draw_check(axs[2], checks, "steering.heading_difference_deg", "deg (steady, either way)", mirror=True)
    legend_outside(axs[2])
    for a in axs:
        a.grid(alpha=0.3)
    figs.save(
        fig, "fig08_10_steering", "Figs. 8-10: yaw rates (paper 3°/s), float lag, heading difference (paper 15°)."
    )

    for res in pid_results:
        d = res.columns
        fig, axs = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
        axs[0].plot(d["t_s"], d["psi_float_deg"], label="float")
        axs[0].plot(d["t_s"], d["psi_glider_deg"], ls="--", label="glider")
        axs[0].plot(d["t_s"], d["setpoint_deg"], "k:", label="set point")
        fig_no = 11 if res.target == "float" else 12
        axs[0].set(
            ylabel="heading (deg)",
            title=f"Fig. {fig_no}: paper PID on the {res.target} heading, 0.1 m/s current toward 0 deg",
        )
        _draw_pid_checks(axs[0], checks, res)
        legend_outside(axs[0])
        axs[1].plot(d["t_s"], d["rudder_deg"])
        axs[1].set(xlabel="time (s)", ylabel="rudder (deg)")
        for a in axs:
            a.grid(alpha=0.3)
        figs.save(fig, f"fig{fig_no}_pid_{res.target}", f"Fig. {fig_no}: paper PID on the {res.target} heading.")
    return figs


def _draw_pid_checks(ax, checks, res) -> None:
    """The PID checks over the last 200 s: the band around the set point the judged heading
    must leave (float target, Fig. 11) or stay in (glider target, Fig. 12)."""
    d = res.columns
    t0 = float(d["t_s"][-1]) - 200.0
    name = {
        "float": "pid.float_target: float max |error| last 200 s",
        "glider": "pid.glider_target: glider max |error| last 200 s",
    }
    c = next((c for c in checks or () if c.quantity == name.get(res.target)), None)
    if c is None:
        return
    sp = float(d["setpoint_deg"][-1])
    half = c.lo if res.target == "float" else c.hi  # > 2 deg (leaves the band) / <= 1 deg (stays in it)
    ax.fill_between(
        [t0, float(d["t_s"][-1])], sp - half, sp + half, color=BAND_COLOUR, alpha=0.3, lw=0,
        label=f"{res.target} |error| {c.tolerance} in the last 200 s (paper: {c.paper}; {'ok' if c.ok else 'FAIL'})",
    )  # fmt: skip
