"""The figure of a fit (``wdr-control identify``): per log, the logged and fitted channels on
the shooting grid and their residuals (degrees, deg/s, m/s as the series give them)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..output.plots import decorate, save_figure  # noqa: E402


def plot_fit(all_series: list[dict[str, np.ndarray]], logs: list[str], path: Path) -> Path:
    """One column per log: each channel logged and fitted, then the residuals of each channel
    (fitted - logged) and the rudder."""
    chans = [k[: -len("_logged_deg")] for k in all_series[0] if k.endswith("_logged_deg")]
    others = [k for k in all_series[0] if "_logged_" in k and not k.endswith("_logged_deg")]
    rows = len(chans) + len(others) + 2
    fig, axs = plt.subplots(
        rows, len(all_series), figsize=(8 * len(all_series), 1.9 * rows), sharex="col", squeeze=False
    )
    for j, s in enumerate(all_series):
        ax = axs[:, j]
        t = s["t_s"]
        keys = [f"{c}_logged_deg" for c in chans] + others
        for i, k in enumerate(keys):
            base, unit = k.split("_logged_")
            ax[i].plot(t, s[k], lw=1.0, color="C0", label="logged")
            ax[i].plot(t, s[f"{base}_fitted_{unit}"], lw=1.0, ls="--", color="C3", label="fitted")
            ax[i].set(ylabel=f"{base} ({unit.replace('_', '/')})")
            ax[-2].plot(t, s[f"{base}_fitted_{unit}"] - s[k], lw=0.8, label=base)
        ax[0].set(title=f"fit: {Path(logs[j]).name}")
        ax[-2].set(ylabel="fitted - logged")
        ax[-1].plot(t, s["rudder_deg"], color="k", lw=1.0, label="logged rudder")
        ax[-1].set(ylabel="rudder (deg)", xlabel="time from the log's start (s)")
        decorate(list(ax))
    return save_figure(fig, path)
