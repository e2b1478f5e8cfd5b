"""Plots of a sweep: pass/fail over the two most influential varied keys, and pass rate and IAE
by the size of the set-point change (a 30 deg and a 180 deg step are never pooled); axis labels
in words with one unit (degrees, seconds and the varied keys' own units)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..metrics import wrap_deg
from .figures import FigureSet
from .plots import plt
from .style import VERDICT_COLOURS, colours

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


#: words for the study keys a sweep varies (the unit comes from the key's suffix)
KEY_WORDS = {
    "waves.height_m": "wave height",
    "waves.length_m": "wave length",
    "waves.direction_deg": "wave direction (toward, from north)",
    "waves.peak_period_s": "wave peak period",
    "waves.spreading_deg": "wave spreading",
    "current.speed_mps": "current speed",
    "current.direction_deg": "current direction (toward, from north)",
    "current.acts_on": "current acts on",
    "wind.speed_mps": "wind speed",
    "wind.direction_deg": "wind direction (toward, from north)",
    "sensors.heading_std_deg": "compass noise std",
    "sensors.yaw_rate_std_deg_s": "gyro noise std",
    "sensors.gps_velocity_std_mps": "GPS velocity noise std",
    "sensors.seed": "sensor noise seed",
    "setpoint.heading_deg": "set point heading",
    "initial.heading_float_deg": "initial float heading",
    "initial.heading_glider_deg": "initial glider heading",
}
_UNITS = (("_deg_s", "deg/s"), ("_deg", "deg"), ("_mps", "m/s"), ("_m", "m"), ("_s", "s"))
_UNIT_WORDS = ("nsspmm", "per_rad", "kgm2", "kg", "n", "nm")


def _label(key: str) -> str:
    """Axis label of a study key in words, with the one unit its suffix names
    (``waves.height_m`` -> ``wave height (m)``; a plant scale factor -> ``(x nominal)``)."""
    if key.startswith("plant.scale."):
        leaf = key.removeprefix("plant.scale.").split(".")
        words = " ".join(leaf).replace("_", " ").split()
        while words and words[-1] in _UNIT_WORDS + ("per", "rad"):
            words.pop()
        return f"plant {' '.join(words)} (x nominal)"
    for suffix, unit in _UNITS:
        if key.endswith(suffix):
            words = KEY_WORDS.get(key) or key.removesuffix(suffix).replace(".", " ").replace("_", " ")
            return f"{words} ({unit})"
    return KEY_WORDS.get(key) or key.replace(".", " ").replace("_", " ")


def setpoint_steps(cases_dir: Path, scenarios) -> dict[int, float]:
    """|set-point change| (deg, 0..180) of each scenario's last change, from its case file:
    the last set point against the one before it, or against the initial heading of the
    controlled body for a single set point."""
    from ..settings import load_study

    out = {}
    for i in sorted(set(scenarios)):
        case = Path(cases_dir) / f"{i}.toml"
        if not case.is_file():
            continue
        st = load_study(case)
        sp = st.setpoint
        if sp is None:
            continue
        if len(sp.schedule) > 1:
            before = sp.schedule[-2][1]
        else:
            before = st.initial.heading_float_rad if sp.target == "float" else st.initial.heading_glider_rad
        out[i] = abs(float(wrap_deg(np.degrees(sp.schedule[-1][1] - before))))
    return out


def step_bins(steps: dict[int, float]) -> list[tuple[str, set[int]]]:
    """(label, scenarios) per group of set-point change: each distinct change (to 1 deg) when
    there are at most 6, else 30-deg bins."""
    vals = {i: round(v) for i, v in steps.items()}
    distinct = sorted(set(vals.values()))
    if len(distinct) <= 6:
        return [(f"{v}°", {i for i, x in vals.items() if x == v}) for v in distinct]
    edges = list(range(0, 181, 30))
    bins = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        members = {i for i, x in steps.items() if lo <= x < hi or (hi == 180 and x == 180)}
        if members:
            bins.append((f"{lo}-{hi}°", members))
    return bins


def plot_sweep(
    rows, spec, controllers, keys, out: Path, fmt: str = "png", embed: bool = False, steps=None
) -> FigureSet:
    """``pass_fail`` (one panel per controller, scenarios coloured by verdict), and, by the
    size of the set-point change (``steps``: scenario -> deg, :func:`setpoint_steps`; without
    it one group), ``pass_by_setpoint`` and ``iae``.  Returns the figures written."""
    figs = FigureSet(out, fmt, embed)
    figs.save(
        _pass_fail_figure(rows, spec, controllers, keys),
        "pass_fail",
        "Pass/fail over the two most influential varied keys.",
    )
    bins = step_bins(steps) if steps else [("all", {r["scenario"] for r in rows})]
    figs.save(_pass_by_step_figure(rows, spec, controllers, bins), "pass_by_setpoint", "Pass rate by set-point change.")
    figs.save(_iae_figure(rows, spec, controllers, bins), "iae", "IAE by set-point change, coloured by verdict.")
    return figs


def verdict(row) -> str:
    """``pass``, ``fail`` or ``lost control`` of a runs.csv row."""
    return "lost control" if row["lost_control"] else "pass" if row["pass"] else "fail"


def _pass_fail_figure(rows, spec, controllers, keys):
    n = len(controllers)
    fig, axs = plt.subplots(1, n, figsize=(4.6 * n, 4.9), squeeze=False, sharex=True, sharey=True)
    kx = keys[0] if keys else None
    ky = keys[1] if len(keys) > 1 else None
    for ax, name in zip(axs[0], controllers):
        rs = [r for r in rows if r["controller"] == name]
        if not rs or kx is None:
            continue
        x, xc = _axis_values(rs, kx)
        y, yc = _axis_values(rs, ky) if ky else (np.zeros(len(rs)), None)
        v = np.array([verdict(r) for r in rs])
        for what, marker in (("pass", "o"), ("fail", "x"), ("lost control", "^")):
            sel = v == what
            ax.scatter(x[sel], y[sel], c=VERDICT_COLOURS[what], marker=marker, s=24, label=f"{what} ({sel.sum()})")
        for col, colour, marker, size, what in REACH_MARKERS:
            hit = np.array([bool(r.get(col)) for r in rs])
            if hit.any():
                ax.scatter(
                    x[hit], y[hit], facecolors="none", edgecolors=colour, marker=marker, s=size, linewidths=0.8,
                    label=f"{what} for any controller ({hit.sum()})",
                )  # fmt: skip
        ax.set_title(f"{name}: {(v == 'pass').mean() * 100:.0f} % pass", fontsize=10)
        ax.set_xlabel(_label(kx))
        if xc:
            ax.set_xticks(range(len(xc)), xc)
        if yc:
            ax.set_yticks(range(len(yc)), yc)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    axs[0][0].set_ylabel(_label(ky) if ky else "")
    fig.suptitle(f"sweep {spec.name}: pass/fail over the two most influential varied keys", fontsize=11)
    return fig


def _pass_by_step_figure(rows, spec, controllers, bins):
    n, nb = len(controllers), len(bins)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.2 * n * nb + 2), 4.6))
    width = 0.8 / n
    for k, (name, c) in enumerate(zip(controllers, colours(n))):
        for b, (_label_b, members) in enumerate(bins):
            rs = [r for r in rows if r["controller"] == name and r["scenario"] in members]
            ok = sum(verdict(r) == "pass" for r in rs)
            rate = 100.0 * ok / len(rs) if rs else 0.0
            xb = b + (k - (n - 1) / 2) * width
            ax.bar(xb, rate, width * 0.92, color=c, label=name if b == 0 else None)
            ax.annotate(
                f"{ok}/{len(rs)}", (xb, rate), xytext=(0, 2), textcoords="offset points", ha="center", fontsize=7
            )
    ax.set_xticks(range(nb), [lab for lab, _ in bins])
    ax.set(
        xlabel="set-point change (deg)",
        ylabel="scenarios passed (%)",
        ylim=(0, 112),
        title=f"sweep {spec.name}: pass rate by set-point change (passed/runs on the bars)",
    )
    ax.title.set_fontsize(11)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8)
    return fig


def _iae_figure(rows, spec, controllers, bins):
    n, nb = len(controllers), len(bins)
    fig, axs = plt.subplots(1, nb, figsize=(max(5.0, 1.4 * n) * nb, 4.8), squeeze=False, sharey=True)
    rng = np.random.default_rng(0)  # the same jitter on every drawing
    pos = np.arange(1, n + 1)
    for ax, (label_b, members) in zip(axs[0], bins):
        for p, name in zip(pos, controllers):
            rs = [r for r in rows if r["controller"] == name and r["scenario"] in members]
            rs = [r for r in rs if r.get(f"{r.get('target') or 'float'}.iae_deg_s") is not None]
            vals = np.array([r[f"{r.get('target') or 'float'}.iae_deg_s"] for r in rs], float)
            ax.boxplot(
                [vals if len(vals) else [np.nan]],
                positions=[p],
                widths=0.5,
                showfliers=False,
                medianprops={"color": "black"},
            )
            jit = p + rng.uniform(-0.17, 0.17, len(vals))
            for what in VERDICT_COLOURS:
                sel = np.array([verdict(r) == what for r in rs], bool)
                if sel.any():
                    ax.scatter(jit[sel], vals[sel], s=10, alpha=0.75, color=VERDICT_COLOURS[what], zorder=3)
        ax.set_xticks(pos, controllers, rotation=20 if n > 3 else 0)
        ax.set_yscale("log")
        ax.set_title(f"set-point change {label_b} ({len(members)} scenarios)", fontsize=10)
        ax.grid(alpha=0.3, which="both")
    axs[0][0].set_ylabel("IAE of the controlled heading (deg s, log scale)")
    for what, colour in VERDICT_COLOURS.items():
        axs[0][-1].scatter([], [], s=14, color=colour, label=what)
    axs[0][-1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8)
    fig.suptitle(f"sweep {spec.name}: IAE by set-point change", fontsize=11)
    return fig
