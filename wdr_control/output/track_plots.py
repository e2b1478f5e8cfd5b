"""``track``: each controller's path of the WDR centre of gravity (east, north in metres) and,
beside it, a compass of the directions the study's current, waves and wind travel toward."""

from __future__ import annotations

import math

from .figures import plt
from .style import colours


def _arrows(study) -> list[tuple[str, float, str]]:
    """(label, direction toward in rad clockwise from north, colour) of the study's drivers."""
    out = []
    if study is None:
        return out
    if study.current is not None and study.current.speed_mps > 0:
        c = study.current
        out.append(
            (f"current {c.speed_mps:.2f} m/s\ntoward {math.degrees(c.direction_rad):.0f}°", c.direction_rad, "black")
        )
    if study.waves is not None and study.waves.height_m > 0:
        w = study.waves
        kind = "waves" if w.spectrum == "regular" else f"{w.spectrum} sea"
        text = f"{kind} H {w.height_m:.2f} m, λ {w.length_m:.1f} m\ntoward {math.degrees(w.direction_rad):.0f}°"
        out.append((text, w.direction_rad, "tab:cyan"))
    wind = getattr(study, "wind", None)
    if wind is not None and wind.speed_mps > 0:
        out.append(
            (
                f"wind {wind.speed_mps:.1f} m/s\ntoward {math.degrees(wind.direction_rad):.0f}°",
                wind.direction_rad,
                "saddlebrown",
            )
        )
    return out


def _compass(ax, arrows) -> None:
    ax.set_xlim(-1.3, 1.3)
    ax.set_ylim(-1.3, 1.3)
    ax.set_aspect("equal")
    ax.add_patch(plt.Circle((0, 0), 1.0, fill=False, color="lightgrey"))
    ax.text(0, 1.12, "N", ha="center", va="bottom", fontsize=9)
    ax.text(1.12, 0, "E", ha="left", va="center", fontsize=9)
    for i, (label, d, colour) in enumerate(arrows):  # clockwise from north: east = sin, north = cos
        off = 0.22 * (i - (len(arrows) - 1) / 2)  # side by side: arrows of the same direction stay apart
        x0, y0 = off * math.cos(d), -off * math.sin(d)
        tip, tail = (x0 + 0.9 * math.sin(d), y0 + 0.9 * math.cos(d)), (x0 - 0.5 * math.sin(d), y0 - 0.5 * math.cos(d))
        ax.annotate(
            "", xy=tip, xytext=tail,
            arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 2.0},
        )  # fmt: skip
        ax.plot([], [], color=colour, lw=2.0, label=label)
    ax.set_xticks([])
    ax.set_yticks([])
    for s in ax.spines.values():
        s.set_visible(False)
    ax.set_title("travelling toward", fontsize=9)


def track_figure(results, title: str, study=None):
    """The figure: track (left), compass and legend (right)."""
    fig = plt.figure(figsize=(10, 7))
    gs = fig.add_gridspec(2, 2, width_ratios=[3.2, 1.0], height_ratios=[1.0, 1.4])
    ax = fig.add_subplot(gs[:, 0])
    for res, c in zip(results, colours(len(results))):
        d = res.columns
        ax.plot(d["east_m"], d["north_m"], color=c, lw=1.2, label=res.controller)
        ax.plot(d["east_m"][-1], d["north_m"][-1], "o", color=c, ms=4)
    ax.plot([0], [0], "k+", ms=10, label="start")
    ax.plot([], [], "o", color="grey", ms=4, label="end")
    ax.set(xlabel="east (m)", ylabel="north (m)", title=f"{title}: track of the WDR centre of gravity")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    cx = fig.add_subplot(gs[0, 1])
    arrows = _arrows(study)
    _compass(cx, arrows)
    lx = fig.add_subplot(gs[1, 1])
    lx.axis("off")
    handles, labels = ax.get_legend_handles_labels()
    h2, l2 = cx.get_legend_handles_labels()
    lx.legend(handles + h2, labels + l2, loc="upper left", fontsize=8, frameon=False)
    return fig
