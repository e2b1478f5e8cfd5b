"""The scenarios that made the earlier NMPC lose control (waves toward 120-240 deg, a beam
current on the float, a current on both bodies, H = 0.35 m, an unpreviewed +-60 deg
schedule): no loss of control, <= 1 % failed solves, every step settles (<= 90 s into
+-2 deg, judged from change to change: metrics.step_metrics, no preview).

Each rule's own scenarios below judge the shipped NMPC by the criteria and check that the rule
acted.  What the NMPC would do with the rule off (the second entry of each study) is measured
by ``benchmarks/rule_ablation.py``, never asserted: an honest improvement elsewhere must not
break a test."""

import dataclasses
import math
import re

import numpy as np
import pytest

from wdr_control.metrics import result_lost_control, result_metrics, step_metrics
from wdr_control.settings import Current, Setpoint, Waves, load_study
from wdr_control.simulation import simulate

from .conftest import study_file

SCENARIOS = {
    "waves toward 120 deg": dict(waves=(0.2, 8.0, 120.0)),
    "waves toward 180 deg": dict(waves=(0.2, 8.0, 180.0)),
    "waves toward 240 deg": dict(waves=(0.2, 8.0, 240.0)),
    "current 0.25 m/s toward 90 deg on the float": dict(current=(0.25, 90.0, "float")),
    "current 0.3 m/s toward 180 deg on both bodies": dict(current=(0.3, 180.0, "both")),
    "H 0.35 m": dict(waves=(0.35, 8.0, 0.0)),
    "+-60 deg every 120 s, no preview": dict(
        schedule=((0.0, 60.0), (120.0, -60.0), (240.0, 60.0), (360.0, -60.0)), duration=480.0
    ),
}


@pytest.fixture(scope="module")
def base():
    return load_study(study_file("default"))


def _study(base, waves=None, current=None, schedule=None, duration=300.0):
    st = dataclasses.replace(base, duration_s=duration)
    if waves is not None:
        st = dataclasses.replace(st, waves=Waves(waves[0], waves[1], math.radians(waves[2])))
    if current is not None:
        st = dataclasses.replace(st, current=Current(current[0], math.radians(current[1]), current[2]))
    if schedule is not None:
        sp = Setpoint("float", tuple((t, math.radians(h)) for t, h in schedule), preview_s=0.0)
        st = dataclasses.replace(st, setpoint=sp)
    return st


@pytest.mark.slow
@pytest.mark.compile
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_trigger_scenario_keeps_control_and_settles(base, name):
    st = _study(base, **SCENARIOS[name])
    assert st.setpoint.preview_s == 0.0
    res = simulate(st, next(s for s in st.controllers if s.name == "nmpc"))
    assert res.preview_s == 0.0
    assert not result_lost_control(res, st.criteria), name
    s = res.solver
    assert s["failures"] <= 0.01 * s["solves"], res.messages
    c = res.columns
    for m in step_metrics(c["t_s"], c["psi_float_deg"], c["setpoint_deg"], res.change_times, 0.0):
        assert m["settling_time_s"] is not None and m["settling_time_s"] <= 90.0, (name, m)


BARRIER = """
name = "barrier"
duration_s = 300.0
[waves]
height_m = 0.298
length_m = 21.8
direction_deg = 23.1
[current]
speed_mps = 0.287
direction_deg = 41.5
acts_on = "float"
[setpoint]
heading_deg = 180.0
[sensors]
heading_std_deg = 1.27
yaw_rate_std_deg_s = 0.10
gps_velocity_std_mps = 0.045
seed = 8329
[plant.scale]
"hydro.float.surge_quadratic_nsspmm" = 1.16
"rudder.lift_slope_per_rad" = 0.79
"vehicle.yaw_inertia_float_kgm2" = 1.19
[[controllers]]
name = "lqi"
config = "lqi"
[[controllers]]
name = "nmpc"
config = "nmpc"
"""


