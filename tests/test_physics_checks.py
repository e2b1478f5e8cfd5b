"""The physics-check harness (:mod:`wdr_control.physics_checks`): structures, signs and the
measurement helpers, on short runs.  The issue-23 acceptance criteria themselves depend on the
plant's physics and are not asserted here."""

import math
from dataclasses import replace

import numpy as np
import pytest

from wdr_control import physics_checks as pc
from wdr_control.metrics import SLACK_TENSION_N
from wdr_control.simulation import study_plant


def _criterion_ok(c):
    assert set(c) == {"name", "value", "op", "limit", "met"}
    assert c["met"] in (True, False, None)
    assert (c["met"] is None) == (c["value"] is None or not math.isfinite(c["value"]))


def _straight_ok(r):
    assert r["speed_mps"] > 0 and r["glider_speed_mps"] > 0 and r["thrust_n"] > 0
    assert math.isfinite(r["min_tension_n"]) and 0.0 <= r["slack_fraction"] <= 1.0
    assert abs(r["heading_drift_deg"]) < 1.0  # rudder 0 in following seas: the heading holds


def test_make_study_is_an_open_loop_study_in_si_units():
    st = pc.make_study(pc.regular_waves(0.2, 8.0, 90.0), duration_s=30.0, heading_deg=45.0, initial_speed_mps=0.2)
    assert st.duration_s == 30.0 and st.dt_s == pc.DT_S and st.plant_variant == "resolved"
    assert st.waves.direction_rad == pytest.approx(math.pi / 2)
    assert st.initial.heading_float_rad == pytest.approx(math.pi / 4) == st.initial.heading_glider_rad
    assert st.initial.speed_mps == 0.2
    (spec,) = st.controllers
    assert spec.type == "open-loop" and spec.settings["rudder_deg"] == [[0.0, 0.0]]
    irr = pc.make_study(pc.jonswap_waves(0.3), duration_s=30.0)
    assert irr.waves.spectrum == "jonswap" and irr.waves.significant_height_m == 0.3
    assert irr.waves.peak_period_s == pc.JONSWAP_TP_S


def test_plant_variant_selects_the_averaged_model_and_is_checked():
    st = pc.make_study(pc.regular_waves(0.2, 8.0), duration_s=30.0, variant="averaged")
    assert study_plant(st).variant == "averaged"
    assert study_plant(replace(st, plant_variant="resolved")).variant == "resolved"
    with pytest.raises(ValueError, match="plant_variant"):
        replace(st, plant_variant="mean")
    avg = pc.run(st).columns
    res = pc.run(replace(st, plant_variant="resolved")).columns
    assert np.all(avg["heave_float_m"] == 0.0) and np.std(res["heave_float_m"]) > 0.03  # no heave when averaged
    assert avg["u_float_mps"][-1] > 0.05 and res["u_float_mps"][-1] > 0.05  # both get going from rest


def test_without_thrust_gives_no_thrust_and_keeps_the_rest():
    P = pc.make_study(None, duration_s=10.0).plant_model
    Q = pc.without_thrust(P)
    assert replace(Q, thrust_table=P.thrust_table, foil_area=P.foil_area) == P
    for closure in ("table", "foils"):  # zero under either thrust closure
        plant = replace(Q, thrust_closure=closure)
        c = pc.run(pc.make_study(pc.regular_waves(0.2, 8.0), duration_s=30.0, plant=plant)).columns
        assert np.max(np.abs(c["thrust_n"])) == 0.0


def test_drift_velocity_is_the_slope_not_the_oscillation():
    t = np.arange(0.0, 150.0, 0.1)
    along = 0.02 * t + 0.1 * np.sin(2.8 * t + 0.3)  # a float moving 0.02 m/s with a 0.1 m orbit
    beta = math.radians(30.0)
    north, east = along * math.cos(beta), along * math.sin(beta)
    a, x = pc.drift_velocity(t, north, east, beta)
    assert a == pytest.approx(0.02, abs=2e-4) and abs(x) < 1e-12
    a2, x2 = pc.drift_velocity(t, north, east, beta + math.pi / 2)  # a drift to port of that direction
    assert a2 == pytest.approx(0.0, abs=1e-12) and x2 == pytest.approx(-0.02, abs=2e-4)


def test_umbilical_stats_count_tensions_at_most_the_slack_threshold():
    s = pc.umbilical_stats([100.0, 0.0, SLACK_TENSION_N, 2 * SLACK_TENSION_N, -5.0])
    assert s == {"min_tension_n": -5.0, "slack_fraction": 0.6}


def test_masks():
    t = np.arange(0.0, 10.01, 0.1)
    assert pc.tail_mask(t, 5.0).sum() == 51 and t[pc.tail_mask(t, 5.0)][0] == pytest.approx(5.0)
    m = pc.window_mask(t, 2.0, 3.0)
    assert m.sum() == 11 and t[m][0] == pytest.approx(2.0) and t[m][-1] == pytest.approx(3.0)


def test_speed_vs_height_rows_and_criterion():
    out = pc.speed_vs_height((0.1, 0.2), duration_s=60.0)
    assert [r["height_m"] for r in out["rows"]] == [0.1, 0.2]
    for r in out["rows"]:
        _straight_ok(r)
    assert out["rows"][1]["speed_mps"] > out["rows"][0]["speed_mps"]  # more wave, more speed
    _criterion_ok(out["criterion"])
    assert out["criterion"]["value"] is None  # the grid lacks H 0.4 and 0.5 m


