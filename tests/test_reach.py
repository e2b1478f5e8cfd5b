"""Constant-rudder reach times: what the plant allows every controller in a study."""

import numpy as np

from wdr_control.reach import constant_rudder_reach, first_within
from wdr_control.settings import load_study
from wdr_control.simulation import simulate


def _study(tmp_path, height_m, heading_deg, extra=""):
    p = tmp_path / "s.toml"
    p.write_text(
        f'name = "s"\nduration_s = 300.0\n[waves]\nheight_m = {height_m}\nlength_m = 8.0\n'
        f"[setpoint]\nheading_deg = {heading_deg}\n{extra}\n"
        '[[controllers]]\nname = "pid-paper"\nconfig = "pid_paper"\n'
    )
    return load_study(p)


def test_first_within_wraps_the_error():
    t = np.arange(5.0)
    assert first_within(t, [170, 175, 179, -179, -170], [-178] * 5, 2.0) == 3.0  # 3 deg, then 1 deg
    assert first_within(t, [0, 1, 2, 3, 4], [90] * 5, 2.0) is None


def test_small_waves_and_a_half_turn_cannot_settle_for_any_controller(tmp_path):
    slow = constant_rudder_reach(_study(tmp_path, 0.1, 180.0))
    assert slow["settling_unreachable"] and slow["settle_band_s"] > 90.0
    fast = constant_rudder_reach(st := _study(tmp_path, 0.2, 30.0))
    assert not fast["settling_unreachable"] and not fast["lost_control_forced"]
    # no controller arrives before the reach time: the paper PID's settling time is later
    pid = simulate(st, st.controllers[0]).columns
    assert first_within(pid["t_s"], pid["psi_float_deg"], pid["setpoint_deg"], 2.0) >= fast["settle_band_s"] - 1e-9


def test_schedules_are_not_assessed(tmp_path):
    p = tmp_path / "s.toml"
    _study(tmp_path, 0.2, 30.0)
    p.write_text(p.read_text().replace("heading_deg = 30.0", "schedule = [[0.0, 30.0], [100.0, 60.0]]"))
    assert constant_rudder_reach(load_study(p)) is None


def test_a_diverging_rollout_gives_no_estimate(tmp_path, monkeypatch):
    import wdr_control.reach as reach
    from wdr_control.errors import SimulationError

    def diverge(*args, **kwargs):
        raise SimulationError("left the model's range")

    monkeypatch.setattr(reach, "simulate", diverge)
    assert constant_rudder_reach(_study(tmp_path, 0.2, 30.0)) is None


def test_a_current_that_turns_the_float_past_the_set_point_forces_an_overshoot(tmp_path):
    """Robustness scenario 18 (seed 1): a 0.20 m/s current on the float, small waves, 30 deg
    from rest.  With full rudder *away* from the set point from t = 0 the float still swings
    about 29 deg past it, so no controller keeps within 3 deg (the NMPC overshoots 29 deg,
    with the true state and model too); the paper scenario has no such bound, and a
    half turn is not assessed (no side is "away")."""
    extra = (
        "[current]\nspeed_mps = 0.19611849415282995\ndirection_deg = 244.93604157977362\n"
        'acts_on = "float"\n[plant.scale]\n"hydro.float.surge_quadratic_nsspmm" = 1.0704055857287527\n'
        '"rudder.lift_slope_per_rad" = 1.1874413697699846\n"vehicle.yaw_inertia_float_kgm2" = 1.486926449621114\n'
    )
    _study(tmp_path, 0.10327474807551529, 30.0, extra)
    text = (
        (tmp_path / "s.toml")
        .read_text()
        .replace("length_m = 8.0\n", "length_m = 15.534887549559107\ndirection_deg = 104.39309352710718\n")
    )
    (tmp_path / "s.toml").write_text(text)
    forced = constant_rudder_reach(load_study(tmp_path / "s.toml"))
    assert forced["overshoot_unreachable"] and 25.0 < forced["overshoot_bound_deg"] < 33.0
    paper = constant_rudder_reach(_study(tmp_path, 0.2, 30.0))
    assert not paper["overshoot_unreachable"] and paper["overshoot_bound_deg"] < 0.0
    half = constant_rudder_reach(_study(tmp_path, 0.2, 180.0))
    assert half["overshoot_bound_deg"] is None and not half["overshoot_unreachable"]