@pytest.mark.slow
@pytest.mark.compile
def test_weather_vaning_barrier_is_passed_the_other_way_round(tmp_path):
    """Scenario 83 of the robustness sweep: a 0.29 m/s current on the float makes a band of
    headings that full rudder cannot cross the short way to 180 deg (the LQI stalls in it and
    loses control); the NMPC's turn rule goes round the other way and keeps control.  The
    vehicle differs from the controllers' model (drag x1.16, rudder lift x0.79, yaw inertia
    x1.19) and the compass is noisier than the README's; no controller has preview."""
    p = tmp_path / "barrier.toml"
    p.write_text(BARRIER)
    st = load_study(p)
    nmpc = simulate(st, st.controllers[1])  # the LQI (the first entry): benchmarks/rule_ablation.py
    assert not result_lost_control(nmpc, st.criteria), nmpc.messages
    assert nmpc.solver["turn_switches"] >= 1


SLOW_SIDE = """
name = "slow-side"
duration_s = 300.0
[waves]
height_m = 0.1764232460108083
length_m = 19.37684060680241
direction_deg = 46.596658913961456
[current]
speed_mps = 0.23818255739480096
direction_deg = 238.72576335439547
acts_on = "float"
[setpoint]
heading_deg = 180.0
[sensors]
heading_std_deg = 0.6591336636152738
yaw_rate_std_deg_s = 0.3310904399290276
gps_velocity_std_mps = 0.01815019409186372
seed = 715160
[plant.scale]
"hydro.float.surge_quadratic_nsspmm" = 0.8802229972804203
"rudder.lift_slope_per_rad" = 0.9762149879800972
"vehicle.yaw_inertia_float_kgm2" = 1.2753689009017222
[[controllers]]
name = "nmpc"
config = "nmpc"
[[controllers]]
name = "nmpc-short-way"
config = "nmpc"
turn_check_deg = 180.0
turn_first_check_s = 10.0
"""


@pytest.mark.slow
@pytest.mark.compile
def test_turn_direction_rollouts_choose_the_open_side(tmp_path):
    """Scenario 92 of the robustness sweep: a 0.24 m/s current on the float; turning to 180 deg
    the positive way stalls near 45-60 deg with full rudder (no trim there), the negative way
    arrives in about 60 s.  The full-rudder roll-outs of the prediction model see it within
    the first 10 s and the NMPC goes the open way round; with the rule off (checked only above
    180 deg of error, first after 10 s, when the error is below 180 deg) it stays on the
    stalled side and loses control."""
    p = tmp_path / "slow_side.toml"
    p.write_text(SLOW_SIDE)
    st = load_study(p)
    ruled = simulate(st, st.controllers[0])  # the rule off: benchmarks/rule_ablation.py
    assert not result_lost_control(ruled, st.criteria), ruled.messages
    assert ruled.solver["turn_switches"] >= 1


HALF_TURN = """
name = "half-turn"
duration_s = 150.0
[waves]
height_m = 0.171
length_m = 10.4
direction_deg = 133.8
[current]
speed_mps = 0.01
direction_deg = 231.8
acts_on = "both"
[setpoint]
heading_deg = 180.0
[sensors]
heading_std_deg = 0.53
yaw_rate_std_deg_s = 0.37
gps_velocity_std_mps = 0.054
seed = 974144
[plant.scale]
"hydro.float.surge_quadratic_nsspmm" = 0.91
"rudder.lift_slope_per_rad" = 0.71
"vehicle.yaw_inertia_float_kgm2" = 1.44
[[controllers]]
name = "nmpc"
config = "nmpc"
[[controllers]]
name = "nmpc-no-hysteresis"
config = "nmpc"
wrap_hysteresis_deg = 0.0
"""


def _rudder_reversals(res, until_s, after_s=-math.inf, beyond_deg=5.0):
    """Sign changes of the rudder command beyond ``beyond_deg`` in (after_s, until_s]."""
    c = res.columns
    cmd = c["rudder_cmd_deg"][(c["t_s"] > after_s) & (c["t_s"] <= until_s)]
    signs = np.sign(cmd[np.abs(cmd) > beyond_deg])
    return int(np.sum(signs[1:] != signs[:-1]))


