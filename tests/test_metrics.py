import numpy as np
import pytest

from wdr_control.metrics import float_lag_s, heading_metrics, rudder_metrics


def test_heading_metrics_first_order_response():
    t = np.arange(0, 600.01, 0.1)
    psi = 30 * (1 - np.exp(-t / 20))
    m = heading_metrics(t, psi, np.full_like(t, 30.0))
    # |e| <= 2 when exp(-t/20) <= 1/15 -> t = 20 ln 15
    assert abs(m["settling_time_s"] - 20 * np.log(15)) < 0.15
    assert m["overshoot_deg"] == 0.0
    assert abs(m["steady_error_deg"]) < 1e-6
    assert m["iae_deg_s"] > 590


def test_heading_metrics_oscillation_never_settles():
    t = np.arange(0, 600.01, 0.1)
    psi = 30 + 10 * np.sin(0.2 * t)
    m = heading_metrics(t, psi, np.full_like(t, 30.0))
    assert m["settling_time_s"] is None
    assert abs(m["oscillation_pp_deg"] - 20) < 0.1


def test_wrapped_error_across_north():
    t = np.arange(0, 200, 0.1)
    m = heading_metrics(t, np.full_like(t, 359.0), np.full_like(t, 1.0))
    assert abs(m["steady_error_deg"] - 2.0) < 1e-9


def test_steady_state_figures_of_an_error_that_crosses_the_half_turn():
    """A heading that sweeps through the point opposite its set point in the steady-state
    window (a turn the long way round still under way): the wrapped error jumps from +180 to
    -180 deg there, and its p-p and mean are those of the continuous error, not of the jump."""
    t = np.arange(0, 300.01, 0.1)
    sp = np.full_like(t, 90.0)
    psi = 90.0 - 290.0 + 0.4 * t  # error 290 - 0.4 t: 210 .. 170 deg over the last 100 s
    m = heading_metrics(t, psi, sp, tail_s=100.0)
    assert m["oscillation_pp_deg"] == pytest.approx(40.0, abs=0.05)
    assert m["steady_error_deg"] == pytest.approx(-170.0, abs=0.05)  # the mean 190 deg, wrapped
    psi2 = 90.0 + 150.0 + 0.5 * t  # error -150 - 0.5 t: -175 .. -300 deg over the last 250 s
    m2 = heading_metrics(t, psi2, sp, tail_s=250.0)
    assert m2["oscillation_pp_deg"] == pytest.approx(125.0, abs=0.06)
    assert m2["steady_error_deg"] == pytest.approx(122.5, abs=0.06)  # the mean -237.5 deg, wrapped
    # an error that does not cross the half turn is measured as before
    m3 = heading_metrics(t, 90.0 - 20.0 + 0.05 * t, sp, tail_s=100.0)
    assert m3["oscillation_pp_deg"] == pytest.approx(5.0, abs=0.01)


def test_rudder_metrics():
    t = np.arange(0, 1.01, 0.1)
    r = np.minimum(10 * t, 5)
    m = rudder_metrics(t, r)
    assert m["max_abs_deg"] == 5 and abs(m["max_rate_deg_s"] - 10) < 1e-9 and abs(m["travel_deg"] - 5) < 1e-9


def test_float_lag_of_a_delayed_signal():
    t = np.arange(0, 200, 0.1)
    rg = np.where(t > 50, 3.0, 0.0) * (1 - np.exp(-(t - 50).clip(0) / 2))
    rf = np.interp(t - 4.0, t, rg)
    assert abs(float_lag_s(t, rf, rg, 50.0) - 4.0) < 0.11


def test_step_windows_do_not_depend_on_the_controller():
    from wdr_control.metrics import step_windows

    assert step_windows([0.0, 200.0, 400.0], 600.0) == [(0.0, 0.0, 200.0), (200.0, 200.0, 400.0), (400.0, 400.0, 600.0)]
    assert step_windows([0.0, 200.0, 400.0], 600.0, 40.0) == [
        (0.0, 0.0, 160.0),
        (160.0, 200.0, 360.0),
        (360.0, 400.0, 600.0),
    ]


def test_judge_requires_every_step():
    from wdr_control.metrics import judge, step_metrics
    from wdr_control.settings import Criteria

    t = np.arange(0, 400.01, 0.1)
    sp = np.where(t < 200, 30.0, -30.0)
    psi = np.where(t < 200, 30 * (1 - np.exp(-t / 10)), 30.0)  # never leaves 30 deg after the change
    steps = step_metrics(t, psi, sp, (0.0, 200.0))
    assert steps[0]["settling_time_s"] < 90 and steps[1]["settling_time_s"] is None
    entry = {"target": "float", "float": {"steps": steps}, "solver": None}
    v = judge(entry, Criteria())
    assert not v["settling_time_s"] and not v["pass"]


