"""Measured physics checks of the plant (issue 23): straight-running speed against the sea
state, thrust in head and following seas, drift without thrust against the Stokes drift,
umbilical tension and slack, and the wave-averaged design model's yaw rate against the
wave-resolved plant's.

Every measurement builds ordinary studies (:func:`~wdr_control.settings.study.study_from_data`,
the study-file format, so a new plant's defaults apply unchanged), runs them with
:func:`~wdr_control.simulation.simulate` and an open-loop rudder schedule, and reads the
recorded columns (``u_float_mps``, ``thrust_n``, ``tension_n``, ...).  Each function returns
plain dicts: ``rows`` (one per run or pair of runs) and, where the issue states one, a
``criterion`` (``value``, ``limit``, ``met``).  SI units and radians inside; the returned rows
carry degrees only in keys ending ``_deg`` (as the recorded columns do).
``benchmarks/physics_tables.py`` prints them as markdown tables.

Conventions: headings and wave directions are clockwise from north, a wave direction is the
direction the waves travel *toward*; "following seas" = waves travelling along the robot's
heading (relative direction 0 deg), "head seas" = against it (180 deg).  The robot starts at
rest unless a function says otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import TrimError
from .metrics import min_tension, slack_fraction
from .model import ModelParams, sea
from .model.wdr import make_sea, peak_enhancement
from .settings.locate import shipped_file
from .settings.study import Study, study_from_data
from .simulation import SimResult, simulate, study_envs

#: Plant step (s) of every run (the shipped studies' step).
DT_S = 0.05
#: Default run length (s) of the straight-running and drift runs; the mean is over the last half.
DURATION_S = 300.0
#: Run length (s) of the drift runs and the time (s) after which their drift is measured.
DRIFT_DURATION_S, DRIFT_SETTLE_S = 3600.0, 300.0
#: Reference sea of the paper (Sec. 4): regular wave height (m) and length (m).
REFERENCE_H_M, REFERENCE_LAMBDA_M = 0.2, 8.0
#: JONSWAP peak period (s) of the irregular seas: peak wave length g Tp^2 / 2 pi = 8.26 m,
#: about the reference sea's.
JONSWAP_TP_S = 2.3
#: The study file the checks' studies pretend to come from (for messages; nothing is read or
#: written there).
_STUDY_PATH = Path("physics_check.toml")


# -- building and running ------------------------------------------------------------------


def regular_waves(height_m: float, length_m: float, direction_deg: float = 0.0) -> dict[str, Any]:
    """A ``[waves]`` table of a regular wave (height m, length m, direction deg)."""
    return {"height_m": float(height_m), "length_m": float(length_m), "direction_deg": float(direction_deg)}


def jonswap_waves(
    hs_m: float, tp_s: float = JONSWAP_TP_S, direction_deg: float = 0.0, seed: int = 1, components: int = 100
) -> dict[str, Any]:
    """A ``[waves]`` table of a long-crested JONSWAP sea (Hs m, Tp s, gamma 3.3)."""
    return {
        "spectrum": "jonswap",
        "significant_height_m": float(hs_m),
        "peak_period_s": float(tp_s),
        "direction_deg": float(direction_deg),
        "seed": int(seed),
        "components": int(components),
    }


def make_study(
    waves: dict[str, Any] | None,
    *,
    duration_s: float = DURATION_S,
    heading_deg: float = 0.0,
    rudder_deg: Sequence[tuple[float, float]] = ((0.0, 0.0),),
    initial_speed_mps: float = 0.0,
    vehicle: str | Path | None = None,
    plant: ModelParams | None = None,
    variant: str = "resolved",
    dt_s: float = DT_S,
) -> Study:
    """A study of one open-loop run (controller ``"open-loop"``, the rudder schedule
    ``rudder_deg = [(t_s, deg), ...]``).

    Parameters
    ----------
    waves : dict or None
        The ``[waves]`` table (:func:`regular_waves`, :func:`jonswap_waves`); None: calm water.
    heading_deg : float
        Initial heading of float and glider (deg).
    initial_speed_mps : float
        Initial surge speed (m/s); 0: from rest.
    vehicle : path, optional
        Model file (default: the shipped ``ocean_rambler``, whatever the working folder holds);
        the design model and the plant.
    plant : ModelParams, optional
        A vehicle that replaces the file's as both design model and plant (e.g.
        :func:`without_thrust`).
    variant : str
        ``"resolved"`` (the plant) or ``"averaged"`` (the wave-averaged design model as the
        plant, ``Study.plant_variant``).
    """
    data: dict[str, Any] = {
        "name": "physics-check",
        "model": str(Path(vehicle).resolve() if vehicle is not None else shipped_file("models", "ocean_rambler")),
        "duration_s": float(duration_s),
        "dt_s": float(dt_s),
        "initial": {
            "heading_float_deg": float(heading_deg),
            "heading_glider_deg": float(heading_deg),
            "speed_mps": float(initial_speed_mps),
        },
        "controllers": [
            {"name": "open-loop", "type": "open-loop", "rudder_deg": [[float(t), float(d)] for t, d in rudder_deg]}
        ],
    }
    if waves is not None:
        data["waves"] = dict(waves)
    study = study_from_data(data, _STUDY_PATH)
    if plant is not None:
        study = replace(study, model=plant, plant_model=plant)
    if variant != "resolved":
        study = replace(study, plant_variant=variant)
    return study


def run(study: Study) -> SimResult:
    """The study's (first) controller simulated on its plant."""
    return simulate(study, study.controllers[0])


