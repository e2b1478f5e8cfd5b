"""Closed-loop acceptance of the NMPC on the wave-resolved plant.

Each 600 s simulation runs once per module (fixtures) and serves several assertions.
Speed is measured in benchmarks/bench_nmpc.py, not here.
"""

import dataclasses
import math

import numpy as np
import pytest

from wdr_control.metrics import heading_metrics, step_metrics
from wdr_control.settings import Sensors, load_study
from wdr_control.simulation import simulate

from .conftest import study_file


def _spec(study, name):
    return next(s for s in study.controllers if s.name == name)


def _metrics(res, change_times=None):
    c = res.columns
    return heading_metrics(c["t_s"], c["psi_float_deg"], c["setpoint_deg"], change_times or res.change_times or (0.0,))


@pytest.fixture(scope="module")
def default_study():
    return load_study(study_file("default"))


@pytest.fixture(scope="module")
def step_study():
    return load_study(study_file("step_schedule"))


@pytest.fixture(scope="module")
def default_runs(default_study):
    return {s.name: simulate(default_study, s) for s in default_study.controllers}


@pytest.fixture(scope="module")
def step_runs(step_study):
    return {s.name: simulate(step_study, s) for s in step_study.controllers}


@pytest.fixture(scope="module")
def noisy_run(default_study):
    st = dataclasses.replace(default_study, sensors=Sensors(math.radians(0.5), math.radians(0.2), 0.02, 7))
    return simulate(st, _spec(st, "nmpc"))


def _check_paper_criteria(res, steady_max_deg):
    m = _metrics(res)
    assert m["settling_time_s"] is not None and m["settling_time_s"] <= 90.0, m
    assert m["overshoot_deg"] <= 3.0, m
    assert abs(m["steady_error_deg"]) <= steady_max_deg, m
    assert m["oscillation_pp_deg"] <= 2.0, m
    assert res.solver["failures"] == 0, res.messages


def _check_rudder(res, study):
    c = res.columns
    rud = np.radians(c["rudder_deg"])
    assert np.max(np.abs(rud)) <= study.model.rudder_max + 1e-9
    rate = np.abs(np.diff(rud)) / np.diff(c["t_s"])
    assert np.max(rate) <= study.model.rudder_rate_max * (1 + 1e-6) + 1e-9


@pytest.mark.compile
def test_default_study_lists_nmpc_and_baselines(default_study, step_study):
    for st in (default_study, step_study):
        names = [s.name for s in st.controllers]
        assert {"pid-paper", "lqi", "nmpc"} <= set(names)


@pytest.mark.slow
@pytest.mark.compile
def test_paper_scenario_unknown_current_meets_criteria(default_runs, default_study):
    res = default_runs["nmpc"]
    assert _spec(default_study, "nmpc").settings.get("estimator", "ekf") == "ekf"
    _check_paper_criteria(res, 0.5)
    _check_rudder(res, default_study)


@pytest.mark.compile
def test_ekf_estimates_the_current(default_runs):
    c = default_runs["nmpc"].columns
    tail = c["t_s"] >= 300
    # true current 0.1 m/s toward north; the averaged model absorbs part of the wave-resolved
    # mismatch in the estimate, so allow 20 %
    assert np.median(c["current_north_est_mps"][tail]) == pytest.approx(0.1, abs=0.02)
    assert abs(np.median(c["current_east_est_mps"][tail])) < 0.02


@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.parametrize("runs", ["default_runs", "step_runs"])
def test_nmpc_iae_lower_than_pid_and_lqi(runs, request):
    r = request.getfixturevalue(runs)
    iae = {n: _metrics(v)["iae_deg_s"] for n, v in r.items()}
    assert iae["nmpc"] < iae["pid-paper"], iae
    assert iae["nmpc"] < iae["lqi"], iae


@pytest.mark.compile
def test_step_schedule_every_step_settles(step_runs, step_study):
    res = step_runs["nmpc"]
    _check_every_step(res, step_study, 0.5)
    _check_rudder(res, step_study)


@pytest.mark.slow
@pytest.mark.compile
def test_sensor_noise_case(noisy_run, default_study):
    _check_paper_criteria(noisy_run, 1.0)
    _check_rudder(noisy_run, default_study)


@pytest.mark.compile
def test_solver_statistics_and_logs(default_runs):
    res = default_runs["nmpc"]
    s = res.solver
    for k in ("median_ms", "p95_ms", "max_ms", "solves", "failures"):
        assert k in s
    assert s["solves"] >= 590
    for k in ("current_north_est_mps", "current_east_est_mps", "solve_ms"):
        assert k in res.columns


@pytest.mark.slow
@pytest.mark.compile
def test_step_schedule_with_sensor_noise(step_study):
    st = dataclasses.replace(step_study, sensors=Sensors(math.radians(0.5), math.radians(0.2), 0.02, 11))
    _check_every_step(simulate(st, _spec(st, "nmpc")), st, 1.0)


def _check_every_step(res, study, steady_max_deg):
    """Each set-point step settles within +-2 deg in <= 90 s with |steady error| <= steady_max_deg,
    judged over its window (metrics.step_windows: from the change -- or the study's
    preview_s before it -- to the next one; the same windows for every controller)."""
    c = res.columns
    steps = step_metrics(c["t_s"], c["psi_float_deg"], c["setpoint_deg"], res.change_times, study.setpoint.preview_s)
    assert len(steps) == len(study.setpoint.schedule)
    for m in steps:
        assert m["settling_time_s"] is not None and m["settling_time_s"] <= 90.0, m
        assert abs(m["steady_error_deg"]) <= steady_max_deg, m
    assert res.solver["failures"] == 0