def test_overshoot_of_a_180_deg_step_is_measured_on_the_side_taken():
    """A 180 deg step: the initial error wraps to -180 whichever way the robot turns; the
    overshoot is measured against the side it approaches from."""
    t = np.arange(0.0, 300.0, 0.1)
    for turn in (+1, -1):
        psi = turn * np.minimum(180.0 + 2.5, 1.5 * t)  # turns past 180 by 2.5 deg
        psi = np.where(t > 150, turn * 180.0, psi)
        m = heading_metrics(t, psi, np.full_like(t, 180.0))
        assert abs(m["overshoot_deg"] - 2.5) < 1e-6, (turn, m)


def test_a_turn_the_long_way_round_is_no_overshoot_but_passing_the_set_point_is():
    """A 90 deg step turned the long way round (0 -> -270 deg): the heading approaches 90 deg
    from below-as-unwrapped, never passes it, and has no overshoot; the same turn ending 4 deg
    past the set point has 4 deg.  An overshoot above 90 deg on the short way is counted in
    full (it is not taken for the long way round)."""
    t = np.arange(0.0, 400.0, 0.1)
    sp = np.full_like(t, 90.0)
    long_way = -np.minimum(270.0, 1.5 * t)
    assert heading_metrics(t, long_way, sp)["overshoot_deg"] == 0.0
    past = np.where(t < 190.0, -np.minimum(274.0, 1.5 * t), -270.0)
    assert abs(heading_metrics(t, past, sp)["overshoot_deg"] - 4.0) < 1e-6
    big = np.where(t < 150.0, np.minimum(200.0, 2.0 * t), 90.0)  # 110 deg past, then back
    assert abs(heading_metrics(t, big, sp)["overshoot_deg"] - 110.0) < 1e-6


def _open_loop_result(tension_n):
    from wdr_control.simulation import SimResult

    t = np.arange(len(tension_n)) * 0.1
    cols = {"t_s": t, "psi_float_deg": 0 * t, "psi_glider_deg": 0 * t, "setpoint_deg": np.nan * t}
    cols.update(rudder_deg=0 * t, tension_n=np.asarray(tension_n, float))
    return SimResult(controller="open", target=None, columns=cols, solver=None, wall_s=0.0, samples=len(t))


def test_result_metrics_report_the_umbilical_minimum_tension_and_slack_fraction():
    from wdr_control.metrics import SLACK_TENSION_N, result_metrics

    m = result_metrics(_open_loop_result([50.0, SLACK_TENSION_N / 2, 0.0, -12.5, 30.0]))
    assert m["min_tension_n"] == -12.5
    assert m["slack_fraction"] == pytest.approx(0.6)  # a vanishing tension is slack too
    assert len(m["warnings"]) == 1 and "slack 60.0 %" in m["warnings"][0]
    taut = result_metrics(_open_loop_result([50.0, 2 * SLACK_TENSION_N, 30.0]))
    assert taut["min_tension_n"] == 2 * SLACK_TENSION_N and taut["slack_fraction"] == 0.0
    assert taut["warnings"] == []


def test_umbilical_figures_follow_the_worker_column_and_the_criteria_figures_follow_them():
    from wdr_control.settings.sweep_file import find_sweep, load_sweep
    from wdr_control.sweep.run import columns
    from wdr_control.sweep.worker import CRITERIA_EXTRA_COLUMNS, FLAT_COLUMNS, UMBILICAL_COLUMNS, flatten

    cols = columns(load_sweep(find_sweep("robustness")))
    extra = len(CRITERIA_EXTRA_COLUMNS)
    assert cols[-extra:] == list(CRITERIA_EXTRA_COLUMNS)  # appended after every earlier column
    assert cols[-extra - 2 : -extra] == ["min_tension_n", "slack_fraction"] == list(UMBILICAL_COLUMNS)
    assert cols.index("worker") == len(cols) - extra - 3  # every earlier column where it was
    row = flatten({"min_tension_n": -3.5, "slack_fraction": 0.25, "wall_s": 1.0})
    assert row["min_tension_n"] == -3.5 and row["slack_fraction"] == 0.25 and row["wall_s"] == 1.0
    assert set(row) == set(FLAT_COLUMNS)
    assert flatten({"diverged": True})["min_tension_n"] is None  # a diverged run: an empty cell


