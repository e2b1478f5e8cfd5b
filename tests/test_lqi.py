"""The LQI baseline: settings checking, margins, closed loop in the paper scenario."""

import numpy as np
import pytest

from wdr_control.errors import ConfigError
from wdr_control.metrics import heading_metrics
from wdr_control.settings import ControllerSpec, load_study, read_toml
from wdr_control.simulation import make_controller, simulate

from .conftest import controller_file, study_file


def _spec(**over):
    s = read_toml(controller_file("lqi"))
    s.pop("type")
    s.update(over)
    return ControllerSpec("lqi", "lqi", s, str(controller_file("lqi")))


def test_lqi_rejects_bad_settings():
    st = load_study(study_file("default"))
    with pytest.raises(ConfigError, match="r_rudder"):
        make_controller(_spec(r_rudder=-1.0), st)
    with pytest.raises(ConfigError, match="unknown key"):
        make_controller(_spec(q_headng=1.0), st)


def test_lqi_margins_and_closed_loop_paper_scenario():
    st = load_study(study_file("default"))
    ctl = make_controller(_spec(), st)
    m = ctl.margins()
    assert m.stable and m.pm_deg > 30
    res = simulate(st, ctl)
    c = res.columns
    met = heading_metrics(c["t_s"], c["psi_float_deg"], c["setpoint_deg"], band_deg=2.0)
    assert met["settling_time_s"] is not None and met["settling_time_s"] < 300
    assert abs(met["steady_error_deg"]) < 0.5
    tail = c["t_s"] > 300
    assert np.max(np.abs(c["psi_float_deg"][tail] - 30.0)) < 2.0


def _lq_cost(design, gains, steps=400, change_at=100, dr=0.5):
    """LQ cost of the LQI's augmented linear design model (state relative to the set point)
    through one set-point change of ``dr`` rad at sample ``change_at``, with the preview
    feed-forward ``gains`` (the disturbance -E dr enters at the change)."""
    Aa, Ba, Q, R = design.Aa, design.Ba, design.Qa, design.r_rudder
    K = np.hstack([design.Kx, [[design.Kz]]])
    E = np.zeros(Aa.shape[0])
    E[[design.states.index("psi_F"), design.states.index("psi_G")]] = 1.0
    delta_r = np.zeros(steps + len(gains) + 1)
    delta_r[change_at] = dr  # r[k + 1] - r[k] at k + 1 = change_at
    a, cost = np.zeros(Aa.shape[0]), 0.0
    for k in range(steps):
        u = float(-(K @ a)[0] + gains @ delta_r[k + 1 : k + 1 + len(gains)])
        cost += float(a @ Q @ a) + R * u * u
        a = Aa @ a + Ba[:, 0] * u - E * delta_r[k + 1]
    return cost


def test_lqi_preview_gains_are_the_lq_optimum():
    """The preview feed-forward is the LQ-optimal answer to a set-point change it sees ahead:
    on the design model it lowers the LQI's own cost below no preview and below the same gains
    scaled by 0.8 or 1.2 (a local check of optimality); the gains fade with the distance."""
    st = load_study(study_file("step_schedule"))
    design = make_controller(_spec(), st).design
    g = design.preview_gains(120)
    assert abs(g[-1]) < 0.05 * abs(g[0])
    best = _lq_cost(design, g)
    assert best < 0.9 * _lq_cost(design, np.zeros(0))
    for scale in (0.8, 1.2):
        assert best < _lq_cost(design, scale * g)


