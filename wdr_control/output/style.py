"""What every figure shares: controller colours, the look of set points, bounds and bands, and
legends placed outside the data."""

from __future__ import annotations

import numpy as np

from .figures import plt

#: the set point: black, dashed, drawn above every line
SETPOINT_STYLE = {"color": "black", "lw": 1.5, "ls": (0, (6, 3)), "zorder": 6}
#: a bound of the criteria or of the plant (overshoot, rudder limit, controller period)
BOUND_STYLE = {"color": "dimgrey", "lw": 1.1, "ls": "--", "zorder": 5}
#: a tolerance or settling band
BAND_COLOUR = "tab:green"
#: pass / fail / lost control in the sweep figures
VERDICT_COLOURS = {"pass": "tab:green", "fail": "tab:orange", "lost control": "tab:red"}


def colours(n: int) -> list:
    """One colour per controller, in the study's order."""
    return [plt.cm.tab10(i % 10) for i in range(n)]


def legend_outside(ax, **kw) -> None:
    """The axes' legend to the right of it, outside the data (nothing to draw: no legend)."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8, **kw)


def decorate(axes, **legend_kw) -> None:
    """Grid on one or several axes, and each one's legend outside it."""
    for a in np.atleast_1d(axes):
        a.grid(alpha=0.3)
        legend_outside(a, **legend_kw)
