"""Heading criteria judged below the wave band (wdr_control.wave_band) and rudder activity as a
criterion (metrics.rudder_metrics, [criteria] rudder_travel_deg_per_min / rate_limited_fraction),
on constructed signals whose answers are known; tolerances come from the filter's own response."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from wdr_control.errors import ConfigError
from wdr_control.metrics import judge, result_metrics, rudder_metrics, steady_windows
from wdr_control.model.sea import GRAVITY
from wdr_control.settings import Criteria, find_study, load_study
from wdr_control.settings.study import Waves
from wdr_control.simulation import SimResult
from wdr_control.wave_band import SPEED_BOUND_MPS, lowest_encounter_rads, study_wave_filter, wave_filter

DT = 0.1
T_END = 300.0
E0 = 0.3  # deg, the steady error of the constructed heading
TAU = 10.0  # s, its approach to the set point
A_LF, W_LF = 0.4, 2 * math.pi / 60.0  # deg, rad/s: a slow (60 s) oscillation the criteria must see
B_WAVE = 1.5  # deg, the wave-frequency yaw amplitude


@pytest.fixture(scope="module")
def study():
    return load_study(find_study("default"))


def _heading(w_wave: float, phase: float = 0.0):
    """``t``, the heading's low-frequency part (known answer), the heading (low + wave yaw), the set point."""
    t = np.arange(0.0, T_END + 1e-9, DT)
    low = (30.0 - E0) * (1 - np.exp(-t / TAU)) + A_LF * np.sin(W_LF * t) * (1 - np.exp(-t / TAU))
    psi = low + B_WAVE * np.sin(w_wave * t + phase)
    return t, low, psi, np.full_like(t, 30.0)


def _result(t, psi, sp, rudder=None, name="c"):
    cols = {"t_s": t, "psi_float_deg": psi, "psi_glider_deg": psi, "setpoint_deg": sp}
    cols["rudder_deg"] = np.zeros_like(t) if rudder is None else rudder
    return SimResult(controller=name, target="float", columns=cols, solver=None, wall_s=0.0, samples=len(t))


def test_the_filter_follows_the_sea_only(study):
    wf = study_wave_filter(study)
    w = study.waves
    k = 2 * math.pi / w.length_m
    u = SPEED_BOUND_MPS + study.current.speed_mps
    assert wf.lowest_encounter_rads == pytest.approx(math.sqrt(GRAVITY * k) - k * u)  # regular: its one frequency
    assert wf.corner_rads == pytest.approx(0.5 * wf.lowest_encounter_rads)
    # two controllers' very different headings and rudders: the same filter
    t, _, psi, sp = _heading(math.sqrt(GRAVITY * k))
    a = result_metrics(_result(t, psi, sp, name="a"), study)
    b = result_metrics(_result(t, 30 + 5 * np.sin(0.3 * t), sp, rudder=np.sin(t), name="b"), study)
    assert a["wave_filter"] == b["wave_filter"] == wf.describe()
    # a longer wave lowers the corner; calm water has none (the raw heading is judged)
    longer = dataclasses.replace(w, length_m=20.0)
    assert wave_filter(longer, study.current).corner_rads < wf.corner_rads
    assert wave_filter(None, study.current) is None


def test_an_irregular_sea_has_five_percent_of_its_variance_below_the_lowest_significant_frequency():
    w = Waves(0.3, 9.81 * 16 / (2 * math.pi), 0.0, spectrum="jonswap", significant_height_m=0.3, peak_period_s=4.0,
              components=100, seed=7)  # fmt: skip
    lo = lowest_encounter_rads(w, None)
    from wdr_control.model.wdr import make_sea

    a, om = make_sea(w)[:2]
    we = np.abs(om - om**2 / GRAVITY * SPEED_BOUND_MPS)
    below = np.sum(a[we < lo] ** 2) / np.sum(a**2)
    assert 0.03 < below <= 0.05 + 1e-12
    assert lo < 2 * math.pi / 4.0  # below the peak