def without_thrust(P: ModelParams) -> ModelParams:
    """A copy of the vehicle whose thrust is zero (for the drift check), under either closure:
    the table closure (``hydrodynamics.foil_thrust``) scales with the Table 2 values, the foil
    closure (``foils.foil_forces``) with the foil area, so both are set to zero.  This is the
    one place to change when a thrust closure is added; :func:`drift_without_thrust` reports
    the largest recorded |thrust| so that a closure this does not switch off shows.
    """
    return replace(P, thrust_table=tuple(tuple(0.0 for _ in row) for row in P.thrust_table), foil_area=0.0)


# -- reading a run ---------------------------------------------------------------------------


def tail_mask(t_s: np.ndarray, tail_s: float) -> np.ndarray:
    """Samples of the last ``tail_s`` seconds of a run (``t >= t_end - tail_s``)."""
    t = np.asarray(t_s, float)
    return t >= t[-1] - tail_s - 1e-9


def window_mask(t_s: np.ndarray, t0_s: float, t1_s: float) -> np.ndarray:
    """Samples with ``t0_s <= t <= t1_s`` (s)."""
    t = np.asarray(t_s, float)
    return (t >= t0_s - 1e-9) & (t <= t1_s + 1e-9)


def drift_velocity(t_s, north_m, east_m, direction_rad: float) -> tuple[float, float]:
    """Mean drift (m/s) of a point along and across (to starboard of) ``direction_rad``: the
    least-squares slopes of its position against time (insensitive to the wave-period
    oscillation, unlike an end-point difference)."""
    t = np.asarray(t_s, float)
    c, s = math.cos(direction_rad), math.sin(direction_rad)
    along = np.asarray(north_m, float) * c + np.asarray(east_m, float) * s
    across = -np.asarray(north_m, float) * s + np.asarray(east_m, float) * c
    return float(np.polyfit(t, along, 1)[0]), float(np.polyfit(t, across, 1)[0])


def umbilical_stats(tension_n) -> dict[str, float]:
    """Minimum umbilical tension (N) and slack fraction (share of the samples with tension
    <= :data:`~wdr_control.metrics.SLACK_TENSION_N`) of a recorded tension series (the
    figures ``metrics.json`` reports, :func:`~wdr_control.metrics.result_metrics`)."""
    return {"min_tension_n": min_tension(tension_n), "slack_fraction": slack_fraction(tension_n)}


