"""The figure of a replay (``wdr-control replay``): headings logged and predicted, the heading
error, the speed logged and predicted, the logged rudder."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .plots import decorate, save_figure  # noqa: E402

#: figure formats a replay writes (matplotlib's savefig by file extension)
FORMATS = ("png", "pdf", "svg")


def plot_replay(series: dict[str, np.ndarray], out: Path, title: str, fmt: str = "png") -> list[Path]:
    """Write ``replay.<fmt>`` from a replay's time series (``ReplayResult.series()``: ``t_s``,
    ``rudder_deg``, ``<signal>_logged_<unit>`` / ``<signal>_predicted_<unit>`` with signals
    ``psi_float``, optionally ``psi_glider`` and ``speed``; degrees and m/s).  Returns the files."""
    t = series["t_s"]
    heads = [s for s in ("psi_float", "psi_glider") if f"{s}_logged_deg" in series]
    speed = "speed_logged_mps" in series
    rows = 3 + speed
    fig, axs = plt.subplots(rows, 1, figsize=(9, 2.3 * rows), sharex=True)
    label = {"psi_float": "float", "psi_glider": "glider"}
    for s, c in zip(heads, ("C0", "C1")):
        axs[0].plot(t, series[f"{s}_logged_deg"], color=c, lw=1.2, label=f"{label[s]} logged")
        axs[0].plot(t, series[f"{s}_predicted_deg"], color=c, lw=1.0, ls="--", label=f"{label[s]} predicted")
        axs[1].plot(t, series[f"{s}_predicted_deg"] - series[f"{s}_logged_deg"], color=c, lw=1.0, label=label[s])
    axs[0].set(ylabel="heading (deg)", title=title)
    axs[1].set(ylabel="predicted - logged (deg)")
    k = 2
    if speed:
        axs[k].plot(t, series["speed_logged_mps"], color="C2", lw=1.0, label="logged")
        axs[k].plot(t, series["speed_predicted_mps"], color="C3", lw=1.0, ls="--", label="predicted")
        axs[k].set(ylabel="speed (m/s)")
        k += 1
    axs[k].plot(t, series["rudder_deg"], color="k", lw=1.0, label="logged rudder")
    axs[k].set(ylabel="rudder (deg)", xlabel="time from the log's start (s)")
    decorate(axs)
    return [save_figure(fig, out / f"replay.{fmt}")]
