"""NMPC settings validation, import path, and the failed-solve fallback."""

import numpy as np
import pytest

from wdr_control.controllers.base import Measurement
from wdr_control.errors import ConfigError
from wdr_control.settings import ControllerSpec, load_study, read_toml
from wdr_control.simulation import initial_state, make_controller, study_envs

from .conftest import controller_file, study_file


@pytest.fixture(scope="module")
def study():
    return load_study(study_file("default"))


def _nmpc(study, **over):
    settings = read_toml(controller_file("nmpc"))
    settings.pop("type")
    settings.update(over)
    spec = ControllerSpec("nmpc", "nmpc", settings, str(controller_file("nmpc")))
    return make_controller(spec, study)


def test_import_from_package():
    from wdr_control.controllers import NMPC, PID  # noqa: F401
    from wdr_control.controllers.nmpc import NMPC as N2

    assert NMPC is N2


@pytest.mark.parametrize(
    "key,value",
    [
        ("horizon_steps", -5),
        ("horizon_steps", 0),
        ("solver", "acados"),
        ("weight_heading", -1.0),
        ("weight_rudder_rate", -0.1),
        ("estimator", "kalman"),
        ("period_s", -1.0),
        ("no_such_key", 1),
    ],
)
def test_bad_settings_name_file_and_key(study, key, value):
    with pytest.raises(ConfigError) as exc:
        _nmpc(study, **{key: value})
    msg = str(exc.value)
    assert "nmpc.toml" in msg and key in msg and "\n" not in msg


def test_cli_bad_nmpc_setting_exit_2(tmp_path, capsys):
    from wdr_control.cli import main

    (tmp_path / "controllers").mkdir()
    (tmp_path / "controllers" / "bad.toml").write_text('type = "nmpc"\nhorizon_steps = -3\n')
    p = tmp_path / "s.toml"
    p.write_text('duration_s = 5.0\n[setpoint]\nheading_deg = 10.0\n[[controllers]]\nname = "n"\nconfig = "bad"\n')
    rc = main(["run", str(p), "--out", str(tmp_path / "o"), "--no-plots"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "bad.toml" in err and "horizon_steps" in err


def test_failed_solve_falls_back_to_shifted_plan(study):
    ctl = _nmpc(study, estimator="oracle")
    env, _ = study_envs(study)
    x0 = initial_state(study)
    x0[6], x0[3] = 0.3, 0.066
    meas = Measurement(0.0, 0, 0, 0, 0, 0.3, 0, 0, x0, env)
    ctl.reset()
    ctl.step(meas, study.setpoint)
    plan = ctl.ms.rudder_plan(ctl._w).copy()

    def broken(**kw):
        raise RuntimeError("simulated QP crash")

    ctl.qp_solver.qp = broken
    meas2 = Measurement(1.0, 0, 0, 0, 0, 0.3, 0, plan[0], x0, env)
    cmd = ctl.step(meas2, study.setpoint)
    assert cmd == pytest.approx(plan[1])  # the shifted previous plan
    assert ctl.stats()["failures"] == 1
    msgs = ctl.messages()
    assert len(msgs) == 1 and "fell back" in msgs[0] and "simulated QP crash" in msgs[0]
    assert np.isfinite(ctl.step(meas2, study.setpoint))
