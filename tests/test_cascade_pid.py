"""The cascade PID: settings, loop margins, closed loop (settles, zero steady error in a current)."""

import pytest

from wdr_control.analysis import study_env, study_heading
from wdr_control.controllers.cascade_pid import cascade_loops
from wdr_control.errors import ConfigError
from wdr_control.linear.linearize import linearize
from wdr_control.linear.loops import loop_margins
from wdr_control.linear.trim import trim
from wdr_control.metrics import heading_metrics
from wdr_control.settings import ControllerSpec, load_study, read_toml
from wdr_control.simulation import make_controller, simulate

from .conftest import controller_file, study_file


def _spec(**over):
    s = read_toml(controller_file("cascade_pid"))
    s.pop("type")
    s.update(over)
    return ControllerSpec("cascade", "cascade_pid", s, str(controller_file("cascade_pid")))


def test_cascade_rejects_bad_settings():
    st = load_study(study_file("default"))
    with pytest.raises(ConfigError, match="outer_ki"):
        make_controller(_spec(outer_ki=-1.0), st)
    with pytest.raises(ConfigError, match="integrator_band_deg"):
        make_controller(_spec(integrator_band_deg=0.0), st)
    with pytest.raises(ConfigError, match="unknown key"):
        make_controller(_spec(outer_kpp=1.0), st)


def test_cascade_inner_loop_is_much_faster_than_the_outer_and_both_have_margins():
    st = load_study(study_file("default"))
    ctl = make_controller(_spec(), st)
    lin = linearize(trim(st.model, study_env(st), study_heading(st)))
    m = {k: loop_margins(L) for k, L in cascade_loops(lin, ctl.gains).items()}
    assert m["outer"].stable
    assert m["inner"].pm_deg > 45 and m["outer"].pm_deg > 45 and m["outer"].gm_db > 6
    assert m["inner"].wgc_rad_s > 4 * m["outer"].wgc_rad_s


@pytest.mark.parametrize("study", ["default", "step_schedule"])
def test_cascade_settles_with_zero_steady_error_in_a_current(study):
    """Default study (current along the heading) and the step schedule (beam current):
    every step settles within the study's 2 deg band and the steady error vanishes."""
    from wdr_control.metrics import step_metrics

    st = load_study(study_file(study))
    res = simulate(st, make_controller(_spec(), st))
    c = res.columns
    for m in step_metrics(c["t_s"], c["psi_float_deg"], c["setpoint_deg"], res.change_times or (0.0,)):
        assert m["settling_time_s"] is not None and m["settling_time_s"] < 150, m
        assert abs(m["steady_error_deg"]) < 0.3, m
    whole = heading_metrics(c["t_s"], c["psi_float_deg"], c["setpoint_deg"], res.change_times or (0.0,))
    assert abs(whole["steady_error_deg"]) < 0.3


def test_cascade_says_so_when_the_study_targets_the_glider():
    from dataclasses import replace

    st = load_study(study_file("default"))
    assert make_controller(_spec(), st).messages() == []
    glider = replace(st, setpoint=replace(st.setpoint, target="glider"))
    (msg,) = make_controller(_spec(), glider).messages()
    assert msg.startswith("cascade:") and "glider" in msg and "float heading" in msg
