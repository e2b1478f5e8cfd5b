"""Plots of a sweep: pass/fail over the two most influential varied keys, and the IAE
distribution per controller (degrees, seconds and the varied keys' own units on the axes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .plots import plt, save_figure

#: the plant's bounds marked on the pass/fail plot: (runs.csv column, colour, marker, size, label)
REACH_MARKERS = (
    ("reach.settling_unreachable", "black", "s", 70, "settling out of reach"),
    ("reach.overshoot_unreachable", "purple", "D", 90, "overshoot forced"),
)


def _axis_values(rows, key):
    vals = [r.get(key) for r in rows]
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return np.array(vals, float), None
    cats = sorted({str(v) for v in vals})
    idx = {c: i for i, c in enumerate(cats)}
    return np.array([idx[str(v)] for v in vals], float), cats


def _label(key: str) -> str:
    """Axis label of a study key, with the unit its suffix names."""
    units = {"_deg_s": "deg/s", "_deg": "deg", "_mps": "m/s", "_m": "m", "_s": "s"}
    for suffix, unit in units.items():
        if key.endswith(suffix):
            return f"{key} ({unit})"
    if key.startswith("plant.scale."):
        return f"{key} (factor)"
    return key


def plot_sweep(rows, spec, controllers, keys, out: Path) -> list[Path]:
    """``pass_fail.png`` (one panel per controller) and ``iae.png``; returns the files."""
    out = Path(out)
    files = []
    n = len(controllers)
    fig, axs = plt.subplots(1, n, figsize=(4.6 * n, 4.6), squeeze=False, sharex=True, sharey=True)
    kx = keys[0] if keys else None
    ky = keys[1] if len(keys) > 1 else None
    for ax, name in zip(axs[0], controllers):
        rs = [r for r in rows if r["controller"] == name]
        if not rs or kx is None:
            continue
        x, xc = _axis_values(rs, kx)
        y, yc = _axis_values(rs, ky) if ky else (np.zeros(len(rs)), None)
        ok = np.array([bool(r["pass"]) for r in rs])
        lost = np.array([bool(r["lost_control"]) for r in rs])
        ax.scatter(x[ok], y[ok], c="tab:green", marker="o", s=22, label=f"pass ({ok.sum()})")
        fail = ~ok & ~lost
        ax.scatter(x[fail], y[fail], c="tab:orange", marker="x", s=26, label=f"fail ({fail.sum()})")
        ax.scatter(x[lost], y[lost], c="tab:red", marker="^", s=26, label=f"lost control ({lost.sum()})")
        for col, colour, marker, size, what in REACH_MARKERS:
            hit = np.array([bool(r.get(col)) for r in rs])
            if hit.any():
                ax.scatter(
                    x[hit], y[hit], facecolors="none", edgecolors=colour, marker=marker, s=size, linewidths=0.8,
                    label=f"{what} for any controller ({hit.sum()})",
                )  # fmt: skip
        ax.set_title(f"{name}: {ok.mean() * 100:.0f} % pass", fontsize=10)
        ax.set_xlabel(_label(kx))
        if xc:
            ax.set_xticks(range(len(xc)), xc)
        if yc:
            ax.set_yticks(range(len(yc)), yc)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    axs[0][0].set_ylabel(_label(ky) if ky else "")
    fig.suptitle(f"sweep {spec.name}: pass/fail over the two most influential varied keys", fontsize=11)
    files.append(save_figure(fig, out / "pass_fail.png"))

    fig, ax = plt.subplots(figsize=(max(5.0, 2.2 * n), 4.5))
    data = []
    for name in controllers:
        v = [r.get(f"{r.get('target') or 'float'}.iae_deg_s") for r in rows if r["controller"] == name]
        data.append(np.array([x for x in v if x is not None], float))
    pos = np.arange(1, n + 1)
    ax.boxplot([d if len(d) else [np.nan] for d in data], positions=pos, widths=0.5, showfliers=False)
    rng = np.random.default_rng(0)
    for p, d in zip(pos, data):
        ax.scatter(p + rng.uniform(-0.15, 0.15, len(d)), d, s=8, alpha=0.6, color="tab:blue")
    ax.set_xticks(pos, controllers)
    ax.set_yscale("log")
    ax.set_ylabel("IAE of the controlled heading (deg s, log scale)")
    ax.set_xlabel("controller")
    ax.set_title(f"sweep {spec.name}: IAE over {len({r['scenario'] for r in rows})} scenarios", fontsize=11)
    ax.grid(alpha=0.3, which="both")
    files.append(save_figure(fig, out / "iae.png"))
    return files