def straight_running(res: SimResult, tail_s: float) -> dict[str, float]:
    """Figures of a straight run over its last ``tail_s`` s: mean float surge speed (m/s,
    over ground), mean glider surge speed, mean thrust (N), the heading drift of the float
    over the whole run (deg, end minus start), and the whole run's :func:`umbilical_stats`."""
    c = res.columns
    m = tail_mask(c["t_s"], tail_s)
    psi = np.unwrap(np.radians(c["psi_float_deg"]))
    return {
        "speed_mps": float(np.mean(c["u_float_mps"][m])),
        "glider_speed_mps": float(np.mean(c["u_glider_mps"][m])),
        "thrust_n": float(np.mean(c["thrust_n"][m])),
        "heading_drift_deg": math.degrees(float(psi[-1] - psi[0])),
        **umbilical_stats(c["tension_n"]),
    }


def _tail(duration_s: float) -> float:
    return duration_s / 2.0


# -- 1-3: straight-running speed and thrust ----------------------------------------------------


def speed_vs_height(
    heights_m: Iterable[float] = (0.1, 0.2, 0.3, 0.4, 0.5),
    length_m: float = REFERENCE_LAMBDA_M,
    duration_s: float = DURATION_S,
    vehicle: str | Path | None = None,
) -> dict[str, Any]:
    """Straight-running speed against the regular wave height in following seas (robot heading
    = wave direction = 0, rudder 0, from rest): mean float speed over the last half of each
    run.  Criterion (saturation): the speed gain from H 0.4 to 0.5 m is less than a third of
    the gain from 0.1 to 0.2 m (``value`` = gain(0.4 -> 0.5) / gain(0.1 -> 0.2), limit 1/3)."""
    rows = []
    for h in heights_m:
        res = run(make_study(regular_waves(h, length_m), duration_s=duration_s, vehicle=vehicle))
        rows.append({"height_m": float(h), "length_m": float(length_m), **straight_running(res, _tail(duration_s))})
    speed = {round(r["height_m"], 9): r["speed_mps"] for r in rows}
    value = None
    if all(h in speed for h in (0.1, 0.2, 0.4, 0.5)):
        value = (speed[0.5] - speed[0.4]) / (speed[0.2] - speed[0.1])
    return {"rows": rows, "criterion": _criterion("gain(0.4->0.5 m) / gain(0.1->0.2 m)", value, "<", 1.0 / 3.0)}


def speed_vs_length(
    lengths_m: Iterable[float] = (4.0, 6.0, 8.0, 10.0, 12.0, 16.0, 20.0, 25.0),
    height_m: float = REFERENCE_H_M,
    duration_s: float = DURATION_S,
    vehicle: str | Path | None = None,
) -> dict[str, Any]:
    """Straight-running speed against the regular wave length at height ``height_m``,
    following seas, rudder 0, from rest.  Criterion: the speed falls monotonically from
    lambda 6 m to 25 m (``value`` = the largest rise between neighbours in that range, m/s;
    limit 0)."""
    rows = []
    for lam in lengths_m:
        res = run(make_study(regular_waves(height_m, lam), duration_s=duration_s, vehicle=vehicle))
        rows.append({"height_m": float(height_m), "length_m": float(lam), **straight_running(res, _tail(duration_s))})
    band = sorted((r["length_m"], r["speed_mps"]) for r in rows if 6.0 - 1e-9 <= r["length_m"] <= 25.0 + 1e-9)
    value = max((b[1] - a[1] for a, b in zip(band, band[1:])), default=None)
    return {"rows": rows, "criterion": _criterion("largest speed rise, lambda 6..25 m (m/s)", value, "<", 0.0)}


