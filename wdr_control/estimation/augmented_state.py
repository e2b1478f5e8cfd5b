"""The EKF's augmented state as named blocks (:data:`BLOCKS`, :data:`Z`).

``z = [xr (10), current (2), yaw_bias (2), current_share, rudder_gain_error, float_yaw_error]``
(SI, rad; the disturbance blocks are those of
:class:`~wdr_control.estimation.disturbances.Disturbances`).  Each block names the
:class:`~wdr_control.estimation.ekf.EKFSettings` fields of its random-walk intensity and of
its initial standard deviation (or a fixed initial standard deviation), so the process-noise
vector and the initial covariance are assembled from the blocks, never from a positional list.
"""

from __future__ import annotations

from dataclasses import dataclass

from .prediction import REDUCED_NAMES


@dataclass(frozen=True)
class StateBlock:
    """One block of the augmented state.

    ``walk``: per entry, the settings field of its random-walk intensity (unit per sqrt(s));
    ``initial``: per entry, the settings field of its initial standard deviation, or a number
    (the same unit as the state)."""

    name: str
    unit: str
    walk: tuple[str, ...]
    initial: tuple[str | float, ...]

    @property
    def size(self) -> int:
        return len(self.walk)


#: the blocks in the order of z
BLOCKS = (
    StateBlock(
        "xr",
        "rad, rad, rad, rad, m/s, m/s, rad/s, rad/s, rad/s, rad/s (" + ", ".join(REDUCED_NAMES) + ")",
        ("q_attitude",) * 2 + ("q_heading",) * 2 + ("q_velocity",) * 2 + ("q_rate",) * 4,
        (0.02, 0.05, 0.01, 0.01, 0.05, 0.05, 0.01, 0.01, 0.01, 0.01),
    ),
    StateBlock("current", "m/s (north, east)", ("q_current",) * 2, ("initial_current_std",) * 2),
    StateBlock("yaw_bias", "rad/s^2 (float, glider)", ("q_yaw_bias",) * 2, ("initial_yaw_bias_std",) * 2),
    StateBlock("current_share", "1 (0..1)", ("q_current_share",), ("initial_current_share_std",)),
    StateBlock("rudder_gain_error", "1 (k)", ("q_rudder_gain",), ("initial_rudder_gain_std",)),
    StateBlock("float_yaw_error", "1 (j)", ("q_float_yaw",), ("initial_float_yaw_std",)),
)


class Layout:
    """Where each block lies in z: ``Z.current`` is a slice, ``Z.index("current_share")`` the
    index of a one-entry block; ``Z.size`` the length of z."""

    def __init__(self, blocks: tuple[StateBlock, ...]):
        self.blocks = blocks
        self._slices: dict[str, slice] = {}
        start = 0
        for b in blocks:
            self._slices[b.name] = slice(start, start + b.size)
            start += b.size
        self.size = start

    def __getattr__(self, name: str) -> slice:
        try:
            return self.__dict__["_slices"][name]
        except KeyError:
            raise AttributeError(name) from None

    def index(self, name: str) -> int:
        s = self._slices[name]
        if s.stop - s.start != 1:
            raise ValueError(f"block {name!r} has {s.stop - s.start} entries, not one")
        return s.start

    def per_entry(self, settings, which: str) -> list[float]:
        """The values of every entry of z from the blocks' ``walk`` or ``initial`` fields of
        ``settings`` (numbers stand for themselves)."""
        out: list[float] = []
        for b in self.blocks:
            out += [float(getattr(settings, v)) if isinstance(v, str) else float(v) for v in getattr(b, which)]
        return out


#: the EKF's augmented state
Z = Layout(BLOCKS)