@pytest.mark.slow
@pytest.mark.compile
def test_a_half_turn_keeps_its_way_round_under_compass_noise(tmp_path):
    """Scenario 72 of the robustness sweep: a 180 deg step from rest, so the wrapped error
    starts at +-180 deg and compass noise flips its sign.  With the wrap hysteresis the NMPC
    keeps the way round it started and settles; without it the plan reverses the rudder
    while the heading is still near the start and the turn is late."""
    p = tmp_path / "half_turn.toml"
    p.write_text(HALF_TURN)
    st = load_study(p)
    kept = simulate(st, st.controllers[0])  # the hysteresis off: benchmarks/rule_ablation.py
    assert _rudder_reversals(kept, 30.0) == 0
    mk = result_metrics(kept)["float"]
    assert mk["settling_time_s"] is not None and mk["settling_time_s"] <= 90.0


MID_RUN_HALF_TURN = """
name = "mid-run-half-turn"
duration_s = 320.0
[waves]
spectrum = "pierson-moskowitz"
significant_height_m = 0.22
peak_period_s = 3.5
direction_deg = 200.0
spreading_deg = 30.0
seed = 11
[wind]
speed_mps = 8.0
direction_deg = 300.0
[current]
speed_mps = 0.15
direction_deg = 110.0
acts_on = "both"
[setpoint]
schedule = [[0.0, 0.0], [200.0, 180.0]]
[sensors]
heading_std_deg = 1.0
yaw_rate_std_deg_s = 0.3
gps_velocity_std_mps = 0.03
seed = 5
[plant.scale]
"rudder.lift_slope_per_rad" = 0.75
"vehicle.yaw_inertia_float_kgm2" = 1.4
[[controllers]]
name = "nmpc"
config = "nmpc"
[[controllers]]
name = "nmpc-late-check"
config = "nmpc"
turn_check_every_s = 10.0
wrap_hysteresis_deg = 0.0
"""


@pytest.mark.slow
@pytest.mark.compile
def test_a_mid_run_half_turn_is_decided_at_the_change(tmp_path):
    """A 180 deg set-point change at 200 s, after the estimator has converged (irregular sea,
    wind, current on both bodies, a weaker rudder and heavier float than modelled): the turn
    rule decides the way round at the change, so the rudder goes one way from then on.  With
    the hysteresis off (which also turns the immediate check off) the plan first follows the
    noisy wrapped error and is reversed by the rule's first check 10 s later."""
    p = tmp_path / "mid.toml"
    p.write_text(MID_RUN_HALF_TURN)
    st = load_study(p)
    now = simulate(st, st.controllers[0])  # the second entry: benchmarks/rule_ablation.py
    # no reversal beyond the trim rudder held before the change
    assert _rudder_reversals(now, 240.0, after_s=200.0, beyond_deg=10.0) == 0


#: held-out sweep scenarios of the rules (study texts by :func:`_stall_study`; the second
#: controller, the rule off unless ``other`` says otherwise, is benchmarks/rule_ablation.py's)
HELD_OUT = {
    "detour-92": dict(
        waves=(0.11785457867813848, 19.973162631990018, 53.79940403364327),
        current=(0.2283320262630113, 297.6382706029223, "float"),
        heading_deg=180.0,
        sensors=(0.214110004235808, 0.5658922510234372, 0.03208728277323086, 942864),
        scale=(0.9804826216290744, 0.8391038187292489, 1.1379875079050477),
    ),
    "other-way-55": dict(
        waves=(0.18367229819293657, 14.399549943011834, 156.4679261471253),
        current=(0.2659391160156452, 195.02869444347348, "float"),
        heading_deg=90.0,
        sensors=(1.3241904153298223, 0.2707934660617037, 0.03808575096432297, 797186),
        scale=(1.0632226649325003, 1.099508671929239, 1.0430189257843572),
    ),
    "against-waves-s43-61": dict(
        waves=(0.20035473658865308, 6.590091832440267, 204.95002280035806),
        current=(0.07038886063977054, 49.78848722717424, "float"),
        heading_deg=90.0,
        sensors=(0.30101299987498714, 0.06905113313249835, 0.03088341252569076, 564461),
        scale=(0.9198732268316916, 1.1980163441759135, 1.0449151693618983),
    ),
    "half-turn-85": dict(
        waves=(0.2667400814463389, 21.07327781902426, 209.87289058393213),
        current=(0.2118896812915863, 339.14217268072935, "float"),
        heading_deg=180.0,
        sensors=(0.9130329564585213, 0.16010689828300037, 0.05885496623161834, 833507),
        scale=(1.1685740685415893, 0.7448442405822041, 1.2444417739053961),
        other=("nmpc-decides-at-10-s", "turn_first_check_s = 10.0"),
    ),
    "reversed-rudder-s13-8": dict(
        waves=(0.1125772141365614, 18.991355898186953, 305.4326551300449),
        current=(0.19761215455001177, 185.50567687999947, "both"),
        heading_deg=30.0,
        sensors=(0.4360905327985162, 0.1746459305353161, 0.05034770152481419, 207689),
        scale=(1.2966384821009247, 1.136949489333753, 1.0955489116985233),
        other=("nmpc-no-progress-check", "model_check_deg = 0.0"),
    ),
    "beyond-horizon-s17-60": dict(
        waves=(0.10183400824989582, 16.13182961393899, 271.25640058775997),
        current=(0.28659620641914707, 197.4145349046769, "float"),
        heading_deg=90.0,
        sensors=(1.0269328058972154, 0.3222506103374394, 0.03471679366634759, 658478),
        scale=(1.1145406643600007, 1.2871041703818364, 1.073470574132751),
    ),
}