def test_lqi_uses_the_studys_preview():
    """With [setpoint] preview_s = 40 s the LQI reports 40 s of preview and answers the
    step-schedule's later changes sooner (per-step IAE over the same windows, from 40 s
    before each change, at least 40 % lower); with 0 it has none."""
    import dataclasses

    from wdr_control.metrics import step_metrics

    st = load_study(study_file("step_schedule"))
    out = {}
    for preview in (0.0, 40.0):
        s = dataclasses.replace(st, setpoint=dataclasses.replace(st.setpoint, preview_s=40.0 if preview else 0.0))
        res = simulate(s, make_controller(_spec(), s))
        assert res.preview_s == preview
        c = res.columns
        out[preview] = step_metrics(c["t_s"], c["psi_float_deg"], c["setpoint_deg"], res.change_times, 40.0)
    for i in (1, 2):  # the changes at 200 s and 400 s (the first is at t = 0: nothing to see ahead)
        assert out[40.0][i]["iae_deg_s"] < 0.6 * out[0.0][i]["iae_deg_s"], (i, out)


def test_lqi_meets_the_overshoot_and_settling_bounds_on_the_default_study():
    """The shipped LQI (anti-windup band, reference prefilter; weights not tuned on this
    study, docs/analysis.md) on the default study: overshoot <= 5 deg, settling <= 60 s, no
    steady error in the current."""
    st = load_study(study_file("default"))
    res = simulate(st, make_controller(_spec(), st))
    c = res.columns
    met = heading_metrics(c["t_s"], c["psi_float_deg"], c["setpoint_deg"])
    assert met["overshoot_deg"] <= 5.0, met
    assert met["settling_time_s"] is not None and met["settling_time_s"] <= 60.0, met
    assert abs(met["steady_error_deg"]) < 0.3, met


def test_lqi_rejects_bad_antiwindup_and_prefilter_settings():
    st = load_study(study_file("default"))
    for key, bad in (
        ("integrator_band_deg", 0.0),
        ("reference_bandwidth_rad_s", 5.0),
        ("reference_rate_max_deg_s", -1.0),
    ):
        with pytest.raises(ConfigError, match=key):
            make_controller(_spec(**{key: bad}), st)


def _measurement(c, i):
    """The recorded sample ``i`` of a run as a noise-free Measurement (rad, rad/s)."""
    from wdr_control.controllers.base import Measurement

    deg = np.radians
    return Measurement(
        float(c["t_s"][i]), deg(c["psi_float_deg"][i]), deg(c["psi_glider_deg"][i]), deg(c["r_float_deg_s"][i]),
        deg(c["r_glider_deg_s"][i]), 0.0, 0.0, deg(c["rudder_deg"][i]), np.zeros(0), np.zeros(0),
    )  # fmt: skip


def test_lqi_follow_stays_bumpless_with_the_prefilter():
    """While another controller steers (the NMPC), follow(applied) restarts the reference at
    the vehicle's heading and sets the integral so that the law gives ``applied``: the LQI's
    next command, taken over mid-turn, is within a degree of what was applied."""
    st = load_study(study_file("default"))
    res = simulate(st, make_controller(_spec(), st))
    c = res.columns
    ctl = make_controller(_spec(), st)
    ctl.reset()
    applied = np.radians(12.0)
    for i in range(0, 200, 10):  # every 0.5 s over the first 10 s of the turn
        ctl.step(_measurement(c, i), st.setpoint)
        ctl.follow(_measurement(c, i), applied)
        assert ctl._u_free - ctl.design.Kz * ctl.z == pytest.approx(applied, abs=1e-9)
    nxt = ctl.step(_measurement(c, 200), st.setpoint)
    assert abs(nxt - applied) < np.radians(1.0)


def _open_loop_commands(ctl, wave_rad, omega, n=400):
    """The LQI's commands on a constructed measurement: both bodies at the set point (0) plus
    a wave yaw ``wave_rad sin(omega t)`` on the headings and its derivative on the gyros; the
    rudder feedback follows the command (fed back, rate-limited by nothing)."""
    from wdr_control.plant.sensors import Measurement
    from wdr_control.settings.study import Setpoint

    sp = Setpoint("float", ((0.0, 0.0),))
    cmds, rudder = [], 0.0
    for k in range(n):
        t = k * ctl.period_s
        yw, rw = wave_rad * np.sin(omega * t), wave_rad * omega * np.cos(omega * t)
        m = Measurement(t, yw, yw, rw, rw, 0.3, 0.0, rudder, np.zeros(12), np.zeros(1))
        rudder = ctl.step(m, sp)
        cmds.append(rudder)
    return np.array(cmds)


