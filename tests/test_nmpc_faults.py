"""Faults injected into the NMPC's solve loop mid-run: invalid QP solutions that the solver
reports as successful, then non-finite linearisations.  Control must never be lost and
must be back with the NMPC, on the set point, within 30 s of the end of each fault."""

import dataclasses

import numpy as np
import pytest

from wdr_control.metrics import result_lost_control, wrap_deg
from wdr_control.settings import load_study
from wdr_control.simulation import make_controller, simulate

from .conftest import study_file

BAD_QP = (100.0, 120.0)  # s: the QP "succeeds" with a plan to -175 deg rudder
NAN_LIN = (200.0, 220.0)  # s: the linearisation is not finite
RECOVER_S = 30.0


@pytest.fixture(scope="module")
def faulty_run():
    study = dataclasses.replace(load_study(study_file("default")), duration_s=320.0)
    spec = next(s for s in study.controllers if s.name == "nmpc")
    ctl = make_controller(spec, study)
    solver = ctl.qp_solver
    clock = {"t": 0.0}
    step, qp_step, data_eval = ctl.step, solver.qp_step, solver._data_eval

    def timed_step(meas, setpoint):
        clock["t"] = meas.t_s
        return step(meas, setpoint)

    def bad_qp_step(w, d_meas):
        dd, why = qp_step(w, d_meas)
        if BAD_QP[0] <= clock["t"] < BAD_QP[1]:
            return np.radians(-175.0) - w[ctl.ms.id], ""
        return dd, why

    def nan_data():
        data_eval()
        if NAN_LIN[0] <= clock["t"] < NAN_LIN[1]:
            solver._X0[3] = np.nan
            solver._H[5] = np.nan

    ctl.step, solver.qp_step, solver._data_eval = timed_step, bad_qp_step, nan_data
    return study, ctl, simulate(study, ctl)


@pytest.mark.slow
@pytest.mark.compile
def test_faults_are_counted_with_their_reasons(faulty_run):
    _, ctl, res = faulty_run
    n_bad = int(BAD_QP[1] - BAD_QP[0]) + int(NAN_LIN[1] - NAN_LIN[0])
    assert res.solver["failures"] == n_bad
    text = " ".join(res.messages)
    assert "planned rudder outside" in text and "not finite at the linearisation point" in text


@pytest.mark.compile
def test_control_is_never_lost_and_recovers_within_30_s(faulty_run):
    study, _, res = faulty_run
    c = res.columns
    assert not result_lost_control(res, study.criteria)
    rud = np.radians(c["rudder_deg"])
    assert np.max(np.abs(rud)) <= study.model.rudder_max + 1e-9
    err = np.abs(wrap_deg(c["setpoint_deg"] - c["psi_float_deg"]))
    for t0, t1 in (BAD_QP, NAN_LIN):
        during = (c["t_s"] >= t0) & (c["t_s"] < t1 + RECOVER_S)
        assert np.max(err[during]) < 10.0  # the safe controller holds the heading meanwhile
        back = (c["t_s"] >= t1 + RECOVER_S) & (c["t_s"] < t1 + RECOVER_S + 50.0)
        assert np.all(c["safe_controller"][back] == 0.0)  # the NMPC steers again
        assert np.max(err[back]) <= 2.0


@pytest.mark.slow
@pytest.mark.compile
def test_a_step_into_a_non_finite_prediction_is_halved():
    """A Gauss-Newton step whose end point has no finite linearisation is halved (the QP data
    are then those of the half step) instead of failing the solve; when no halving helps, the
    last finite iterate is the result."""
    study = dataclasses.replace(load_study(study_file("default")), duration_s=3.0)
    ctl = make_controller(next(s for s in study.controllers if s.name == "nmpc"), study)
    solver = ctl.qp_solver
    calls = []
    solve = solver.solve

    def record(w, p, iters):
        calls.append((w.copy(), p.copy()))
        return solve(w, p, iters)

    solver.solve = record
    simulate(study, ctl)
    solver.solve = solve
    w0, p = calls[0]  # the cold start of the first sample
    linearise = solver.linearise
    points = []

    def refuse(after):
        def lin(w, p_):
            points.append(w.copy())
            return linearise(w, p_) if len(points) <= after or len(points) > after + 1 else False

        return lin

    solver.linearise = refuse(1)  # the first full step's end point is refused once
    w, ok, why = solver.solve(w0, p, 2)
    assert ok and why == "" and np.isfinite(w).all()
    full, half = points[1], points[2]
    assert np.allclose(half, w0 + 0.5 * (full - w0))
    assert ctl.plan_problem(w, float(p[ctl.ms.nx])) == ""

    points.clear()
    solver.linearise = lambda w_, p_: (points.append(w_.copy()) or len(points) == 1) and linearise(w_, p_)
    w, ok, why = solver.solve(w0, p, 2)
    assert ok and np.array_equal(w, w0)  # every later point refused: the finite start is kept
    assert len(points) == 2 + solver.backtracks
    solver.linearise = linearise


@pytest.mark.slow
@pytest.mark.compile
def test_a_qp_step_just_outside_a_bound_is_put_on_it():
    """DAQP reports "optimal" for steps a few 1e-6 rad outside a rudder bound the plan holds:
    within ``limit_tolerance_rad`` such a step is put onto the bound; beyond it, it fails."""
    study = dataclasses.replace(load_study(study_file("default")), duration_s=3.0)
    ctl = make_controller(next(s for s in study.controllers if s.name == "nmpc"), study)
    simulate(study, ctl)
    solver, ms = ctl.qp_solver, ctl.ms
    assert solver.feasibility_tol == ctl.limit_tol
    w = ctl.planner.w.copy()
    w[ms.id] = ms.angle  # the whole plan at the +30 deg limit
    qp_eval = solver._qp_eval
    for outside, accepted in ((3e-6, True), (1e-2, False)):

        def past_the_bound(outside=outside):
            qp_eval()
            solver._dd[:] = outside

        solver._qp_eval = past_the_bound
        solver.linearise(w, np.zeros(ms.npar))
        dd, why = solver.qp_step(w, ms.angle)
        if accepted:
            assert why == "" and np.all(w[ms.id] + dd <= ms.angle)
        else:
            assert "violates its constraints by 0.01" in why
    solver._qp_eval = qp_eval