def test_filtered_criteria_recover_the_low_frequency_heading(study):
    wf = study_wave_filter(study)
    w_wave = math.sqrt(GRAVITY * 2 * math.pi / study.waves.length_m)
    t, low, psi, sp = _heading(w_wave)
    m = result_metrics(_result(t, psi, sp), study)["float"]
    g_wave = float(wf.gain(w_wave))  # what is left of the wave yaw
    g_lf = float(wf.gain(W_LF))  # what is kept of the slow oscillation
    residual = B_WAVE * g_wave + A_LF * (1 - g_lf)
    tail = (t >= T_END - 100.0) & (t <= T_END - wf.edge_s)  # the valid part of the steady-state window
    err = 30.0 - low
    assert g_wave < 0.02 and g_lf > 0.999
    assert m["steady_error_deg"] == pytest.approx(np.mean(err[tail]), abs=residual)
    assert m["oscillation_pp_deg"] == pytest.approx(np.ptp(err[tail]), abs=2 * residual + 1e-3)
    # settling: the low-frequency heading enters the 2-deg band at a known time; the filtered one
    # within the time the residual moves the error at that slope
    t_in = t[np.nonzero(np.abs(err) > 2.0)[0][-1] + 1]
    slope = (30.0 - E0) / TAU * math.exp(-t_in / TAU)
    assert m["settling_time_s"] == pytest.approx(t_in, abs=residual / slope + 2 * DT)
    valid = (t >= wf.edge_s) & (t <= T_END - wf.edge_s)
    assert m["overshoot_deg"] == pytest.approx(max(0.0, np.max(low[valid] - 30.0)), abs=residual)
    # the raw figures stay beside them and show the wave yaw
    assert m["oscillation_pp_raw_deg"] > 2 * B_WAVE and m["overshoot_raw_deg"] > B_WAVE - E0 - A_LF - residual
    # the wave-frequency yaw (raw - low-passed) of the constructed oscillation
    kept = B_WAVE * (1 - g_wave)
    assert m["wave_yaw_std_deg"] == pytest.approx(kept / math.sqrt(2), rel=0.02)
    assert m["wave_yaw_pp_deg"] == pytest.approx(2 * kept, rel=0.02)


@pytest.mark.parametrize("phase", np.linspace(0, 2 * math.pi, 8, endpoint=False))
def test_the_record_ends_neither_invent_nor_hide_an_error(study, phase):
    """Whatever phase of the wave the record ends in, the judged steady state is the same."""
    wf = study_wave_filter(study)
    w_wave = math.sqrt(GRAVITY * 2 * math.pi / study.waves.length_m)
    t, low, psi, sp = _heading(w_wave, phase)
    m = result_metrics(_result(t, psi, sp), study)["float"]
    tail = (t >= T_END - 100.0) & (t <= T_END - wf.edge_s)
    residual = B_WAVE * float(wf.gain(w_wave)) + A_LF * (1 - float(wf.gain(W_LF)))
    assert m["oscillation_pp_deg"] == pytest.approx(np.ptp((30.0 - low)[tail]), abs=2 * residual + 1e-3)


def test_calm_water_judges_the_raw_heading(study):
    calm = dataclasses.replace(study, waves=None)
    t, _, psi, sp = _heading(2.0)
    m = result_metrics(_result(t, psi, sp), calm)["float"]
    for key in ("settling_time_s", "overshoot_deg", "steady_error_deg", "oscillation_pp_deg"):
        raw = key.replace("_s", "_raw_s") if key.endswith("_time_s") else key.replace("_deg", "_raw_deg")
        assert m[key] == m[raw]
    assert m["wave_yaw_std_deg"] == 0.0 and m["wave_yaw_pp_deg"] == 0.0


def test_a_short_run_stays_not_judged_with_the_filter(study):
    t, _, psi, sp = _heading(2.77)
    short = t <= 60.0
    m = result_metrics(_result(t[short], psi[short], sp[short]), study)
    assert set(m["float"]["not_judged"]) == {"steady_error_deg", "oscillation_pp_deg"}
    assert np.isnan(m["float"]["oscillation_pp_deg"]) and np.isnan(m["float"]["oscillation_pp_raw_deg"])
    assert m["rudder"]["steady_travel_deg_per_min"] is None
    v = judge(m, Criteria())
    assert not v["pass"] and {"rudder_travel_deg_per_min", "steady_error_deg"} <= set(v["not_judged"])


