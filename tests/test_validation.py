"""The paper's Section 4 numbers, as measured by `wdr-control validate`."""

import json

import pytest

from wdr_control.cli import main


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["validate", "--json", "--no-plots", "--out", str(tmp_path_factory.mktemp("v"))])
    return rc, json.loads(buf.getvalue())


def test_validate_exit_status_and_keys(report):
    rc, r = report
    assert set(r["longitudinal"]) >= {
        "mean_speed_float_mps",
        "mean_speed_glider_mps",
        "speed_float_period_s",
        "pitch_mean_deg",
        "pitch_amplitude_deg",
    }
    assert set(r["steering"]) >= {
        "yaw_rate_float_deg_s",
        "yaw_rate_glider_deg_s",
        "float_lag_s",
        "heading_difference_deg",
    }
    assert set(r["pid"]) == {"float_target", "glider_target"}
    assert rc == (0 if r["ok"] else 1)


def test_longitudinal(report):
    lo = report[1]["longitudinal"]
    assert abs(lo["mean_speed_float_mps"] - 0.30) <= 0.03
    assert abs(lo["mean_speed_glider_mps"] - 0.30) <= 0.03
    assert abs(lo["mean_speed_float_mps"] - lo["mean_speed_glider_mps"]) <= 0.01
    assert abs(lo["speed_float_period_s"] / lo["encounter_period_s"] - 1) <= 0.15
    assert 3.5 <= lo["pitch_mean_deg"] <= 7.5
    assert 0.5 <= lo["pitch_amplitude_deg"] <= 2.0


def test_steering(report):
    s = report[1]["steering"]
    assert abs(s["yaw_rate_float_deg_s"] - 3.0) <= 0.6
    assert abs(s["yaw_rate_glider_deg_s"] - 3.0) <= 0.6
    assert abs(s["float_lag_s"] - 5.0) <= 1.5
    assert abs(s["heading_difference_deg"] - 15.0) <= 3.0


def test_paper_pid_float_fails_glider_converges(report):
    x = report[1]["pid_checks"]
    assert x["float"]["float_max_abs_err_last200_deg"] > 2.0  # Fig. 11
    assert x["glider"]["glider_max_abs_err_last200_deg"] <= 1.0  # Fig. 12
    assert x["glider"]["float_mean_offset_last200_deg"] >= 1.0
