"""The float that yields to the umbilical (docs/model.md, "A float that yields"): the
buoyancy law, the unloaded float on the wave surface, and short plant runs."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from wdr_control.model.float_heave import buoyancy_change, heave_acceleration
from wdr_control.model.sea import GRAVITY
from wdr_control.settings import load_model_file, shipped_file
from wdr_control.settings.study import study_from_data
from wdr_control.settings.toml_reader import read_toml
from wdr_control.simulation import simulate


@pytest.fixture(scope="module")
def P():
    return load_model_file(shipped_file("models", "ocean_rambler")).with_options(float_heave="yielding")


def test_buoyancy_is_the_waterplane_spring_between_the_float_leaving_the_water_and_going_under(P):
    k = P.rho * GRAVITY * P.float_waterplane_area
    for s in (-0.02, 0.0, 0.03):  # well inside the limits: rho g A_wp s
        assert float(buoyancy_change(P, s)) == pytest.approx(k * s, abs=1e-6)
    assert float(buoyancy_change(P, 5.0)) == pytest.approx(P.float_reserve_buoyancy, rel=1e-9)
    assert float(buoyancy_change(P, -5.0)) == pytest.approx(-(P.m_F * GRAVITY + P.W), rel=1e-9)
    ss = np.linspace(-1.0, 1.0, 401)
    B = np.array([float(buoyancy_change(P, s)) for s in ss])
    assert np.all(np.diff(B) >= -1e-9)  # deeper is never less buoyant ...
    inside = (-(P.m_F * GRAVITY + P.W) + 1.0 < B) & (P.float_reserve_buoyancy - 1.0 > B)
    assert np.all(np.diff(B[inside]) > 0)  # ... and strictly more between the limits
    assert B.min() > -(P.m_F * GRAVITY + P.W) - 1e-9 and B.max() < P.float_reserve_buoyancy + 1e-9


def test_unloaded_float_rests_on_the_surface_and_a_pull_sinks_it(P):
    assert float(heave_acceleration(P, 0.0, 0.0, P.W)) == 0.0  # the static tension: the paper's float
    assert float(heave_acceleration(P, 0.0, 0.0, P.W + 100.0)) > 0  # pulled down (down positive)
    assert float(heave_acceleration(P, 0.0, 0.0, 0.0)) < 0  # slack: the float rises
    assert float(heave_acceleration(P, 0.0, 0.1, P.W)) < 0  # damped


def _columns(waves, model, duration_s=120.0):
    path = shipped_file("studies", "paper_longitudinal")
    d = copy.deepcopy(read_toml(path))
    d["waves"], d["duration_s"] = waves, duration_s
    d["plant"] = {"set": {"thrust.closure": "foils", "float_heave.model": model}}
    st = study_from_data(d, path)
    return simulate(st, st.controllers[0]).columns


@pytest.mark.compile
def test_yielding_float_dips_under_tension():
    waves = {"height_m": 0.5, "length_m": 8.0, "direction_deg": 0.0}
    y = _columns(waves, "yielding")
    late = y["t_s"] >= 60.0
    # the float's heave below the wave surface (heave_float is down positive, the elevation up)
    sink = y["heave_float_m"] + y["wave_elevation_m"]
    assert np.ptp(sink[late]) > 0.02  # it yields ...
    assert np.abs(sink).max() < 0.5  # ... but stays near the surface
    tension = y["tension_n"][late]
    assert np.corrcoef(sink[late], tension)[0, 1] > 0.5  # pulled down when the link pulls
    assert tension.min() >= 0.0
    p = _columns(waves, "prescribed")
    sink_p = p["heave_float_m"] + p["wave_elevation_m"]
    assert np.abs(sink_p).max() < 1e-9  # prescribed: the paper's float, on the surface


@pytest.mark.compile
def test_yielding_float_in_calm_water_stays_put():
    c = _columns(None, "yielding", duration_s=30.0)
    assert np.abs(c["heave_float_m"]).max() < 1e-6