def _rudder():
    """0-100 s: 2 deg amplitude, 10 s period (peaks on samples: 80 deg of travel, max rate 1.26 deg/s);
    100-200 s: a +-5 deg triangle at exactly 10 deg/s (1000 deg, every interval at the limit)."""
    t = np.arange(0.0, 200.0 + 1e-9, DT)
    slow = 2.0 * np.sin(2 * math.pi * t / 10.0)
    tri = 5.0 - np.abs(((t - 100.0) * 10.0 + 5.0) % 20.0 - 10.0) - 0.0
    tri = np.where(t >= 100.0, tri - tri[np.searchsorted(t, 100.0)], 0.0)  # starts at 0, continuous
    return t, np.where(t < 100.0, slow, tri)


def test_rudder_travel_per_minute_and_rate_limited_fraction():
    t, r = _rudder()
    m = rudder_metrics(t, r, 10.0, steady=[(100.0, 200.0)])
    assert m["travel_deg"] == pytest.approx(80.0 + 1000.0)
    assert m["travel_deg_per_min"] == pytest.approx(60.0 * 1080.0 / 200.0)
    assert m["rate_limited_fraction"] == pytest.approx(0.5)
    assert m["steady_travel_deg_per_min"] == pytest.approx(600.0)
    assert m["steady_rate_limited_fraction"] == pytest.approx(1.0)
    # 0.99 of the limit counts, a slower rudder does not
    assert rudder_metrics(t, 9.95 * t, 10.0)["rate_limited_fraction"] == 1.0
    assert rudder_metrics(t, 9.85 * t, 10.0)["rate_limited_fraction"] == 0.0
    assert rudder_metrics(t, r)["rate_limited_fraction"] is None  # no limit given


def test_the_rudder_criteria_bound_the_steady_state_activity():
    t, r = _rudder()
    entry = {"target": "float", "float": {}, "rudder": rudder_metrics(t, r, 10.0, steady=[(0.0, 100.0)])}
    base = Criteria(settling_time_s=1e9, overshoot_deg=1e9, steady_error_deg=1e9, oscillation_pp_deg=1e9)
    entry["float"] = {"settling_time_s": 0.0, "overshoot_deg": 0.0, "steady_error_deg": 0.0, "oscillation_pp_deg": 0.0}
    assert entry["rudder"]["steady_travel_deg_per_min"] == pytest.approx(48.0)
    assert judge(entry, dataclasses.replace(base, rudder_travel_deg_per_min=50.0))["pass"]
    v = judge(entry, dataclasses.replace(base, rudder_travel_deg_per_min=40.0))
    assert not v["rudder_travel_deg_per_min"] and not v["pass"]
    busy = {**entry, "rudder": rudder_metrics(t, r, 10.0, steady=[(100.0, 200.0)])}
    v = judge(busy, dataclasses.replace(base, rudder_travel_deg_per_min=1e4, rate_limited_fraction=0.5))
    assert not v["rate_limited_fraction"] and v["rudder_travel_deg_per_min"] and not v["pass"]
    assert steady_windows((0.0,), 300.0) == [(200.0, 300.0)] and steady_windows((0.0,), 60.0) == []


def _study_with(tmp_path, criteria: str):
    p = tmp_path / "s.toml"
    p.write_text(find_study("default").read_text() + "\n[criteria]\n" + criteria + "\n")
    return p


def test_the_rudder_bounds_are_read_from_criteria(tmp_path):
    st = load_study(_study_with(tmp_path, "rudder_travel_deg_per_min = 25.0\nrate_limited_fraction = 0.05"))
    assert st.criteria.rudder_travel_deg_per_min == 25.0 and st.criteria.rate_limited_fraction == 0.05
    assert load_study(find_study("default")).criteria == Criteria()


@pytest.mark.parametrize(
    "text, words",
    [
        ("rudder_travel_deg_per_min = -1.0", "must be > 0 deg/min"),
        ("rudder_travel_deg_per_min = 'lots'", "expected a number in deg/min"),
        ("rate_limited_fraction = 1.5", "must lie in [0, 1]"),
    ],
)
def test_a_bad_rudder_bound_is_a_config_error_naming_file_and_key(tmp_path, text, words):
    p = _study_with(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        load_study(p)
    msg = str(exc.value)
    assert str(p) in msg and text.split(" =")[0] in msg and words in msg