def test_lqi_wave_filter_keeps_the_wave_yaw_out_of_the_rudder():
    st = load_study(study_file("default"))
    plain = make_controller(_spec(), st)
    filtered = make_controller(_spec(wave_filter=True), st)
    assert plain.design.wave is None and filtered.design.wave is not None
    omega = filtered.design.wave.omega_rad_s  # the sea of the study (H 0.2 m, lambda 8 m)
    assert omega == pytest.approx(np.sqrt(9.81 * 2 * np.pi / 8.0), rel=1e-6)
    amp = np.radians(2.0)
    tail = slice(200, None)
    spread_plain = np.ptp(_open_loop_commands(plain, amp, omega)[tail])
    spread_filtered = np.ptp(_open_loop_commands(filtered, amp, omega)[tail])
    assert spread_filtered < 0.5 * spread_plain  # the rudder no longer answers the wave yaw
    # a low-frequency heading error still gets the full answer: the same first command
    from wdr_control.plant.sensors import Measurement
    from wdr_control.settings.study import Setpoint

    sp = Setpoint("float", ((0.0, np.radians(10.0)),))
    m = Measurement(0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 0.0, 0.0, np.zeros(12), np.zeros(1))
    a, b = make_controller(_spec(), st), make_controller(_spec(wave_filter=True), st)
    a.reference = b.reference = type(a.reference)(0.0, a.reference.rate_max, a.period_s)  # no prefilter
    assert b.step(m, sp) == pytest.approx(a.step(m, sp), rel=0.25)


def test_lqi_wave_filter_off_is_the_plain_design_and_bad_settings_are_named():
    st = load_study(study_file("default"))
    off = make_controller(_spec(wave_filter=False, wave_yaw_std_deg=3.0), st)
    plain = make_controller(_spec(), st)
    np.testing.assert_array_equal(off.design.M, plain.design.M)
    assert off.design.M.shape == (len(off.design.states), 4)
    with pytest.raises(ConfigError, match="wave_yaw_std_deg"):
        make_controller(_spec(wave_filter=True, wave_yaw_std_deg=0.0), st)
    with pytest.raises(ConfigError, match="wave_filter"):
        make_controller(_spec(wave_filter="yes"), st)


_OFFSET_STUDY = """
name = "large-offset"
model = "ocean_rambler"
duration_s = 300.0
dt_s = 0.05
[waves]
height_m = 0.28
length_m = 5.5
direction_deg = 135.0
[current]
speed_mps = 0.2
direction_deg = 250.0
acts_on = "both"
[setpoint]
target = "float"
heading_deg = -120.0
[sensors]
heading_std_deg = 1.0
yaw_rate_std_deg_s = 0.4
seed = 17
[plant.scale]
"rudder.lift_slope_per_rad" = 0.8
"vehicle.yaw_inertia_float_kgm2" = 1.3
"""


def test_lqi_removes_an_offset_larger_than_its_integrator_band(tmp_path):
    """A made-up case (steep quartering sea, a current on both bodies, a plant whose rudder is
    weaker and float heavier than the design model's) where the LQI with its wave filter comes
    out of the turn more than 30 deg off: with the band's error clipped (the default) the
    integral still removes the offset (with the old "hold" band it froze and the heading stayed
    about 50 deg off for good: docs/experiments/2026-12-21-antiwindup-turns.md)."""
    path = tmp_path / "offset.toml"
    path.write_text(_OFFSET_STUDY)
    st = load_study(path)
    res = simulate(st, make_controller(_spec(wave_filter=True), st))
    c = res.columns
    met = heading_metrics(c["t_s"], c["psi_float_deg"], c["setpoint_deg"])
    assert abs(met["steady_error_deg"]) < 0.5, met
    assert max(abs(c["lqi_integral"])) > 0.0