def _stall_study(
    waves,
    current,
    heading_deg,
    sensors,
    scale,
    other=("nmpc-no-stall-rules", "turn_stall_deg = 0.0"),
    design="",
    settings="",
):
    """A held-out sweep scenario (seed 7 of the robustness sweep) as a study text: the NMPC
    and, by default, the NMPC without the stall rules (``turn_stall_deg = 0`` turns them off);
    ``design`` names a design model file for both (default: the study's model); ``settings``
    are TOML lines for both NMPCs."""
    own = f'model = "{design}"' if design else ""
    h, lam, wd = waves
    c, cd, on = current
    hs, rs, gs, seed = sensors
    drag, lift, inertia = scale
    return f"""
name = "stall"
duration_s = 300.0
[waves]
height_m = {h}
length_m = {lam}
direction_deg = {wd}
[current]
speed_mps = {c}
direction_deg = {cd}
acts_on = "{on}"
[setpoint]
heading_deg = {heading_deg}
[sensors]
heading_std_deg = {hs}
yaw_rate_std_deg_s = {rs}
gps_velocity_std_mps = {gs}
seed = {seed}
[plant.scale]
"hydro.float.surge_quadratic_nsspmm" = {drag}
"rudder.lift_slope_per_rad" = {lift}
"vehicle.yaw_inertia_float_kgm2" = {inertia}
[[controllers]]
name = "nmpc"
config = "nmpc"
{own}
{settings}
[[controllers]]
name = "{other[0]}"
config = "nmpc"
{own}
{settings}
{other[1]}
"""


def _one_ratio_model(tmp_path) -> str:
    """The shipped model with the single following-sea orbital ratio (0.59) instead of its
    table: a design model that runs ~20 % too fast against short waves (measured in docs/experiments/).
    Writes it beside the study; returns its file name."""
    from wdr_control.settings import shipped_file

    text = shipped_file("models", "ocean_rambler").read_text()
    one = "averaged_orbital_ratio = 0.59\n"
    text, n = re.subn(r"averaged_orbital_ratio_table = \[.*?\]\]\n", one, text, flags=re.S)
    assert n == 1
    (tmp_path / "one_ratio.toml").write_text(text)
    return "one_ratio.toml"


def _run_ruled(tmp_path, *scenario, **kw):
    """Write the study of :func:`_stall_study` and run its first controller, the shipped
    NMPC: (study, run).  Its second entry (the rule off, or another design model) is what
    ``benchmarks/rule_ablation.py`` compares with; a test judges only the shipped NMPC."""
    p = tmp_path / "scenario.toml"
    p.write_text(_stall_study(*scenario, **kw))
    st = load_study(p)
    return st, simulate(st, st.controllers[0])