def thrust_head_vs_following(
    heights_m: Iterable[float] = (0.2, 0.3),
    length_m: float = 4.0,
    duration_s: float = DURATION_S,
    vehicle: str | Path | None = None,
) -> dict[str, Any]:
    """Mean thrust (last half of a run, rudder 0, from rest) in head seas (waves toward 180
    deg of the heading) and following seas (toward the heading) at wave length ``length_m``.
    Criterion: head / following thrust <= 1.2 at every height (``value`` = the largest ratio)."""
    rows = []
    for h in heights_m:
        fig = {}
        for label, wave_dir in (("following", 0.0), ("head", 180.0)):
            res = run(make_study(regular_waves(h, length_m, wave_dir), duration_s=duration_s, vehicle=vehicle))
            fig[label] = straight_running(res, _tail(duration_s))
        fol, head = fig["following"], fig["head"]
        rows.append(
            {
                "height_m": float(h),
                "length_m": float(length_m),
                "thrust_following_n": fol["thrust_n"],
                "thrust_head_n": head["thrust_n"],
                "ratio": head["thrust_n"] / fol["thrust_n"] if fol["thrust_n"] else math.nan,
                "speed_following_mps": fol["speed_mps"],
                "speed_head_mps": head["speed_mps"],
                "min_tension_following_n": fol["min_tension_n"],
                "min_tension_head_n": head["min_tension_n"],
                "slack_fraction_following": fol["slack_fraction"],
                "slack_fraction_head": head["slack_fraction"],
            }
        )
    value = max((r["ratio"] for r in rows), default=None)
    return {"rows": rows, "criterion": _criterion("largest head / following thrust", value, "<=", 1.2)}


# -- 4: drift without thrust -------------------------------------------------------------------


def drift_without_thrust(
    duration_s: float = DRIFT_DURATION_S,
    vehicle: str | Path | None = None,
    seas: Sequence[tuple[str, dict[str, Any]]] | None = None,
    settle_s: float = DRIFT_SETTLE_S,
) -> dict[str, Any]:
    """Drift of the robot with its thrust switched off (:func:`without_thrust`), rudder 0,
    from rest, heading along the waves (the sea's ``direction_deg``): the mean drift velocity
    of the float hinge along the wave direction from ``settle_s`` to the end of the run
    (:func:`drift_velocity`), against the surface Stokes drift of the environment vector
    (``stokes_north_mps``, ``stokes_east_mps`` of ``make_env``, projected on the wave
    direction) and, for a JONSWAP sea, against the spectrum's full integral
    (:func:`~wdr_control.model.sea.spectral_stokes_drift`; ``stokes_band_mps``: the sum over
    the synthesised components, which hold only the synthesis band).  ``seas``: (label,
    ``[waves]`` table) pairs, default a regular wave H 0.2 m, lambda 8 m and a long-crested
    JONSWAP sea Hs 0.2 m, Tp 2.3 s.  Criterion:
    |drift / Stokes drift (environment) - 1| <= 0.05 in every sea (``value`` = the largest
    deviation).

    The drift settles within about 100 s; in the irregular sea the wave groups make it wander
    (+-2 % over seeds 1-3 in 3300 s, +-3 % in 1500 s), hence the long default run.  Heading
    along the waves is an equilibrium by mirror symmetry in a long-crested sea, but not a
    stable one: the float, held back at its bow hinge by the glider, would rather trail
    downstream (heading against the waves); ``heading_drift_deg`` shows when it turns."""
    from .model import ENV_IX

    if seas is None:
        seas = (
            ("regular H 0.2 m, lambda 8 m", regular_waves(REFERENCE_H_M, REFERENCE_LAMBDA_M)),
            (f"JONSWAP Hs 0.2 m, Tp {JONSWAP_TP_S:g} s", jonswap_waves(0.2)),
        )
    rows = []
    for label, waves in seas:
        kw = dict(duration_s=duration_s, heading_deg=waves.get("direction_deg", 0.0), vehicle=vehicle)
        study = make_study(waves, **kw, plant=without_thrust(make_study(waves, **kw).plant_model))
        res = run(study)
        c = res.columns
        beta = study.waves.direction_rad
        m = window_mask(c["t_s"], min(settle_s, duration_s / 2), duration_s)
        along, across = drift_velocity(c["t_s"][m], c["float_north_m"][m], c["float_east_m"][m], beta)
        env, _ = study_envs(study)
        stokes = float(
            env[ENV_IX["stokes_north_mps"]] * math.cos(beta) + env[ENV_IX["stokes_east_mps"]] * math.sin(beta)
        )
        spectral = band = None
        w = study.waves
        if w.spectrum != "regular":
            hs, tp, gamma = w.significant_height_m, w.peak_period_s, peak_enhancement(w)
            n, e = sea.spectral_stokes_drift(hs, tp, gamma, beta, w.spreading_rad)
            spectral = n * math.cos(beta) + e * math.sin(beta)
            n, e = sea.stokes_drift(make_sea(w))  # what the synthesised components carry
            band = n * math.cos(beta) + e * math.sin(beta)
        rows.append(
            {
                "sea": label,
                "drift_along_mps": along,
                "drift_across_mps": across,
                "stokes_env_mps": stokes,
                "ratio_env": along / stokes if stokes else math.nan,
                "stokes_spectral_mps": spectral,
                "ratio_spectral": along / spectral if spectral else None,
                "stokes_band_mps": band,
                "max_abs_thrust_n": float(np.max(np.abs(c["thrust_n"]))),
                "heading_drift_deg": float(
                    np.degrees(np.unwrap(np.radians(c["psi_float_deg"])))[-1] - c["psi_float_deg"][0]
                ),
                **umbilical_stats(c["tension_n"]),
            }
        )
    value = max((abs(r["ratio_env"] - 1.0) for r in rows), default=None)
    return {"rows": rows, "criterion": _criterion("largest |drift / Stokes drift (env) - 1|", value, "<=", 0.05)}


