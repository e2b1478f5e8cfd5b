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


@pytest.mark.compile
def test_import_from_package():
    from wdr_control.controllers import NMPC, PID  # noqa: F401
    from wdr_control.controllers.nmpc import NMPC as N2

    assert NMPC is N2


@pytest.mark.compile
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


@pytest.mark.compile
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


def _meas_pair(study):
    env, _ = study_envs(study)
    x0 = initial_state(study)
    x0[6], x0[3] = 0.3, 0.066
    return Measurement(0.0, 0, 0, 0, 0, 0.3, 0, 0, x0, env), x0, env


@pytest.mark.slow
@pytest.mark.compile
def test_failed_solve_restarts_cold_then_hands_over_to_the_safe_controller(study):
    ctl = _nmpc(study, estimator="oracle", fallback_after=2, healthy_after=2)
    meas, x0, env = _meas_pair(study)
    ctl.reset()
    ctl.step(meas, study.setpoint)
    good = ctl.qp_solver.qp_step

    def broken(*a, **kw):
        raise RuntimeError("simulated QP crash")

    ctl.qp_solver.qp_step = broken
    cmds = []
    for k in range(1, 4):
        cmds.append(ctl.step(Measurement(float(k), 0, 0, 0, 0, 0.3, 0, 0.0, x0, env), study.setpoint))
    st = ctl.stats()
    # the first failure discards the warm start and retries cold; later samples start cold
    assert st["failures"] == 3 and st["cold_restarts"] == 1 and st["safe_controller_samples"] == 3
    assert ctl.planner.w is None  # the plan is discarded, never shifted on
    assert all(np.isfinite(cmds)) and all(abs(c) <= study.model.rudder_max for c in cmds)
    msgs = ctl.messages()
    assert any("simulated QP crash" in m and "safe controller" in m for m in msgs), msgs
    ctl.qp_solver.qp_step = good
    ctl.step(Measurement(4.0, 0, 0, 0, 0, 0.3, 0, 0.0, x0, env), study.setpoint)
    assert ctl.log()["safe_controller"] == 1.0  # one valid solve: the safe controller stays (healthy_after = 2)
    ctl.step(Measurement(5.0, 0, 0, 0, 0, 0.3, 0, 0.0, x0, env), study.setpoint)
    assert ctl.log()["safe_controller"] == 0.0
    assert ctl.stats()["failures"] == 3


@pytest.mark.slow
@pytest.mark.compile
def test_invalid_qp_step_is_rejected_with_its_reason(study):
    ctl = _nmpc(study, estimator="oracle")
    meas, x0, env = _meas_pair(study)
    ctl.reset()
    ctl.step(meas, study.setpoint)
    good = ctl.qp_solver.qp_step

    def wild(w, d_meas):  # a "successful" step to a -175 deg rudder
        dd, _ = good(w, d_meas)
        return dd - np.radians(175.0) - w[ctl.ms.id] - dd, ""

    ctl.qp_solver.qp_step = wild
    cmd = ctl.step(Measurement(1.0, 0, 0, 0, 0, 0.3, 0, 0.0, x0, env), study.setpoint)
    assert abs(cmd) <= study.model.rudder_max
    assert ctl.stats()["failures"] == 1
    assert "planned rudder outside" in " ".join(ctl.messages())


@pytest.mark.slow
@pytest.mark.compile
def test_keyboard_interrupt_is_never_a_failure(study):
    ctl = _nmpc(study, estimator="oracle")
    meas, x0, env = _meas_pair(study)
    ctl.reset()
    ctl.step(meas, study.setpoint)

    def interrupted(*a, **kw):
        raise RuntimeError("Error in Function::call for 'q': KeyboardInterrupt")

    ctl.qp_solver.qp_step = interrupted
    with pytest.raises(KeyboardInterrupt):
        ctl.step(Measurement(1.0, 0, 0, 0, 0, 0.3, 0, 0.0, x0, env), study.setpoint)
    assert ctl.stats()["failures"] == 0 and ctl.stats()["cold_restarts"] == 0