def test_speed_vs_length_criterion_is_measured():
    out = pc.speed_vs_length((6.0, 25.0), duration_s=60.0)
    for r in out["rows"]:
        _straight_ok(r)
    rise = out["rows"][1]["speed_mps"] - out["rows"][0]["speed_mps"]
    assert out["criterion"]["value"] == pytest.approx(rise)
    _criterion_ok(out["criterion"])


def test_thrust_head_vs_following_ratio():
    out = pc.thrust_head_vs_following((0.2,), duration_s=60.0)
    (r,) = out["rows"]
    assert r["thrust_following_n"] > 0 and r["thrust_head_n"] > 0
    assert r["ratio"] == pytest.approx(r["thrust_head_n"] / r["thrust_following_n"])
    assert r["speed_following_mps"] > 0 and r["speed_head_mps"] > 0
    assert 0 <= r["slack_fraction_head"] <= 1 and 0 <= r["slack_fraction_following"] <= 1
    assert out["criterion"]["value"] == r["ratio"]


def test_drift_without_thrust_goes_with_the_waves():
    sea = [("regular toward 60 deg", pc.regular_waves(0.2, 8.0, 60.0))]
    out = pc.drift_without_thrust(duration_s=200.0, seas=sea, settle_s=100.0)
    (r,) = out["rows"]
    assert r["max_abs_thrust_n"] == 0.0
    assert r["stokes_env_mps"] > 0 and r["stokes_spectral_mps"] is None
    assert r["drift_along_mps"] > 0 and abs(r["drift_across_mps"]) < 0.2 * r["drift_along_mps"]
    assert r["ratio_env"] == pytest.approx(r["drift_along_mps"] / r["stokes_env_mps"])
    assert abs(r["heading_drift_deg"]) < 1.0  # started along the waves, it stays (mirror symmetry)
    _criterion_ok(out["criterion"])


@pytest.mark.slow
def test_drift_without_thrust_in_an_irregular_sea():
    sea = [("JONSWAP", pc.jonswap_waves(0.2, components=25))]
    (r,) = pc.drift_without_thrust(duration_s=300.0, seas=sea, settle_s=100.0)["rows"]
    assert r["max_abs_thrust_n"] == 0.0 and r["drift_along_mps"] > 0
    assert 0 < r["stokes_band_mps"] < r["stokes_spectral_mps"]
    assert r["ratio_spectral"] == pytest.approx(r["drift_along_mps"] / r["stokes_spectral_mps"])


def test_umbilical_table_and_summary():
    seas = [("H 0.4 m", pc.regular_waves(0.4, 8.0))]
    out = pc.umbilical(duration_s=60.0, seas=seas)
    (r,) = out["rows"]
    assert r["sea"] == "H 0.4 m" and 0.0 <= r["slack_fraction"] <= 1.0
    assert out["criterion"]["value"] == r["min_tension_n"]
    tables = {
        "a": {"rows": [{"height_m": 0.2, "length_m": 8.0, "min_tension_n": 5.0, "slack_fraction": 0.0}]},
        "b": {
            "rows": [
                {
                    "height_m": 0.3,
                    "length_m": 4.0,
                    "min_tension_following_n": -1.0,
                    "slack_fraction_following": 0.1,
                    "min_tension_head_n": 2.0,
                    "slack_fraction_head": 0.0,
                }
            ]
        },
    }
    rows = pc.umbilical_summary(tables)
    assert [(x["table"], x["min_tension_n"], x["slack_fraction"]) for x in rows] == [
        ("a", 5.0, 0.0),
        ("b", -1.0, 0.1),
        ("b", 2.0, 0.0),
    ]
    assert rows[2]["run"] == "H 0.3 m, lambda 4 m, head"


@pytest.mark.parametrize("variant", ["resolved", "averaged"])
def test_yaw_rate_step_turns_the_way_of_the_rudder(variant):
    kw = dict(step_s=10.0, window_s=(10.0, 20.0))
    port = pc.yaw_rate_step(90.0, -20.0, variant, **kw)
    stbd = pc.yaw_rate_step(90.0, 20.0, variant, **kw)
    assert stbd["yaw_rate_deg_s"] > 0.5 and port["yaw_rate_deg_s"] < -0.5  # rudder > 0 turns to starboard
    assert stbd["turned_deg"] > 0 and stbd["speed_mps"] > 0.1
    assert abs(stbd["heading_at_step_deg"]) < 10.0  # rudder 0 before the step: about straight
    assert stbd["initial_speed_mps"] == pytest.approx(port["initial_speed_mps"])  # the trim speed
    assert stbd["initial_speed_mps"] > 0.1


def test_yaw_rate_averaged_vs_plant_rows():
    out = pc.yaw_rate_averaged_vs_plant((180.0,), (20.0,), step_s=10.0, window_s=(10.0, 20.0))
    (r,) = out["rows"]
    assert r["plant_deg_s"] > 0 and r["averaged_deg_s"] > 0
    assert r["rel_error"] == pytest.approx(r["averaged_deg_s"] / r["plant_deg_s"] - 1)
    assert out["window_s"] == [20.0, 30.0]
    _criterion_ok(out["criterion"])
