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


#: Most directions per frequency of a spread sea (see :func:`directions_per_frequency`).
DIRECTIONS_MAX = 5


def directions_per_frequency(components: int) -> int:
    """Directions M per frequency of a spread sea of ``components`` components: about one
    per 10 components, 2 to :data:`DIRECTIONS_MAX` (5 from 50 components on, 2 below 30),
    so that the sea keeps at least 10 frequencies once it has 20 components; 1 (the mean
    direction only: one component cannot spread) for a single component."""
    if components < 2:
        return 1
    return min(DIRECTIONS_MAX, max(2, components // 10))


def _spreading_cdf(spreading_rad: float, points: int = 20001) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Half of the cos^(2s)(theta/2) spreading on its own grid: offsets ``theta`` (rad, 0 to
    min(pi, 12 sigma)), the probability ``F`` of an offset in (0, theta) (0 to 1/2) and
    ``C``, the integral of cos over the same part (trapezoid rule on ``points`` points)."""
    s = spreading_exponent(spreading_rad)
    theta = np.linspace(0.0, min(math.pi, 12.0 * spreading_rad), points)
    pdf = np.cos(theta / 2) ** (2 * s)

    def cumulative(f):
        return np.concatenate([[0.0], np.cumsum((f[1:] + f[:-1]) / 2 * np.diff(theta))])

    F, C = cumulative(pdf), cumulative(pdf * np.cos(theta))
    return theta, F / (2 * F[-1]), C / (2 * F[-1])


def spread_offsets(spreading_rad: float, m: int) -> np.ndarray:
    """``m`` direction offsets (rad, ascending, symmetric about 0) that represent the
    cos^(2s)((theta - theta0)/2) spreading of directional standard deviation
    ``spreading_rad`` with equal energies.

    The spreading is cut into ``m`` strata of equal probability; each holds one direction,
    on its side of the mean, whose cosine is the stratum's mean cosine.  The offsets come in
    +- pairs, so the energy-weighted mean direction is exactly the mean, and their mean
    cosine is the spreading's, s/(s+1), so the spread sqrt(2 (1 - mean cos)) (the DNV
    directional standard deviation, :func:`spreading_exponent`) is exactly the requested
    one.  Odd ``m``: the middle stratum's direction is the mean itself (cosine 1, above its
    stratum's mean cosine); the pairs give up that excess equally, so the total still holds.
    """
    if m == 1 or spreading_rad <= 0:
        return np.zeros(m)
    theta, F, C = _spreading_cdf(spreading_rad)
    # the strata on the positive side, as probabilities F in (0, 1/2); odd m: the middle
    # stratum's positive half first
    edges = (np.arange(m // 2 + 1) + (m % 2) / 2) / m
    cos_mean = np.diff(np.interp(edges, F, C)) / np.diff(edges)
    if m % 2:
        c_mid = np.interp(edges[0], F, C) / edges[0]
        cos_mean -= (1.0 - c_mid) / (m - 1)
    half = np.arccos(np.clip(cos_mean, -1.0, 1.0))
    return np.concatenate([-half[::-1], np.zeros(m % 2), half])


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

    Long-crested (``spreading_rad = 0``): ``components`` frequencies, one per equal bin of
    ``BAND`` x peak frequency, drawn uniformly inside its bin (no repetition period), all
    travelling toward ``direction_rad``.  Spread (cos-2s about ``direction_rad``): the
    ``components`` split into ``n_f = components // M`` frequencies (bins as above) x
    ``M`` = :func:`directions_per_frequency` directions, the ``components - n_f M`` left
    over adding one direction each to the most energetic frequencies; the directions of a
    frequency are :func:`spread_offsets`, so every frequency's energy-weighted mean
    direction and directional spread are the requested ones.  Amplitudes: per frequency
    ``a = sqrt(2 S(w) dw)``, rescaled so that ``sum a^2 / 2 = hs^2 / 16`` exactly (4 sqrt(m0)
    = hs), shared equally by its directions (``a / sqrt(m)`` each); phases uniform and
    independent per component.  The same arguments give the same sea.

    Returns
    -------
    array (len(SEA_FIELDS), n_max)
        Rows :data:`SEA_FIELDS`; columns beyond ``components`` are zero.
    """
    if not 1 <= components <= n_max:
        raise ValueError(f"components must be 1..{n_max}, got {components}")
    rng = np.random.default_rng(seed)
    m = directions_per_frequency(components) if spreading_rad > 0 else 1
    n_f = components // m
    wp = 2 * math.pi / tp
    lo, hi = BAND[0] * wp, BAND[1] * wp
    dw = (hi - lo) / n_f
    w = lo + (np.arange(n_f) + rng.uniform(size=n_f)) * dw
    a = np.sqrt(2 * jonswap(w, hs, tp, gamma) * dw)
    a *= (hs / 4.0) / math.sqrt(np.sum(a**2) / 2)
    phase = rng.uniform(0.0, 2 * math.pi, components)
    if m > 1:
        counts = np.full(n_f, m)
        counts[np.argsort(-a, kind="stable")[: components - n_f * m]] += 1
        offsets = {c: spread_offsets(spreading_rad, int(c)) for c in set(counts.tolist())}
        dirs = direction_rad + np.concatenate([offsets[c] for c in counts])
        a, w = np.repeat(a / np.sqrt(counts), counts), np.repeat(w, counts)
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


#: Quadrature of :func:`spectral_stokes_drift`: Gauss-Legendre nodes per panel and the panel
#: edges as multiples of the peak frequency (geometric, split at the peak); beyond the last
#: edge the w^-2 tail of w^3 S(w) is integrated analytically.
_STOKES_NODES = 32
_STOKES_EDGES = np.concatenate([np.geomspace(0.2, 1.0, 9), np.geomspace(1.0, 20.0, 25)[1:]])


def spectral_moment_3(hs: float, tp: float, gamma: float) -> float:
    """Third spectral moment m3 = int_0^inf w^3 S(w) dw (m^2 rad^3/s^3) of the JONSWAP
    spectrum :func:`jonswap` (``gamma = 1``: Pierson-Moskowitz).

    Gauss-Legendre quadrature over 0.2..20 x the peak frequency (below 0.2 w_p the spectrum
    is below exp(-780) of its peak); beyond 20 w_p, S = (5/16) hs^2 w_p^4 w^-5 to within
    1e-5 (the peak enhancement is 1 there), so the tail is w_e^4 S(w_e) at the edge w_e.
    Relative error below 1e-6 for gamma 1..10 (tests/test_sea.py: against the closed form
    (5/16) hs^2 w_p^3 Gamma(5/4) 1.25^(-1/4) for gamma = 1 and an adaptive quadrature).
    """
    wp = 2 * math.pi / tp
    x, wt = np.polynomial.legendre.leggauss(_STOKES_NODES)
    lo, hi = wp * _STOKES_EDGES[:-1, None], wp * _STOKES_EDGES[1:, None]
    w = ((hi - lo) * x + hi + lo) / 2
    body = float(np.sum((hi - lo) / 2 * wt * w**3 * jonswap(w, hs, tp, gamma)))
    edge = wp * _STOKES_EDGES[-1]
    return body + edge**4 * float(jonswap(edge, hs, tp, gamma))


def spreading_mean_cosine(spreading_rad: float) -> float:
    """Mean of cos(theta - theta0) over the cos^(2s)((theta - theta0)/2) spreading of
    directional standard deviation ``spreading_rad``: s / (s + 1) (1 when long-crested)."""
    if spreading_rad <= 0:
        return 1.0
    s = spreading_exponent(spreading_rad)
    return s / (s + 1.0)


def spectral_stokes_drift(
    hs: float, tp: float, gamma: float, direction_rad: float, spreading_rad: float
) -> tuple[float, float]:
    """Surface Stokes drift (north, east; m/s) of the requested directional sea, deep water:
    (2/g) m3 (:func:`spectral_moment_3`) times the spreading's mean cosine
    (:func:`spreading_mean_cosine`), along ``direction_rad``.

    Unlike :func:`stokes_drift` of the synthesised components, which hold only ``BAND``
    (0.5..3 x the peak frequency), this covers the whole spectrum: the band misses a third of
    the drift (its high-frequency tail carries w^3 S ~ w^-2)."""
    u = 2.0 / GRAVITY * spectral_moment_3(hs, tp, gamma) * spreading_mean_cosine(spreading_rad)
    return u * math.cos(direction_rad), u * math.sin(direction_rad)
