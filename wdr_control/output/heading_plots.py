"""``headings``: every controller's float and glider headings with the set point, the settling
band, the overshoot bound and each controller's settling time; below, a zoomed panel of the
controlled heading past the set point, so a 0.6 deg and a 16 deg overshoot can be told apart
next to a +-40 deg limit cycle.  Degrees and seconds on the axes."""

from __future__ import annotations

import numpy as np

from ..metrics import SETTLE_BAND_DEG, wrap_deg
from .figures import plt
from .style import BAND_COLOUR, BOUND_STYLE, SETPOINT_STYLE, colours, legend_outside

#: half-height (deg) of the zoomed panel, at least (widened to show the overshoot bound)
ZOOM_DEG = 5.0


def _step_signs(t, psi, sp, change_times) -> np.ndarray:
    """+1 / -1 per sample: the side the heading came from at the start of its step (the
    heading past the set point reads positive, as the overshoot is judged)."""
    sign = np.ones_like(t)
    for k, tc in enumerate(change_times):
        i = min(int(np.searchsorted(t, tc)), len(t) - 1)
        e0 = float(wrap_deg(sp[i] - psi[i]))
        s = -1.0 if e0 < 0 else 1.0
        t_end = change_times[k + 1] if k + 1 < len(change_times) else np.inf
        sign[(t >= tc) & (t < t_end)] = s
    return sign


def past_setpoint_deg(res) -> np.ndarray:
    """Heading of the controlled body past the set point (deg; positive beyond it, negative
    short of it), step by step."""
    d = res.columns
    psi = d[f"psi_{res.target}_deg"]
    sp = d["setpoint_deg"]
    ch = res.change_times or (0.0,)
    return _step_signs(d["t_s"], psi, sp, ch) * -wrap_deg(sp - psi)


#: a white box behind text drawn over data
_LABEL_BOX = {"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8}


def _metric(metrics, res, key: str):
    """metrics.json value ``key`` of the controlled heading of ``res`` (None if absent)."""
    m = (metrics or {}).get("controllers", {}).get(res.controller) or {}
    h = m.get(res.target) or {}
    return h.get(key)


def _settling(metrics, res) -> float | None:
    return _metric(metrics, res, "settling_time_s")


def _zoom_bounds(zx, criteria, ref) -> None:
    """The zoomed panel's band, set point, overshoot bound and settling bound."""
    zx.axhspan(
        -SETTLE_BAND_DEG, SETTLE_BAND_DEG, color=BAND_COLOUR, alpha=0.35, lw=0, label=f"±{SETTLE_BAND_DEG:g}° band"
    )
    zx.axhline(0.0, **SETPOINT_STYLE)
    if criteria is None:
        return
    zx.axhline(criteria.overshoot_deg, **BOUND_STYLE, label="overshoot bound")
    if ref is not None:
        tb = max(ref.change_times or (0.0,)) + criteria.settling_time_s
        label = f"settling bound {criteria.settling_time_s:g} s (criteria)"
        zx.axvline(tb, color="black", lw=1.0, ls="-.", zorder=5, label=label)


def headings_figure(results, title: str, criteria=None, metrics=None):
    """The figure (two panels); ``criteria`` (:class:`~wdr_control.settings.Criteria`) gives
    the overshoot bound, ``metrics`` (metrics.json) each controller's settling time."""
    cols = colours(len(results))
    closed = [(r, c) for r, c in zip(results, cols) if r.target is not None]
    fig, (ax, zx) = plt.subplots(
        2, 1, figsize=(11, 8.2), sharex=True, gridspec_kw={"height_ratios": [3, 2]}, constrained_layout=False
    )
    for res, c in zip(results, cols):
        d = res.columns
        ax.plot(d["t_s"], d["psi_float_deg"], color=c, lw=1.4, label=f"{res.controller}: float")
        ax.plot(d["t_s"], d["psi_glider_deg"], color=c, lw=0.9, ls="--", label=f"{res.controller}: glider")
    ref = closed[0][0] if closed else None
    bound = criteria.overshoot_deg if criteria is not None else None
    if ref is not None:
        d = ref.columns
        t, sp = d["t_s"], d["setpoint_deg"]
        band = SETTLE_BAND_DEG
        ax.fill_between(t, sp - band, sp + band, color=BAND_COLOUR, alpha=0.35, lw=0, label=f"±{band:g}° settling band")
        ax.plot(t, sp, **SETPOINT_STYLE, label="set point")
        if bound is not None:
            sign = _step_signs(t, d[f"psi_{ref.target}_deg"], sp, ref.change_times or (0.0,))
            ax.plot(t, sp + sign * bound, **BOUND_STYLE, label=f"overshoot bound {bound:g}° (criteria)")
    zoom = max(ZOOM_DEG, 1.25 * bound) if bound is not None else ZOOM_DEG
    _zoom_bounds(zx, criteria, ref)
    settle_bound = criteria.settling_time_s if criteria is not None else None
    iae = [_metric(metrics, r, "iae_deg_s") for r, _ in closed]
    order = np.argsort([-(v if v is not None else np.inf) for v in iae], kind="stable")  # worst first, best on top
    for z, i in enumerate(order):
        res, c = closed[i]
        zx.plot(
            res.columns["t_s"], past_setpoint_deg(res), color=c, lw=1.1, zorder=2 + 0.1 * z,
            label=f"{res.controller} ({res.target})",
        )  # fmt: skip
    for k, (res, c) in enumerate(closed):
        d = res.columns
        settle = _settling(metrics, res)
        t_last = max(res.change_times or (0.0,))
        if settle is None:
            continue
        ts = t_last + settle
        sp_end = float(d["setpoint_deg"][-1])
        late = settle_bound is not None and settle > settle_bound
        ax.plot([ts], [sp_end], marker="|", ms=22, mew=2.2, color=c, zorder=7, ls="none")
        ax.annotate(
            f"{res.controller} settled {settle:.0f} s" + (f" (> {settle_bound:g} s)" if late else ""), (ts, sp_end),
            xytext=(4 if not late else -4, 10 + 13 * k), textcoords="offset points", fontsize=8, color=c, zorder=8,
            ha="left" if not late else "right", bbox=_LABEL_BOX,
        )  # fmt: skip
        zx.axvline(ts, color=c, lw=1.0, ls=":", zorder=1)
        zx.annotate(
            f"{settle:.0f} s", (ts, zoom), xytext=(3, -12 - 11 * k), textcoords="offset points", fontsize=8, color=c,
            bbox=_LABEL_BOX, zorder=8,
        )  # fmt: skip
    unsettled = [r.controller for r, _ in closed if _settling(metrics, r) is None] if metrics else []
    ax.set(ylabel="heading (deg, clockwise from north)", title=f"{title}: headings")
    zx.set(
        xlabel="time (s)",
        ylabel="controlled heading past\nthe set point (deg)",
        ylim=(-zoom, zoom),
        title=f"zoom: ±{zoom:g}° around the set point (lines leaving the panel are clipped)"
        + (f"; not settled: {', '.join(unsettled)}" if unsettled else ""),
    )
    zx.title.set_fontsize(9)
    for a in (ax, zx):
        a.grid(alpha=0.3)
    legend_outside(ax)
    if closed:
        legend_outside(zx)
    return fig