# -- 5: umbilical ------------------------------------------------------------------------------


def umbilical(
    duration_s: float = DURATION_S,
    vehicle: str | Path | None = None,
    seas: Sequence[tuple[str, dict[str, Any]]] | None = None,
) -> dict[str, Any]:
    """Minimum umbilical tension (N) and slack fraction of straight runs (rudder 0, from rest,
    heading 0) in ``seas`` ((label, ``[waves]`` table) pairs; default the sweep box's steep
    corners and beyond: regular H 0.3 m at lambda 4 m head and following, H 0.4 m at lambda 8
    m, and long-crested JONSWAP seas Hs 0.3 and 0.5 m, Tp 2.3 s).  Criterion: minimum tension
    >= 0 in every run (``value`` = the smallest minimum, N)."""
    if seas is None:
        seas = (
            ("regular H 0.3 m, lambda 4 m, following", regular_waves(0.3, 4.0, 0.0)),
            ("regular H 0.3 m, lambda 4 m, head", regular_waves(0.3, 4.0, 180.0)),
            ("regular H 0.4 m, lambda 8 m, following", regular_waves(0.4, 8.0, 0.0)),
            (f"JONSWAP Hs 0.3 m, Tp {JONSWAP_TP_S:g} s", jonswap_waves(0.3)),
            (f"JONSWAP Hs 0.5 m, Tp {JONSWAP_TP_S:g} s", jonswap_waves(0.5)),
        )
    rows = []
    for label, waves in seas:
        res = run(make_study(waves, duration_s=duration_s, vehicle=vehicle))
        rows.append({"sea": label, **straight_running(res, _tail(duration_s))})
    value = min((r["min_tension_n"] for r in rows), default=None)
    return {"rows": rows, "criterion": _criterion("smallest minimum tension (N)", value, ">=", 0.0)}


