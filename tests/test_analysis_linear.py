"""Trim, linearisation (vs finite differences and vs the nonlinear model), float lag,
margins of a textbook loop, CLI JSON keys."""

import json
import math
from types import SimpleNamespace as NS

import casadi as ca
import control
import numpy as np
import pytest

from wdr_control.linear import PIDGains, TrimError, float_lag, jacobians, linearize, loop_margins, pid_loop, trim
from wdr_control.linear.functions import model_functions
from wdr_control.model import IX, make_env
from wdr_control.settings import read_toml

from .conftest import controller_file, shipped_model, study_file

P = shipped_model()
_PID = read_toml(controller_file("pid_paper"))
PAPER = PIDGains(_PID["kp"], _PID["ki"], _PID["kd"], _PID["period_s"])
WAVES = NS(height_m=0.2, length_m=8.0, direction_rad=0.0)
ENV0 = make_env(P, WAVES, None)
ENVC = make_env(P, WAVES, NS(speed_mps=0.1, direction_rad=0.0, acts_on="float"))


def test_trim_is_steady_and_calibrated():
    T = trim(P, ENV0)
    xd = np.asarray(model_functions(P).model.f(T.x, T.delta, 0, ENV0)).ravel()
    assert np.max(np.abs(xd[2:])) < 1e-8
    assert 0.25 < T.speed_mps < 0.35  # calibration 0.30 m/s
    assert 3.0 < math.degrees(T.pitch_rad) < 4.6  # calibration 3.8 deg
    Tc = trim(P, ENVC, math.radians(30))
    xd = np.asarray(model_functions(P).model.f(Tc.x, Tc.delta, 0, ENVC)).ravel()
    assert np.max(np.abs(xd[2:])) < 1e-8 and abs(Tc.heading_difference_rad) > 0.01


def test_no_trim_in_calm_water():
    with pytest.raises(TrimError, match="no forward trim|no steady"):
        trim(P, make_env(P, None, None))


def test_jacobian_matches_finite_differences():
    T = trim(P, ENVC, 0.3)
    A, B = jacobians(T)
    f = model_functions(P).model.f
    h = 1e-6
    for j in range(12):
        e = np.zeros(12)
        e[j] = h
        fd = (np.asarray(f(T.x + e, T.delta, 0, ENVC)) - np.asarray(f(T.x - e, T.delta, 0, ENVC))).ravel() / (2 * h)
        assert np.allclose(fd, A[:, j], atol=1e-6, rtol=1e-4), j
    fd = (np.asarray(f(T.x, T.delta + h, 0, ENVC)) - np.asarray(f(T.x, T.delta - h, 0, ENVC))).ravel() / (2 * h)
    assert np.allclose(fd, B[:, 0], atol=1e-6, rtol=1e-4)
    lin = linearize(T)
    assert list(lin.input_labels) == ["rudder"]
    assert list(lin.output_labels) == ["psi_float", "psi_glider", "r_float", "r_glider"]
    assert "xi" not in lin.state_labels and lin.nstates == 10


def _simulate_nonlinear(T, rudder_fn, t_end, dt=0.05):
    M = model_functions(P).model
    x = ca.SX.sym("x", 12)
    d = ca.SX.sym("d")
    step = ca.Function("s", [x, d], [M.rk4_expr(x, d, 0, ENV0, dt)])
    n = int(round(t_end / dt))
    ts = np.arange(n + 1) * dt
    us = np.array([rudder_fn(t) for t in ts[:-1] + dt / 2])
    X = np.asarray(step.mapaccum("acc", n)(T.x, us[None, :] + T.delta))
    return ts, np.hstack([T.x[:, None], X])


def test_linear_step_matches_nonlinear():
    T = trim(P, ENV0)
    lin = linearize(T)
    du = math.radians(2)
    ts, X = _simulate_nonlinear(T, lambda t: du, 60.0)
    r = control.forced_response(lin, ts, np.full_like(ts, du))
    for name, out in (("psi_F", 0), ("psi_G", 1)):
        nl = X[IX[name]] - T.x[IX[name]]
        li = r.outputs[out]
        rng = np.ptp(nl)
        assert rng > math.radians(5)
        assert np.max(np.abs(nl - li)) <= 0.10 * rng, name


