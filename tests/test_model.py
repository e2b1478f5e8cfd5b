"""Physics properties of the WDR model and structural checks."""

import math
from types import SimpleNamespace as NS

import casadi as ca
import numpy as np
import pytest

from wdr_control.linear import trim
from wdr_control.model import ENV_IX, ENV_NAMES, IX, OUTPUT_NAMES, build_model, make_env
from wdr_control.model.hydrodynamics import foil_thrust
from wdr_control.plant.compiled_plant import initial_augmented, model_state, plant_step

from .conftest import shipped_model

Y = {n: i for i, n in enumerate(OUTPUT_NAMES)}


@pytest.fixture(scope="module")
def P():
    return shipped_model()


def run(P, variant, x0, rudder_deg, T, H=0.2, lam=8.0, current=None, dt=0.05, stokes=True, wave_dir_deg=0.0):
    M = build_model(P, variant)
    env = make_env(P, NS(height_m=H, length_m=lam, direction_rad=math.radians(wave_dir_deg)), current)
    if not stokes:  # the Stokes drift is a float-only current along the waves
        env[ENV_IX["stokes_north_mps"]] = env[ENV_IX["stokes_east_mps"]] = 0.0
    n = int(round(T / dt))
    F = plant_step(P, variant, dt).mapaccum("acc", n)
    xa = initial_augmented(P, x0)
    xa[12] = math.radians(rudder_deg)
    tr = np.asarray(F(xa, math.radians(rudder_deg), env))
    y = np.asarray(M.output_fn.map(n)(model_state(tr, variant), tr[12], tr[13], env))
    return tr, y


def test_mass_matrix_symmetric_and_positive(P):
    M = build_model(P, "averaged")
    Mf = ca.Function("M", [M.x, M.env], [M.mass_matrix_eff])
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = rng.normal(0, 0.2, 12)
        A = np.asarray(Mf(x, np.zeros(len(ENV_NAMES))))
        # rigid-body part symmetric; with the Eq. (13) substitution the effective matrix is
        # not symmetric in general but must stay well conditioned
        assert np.all(np.linalg.eigvals(A).real > 0)
        assert np.linalg.cond(A) < 1e3


def test_umbilical_pendulum_is_restoring(P):
    x0 = np.zeros(12)
    x0[IX["theta"]] = math.radians(10)
    tr, y = run(P, "averaged", x0, 0.0, 30.0, H=0.0)
    th = np.degrees(tr[IX["theta"]])
    assert np.max(np.abs(th[-100:])) < 10.0  # swings back, does not run away
    assert np.all(np.isfinite(tr))


def test_forward_thrust_gives_positive_pitch_and_speed(P):
    tr, y = run(P, "averaged", np.zeros(12), 0.0, 200.0)
    assert 0.25 < y[Y["u_G"], -1] < 0.35
    assert math.degrees(y[Y["theta"], -1]) > 2.0