def _short_step(duration_s, change_s=0.0):
    """A heading that settles at 30 deg in 20 s after a change to it at ``change_s`` (from 0 deg)."""
    t = np.arange(0, duration_s + 1e-9, 0.1)
    sp = np.where(t < change_s, 0.0, 30.0)
    psi = np.where(t < change_s, 0.0, 30 * (1 - np.exp(-(t - change_s).clip(0) / 5)))
    return t, psi, sp


def test_a_run_shorter_than_the_steady_state_window_has_no_steady_state_metrics():
    from wdr_control.metrics import TAIL_S

    t, psi, sp = _short_step(TAIL_S - 10.0)
    m = heading_metrics(t, psi, sp)
    assert np.isnan(m["steady_error_deg"]) and np.isnan(m["oscillation_pp_deg"])
    assert set(m["not_judged"]) == {"steady_error_deg", "oscillation_pp_deg"}
    assert "90.0 s after the last set-point change" in m["not_judged"]["steady_error_deg"]
    assert m["settling_time_s"] is not None and m["settling_time_s"] < 20  # the transient metrics stay
    long = heading_metrics(*_short_step(TAIL_S))  # exactly the window: measured
    assert "not_judged" not in long and np.isfinite(long["steady_error_deg"])


def test_a_late_set_point_change_counts_from_the_change_not_the_start():
    # 300 s run, last change at 250 s: 50 s of steady state only
    t, psi, sp = _short_step(300.0, change_s=250.0)
    m = heading_metrics(t, psi, sp, change_times=(0.0, 250.0))
    assert np.isnan(m["steady_error_deg"]) and "50.0 s" in m["not_judged"]["oscillation_pp_deg"]


def test_judge_does_not_pass_a_criterion_it_could_not_judge():
    from wdr_control.metrics import judge
    from wdr_control.settings import Criteria

    t, psi, sp = _short_step(60.0)
    entry = {"target": "float", "float": heading_metrics(t, psi, sp), "solver": None}
    v = judge(entry, Criteria())
    assert v["settling_time_s"] and v["overshoot_deg"]  # judged and met
    assert not v["steady_error_deg"] and not v["oscillation_pp_deg"] and not v["pass"]
    assert set(v["not_judged"]) == {"steady_error_deg", "oscillation_pp_deg"}
    t_full, psi_full, sp_full = _short_step(300.0)
    quiet = rudder_metrics(t_full, np.zeros_like(t_full), 10.0)  # a rudder that meets its criteria
    full = judge({"target": "float", "float": heading_metrics(t_full, psi_full, sp_full), "rudder": quiet}, Criteria())
    assert full["pass"] and "not_judged" not in full


def test_a_short_step_is_not_judged_but_a_measured_failing_step_is_a_failure():
    from wdr_control.metrics import judge, step_metrics
    from wdr_control.settings import Criteria

    t = np.arange(0, 260.01, 0.1)
    sp = np.where(t < 200, 30.0, 40.0)
    psi = np.where(t < 200, 30.0 + 5.0 * np.sin(t), 40.0)  # step 1 oscillates 10 deg p-p; step 2 only 60 s long
    steps = step_metrics(t, psi, sp, (0.0, 200.0))
    assert "not_judged" not in steps[0] and "not_judged" in steps[1]
    v = judge({"target": "float", "float": {"steps": steps}, "solver": None}, Criteria())
    assert not v["oscillation_pp_deg"] and "oscillation_pp_deg" not in v["not_judged"]  # failed, not unjudged
    assert "steady_error_deg" in v["not_judged"] and not v["pass"]


def test_the_shipped_sweep_and_studies_measure_their_steady_state():
    """The steady-state window fits every shipped study's and the robustness sweep's steps, so
    none of their verdicts is 'not judged'."""
    from wdr_control.metrics import TAIL_S, step_windows
    from wdr_control.settings import find_study, load_study
    from wdr_control.settings.sweep_file import find_sweep, load_sweep

    for name in ("default", "step_schedule", "paper_pid"):
        st = load_study(find_study(name))
        for _, change, end in step_windows(st.setpoint.change_times(), st.duration_s, st.setpoint.preview_s):
            assert end - change >= TAIL_S, (name, change, end)
    spec = load_sweep(find_sweep("robustness"))
    assert dict(spec.fixed)["duration_s"] >= TAIL_S  # one set-point change, at t = 0
    assert not any(v.key in ("duration_s", "setpoint.schedule") for v in spec.vary)