def umbilical_summary(tables: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """Minimum tension and slack fraction of every run of the other tables (one row per run:
    table, run label, min_tension_n, slack_fraction), for the umbilical table."""
    out = []
    for name, tab in tables.items():
        for r in tab.get("rows", []):
            if "min_tension_n" in r:
                label = r.get("sea") or f"H {r['height_m']:g} m, lambda {r['length_m']:g} m"
                stats = {k: r[k] for k in ("min_tension_n", "slack_fraction")}
                out.append({"table": name, "run": label, **stats})
            for side in ("following", "head"):
                if f"min_tension_{side}_n" in r:
                    out.append(
                        {
                            "table": name,
                            "run": f"H {r['height_m']:g} m, lambda {r['length_m']:g} m, {side}",
                            "min_tension_n": r[f"min_tension_{side}_n"],
                            "slack_fraction": r[f"slack_fraction_{side}"],
                        }
                    )
    return out


# -- 6: averaged model against the plant -------------------------------------------------------


def trim_speed(study: Study) -> float:
    """Straight-running surge speed (m/s) of the wave-averaged model at the study's initial
    float heading (:func:`~wdr_control.linear.trim.trim`); 0 when no trim exists."""
    from .linear.trim import trim

    env, _ = study_envs(study)
    try:
        return trim(study.plant_model, env, study.initial.heading_float_rad).speed_mps
    except TrimError:
        return 0.0


def yaw_rate_step(
    wave_dir_deg: float,
    rudder_deg: float,
    variant: str,
    *,
    height_m: float = REFERENCE_H_M,
    length_m: float = REFERENCE_LAMBDA_M,
    step_s: float = 60.0,
    window_s: tuple[float, float] = (20.0, 60.0),
    vehicle: str | Path | None = None,
) -> dict[str, float]:
    """Float yaw rate after a rudder step, on one model ``variant`` (``"resolved"``: the plant;
    ``"averaged"``: the design model).

    The measurement: heading 0, regular waves travelling toward ``wave_dir_deg`` (relative to
    the initial heading; 0 following, 180 head seas), the robot starts at the wave-averaged
    model's trim speed (:func:`trim_speed`) with the rudder at 0, the rudder steps to
    ``rudder_deg`` at ``step_s`` (rate-limited by the actuator), and the figure is the mean
    float yaw rate ``r_float`` over ``window_s`` after the step (the same window for both
    models).  The heading turns during the window (about 120 deg at 3 deg/s over 40 s), so the
    relative wave direction is the one at the start (with the rudder at 0 rather than the trim
    rudder the heading drifts by about 5 deg before the step in oblique seas:
    ``heading_at_step_deg``).  Returns ``yaw_rate_deg_s``, the heading turned in the window
    (deg), the float heading at the step (deg), the mean float speed in the window (m/s) and
    the initial speed (m/s)."""
    duration = step_s + window_s[1]
    waves = regular_waves(height_m, length_m, wave_dir_deg)
    base = make_study(waves, duration_s=duration, vehicle=vehicle)
    u0 = trim_speed(base)
    schedule = ((0.0, 0.0), (step_s, rudder_deg))
    study = make_study(
        waves, duration_s=duration, rudder_deg=schedule, initial_speed_mps=u0, vehicle=vehicle, variant=variant
    )
    c = run(study).columns
    m = window_mask(c["t_s"], step_s + window_s[0], step_s + window_s[1])
    psi = np.degrees(np.unwrap(np.radians(c["psi_float_deg"])))
    at_step = float(np.interp(step_s, c["t_s"], psi))
    return {
        "yaw_rate_deg_s": float(np.mean(c["r_float_deg_s"][m])),
        "turned_deg": float(psi[m][-1] - psi[m][0]),
        "heading_at_step_deg": at_step,
        "speed_mps": float(np.mean(c["u_float_mps"][m])),
        "initial_speed_mps": u0,
    }


def yaw_rate_averaged_vs_plant(
    wave_dirs_deg: Iterable[float] = (0.0, 45.0, 90.0, 135.0, 180.0),
    rudders_deg: Iterable[float] = (20.0, -20.0),
    step_s: float = 60.0,
    window_s: tuple[float, float] = (20.0, 60.0),
    vehicle: str | Path | None = None,
) -> dict[str, Any]:
    """:func:`yaw_rate_step` on the plant and on the wave-averaged model for every wave
    direction and rudder (H 0.2 m, lambda 8 m); relative error = averaged / plant - 1.
    Criterion: |relative error| <= 0.07 everywhere (``value`` = the largest)."""
    rows = []
    rudders = tuple(rudders_deg)
    for wd in wave_dirs_deg:
        for rd in rudders:
            kw = dict(step_s=step_s, window_s=window_s, vehicle=vehicle)
            p = yaw_rate_step(wd, rd, "resolved", **kw)
            a = yaw_rate_step(wd, rd, "averaged", **kw)
            rows.append(
                {
                    "wave_dir_deg": float(wd),
                    "rudder_deg": float(rd),
                    "plant_deg_s": p["yaw_rate_deg_s"],
                    "averaged_deg_s": a["yaw_rate_deg_s"],
                    "rel_error": a["yaw_rate_deg_s"] / p["yaw_rate_deg_s"] - 1.0 if p["yaw_rate_deg_s"] else math.nan,
                    "plant_turned_deg": p["turned_deg"],
                    "plant_heading_at_step_deg": p["heading_at_step_deg"],
                    "averaged_heading_at_step_deg": a["heading_at_step_deg"],
                    "plant_speed_mps": p["speed_mps"],
                    "averaged_speed_mps": a["speed_mps"],
                    "initial_speed_mps": p["initial_speed_mps"],
                }
            )
    value = max((abs(r["rel_error"]) for r in rows), default=None)
    return {
        "rows": rows,
        "step_s": step_s,
        "window_s": [step_s + window_s[0], step_s + window_s[1]],
        "criterion": _criterion("largest |averaged / plant yaw rate - 1|", value, "<=", 0.07),
    }


def _criterion(name: str, value: float | None, op: str, limit: float) -> dict[str, Any]:
    """``{"name", "value", "op", "limit", "met"}`` (``met`` None when not measured)."""
    ok = {"<": lambda v: v < limit, "<=": lambda v: v <= limit, ">=": lambda v: v >= limit}[op]
    met = None if value is None or not math.isfinite(value) else bool(ok(value))
    return {"name": name, "value": value, "op": op, "limit": limit, "met": met}


# -- calibration of the wave-averaged model -----------------------------------------------

#: Wave lengths (m) of the shipped ``[hydro] averaged_orbital_ratio_table``.
ORBITAL_TABLE_LENGTHS_M = (4.0, 5.0, 6.5, 8.0, 10.0, 12.0, 16.0, 20.0, 25.0)


def orbital_ratio_table(
    vehicle: str | Path | None = None,
    lengths_m: Iterable[float] = ORBITAL_TABLE_LENGTHS_M,
    height_m: float = REFERENCE_H_M,
    duration_s: float = 400.0,
    tail_s: float = 200.0,
) -> list[list[float]]:
    """The wave-averaged model's ``[hydro] averaged_orbital_ratio_table`` measured on the
    plant of ``vehicle``: per wave length, the float's relative surge-flow amplitude over the
    surface orbital velocity amplitude ``a omega``, ``sqrt(2) std(u_F_rel) / (a omega)`` over
    the last ``tail_s`` of a straight run from rest (rudder 0, heading 0) of ``duration_s``,
    with the waves (travelling toward the heading) and against them (docs/model.md, "The sea
    as the heading controller sees it").  Rows ``[length_m, r_with, r_against]``."""
    from types import SimpleNamespace

    from .model import OUT_IX, make_env
    from .plant.compiled_plant import Plant
    from .settings.model_file import load_model_file

    P = load_model_file(vehicle or shipped_file("models", "ocean_rambler"))
    block = 200
    n_blocks, n_tail = int(round(duration_s / (block * DT_S))), int(round(tail_s / (block * DT_S)))
    plant = Plant.get(P, "resolved", DT_S)
    rows = []
    for lam in lengths_m:
        k = 2 * math.pi / lam
        amp_orbital = height_m / 2 * math.sqrt(sea.GRAVITY * k)
        row = [float(lam)]
        for direction in (0.0, math.pi):
            env = make_env(P, SimpleNamespace(height_m=height_m, length_m=lam, direction_rad=direction), None)
            stepper = plant.stepper(block, env)
            stepper.xa[:] = plant.initial(np.zeros(12))
            flow = []
            for b in range(n_blocks):
                stepper.advance(0.0)
                if b >= n_blocks - n_tail:
                    flow.append(plant.outputs_over(stepper.traj, env)[OUT_IX["u_F_rel"], :])
            row.append(float(math.sqrt(2) * np.std(np.concatenate(flow)) / amp_orbital))
        rows.append(row)
    return rows
