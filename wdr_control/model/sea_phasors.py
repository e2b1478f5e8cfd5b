"""The sea's phase at the float as unit phasors (cos chi, sin chi), exact or advanced from a
reference (CasADi expressions).

The phase of component ``i`` at a horizontal point ``p`` (NED, m) and time ``t`` (s) is
(Airy, deep water; docs/model.md "Waves and sea")::

    chi_i(p, t) = k_i (p . d_i) - omega_i t + phase_i,    d_i = (cos b_i, sin b_i)

The model needs cos and sin of ``chi_i`` at two points of the float: its hinge and its centre
of lateral resistance (first-order wave yaw moment).  Evaluated directly that is a sine and a
cosine per point, component and right-hand-side evaluation, which is most of the cost of an
irregular sea of ~100 components.

A **reference** holds the phasors at both points at one state and time (the start of a plant
step).  :func:`advance_in_time` rotates them exactly to a later time by the constant rotation
``omega_i tau`` (no trigonometry when cos/sin of ``omega_i tau`` are given), and
:func:`at_points` corrects them for the small displacement of each point since the reference,
``delta_i = k_i d_i . (p - p_ref)``, with Taylor polynomials (:func:`_rotate`).  Within one
plant step of ``h`` s the displacement is at most ``h |v|``, so ``|delta_i| <= k_i h |v| =
omega_i h (omega_i |v| / g)``; the float's speed over ground stays below 1 m/s and
``omega_i <= 19 rad/s`` (peak periods >= 1 s), so ``|delta_i| <= 2 omega_i h`` and the
series' error ``delta**9 / 9!`` is below RK4's own local error ``(omega_i h)**5 / 120`` for
every ``omega_i h <= 1``: the step is as accurate as with the direct evaluation (measured
in ``tests/test_sea_phasors.py``; in the benchmark's sea, ``|delta| < 0.2`` and the two
agree to rounding).  At the reference point itself ``delta`` is
symbolically zero and CasADi folds the series away, so :func:`exact` costs no more than the
direct evaluation.

Reference layout (one flat column, ``n`` components): ``[cos chi_h (n), sin chi_h (n),
cos chi_c (n), sin chi_c (n), p_h (2), p_c (2)]`` with ``h`` the hinge, ``c`` the centre of
lateral resistance, positions north/east in m.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca


def reference_size(n: int) -> int:
    """Length of the reference vector of a sea of ``n`` components."""
    return 4 * n + 4


def exact(k, cb, sb, om, ph, p_h, p_c, t) -> Any:
    """The reference at points ``p_h``, ``p_c`` (north, east; m) and time ``t`` (s), evaluated
    directly: ``k`` (rad/m), ``cb``/``sb`` (cos/sin of the direction travelled toward),
    ``om`` (rad/s) and ``ph`` (rad) are the components' rows (any CasADi type, or numbers
    for a single regular wave)."""
    chi_h = k * (p_h[0] * cb + p_h[1] * sb) - om * t + ph
    chi_c = k * (p_c[0] * cb + p_c[1] * sb) - om * t + ph
    return ca.vertcat(ca.cos(chi_h), ca.sin(chi_h), ca.cos(chi_c), ca.sin(chi_c), p_h[0], p_h[1], p_c[0], p_c[1])


def _split(ref, n: int):
    return [ref[i * n : (i + 1) * n] for i in range(4)], ref[4 * n : 4 * n + 4]


def advance_in_time(ref, cos_wt, sin_wt, n: int) -> Any:
    """The reference ``tau`` seconds later at the same points: every phase moves by
    ``-omega_i tau``; ``cos_wt``/``sin_wt`` are cos/sin of ``omega_i tau`` (n each)."""
    (ch, sh, cc, sc), pos = _split(ref, n)
    return ca.vertcat(
        ch * cos_wt + sh * sin_wt,
        sh * cos_wt - ch * sin_wt,
        cc * cos_wt + sc * sin_wt,
        sc * cos_wt - cc * sin_wt,
        pos,
    )


def double_time(cos_wt, sin_wt) -> tuple[Any, Any]:
    """cos/sin of ``2 omega tau`` from cos/sin of ``omega tau`` (double-angle formulas)."""
    return 1 - 2 * sin_wt**2, 2 * sin_wt * cos_wt


#: Taylor coefficients of ``sin(d) / d`` and ``cos(d)`` in powers of ``d**2`` (degree 7 and 8
#: in ``d``), as doubles: :func:`_rotate` multiplies by them (no divisions)
_SIN_COEF = tuple((-1) ** j / math.factorial(2 * j + 1) for j in range(4))
_COS_COEF = tuple((-1) ** j / math.factorial(2 * j) for j in range(5))


def _horner(coef, z) -> Any:
    """``coef[0] + z * (coef[1] + z * (...))``."""
    acc = coef[-1]
    for c in reversed(coef[:-1]):
        acc = c + z * acc
    return acc


def _rotate(c, s, delta) -> tuple[Any, Any]:
    """(cos, sin) of ``chi + delta`` from (cos, sin) of ``chi`` and a small ``delta`` (rad):
    Taylor polynomials of degree 7 (sine) and 8 (cosine) in Horner form in ``delta**2``
    (7 and 9 operations, no division), truncation error below ``delta**9 / 9!`` (2.8e-6 at
    1 rad, 1.1e-11 at 0.25 rad); the rounding of the coefficients and the evaluation adds a
    few units in the last place."""
    d2 = delta * delta
    sin_d = delta * _horner(_SIN_COEF, d2)
    cos_d = _horner(_COS_COEF, d2)
    return c * cos_d - s * sin_d, s * cos_d + c * sin_d


def at_points(ref, k, cb, sb, p_h, p_c, n: int) -> tuple[Any, Any, Any, Any]:
    """(cos chi_h, sin chi_h, cos chi_c, sin chi_c) at the points ``p_h``, ``p_c`` (north,
    east; m) at the reference's time, from the reference by the displacement series."""
    (ch, sh, cc, sc), pos = _split(ref, n)
    d_h = k * ((p_h[0] - pos[0]) * cb + (p_h[1] - pos[1]) * sb)
    d_c = k * ((p_c[0] - pos[2]) * cb + (p_c[1] - pos[3]) * sb)
    return (*_rotate(ch, sh, d_h), *_rotate(cc, sc, d_c))
