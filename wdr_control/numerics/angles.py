"""Angle helpers (radians)."""

from __future__ import annotations

import math

import numpy as np


def wrap_pi(a):
    """Smallest signed angle (rad) in [-pi, pi) (Fossen's ssa); numbers or numpy arrays."""
    if isinstance(a, np.ndarray):
        return (a + math.pi) % (2 * math.pi) - math.pi
    return (a + math.pi) % (2 * math.pi) - math.pi
