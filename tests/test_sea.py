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


def _mean_direction_and_spread(comp):
    """Energy-weighted mean direction (rad, as ``equivalent_regular``) and directional spread
    sqrt(2 (1 - R)) (rad; R the mean resultant length, the DNV directional std)."""
    a, _, _, b, _ = comp
    n, e = np.sum(a**2 * np.cos(b)), np.sum(a**2 * np.sin(b))
    return math.atan2(e, n), math.sqrt(2 * (1 - math.hypot(n, e) / np.sum(a**2)))


@pytest.mark.parametrize("components", [2, 7, 25, 100, 128])
@pytest.mark.parametrize("spread_deg", [10.0, 30.0, 60.0, 80.0])
def test_a_spread_sea_has_the_requested_mean_direction_spread_and_height(components, spread_deg):
    mean_dir = math.radians(200.0)
    means, spreads = [], []
    for seed in range(20):
        comp = sea.synthesize(0.3, 3.0, 3.3, mean_dir, math.radians(spread_deg), components, seed, n_max=128)
        a, w, k, b, phase = comp[:, :components]
        assert np.all(a > 0) and np.all(comp[:, components:] == 0)
        assert 4 * math.sqrt(np.sum(a**2) / 2) == pytest.approx(0.3, rel=1e-12)
        wp = 2 * math.pi / 3.0
        assert np.all((w >= sea.BAND[0] * wp) & (w <= sea.BAND[1] * wp))
        assert np.allclose(k, w**2 / sea.GRAVITY, rtol=1e-15)
        assert np.all((phase >= 0) & (phase < 2 * math.pi)) and len(np.unique(phase)) == components
        m = sea.directions_per_frequency(components)
        assert components // m == len(np.unique(w))  # n_f frequencies, each m or m + 1 directions
        mean, spread = _mean_direction_and_spread(comp)
        means.append(math.remainder(mean - mean_dir, 2 * math.pi))
        spreads.append(spread)
    assert np.degrees(np.std(means)) < 5.0 and np.max(np.abs(means)) < 1e-9
    assert np.degrees(np.max(np.abs(np.array(spreads) - math.radians(spread_deg)))) < 0.01


@pytest.mark.parametrize("m", [2, 3, 4, 5, 6, 7])
@pytest.mark.parametrize("spread_deg", [5.0, 30.0, 60.0, 80.0])
def test_spread_offsets_are_symmetric_with_the_spreadings_mean_cosine(m, spread_deg):
    spread = math.radians(spread_deg)
    off = sea.spread_offsets(spread, m)
    assert len(off) == m and np.all(np.diff(off) > 0) and np.allclose(off, -off[::-1], atol=1e-15)
    # the mean cosine, checked against a quadrature of the cos^(2s)(theta/2) density
    s = sea.spreading_exponent(spread)
    theta = np.linspace(-math.pi, math.pi, 400001)
    pdf = np.cos(theta / 2) ** (2 * s)
    numeric = np.trapezoid(pdf * np.cos(theta), theta) / np.trapezoid(pdf, theta)
    assert sea.spreading_mean_cosine(spread) == pytest.approx(numeric, abs=1e-6)
    assert np.mean(np.cos(off)) == pytest.approx(s / (s + 1), abs=2e-5)
    # each direction lies in its stratum of equal probability
    cdf = np.concatenate([[0.0], np.cumsum((pdf[1:] + pdf[:-1]) / 2)])
    stratum = np.floor(np.interp(off, theta, cdf / cdf[-1]) * m)
    assert np.array_equal(stratum, np.arange(m))


def test_a_long_crested_sea_is_the_documented_draw():
    """Spreading 0 (the shipped sweep and the tests' regular-like seas): one component per
    equal frequency bin, the frequencies from the seed's first ``components`` uniforms and the
    phases from the next ``components``, all toward the mean direction."""
    for components, seed in ((100, 4), (25, 1), (128, 9)):
        comp = sea.synthesize(0.2, 2.26, 3.3, 0.4, 0.0, components, seed, n_max=components)
        u = np.random.default_rng(seed).uniform(size=2 * components)
        wp = 2 * math.pi / 2.26
        lo, hi = sea.BAND[0] * wp, sea.BAND[1] * wp
        dw = (hi - lo) / components
        assert np.array_equal(comp[1], lo + (np.arange(components) + u[:components]) * dw)
        assert np.array_equal(comp[4], 2 * math.pi * u[components:])
        assert np.all(comp[3] == 0.4)
        a = comp[0]
        shape = np.sqrt(sea.jonswap(comp[1], 0.2, 2.26, 3.3))
        assert np.allclose(a / a[0], shape / shape[0], rtol=1e-13)


