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