def _kept_by_the_rule(st, ruled, counter: str) -> dict:
    """Control kept, and the rule acted (``solver[counter]`` > 0); the run's float metrics."""
    assert not result_lost_control(ruled, st.criteria), ruled.messages
    assert ruled.solver[counter] > 0
    return result_metrics(ruled)["float"]


@pytest.mark.slow
@pytest.mark.compile
def test_a_stalled_turn_flies_the_detour_the_rollout_found(tmp_path):
    """Held-out scenario 92 (small waves, H 0.12 m; 0.23 m/s current on the float; 180 deg):
    with full positive rudder the float stalls near 100 deg for good.  The full-rudder
    roll-out with the *negative* rudder arrives the same way round, by first swinging away to
    about 30 deg and then back past the start (the current carries the float round).  The
    NMPC's 40 s plan cannot see that; the stall rule flies the roll-out's rudder and keeps
    control.  Without the rule the NMPC loses control.

    With the way-round hysteresis (``turn_keep_switched``, the default) the NMPC keeps the way
    it chose at 3 s, turns without a stall and settles at 112 s (overshoot 11 deg), so the rule
    is exercised here with the hysteresis off (it reversed that choice at 13 s, as before)."""
    st, ruled = _run_ruled(tmp_path, **HELD_OUT["detour-92"], settings="turn_keep_switched = false")
    m = _kept_by_the_rule(st, ruled, "detours")
    assert m["settling_time_s"] is not None and m["settling_time_s"] < 200.0
    assert abs(m["steady_error_deg"]) <= st.criteria.steady_error_deg


@pytest.mark.slow
@pytest.mark.compile
def test_a_changed_way_round_is_kept_while_the_arrival_estimates_swing(tmp_path):
    """Held-out seed-2 scenario 54 (H 0.10 m, slow vehicle; 0.14 m/s current on the float;
    90 deg from rest): the short way creeps, the long way round arrives (at full negative
    rudder the plant reaches the 20 deg band in 108 s).  At 30 s the roll-outs say the long way
    is sooner and the NMPC switches; at 40 s, with the current estimate moved, they say the
    opposite.  The shipped NMPC keeps the switched way (it has not stalled) and keeps control;
    reversing there (``turn_keep_switched = false``) lost control
    (docs/experiments/2026-12-21-antiwindup-turns.md)."""
    study = _stall_study(
        waves=(0.10493706290235819, 6.0257573908987325, 295.81063280153404),
        current=(0.13604749700813895, 241.99444082949026, "float"),
        heading_deg=90.0,
        sensors=(1.0936991612440574, 0.28552419835830833, 0.029565451854466036, 392937),
        scale=(0.78949285412891, 1.01947089100506, 1.4329426355045625),
    )
    p = tmp_path / "scenario.toml"
    p.write_text(study)
    st = load_study(p)
    kept = simulate(st, st.controllers[0])
    assert not result_lost_control(kept, st.criteria), kept.messages
    assert kept.solver["turn_switches"] == 1


@pytest.mark.slow
@pytest.mark.compile
def test_a_stalled_turn_is_tried_the_other_way_round(tmp_path):
    """Held-out scenario 55 (0.27 m/s current on the float, 90 deg, plant unlike the model):
    the prediction model says the short way arrives in about 120 s, but the true plant creeps
    (about 1 deg per 10 s) and the prediction recedes.  After two stalled checks the NMPC
    tries the long way round once and settles; without the rule it loses control.

    The controllers are designed on a model that is wrong about this sea: the shipped one with
    the single following-sea orbital ratio (0.59) instead of its table, so its prediction
    runs ~20 % too fast against the waves (docs/experiments/).  With the shipped model the
    regular roll-out check already sees the stall here and takes the long way round at once.

    (Without the wave filter, on the plant with the slack umbilical and the Stokes drift counted
    once, the switched turn missed the steady-error criterion, 0.555 > 0.5 deg, and this test was
    an expected failure; with it: 0.38 deg, settled at 198 s, docs/experiments/2026-12-21-wave-filter.md.)"""
    st, ruled = _run_ruled(tmp_path, **HELD_OUT["other-way-55"], design=_one_ratio_model(tmp_path))
    m = _kept_by_the_rule(st, ruled, "turn_switches")
    assert m["settling_time_s"] is not None
    assert m["overshoot_deg"] <= st.criteria.overshoot_deg  # the long way round is no overshoot
    assert abs(m["steady_error_deg"]) <= st.criteria.steady_error_deg