def test_the_spectral_stokes_drift_integrates_the_whole_spectrum():
    from scipy import integrate

    hs, tp = 0.2, 2.26
    wp = 2 * math.pi / tp
    # Pierson-Moskowitz: m3 = (5/16) hs^2 wp^3 Gamma(5/4) 1.25^(-1/4) in closed form
    closed = 5 / 16 * hs**2 * wp**3 * math.gamma(1.25) * 1.25**-0.25
    assert sea.spectral_moment_3(hs, tp, 1.0) == pytest.approx(closed, rel=1e-6)
    for gamma in (1.0, 3.3, 7.0):

        def f(w, gamma=gamma):
            return w**3 * sea.jonswap(w, hs, tp, gamma)

        ref = integrate.quad(f, 0.05 * wp, 1e3 * wp, points=[wp], limit=1000, epsabs=0, epsrel=1e-12)[0]
        ref += integrate.quad(f, 1e3 * wp, math.inf, epsabs=0, epsrel=1e-12)[0]
        assert sea.spectral_moment_3(hs, tp, gamma) == pytest.approx(ref, rel=1e-6)
        north, east = sea.spectral_stokes_drift(hs, tp, gamma, 0.0, 0.0)
        assert east == 0.0 and north == pytest.approx(2 / sea.GRAVITY * ref, rel=5e-3)
        # the synthesised band (0.5..3 wp) holds about two thirds of it
        band = sea.stokes_drift(sea.synthesize(hs, tp, gamma, 0.0, 0.0, 100, 1))[0]
        assert 0.55 < band / north < 0.75
    # spreading: times the mean cosine s/(s+1), along the mean direction
    spread, b = math.radians(30.0), math.radians(250.0)
    s = sea.spreading_exponent(spread)
    n0 = sea.spectral_stokes_drift(hs, tp, 3.3, 0.0, 0.0)[0]
    n, e = sea.spectral_stokes_drift(hs, tp, 3.3, b, spread)
    assert math.hypot(n, e) == pytest.approx(n0 * s / (s + 1), rel=1e-14)
    assert math.atan2(e, n) == pytest.approx(math.remainder(b, 2 * math.pi), abs=1e-14)


def test_the_environment_takes_the_spectral_stokes_drift_and_the_regular_waves_own():
    from wdr_control.model.signals import ENV_IX
    from wdr_control.model.wdr import make_env
    from wdr_control.settings import Waves, default_study_path

    P = load_study(default_study_path()).model

    def drift(waves):
        env = make_env(P, waves)
        return env[ENV_IX["stokes_north_mps"]], env[ENV_IX["stokes_east_mps"]]

    k, b = 2 * math.pi / 8.0, math.radians(30.0)  # regular: a^2 w k along the wave, a = H/2
    u = 0.1**2 * math.sqrt(sea.GRAVITY * k) * k
    assert drift(Waves(0.2, 8.0, b)) == pytest.approx((u * math.cos(b), u * math.sin(b)), rel=1e-14)
    for spectrum, gamma in (("jonswap", 2.0), ("pierson-moskowitz", 1.0)):
        # fmt: off
        waves = Waves(0.2, 8.0, math.radians(120.0), spectrum=spectrum, significant_height_m=0.2, peak_period_s=2.26,
                      gamma=2.0, spreading_rad=math.radians(30.0), components=50, seed=3)
        # fmt: on
        assert drift(waves) == pytest.approx(
            sea.spectral_stokes_drift(0.2, 2.26, gamma, math.radians(120.0), math.radians(30.0)), rel=1e-14
        )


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
    assert abs(4 * np.std(eta) - 0.3) / 0.3 < 0.15  # 300 s; 1800 s: docs/experiments/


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
