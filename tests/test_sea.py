"""Irregular seas, tension and wind: the settings, the synthesis and the run's warnings."""

import math

import numpy as np
import pytest

from wdr_control.errors import ConfigError
from wdr_control.metrics import result_metrics
from wdr_control.model import sea
from wdr_control.settings import load_study
from wdr_control.simulation import simulate


def _study(tmp_path, waves, extra="", duration=120.0):
    p = tmp_path / "s.toml"
    p.write_text(
        f'name = "s"\nduration_s = {duration}\n[waves]\n{waves}\n{extra}\n'
        '[[controllers]]\nname = "ol"\ntype = "open-loop"\nrudder_deg = [[0.0, 0.0]]\n'
    )
    return load_study(p)


def test_synthesis_is_seeded_and_has_the_requested_height():
    a = sea.synthesize(0.3, 3.0, 3.3, 0.0, math.radians(20), 100, seed=4)
    b = sea.synthesize(0.3, 3.0, 3.3, 0.0, math.radians(20), 100, seed=4)
    c = sea.synthesize(0.3, 3.0, 3.3, 0.0, math.radians(20), 100, seed=5)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    amp, w = a[0, :100], a[1, :100]
    assert 4 * math.sqrt(np.sum(amp**2) / 2) == pytest.approx(0.3, rel=1e-12)
    wp = w[np.argmax(amp)]
    assert abs(2 * math.pi / wp - 3.0) / 3.0 < 0.1
    assert np.all(a[:, 100:] == 0)  # zero-padded to SEA_MAX


def test_jonswap_study_keys_and_errors(tmp_path):
    st = _study(
        tmp_path,
        'spectrum = "jonswap"\nsignificant_height_m = 0.25\npeak_period_s = 2.5\ncomponents = 50\nseed = 3',
        "[wind]\nspeed_mps = 6.0\ndirection_deg = 90.0",
    )
    assert st.waves.spectrum == "jonswap" and st.waves.components == 50
    assert st.wind.speed_mps == 6.0 and st.wind.direction_rad == pytest.approx(math.pi / 2)
    with pytest.raises(ConfigError, match="components"):
        _study(tmp_path, 'spectrum = "jonswap"\nsignificant_height_m = 0.25\npeak_period_s = 2.5\ncomponents = 500')
    with pytest.raises(ConfigError, match="steepness"):
        _study(tmp_path, 'spectrum = "pierson-moskowitz"\nsignificant_height_m = 1.0\npeak_period_s = 1.5')


@pytest.mark.slow
def test_irregular_run_reproduces_and_records_the_elevation(tmp_path):
    w = 'spectrum = "jonswap"\nsignificant_height_m = 0.3\npeak_period_s = 3.0\ndirection_deg = 90.0\nseed = 2'
    st = _study(tmp_path, w, duration=300.0)
    r1, r2 = simulate(st, st.controllers[0]), simulate(st, st.controllers[0])
    for k in r1.columns:
        assert np.array_equal(r1.columns[k], r2.columns[k], equal_nan=True), k
    eta = r1.columns["wave_elevation_m"]
    assert abs(4 * np.std(eta) - 0.3) / 0.3 < 0.15  # 300 s; the 1800 s figure is in docs/model.md


def test_taut_in_the_paper_sea_slack_and_warned_at_045_m(tmp_path):
    ok = simulate(st := _study(tmp_path, "height_m = 0.2\nlength_m = 8.0"), st.controllers[0])
    m = result_metrics(ok)
    assert np.min(ok.columns["tension_n"]) > 0 and m["slack_fraction"] == 0.0 and m["warnings"] == []
    bad = simulate(st := _study(tmp_path, "height_m = 0.45\nlength_m = 8.0"), st.controllers[0])
    m = result_metrics(bad)
    assert m["slack_fraction"] > 0
    assert len(m["warnings"]) == 1 and "slack" in m["warnings"][0]


def test_wind_on_the_beam_yaws_the_float(tmp_path):
    calm = simulate(st := _study(tmp_path, "height_m = 0.2\nlength_m = 8.0"), st.controllers[0])
    wind = _study(tmp_path, "height_m = 0.2\nlength_m = 8.0", "[wind]\nspeed_mps = 10.0\ndirection_deg = 90.0")
    windy = simulate(wind, wind.controllers[0])
    turn = np.degrees(np.unwrap(np.radians(windy.columns["psi_float_deg"])))[-1]
    assert abs(calm.columns["psi_float_deg"][-1]) < 0.5 < abs(turn)


@pytest.mark.slow
def test_a_sea_the_plant_step_does_not_resolve_is_warned(tmp_path):
    def step_warnings(tp, dt_line=""):
        w = f'spectrum = "jonswap"\nsignificant_height_m = 0.05\npeak_period_s = {tp}\ncomponents = 25'
        st = _study(tmp_path, w, duration=5.0)
        if dt_line:
            p = tmp_path / "s.toml"
            p.write_text(p.read_text().replace("duration_s = 5.0", f"duration_s = 5.0\n{dt_line}"))
            st = load_study(p)
        warnings = result_metrics(simulate(st, st.controllers[0]))["warnings"]
        return [w for w in warnings if "does not resolve" in w]

    (w,) = step_warnings(1.0)  # components up to 3 x the peak frequency: 18.8 rad/s
    assert "omega * dt_s = 0.94 rad" in w and "dt_s <= 0.027 s" in w
    assert step_warnings(1.0, "dt_s = 0.025") == []
    assert step_warnings(2.26) == []
