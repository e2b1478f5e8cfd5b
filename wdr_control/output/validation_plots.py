"""Figures of the validation run, laid out like the paper's Figs. 4-12 (degrees, seconds, metres)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .plots import plt, save_figure


def plot_validation(out: Path, lon, lon_st, ste, pid_results) -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = []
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
    ax.legend(fontsize=8)
    ax = axs[1, 0]
    ax.plot(c["t_s"], c["theta_deg"], lw=0.8)
    ax.set(xlabel="time (s)", ylabel="umbilical pitch θ (deg)", title="Fig. 6: umbilical pitch")
    ax = axs[1, 1]
    sel = c["t_s"] <= 20
    ax.plot(c["t_s"][sel], -(c["heave_float_m"][sel] - c["heave_float_m"][0]), label="float")
    ax.plot(c["t_s"][sel], -(glider_depth[sel] - glider_depth[0]), ls="--", label="glider")
    ax.set(xlabel="time (s)", ylabel="vertical displacement (m, up)", title="Fig. 7: vertical displacements")
    ax.legend(fontsize=8)
    for a in axs.flat:
        a.grid(alpha=0.3)
    files.append(save_figure(fig, out / "fig04_07_longitudinal.png"))

    s = ste.columns
    fig, axs = plt.subplots(3, 1, figsize=(11, 9), sharex=True)
    axs[0].plot(s["t_s"], s["r_float_deg_s"], label="float yaw rate")
    axs[0].plot(s["t_s"], s["r_glider_deg_s"], ls="--", label="glider yaw rate")
    ax2 = axs[0].twinx()
    ax2.plot(s["t_s"], s["rudder_deg"], color="grey", lw=0.7, label="rudder")
    ax2.set_ylabel("rudder (deg)", color="grey")
    axs[0].set(ylabel="yaw rate (deg/s)", title="Figs. 8-9: yaw rates of float and glider at +-20 deg rudder")
    axs[0].legend(fontsize=8, loc="upper left")
    axs[1].plot(s["t_s"], s["psi_float_deg"], label="float")
    axs[1].plot(s["t_s"], s["psi_glider_deg"], ls="--", label="glider")
    axs[1].set(ylabel="heading (deg)")
    axs[1].legend(fontsize=8)
    axs[2].plot(s["t_s"], s["psi_glider_deg"] - s["psi_float_deg"])
    axs[2].set(xlabel="time (s)", ylabel="ψ_G − ψ_F (deg)", title="Fig. 10: heading difference")
    for a in axs:
        a.grid(alpha=0.3)
    files.append(save_figure(fig, out / "fig08_10_steering.png"))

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
        axs[0].legend(fontsize=8)
        axs[1].plot(d["t_s"], d["rudder_deg"])
        axs[1].set(xlabel="time (s)", ylabel="rudder (deg)")
        for a in axs:
            a.grid(alpha=0.3)
        files.append(save_figure(fig, out / f"fig{fig_no}_pid_{res.target}.png"))
    return files