@pytest.mark.slow
@pytest.mark.compile
def test_a_90_degree_step_against_the_waves_does_not_overshoot(tmp_path):
    """Fresh-seed 43 scenario 61 (90 deg from rest, waves travelling toward 205 deg, i.e.
    against the start heading; H 0.2 m, 6.6 m; 0.07 m/s current on the float; rudder lift
    x1.2): the design model with the orbital-flow table brakes in time.  Designed on the
    one-ratio model, which runs ~20 % too fast against these waves, the EKF puts the missing
    rudder authority into the float-response error (at its bound) and the float overshoots."""
    st, shipped = _run_ruled(tmp_path, **HELD_OUT["against-waves-s43-61"])
    good = result_metrics(shipped)["float"]
    assert good["overshoot_deg"] <= st.criteria.overshoot_deg
    assert good["settling_time_s"] is not None and good["settling_time_s"] <= st.criteria.settling_time_s


@pytest.mark.slow
@pytest.mark.compile
def test_a_half_turn_from_the_start_is_decided_after_the_first_estimates(tmp_path):
    """Held-out scenario 85 (0.21 m/s current on the float, 180 deg from rest, rudder lift
    x0.74): the negative way round arrives in about 60 s, the positive in about 120 s.  The
    first sample's wrapped error picks a side by compass noise; the full-rudder roll-outs
    after the EKF's first 3 s (``turn_first_check_s``) take the open side and settle within
    90 s; deciding only after 10 s (the rule for other set points) settles later than 90 s."""
    st, run = _run_ruled(tmp_path, **HELD_OUT["half-turn-85"])
    early = result_metrics(run)["float"]
    assert early["settling_time_s"] is not None and early["settling_time_s"] <= st.criteria.settling_time_s


@pytest.mark.slow
@pytest.mark.compile
def test_a_rudder_the_model_has_reversed_is_caught_by_the_progress_check(tmp_path):
    """Held-out scenario 8 of seed 13 (weak waves, H 0.11 m; 0.2 m/s head current on both
    bodies; drag x1.30): the vehicle drifts backwards over ground.  In the first 8 s the EKF
    puts the current on the float alone, so the model's glider moves backwards through the
    water and its rudder acts reversed: the plan steers away from the 30 deg set point.  The
    progress check sees the model promise progress while the heading moves away, resets the
    EKF's model errors, and the NMPC keeps control; without it (``model_check_deg = 0``) the
    NMPC loses control, where the paper PID and the LQI keep it."""
    st, ruled = _run_ruled(tmp_path, **HELD_OUT["reversed-rudder-s13-8"])
    m = _kept_by_the_rule(st, ruled, "model_resets")
    assert any("progress check" in msg for msg in ruled.messages)  # the user is told when
    assert m["settling_time_s"] is not None
    assert m["overshoot_deg"] <= st.criteria.overshoot_deg
    assert abs(m["steady_error_deg"]) <= st.criteria.steady_error_deg


@pytest.mark.slow
@pytest.mark.compile
def test_a_stalled_turn_whose_arrival_lies_beyond_the_horizon_holds_full_rudder(tmp_path):
    """Held-out scenario 60 of seed 17 (weak waves, H 0.10 m; 0.29 m/s current on the float,
    90 deg): the float stalls near 23 deg.  The full-rudder roll-outs arrive, but only after
    about 150 s, beyond the 40 s plan, whose rudder wanders between 0 and 30 deg without
    progress.  After two stalled checks the NMPC flies the soonest roll-out and keeps
    control; without the stall rules (``turn_stall_deg = 0``) it loses control."""
    st, ruled = _run_ruled(tmp_path, **HELD_OUT["beyond-horizon-s17-60"])
    m = _kept_by_the_rule(st, ruled, "detours")
    assert abs(m["steady_error_deg"]) < st.criteria.lost_control_error_deg
