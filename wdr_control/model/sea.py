"""Irregular seas: JONSWAP and Pierson-Moskowitz spectra and their synthesis into a sum of
Airy components with seeded random phases (numpy only; the model reads the components as a
runtime vector, :data:`SEA_FIELDS` x :data:`SEA_MAX`).

Elevation at a horizontal point ``p`` (NED, m) and time ``t`` (s)::

    eta(p, t) = sum_i a_i cos(k_i (p_n cos b_i + p_e sin b_i) - w_i t + phase_i)

with deep-water dispersion ``w_i^2 = g k_i`` and ``b_i`` the direction component ``i``
travels toward (clockwise from north).  Regular waves are one component with phase 0.
"""

from __future__ import annotations

import math

import numpy as np

GRAVITY = 9.81
#: Rows of the sea input: amplitude (m), frequency (rad/s), wave number (rad/m), direction
#: travelled toward (rad), phase (rad).
SEA_FIELDS = ("amp_m", "freq_rads", "number_radpm", "dir_rad", "phase_rad")
#: Rows of the plant's sea input: the direction enters as its cosine and sine (north, east
#: components of the unit vector), so the compiled plant evaluates no trigonometry of it.
SEA_INPUT_FIELDS = ("amp_m", "freq_rads", "number_radpm", "dir_cos", "dir_sin", "phase_rad")
#: Most components of an irregular sea (a study asks for at most this many).
SEA_MAX = 128
#: Sizes of the compiled irregular-sea plant: a sea of n components runs on the smallest
#: size >= n (zero-padded), so a handful of builds serve every component count.
SEA_SIZES = (25, 50, 100, SEA_MAX)


def plant_size(components: int) -> int:
    """The compiled sea size that serves ``components`` components."""
    return next(s for s in SEA_SIZES if s >= components)


#: Frequency range of the synthesis as multiples of the peak frequency.
BAND = (0.5, 3.0)


def jonswap(omega, hs: float, tp: float, gamma: float = 3.3) -> np.ndarray:
    """JONSWAP variance density S(omega) (m^2 s/rad) of significant height ``hs`` (m), peak
    period ``tp`` (s) and peak enhancement ``gamma`` (1 = Pierson-Moskowitz), DNV-RP-C205
    form with sigma = 0.07 below and 0.09 above the peak; normalised to m0 = hs^2/16."""
    w = np.asarray(omega, float)
    wp = 2 * math.pi / tp
    sigma = np.where(w <= wp, 0.07, 0.09)
    base = 5.0 / 16.0 * hs**2 * wp**4 * w**-5.0 * np.exp(-1.25 * (wp / w) ** 4)
    return (1 - 0.287 * math.log(gamma)) * base * gamma ** np.exp(-((w - wp) ** 2) / (2 * sigma**2 * wp**2))


def spreading_exponent(spreading_rad: float) -> float:
    """Exponent s of the cos^(2s)((theta - theta0)/2) spreading whose directional standard
    deviation is ``spreading_rad`` (sigma = sqrt(2 / (s + 1)), DNV-RP-C205)."""
    return 2.0 / spreading_rad**2 - 1.0


def synthesize(
    hs: float,
    tp: float,
    gamma: float,
    direction_rad: float,
    spreading_rad: float,
    components: int,
    seed: int,
    n_max: int = SEA_MAX,
) -> np.ndarray:
    """Seeded random-phase synthesis of a JONSWAP sea (``gamma = 1``: Pierson-Moskowitz).

    Frequencies: one per equal bin of ``BAND`` x peak frequency, drawn uniformly inside its
    bin (no repetition period); amplitudes ``a_i = sqrt(2 S(w_i) dw)``, rescaled so that
    ``sum a_i^2 / 2 = hs^2 / 16`` exactly (4 sqrt(m0) = hs); phases uniform; directions drawn
    from the cos-2s spreading about ``direction_rad`` (``spreading_rad = 0``: long-crested).
    The same arguments give the same sea.

    Returns
    -------
    array (len(SEA_FIELDS), n_max)
        Rows :data:`SEA_FIELDS`; columns beyond ``components`` are zero.
    """
    if not 1 <= components <= n_max:
        raise ValueError(f"components must be 1..{n_max}, got {components}")
    rng = np.random.default_rng(seed)
    wp = 2 * math.pi / tp
    lo, hi = BAND[0] * wp, BAND[1] * wp
    dw = (hi - lo) / components
    w = lo + (np.arange(components) + rng.uniform(size=components)) * dw
    a = np.sqrt(2 * jonswap(w, hs, tp, gamma) * dw)
    a *= (hs / 4.0) / math.sqrt(np.sum(a**2) / 2)
    phase = rng.uniform(0.0, 2 * math.pi, components)
    if spreading_rad > 0:
        s = spreading_exponent(spreading_rad)
        grid = np.linspace(-math.pi, math.pi, 4001)
        cdf = np.cumsum(np.cos(grid / 2) ** (2 * s))
        cdf /= cdf[-1]
        dirs = direction_rad + np.interp(rng.uniform(size=components), cdf, grid)
    else:
        dirs = np.full(components, direction_rad)
    out = np.zeros((len(SEA_FIELDS), n_max))
    out[0, :components] = a
    out[1, :components] = w
    out[2, :components] = w**2 / GRAVITY
    out[3, :components] = dirs
    out[4, :components] = phase
    return out


def regular(height_m: float, length_m: float, direction_rad: float) -> np.ndarray:
    """A regular Airy wave as one component (:data:`SEA_FIELDS` x 1)."""
    k = 2 * math.pi / length_m
    return np.array([[height_m / 2], [math.sqrt(GRAVITY * k)], [k], [direction_rad], [0.0]])


def equivalent_regular(sea: np.ndarray) -> tuple[float, float, float]:
    """(amplitude m, frequency rad/s, direction rad) of the regular wave with the same mean
    square elevation and the same mean square heave velocity (at zero speed) as ``sea``:
    the wave the wave-averaged model uses for the mean thrust of an irregular sea."""
    a, w, _, b, _ = sea
    m0 = float(np.sum(a**2))
    if m0 <= 0:
        return 0.0, 0.0, 0.0
    w_eq = math.sqrt(float(np.sum(a**2 * w**2)) / m0)
    b_eq = math.atan2(float(np.sum(a**2 * np.sin(b))), float(np.sum(a**2 * np.cos(b))))
    return math.sqrt(m0), w_eq, b_eq


def stokes_drift(sea: np.ndarray) -> tuple[float, float]:
    """Surface Stokes drift (north, east; m/s) of a sea: sum of w_i k_i a_i^2 along each
    component's direction (deep water, at the surface)."""
    a, w, k, b, _ = sea
    s = w * k * a**2
    return float(np.sum(s * np.cos(b))), float(np.sum(s * np.sin(b)))