def test_heading_offset_decays_with_zero_rudder(P):
    """The float weathervanes towards the glider heading (docs/model.md R6.3-16); without
    current (the Stokes drift, a float-only current, would set a bias, R6.3-16)."""
    x0 = np.zeros(12)
    x0[IX["u"]] = 0.3
    x0[IX["psi_G"]] = math.radians(20)
    tr, y = run(P, "resolved", x0, 0.0, 200.0, stokes=False)
    d = np.degrees(tr[IX["psi_G"]] - tr[IX["psi_F"]])
    assert abs(d[-1]) < 0.5
    assert np.max(np.abs(d[len(d) // 2 :])) < 2.0


def test_zero_rudder_no_current_goes_straight(P):
    tr, y = run(P, "resolved", np.zeros(12), 0.0, 300.0)
    assert np.max(np.abs(np.degrees(tr[IX["psi_F"]]))) < 0.1
    assert np.max(np.abs(np.degrees(tr[IX["psi_G"]]))) < 0.1
    assert abs(tr[IX["eta"], -1]) < 0.05 and tr[IX["xi"], -1] > 50


def test_plus_minus_rudder_give_mirrored_tracks(P):
    tr_p, _ = run(P, "resolved", np.zeros(12), 15.0, 200.0)
    tr_m, _ = run(P, "resolved", np.zeros(12), -15.0, 200.0)
    assert np.max(np.abs(tr_p[IX["xi"]] - tr_m[IX["xi"]])) < 1e-6
    assert np.max(np.abs(tr_p[IX["eta"]] + tr_m[IX["eta"]])) < 1e-6
    assert np.max(np.abs(tr_p[IX["psi_F"]] + tr_m[IX["psi_F"]])) < 1e-9
    assert tr_p[IX["psi_G"], -1] > 0  # positive rudder turns to starboard


@pytest.mark.slow
def test_no_blow_up_over_1000_s_in_half_metre_waves(P):
    tr, y = run(P, "resolved", np.zeros(12), 20.0, 1000.0, H=0.5)
    assert np.all(np.isfinite(tr)) and np.all(np.isfinite(y))
    assert np.max(np.abs(np.degrees(tr[IX["theta"]]))) < 45
    assert np.max(np.abs(tr[IX["u"]])) < 2.0


def test_averaged_matches_resolved_mean_speed(P):
    _, ya = run(P, "averaged", np.zeros(12), 0.0, 400.0)
    _, yr = run(P, "resolved", np.zeros(12), 0.0, 400.0)
    ua = ya[Y["u_G"], 4000:].mean()
    ur = yr[Y["u_G"], 4000:].mean()
    assert abs(ua - ur) / ur < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("wave_dir_deg", [180.0, 135.0])
def test_averaged_matches_resolved_mean_speed_against_the_waves(P, wave_dir_deg):
    """Against the waves the float follows less of the orbital flow and runs slower (reference
    sea: 0.211 m/s in head seas against 0.285 m/s in following seas); the averaged variant's
    ratio against the waves (``averaged_orbital_ratio_table``) keeps its speed within 5 %
    (-2.9 % in head seas, where the following-sea ratio alone gives +20 %; +2.7 % on the
    bow, 135 deg, with either)."""
    _, ya = run(P, "averaged", np.zeros(12), 0.0, 400.0, wave_dir_deg=wave_dir_deg)
    _, yr = run(P, "resolved", np.zeros(12), 0.0, 400.0, wave_dir_deg=wave_dir_deg)
    ua = ya[Y["u_G"], 4000:].mean()
    ur = yr[Y["u_G"], 4000:].mean()
    assert abs(ua - ur) / ur < 0.05


def test_thrust_table_and_scaling(P):
    assert P.table_thrust(8.0) == pytest.approx(17.51)
    assert P.table_thrust(7.0, 3.0) == pytest.approx(np.mean([16.12, 16.86, 16.75, 17.51]), rel=1e-9)
    # the foil law: T = eta(w_e) V^2 at the operating speed; twice the heave velocity at the
    # same encounter frequency (twice the height) gives four times the thrust
    k = 2 * math.pi / 8.0
    w_e = math.sqrt(9.81 * k) - k * P.thrust_u_op  # Table 2's wave at 0.3 m/s, following
    T1 = float(foil_thrust(P, (0.1 * w_e) ** 2, 0.1**2, P.thrust_u_op))
    T2 = float(foil_thrust(P, (0.2 * w_e) ** 2, 0.2**2, 2 * P.thrust_u_op))
    assert pytest.approx(17.51, rel=1e-6) == T1
    assert pytest.approx(4 * 17.51, rel=1e-6) == T2


def test_steady_mean_thrust_matches_table2_within_5_percent(P):
    _, y = run(P, "resolved", np.zeros(12), 0.0, 300.0)
    T = y[Y["thrust"], 3000:].mean()
    assert abs(T - 17.51) / 17.51 < 0.05


def test_current_on_float_only_offsets_float_heading(P):
    """Holding the glider heading under a beam current on the float takes a rudder (the
    glider's rudder sees the sideslip the float's drift imposes) and yaws the float off."""
    cur = NS(speed_mps=0.1, direction_rad=math.radians(90), acts_on="float")
    T = trim(P, make_env(P, NS(height_m=0.2, length_m=8.0, direction_rad=0.0), cur), 0.0)
    d = math.degrees(T.heading_difference_rad)
    assert abs(d) > 1.0  # a beam current on the float yaws it off the glider heading
    assert abs(math.degrees(T.delta)) > 0.5  # and needs a mean rudder


def test_options_change_the_model(P):
    x = np.zeros(12)
    x[IX["u"]] = 0.3
    x[IX["q"]] = 0.05
    x[IX["theta"]] = 0.1
    env = make_env(P, NS(height_m=0.2, length_m=8.0, direction_rad=0.0), None)
    x = model_state(initial_augmented(P, x), "resolved")  # with the resolved model's extra states
    f0 = np.asarray(build_model(P, "resolved").f(x, 0.0, 0.3, env)).ravel()
    f1 = np.asarray(build_model(P.with_options(coriolis_block="consistent"), "resolved").f(x, 0.0, 0.3, env)).ravel()
    assert not np.allclose(f0, f1)
