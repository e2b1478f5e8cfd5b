"""The umbilical that can go slack, the foil closure and the Stokes drift counted once
(docs/model.md): unit checks of the small functions and short plant runs."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from wdr_control.model import ENV_IX
from wdr_control.model.foils import foil_forces, mean_foil_thrust
from wdr_control.model.umbilical import link_tension, thrust_transmission
from wdr_control.settings import load_model_file, shipped_file
from wdr_control.settings.study import study_from_data
from wdr_control.settings.toml_reader import read_toml
from wdr_control.simulation import simulate, study_envs

pytestmark = pytest.mark.compile


@pytest.fixture(scope="module")
def P():
    return load_model_file(shipped_file("models", "ocean_rambler"))


def _study(waves, duration_s=200.0, plant_set=None):
    path = shipped_file("studies", "paper_longitudinal")
    d = copy.deepcopy(read_toml(path))
    d["waves"], d["duration_s"] = waves, duration_s
    if plant_set:
        d["plant"] = {"set": plant_set}
    return study_from_data(d, path)


def _run(waves, duration_s=200.0, plant_set=None):
    st = _study(waves, duration_s, plant_set)
    return st, simulate(st, st.controllers[0]).columns


def test_link_never_pushes(P):
    assert float(link_tension(P, -0.01, 0.0)) == 0.0  # slack
    assert float(link_tension(P, 0.005, -10.0)) == 0.0  # stretched but closing fast: no compression
    e, de = 0.01, 0.02
    assert float(link_tension(P, e, de)) == pytest.approx(P.umbilical_stiffness * e + P.umbilical_damping * de)
    assert float(thrust_transmission(P, 0.0)) == 0.0 and float(thrust_transmission(P, 240.0)) > 0.999


def test_foils_pull_forward_on_both_strokes_and_resist_the_heave(P):
    for w in (0.2, -0.2):
        X, Z = (float(v) for v in foil_forces(P, 0.3, w))
        assert X > 0  # "the lift always forward"
        assert Z * w < 0  # the heave force opposes the glider's motion through the water
    means = [float(mean_foil_thrust(P, 0.3, W)) for W in (0.1, 0.2, 0.3)]
    assert means[0] < means[1] < means[2]
    assert float(mean_foil_thrust(P, 0.3, 0.0)) < 0  # no heave: only the foils' drag


def test_taut_in_moderate_seas_slack_in_steep_ones_never_compressed():
    _, calm = _run({"height_m": 0.2, "length_m": 8.0, "direction_deg": 0.0})
    assert calm["tension_n"].min() > 50.0  # taut throughout
    _, steep = _run({"height_m": 0.4, "length_m": 8.0, "direction_deg": 0.0})
    t = steep["tension_n"]
    assert t.min() >= 0.0
    assert 0.05 < np.mean(t <= 1e-9) < 0.9  # it goes slack part of the time


def test_no_compression_in_an_irregular_sea_of_significant_height_half_a_metre():
    waves = {"spectrum": "jonswap", "significant_height_m": 0.5, "peak_period_s": 3.0, "direction_deg": 0.0,
             "components": 25, "seed": 3}  # fmt: skip
    _, c = _run(waves, 150.0)
    assert np.all(np.isfinite(c["tension_n"])) and c["tension_n"].min() >= 0.0
    assert np.mean(c["tension_n"] <= 1e-9) > 0.0


@pytest.mark.parametrize("closure", ["table", "foils"])
def test_the_foil_closure_is_selectable_and_runs(closure):
    _, c = _run({"height_m": 0.2, "length_m": 8.0, "direction_deg": 0.0}, 150.0, {"thrust.closure": closure})
    u = c["u_float_mps"][c["t_s"] > 75].mean()
    assert 0.2 < u < 0.35


def test_drift_without_thrust_is_the_stokes_drift_once():
    """No thrust (foils of 1 cm^2): the float drifts with the surface Stokes drift; counted
    twice (the earlier plant) it drifted at 1.19 times it."""
    st, c = _run({"height_m": 0.2, "length_m": 8.0, "direction_deg": 0.0}, 400.0,
                 {"thrust.closure": "foils", "foils.area_m2": 1e-4})  # fmt: skip
    sel = c["t_s"] >= 200
    v = np.polyfit(c["t_s"][sel], c["float_north_m"][sel], 1)[0]
    u_s = study_envs(st)[0][ENV_IX["stokes_north_mps"]]
    assert u_s == pytest.approx(0.5 * 0.1**2 * 2 * math.pi / 8.0 * math.sqrt(9.81 * 2 * math.pi / 8.0) * 2, rel=1e-9)
    # the glider 4 m down sees no Stokes drift and holds the robot back a little
    assert 0.9 * u_s < v < 1.0 * u_s