@pytest.mark.slow
@pytest.mark.parametrize("w", [0.02, 0.05, 0.1])
def test_sine_response_matches_bode(w):
    T = trim(P, ENV0)
    lag = float_lag(linearize(T))
    amp = math.radians(1.0)
    periods = 3
    t_end = 3 * 2 * math.pi / w + 2 * math.pi / w * periods
    ts, X = _simulate_nonlinear(T, lambda t: amp * math.sin(w * t), t_end, dt=0.1)
    keep = ts >= t_end - periods * 2 * math.pi / w
    t = ts[keep]
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t), t])
    for name, G in (("psi_G", lag.G_glider), ("psi_F", lag.G_float)):
        y = X[IX[name], keep] - T.x[IX[name]]
        c, *_ = np.linalg.lstsq(basis, y, rcond=None)
        meas = complex(c[0], c[1]) / amp  # a sin + b cos = Im[(a + i b) e^{iwt}]
        pred = complex(np.asarray(control.frequency_response(G, [w]).complex).ravel()[0])
        assert abs(20 * math.log10(abs(meas) / abs(pred))) < 1.0, name
        dphi = math.degrees(math.remainder(np.angle(meas) - np.angle(pred), 2 * math.pi))
        assert abs(dphi) < 10.0, name


def test_float_lag_near_time_domain_lag():
    from wdr_control.validation import steering

    measured = steering(study_file("paper_steering"))[0]["float_lag_s"]
    lag = float_lag(linearize(trim(P, ENV0)))
    assert abs(lag.delay0_s - measured) <= 0.35 * measured
    assert lag.phase_deg_at(0.05) < 0
    assert abs(lag.delay_at(0.01) - lag.delay0_s) < 0.2  # flat at low frequency


def test_margins_of_textbook_loop():
    # L = 4 / (s (s+1)(s+2)): |L(j w)| phase -180 at w = sqrt(2), |L| = 4/6 -> GM = 1.5
    L = control.ss(control.tf([4], [1, 3, 2, 0]))
    m = loop_margins(L)
    assert m.stable
    assert m.gm == pytest.approx(1.5, rel=1e-3)
    assert m.wpc_rad_s == pytest.approx(math.sqrt(2), rel=1e-3)
    # gain crossover: w^2 (w^2+1)(w^2+4) = 16
    wc = float(np.sqrt(np.max(np.roots([1, 5, 4, -16]).real)))
    pm = 180 - 90 - math.degrees(math.atan(wc) + math.atan(wc / 2))
    assert m.wgc_rad_s == pytest.approx(wc, rel=1e-3)
    assert m.pm_deg == pytest.approx(pm, abs=0.1)
    # the same loop with gain 8 (> GM) is unstable
    assert not loop_margins(control.ss(control.tf([8], [1, 3, 2, 0]))).stable
    # discrete loop of the same plant (grid method) agrees with the continuous margins at small T
    Ld = control.c2d(L, 0.01, "zoh")
    md = loop_margins(Ld)
    assert md.gm == pytest.approx(1.5, rel=0.03) and md.pm_deg == pytest.approx(pm, abs=1.5)


def test_float_loop_less_phase_margin_than_glider():
    lin = linearize(trim(P, ENVC, math.radians(30)))
    mf, mg = loop_margins(pid_loop(lin, "float", PAPER)), loop_margins(pid_loop(lin, "glider", PAPER))
    assert mf.pm_deg < mg.pm_deg
    assert mg.stable


def test_cli_json_keys(capsys):
    from wdr_control.cli import main

    rc = main(["bode", "--json", "--no-plots"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d["trim"]) >= {"speed_mps", "pitch_deg", "rudder_deg"}
    assert set(d["float_lag"]) >= {"delay_s", "phase_deg_at_0p05_rad_s"}
    for k in ("pid_float", "pid_glider", "lqi"):
        assert set(d["margins"][k]) >= {"gm_db", "pm_deg", "wgc_rad_s", "wpc_rad_s"}
    for k in ("pid_float", "pid_glider"):
        assert all(len(p) == 2 for p in d["closed_loop_poles"][k])
    rc = main(["rlocus", "--json", "--no-plots", "--controller", "nope"])
    assert rc == 2


def test_analysis_reuses_built_functions():
    """The trim and Jacobian functions are built once per vehicle (memo), not per call."""
    assert model_functions(P) is model_functions(P)
    from wdr_control.model import build_model

    assert model_functions(P).model is build_model(P, "averaged")
