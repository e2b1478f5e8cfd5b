"""The anti-windup and the reference prefilter objects on constructed signals."""

import math

import pytest

from wdr_control.controllers.antiwindup import ConditionalIntegrator
from wdr_control.controllers.reference_filter import ReferenceFilter
from wdr_control.errors import ConfigError
from wdr_control.settings.toml_reader import TableReader


def test_integrator_hold_integrates_only_inside_the_band():
    aw = ConditionalIntegrator(band=math.radians(5.0), beyond="hold")
    z = 0.0
    for e_deg in (10.0, 6.0, 4.0, -3.0, 20.0):
        z = aw.update(z, math.radians(e_deg), 0.1, 0.1, 1.0, 0.5)
    assert z == pytest.approx(0.5 * math.radians(4.0 - 3.0))


def test_integrator_clip_takes_the_band_beyond_it_so_a_large_offset_is_still_removed():
    aw = ConditionalIntegrator(band=math.radians(5.0))  # "clip" is the default
    z = 0.0
    for e_deg in (10.0, 6.0, 4.0, -3.0, -20.0):
        z = aw.update(z, math.radians(e_deg), 0.1, 0.1, 1.0, 0.5)
    assert z == pytest.approx(0.5 * math.radians(5.0 + 5.0 + 4.0 - 3.0 - 5.0))
    # a steady 52 deg offset keeps moving the integral (a "hold" band would freeze it for good)
    z = 0.0
    for _ in range(100):
        z = aw.update(z, math.radians(52.0), 0.1, 0.1, 1.0, 0.5)
    assert z == pytest.approx(100 * 0.5 * math.radians(5.0))
    # the saturation clamp still stops an outward increment beyond the band
    assert not aw.integrates(math.radians(52.0), 0.7, 0.5, 1.0)
    assert aw.integrates(math.radians(-52.0), 0.7, 0.5, 1.0)


def test_integrator_clamp_lets_only_an_unwinding_increment_through_at_saturation():
    aw = ConditionalIntegrator()  # no band
    # u = +0.7 clipped to 0.5; du/dz = +1: a positive error would push further out, a negative one back in
    assert not aw.integrates(0.01, 0.7, 0.5, 1.0)
    assert aw.integrates(-0.01, 0.7, 0.5, 1.0)
    # LQI convention u = ... - Kz z: du/dz < 0 reverses which error unwinds
    assert aw.integrates(0.01, 0.7, 0.5, -1.0)
    assert not aw.integrates(-0.01, 0.7, 0.5, -1.0)
    assert aw.integrates(0.3, 0.2, 0.2 + 1e-12, 1.0)  # round-off is no saturation


def test_integrator_reads_its_band_and_rejects_bad_values():
    assert ConditionalIntegrator.from_settings(TableReader({}, "c.toml"), 30.0).band == pytest.approx(math.radians(30))
    assert (
        ConditionalIntegrator.from_settings(TableReader({"integrator_band_deg": 180.0}, "c.toml"), 30.0).band
        == math.inf
    )
    for bad in (0.0, -1.0, 200.0, "wide"):
        with pytest.raises(ConfigError, match="integrator_band_deg"):
            ConditionalIntegrator.from_settings(TableReader({"integrator_band_deg": bad}, "c.toml"), 30.0)
    assert ConditionalIntegrator.from_settings(TableReader({}, "c.toml"), 30.0).beyond == "clip"
    held = TableReader({"integrator_beyond_band": "hold"}, "c.toml")
    assert ConditionalIntegrator.from_settings(held, 30.0).beyond == "hold"
    for bad in ("freeze", 1.0):
        with pytest.raises(ConfigError, match="integrator_beyond_band"):
            ConditionalIntegrator.from_settings(TableReader({"integrator_beyond_band": bad}, "c.toml"), 30.0)
    with pytest.raises(ValueError, match="beyond"):
        ConditionalIntegrator(band=1.0, beyond="freeze")


def test_reference_filter_step_response_has_no_overshoot_and_respects_the_rate_limit():
    f = ReferenceFilter(omega=0.1, rate_max=math.radians(2.0), period_s=0.5)
    f.reset(0.0)
    target = math.radians(90.0)
    out = [f.step(target) for _ in range(2000)]
    heads = [h for h, _ in out]
    rates = [r for _, r in out]
    assert max(heads) <= target + 1e-12  # critically damped: no overshoot
    assert max(abs(r) for r in rates) <= math.radians(2.0) + 1e-12
    assert max(rates) == pytest.approx(math.radians(2.0))  # a 90 deg step is rate limited
    assert heads[-1] == pytest.approx(target, abs=1e-6)
    assert all(b >= a - 1e-12 for a, b in zip(heads, heads[1:]))  # monotone


def test_reference_filter_small_step_is_the_linear_second_order_filter():
    """A 1 deg step stays below the rate limit: 63 % of the way after about 2.15 / omega s
    ((1 + w t) e^{-w t} = 0.37 at w t = 2.15) and within 2 % after about 5.8 / omega."""
    w, T = 0.1, 0.05
    f = ReferenceFilter(omega=w, rate_max=1.0, period_s=T)
    f.reset(0.0)
    hist = [f.step(1.0)[0] for _ in range(int(100 / T))]
    t63 = T * next(i for i, h in enumerate(hist) if h >= 0.632)
    t98 = T * next(i for i, h in enumerate(hist) if h >= 0.98)
    assert t63 == pytest.approx(2.15 / w, rel=0.05)
    assert t98 == pytest.approx(5.83 / w, rel=0.05)


def test_reference_filter_goes_the_short_way_round_and_off_passes_through():
    f = ReferenceFilter(omega=0.1, rate_max=math.radians(5.0), period_s=0.5)
    f.reset(math.radians(170.0))
    h, r = f.step(math.radians(-170.0))  # 20 deg away across +-180: turns positive
    assert r > 0 and h > math.radians(170.0)
    off = ReferenceFilter(omega=0.0, rate_max=1.0, period_s=0.5)
    assert off.step(0.3) == (0.3, 0.0)
    assert not off.active


def test_reference_filter_rejects_bad_settings():
    with pytest.raises(ConfigError, match="reference_bandwidth_rad_s"):
        ReferenceFilter.from_settings(TableReader({"reference_bandwidth_rad_s": 2.0}, "c.toml"), 0.5, 0.1, 2.0)
    with pytest.raises(ConfigError, match="reference_bandwidth_rad_s"):
        ReferenceFilter.from_settings(TableReader({"reference_bandwidth_rad_s": -0.1}, "c.toml"), 0.5, 0.1, 2.0)
    with pytest.raises(ConfigError, match="reference_rate_max_deg_s"):
        ReferenceFilter.from_settings(TableReader({"reference_rate_max_deg_s": 0.0}, "c.toml"), 0.5, 0.1, 2.0)
