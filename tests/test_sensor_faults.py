"""A bad sensor sample is a counted fault, never a silently pinned rudder (issue 20, section 4).

The sensor gate (:mod:`wdr_control.controllers.sensor_gate`) is tested on synthetic samples; the
closed loops inject bad samples by replacing the simulation's ``measure``.  Reproducers on the
code before the gate: one NaN float-compass sample at t = 5 s made the LQI pin the rudder at
+30 deg for the rest of the run (and the NMPC, whose EKF went non-finite: "115 of 120 samples
had no valid NMPC plan"), with 0 faults reported; a persistent NaN compass pinned the PID.
"""

import dataclasses
import json
import math
import textwrap
from types import SimpleNamespace

import numpy as np
import pytest

import wdr_control.simulation as simulation
from wdr_control.cli import main
from wdr_control.controllers.base import Measurement
from wdr_control.controllers.sensor_gate import CHANNELS, GateSettings, SensorGate, failed_channels
from wdr_control.errors import ControllerError
from wdr_control.estimation import CurrentEKF, PredictionModel
from wdr_control.metrics import judge, result_metrics
from wdr_control.model import make_env
from wdr_control.settings import load_study
from wdr_control.simulation import _finite_command, command_bound, simulate
from wdr_control.sweep.worker import METRIC_COLUMNS, flatten, run_case

from .conftest import shipped_model, shipped_study

SETPOINT_DEG = 30.0  # the default study's float heading set point
#: a PID on the paper's structure with gains that settle in the default scenario (the paper's
#: gains oscillate by +-35 deg whatever the sensors do, which would hide a pinned rudder)
TUNED_PID = {"kp": 0.5, "kd": 2.0, "ki": 0.005}


# ---------------------------------------------------------------- the gate on synthetic samples
def _meas(**kw) -> Measurement:
    values = dict(
        t_s=0.0,
        psi_float=0.1,
        psi_glider=0.2,
        r_float=0.01,
        r_glider=0.02,
        float_vn=0.9,
        float_ve=0.1,
        rudder=0.05,
        x_true=np.zeros(12),
        env=np.zeros(8),
    )
    values.update(kw)
    return Measurement(**values)


def test_gate_passes_a_valid_sample_through_unchanged():
    gate = SensorGate()
    m = _meas()
    out = gate.check(m)
    assert out.meas is m and out.valid and out.invalid == ()
    assert gate.faults == {} and gate.channel_faults == {} and gate.samples == 1


def test_gate_counts_each_bad_sample_by_reason_and_substitutes_the_last_valid_one():
    gate = SensorGate(settings=GateSettings(rudder_max_rad=math.radians(30.0)))
    gate.check(_meas(psi_float=0.4, r_glider=0.03, rudder=0.1))
    out = gate.check(_meas(psi_float=math.nan, r_glider=50.0, rudder=math.inf, float_vn=0.8))
    assert out.invalid == ("psi_float", "r_glider", "rudder")
    assert (out.meas.psi_float, out.meas.r_glider, out.meas.rudder) == (0.4, 0.03, 0.1)
    assert out.meas.float_vn == 0.8  # a valid channel of the same sample is kept
    out = gate.check(_meas(psi_float=-math.inf, float_ve=-25.0))
    assert out.invalid == ("psi_float", "float_ve")
    assert out.meas.psi_float == 0.4 and out.meas.float_ve == 0.1
    assert gate.faults == {
        "psi_float not finite": 2,
        "r_glider out of range": 1,
        "rudder not finite": 1,
        "float_ve out of range": 1,
    }
    assert gate.channel_faults == {"psi_float": 2, "r_glider": 1, "rudder": 1, "float_ve": 1}
    assert gate.samples == 3
    gate.reset()
    assert gate.faults == {} and gate.samples == 0 and gate.last["psi_float"] == 0.0


def test_gate_ranges_are_physical():
    s = GateSettings(rudder_max_rad=math.radians(30.0))
    gate = SensorGate(settings=s)
    # continuous headings: any number of turns a run can make is valid, 1e308 is not; 10 rad/s,
    # 20 m/s, twice the rudder limit
    assert gate.reason("psi_float", -1e8) is None
    assert gate.reason("psi_glider", 1e308) == "psi_glider out of range"
    assert gate.reason("r_float", 9.9) is None and gate.reason("r_float", -10.5) == "r_float out of range"
    assert gate.reason("float_vn", 19.0) is None and gate.reason("float_vn", 21.0) == "float_vn out of range"
    assert gate.reason("rudder", math.radians(55.0)) is None
    assert gate.reason("rudder", math.radians(65.0)) == "rudder out of range"
    assert gate.reason("r_glider", True) == "r_glider not a number"
    assert gate.reason("r_glider", np.bool_(False)) == "r_glider not a number"
    assert gate.reason("r_glider", np.float32(0.1)) is None
    assert gate.reason("r_glider", "0.1") == "r_glider not a number"
    assert gate.reason("r_glider", None) == "r_glider not a number"


def test_gate_before_the_first_valid_sample_gives_the_prior_and_checks_only_its_channels():
    gate = SensorGate(("psi_float", "r_float"), prior={"psi_float": 0.7})
    out = gate.check(_meas(psi_float=math.nan, r_float=math.nan, psi_glider=math.nan))
    assert out.invalid == ("psi_float", "r_float")  # the glider compass is not this gate's
    assert out.meas.psi_float == 0.7 and out.meas.r_float == 0.0
    assert math.isnan(out.meas.psi_glider)
    with pytest.raises(ValueError, match="compass"):
        SensorGate(("compass",))
    assert set(CHANNELS) == {"psi_float", "psi_glider", "r_float", "r_glider", "float_vn", "float_ve", "rudder"}


def test_failed_channels_are_those_beyond_the_fraction():
    assert failed_channels({"psi_float": 2, "r_glider": 1}, 100, 0.01) == ["psi_float"]
    assert failed_channels({"psi_float": 1}, 100, 0.01) == []  # at the limit: not beyond it
    assert failed_channels({"r_glider": 50, "psi_float": 90}, 100, 0.01) == ["psi_float", "r_glider"]
    assert failed_channels({}, 0, 0.01) == []


# ---------------------------------------------------------------- the EKF's update of the valid channels
@pytest.fixture(scope="module")
def pred():
    P = shipped_model()
    env = make_env(P, SimpleNamespace(height_m=0.2, length_m=8.0, direction_rad=0.0), None)
    return PredictionModel(P, env)


@pytest.mark.compile
def test_ekf_update_ignores_the_invalid_channels(pred):
    first = _meas(psi_float=0.0, psi_glider=0.0, r_float=0.0, r_glider=0.0, float_vn=0.3, float_ve=0.0, rudder=0.0)
    nxt = dataclasses.replace(first, t_s=1.0, psi_float=0.02, psi_glider=0.03, r_float=0.01, r_glider=0.02)
    ekfs = [CurrentEKF(pred, 1.0, compile=False) for _ in range(4)]
    for e in ekfs:
        e.reset(first)
    a = ekfs[0].step(dataclasses.replace(nxt, psi_float=1e6), 0.05, ("psi_float",))
    b = ekfs[1].step(nxt, 0.05, ("psi_float",))
    full = ekfs[2].step(nxt, 0.05)
    none = ekfs[3].step(dataclasses.replace(nxt, **dict.fromkeys(CHANNELS[:6], 1e6)), 0.05, CHANNELS[:6])
    assert np.array_equal(a.xr, b.xr) and np.all(np.isfinite(a.xr))  # the bad value is never read
    assert not np.allclose(a.xr, full.xr)  # the other channels did update (differently from all six)
    # none valid: predict only, so the heading is the prediction's, far from 1e6, and P grew
    assert abs(none.xr[2]) < 0.1 and np.trace(ekfs[3].P) > np.trace(ekfs[2].P)


# ---------------------------------------------------------------- closed loops with injected bad samples
def _inject(monkeypatch, channel, value=math.nan, at=None, start=None):
    """Replace ``channel`` of the simulation's measurements by ``value`` at t = ``at`` or from ``start``."""
    measure = simulation.measure

    def bad(t, *args, **kwargs):
        m = measure(t, *args, **kwargs)
        if (at is not None and abs(t - at) < 1e-9) or (start is not None and t >= start - 1e-9):
            m = dataclasses.replace(m, **{channel: value})
        return m

    monkeypatch.setattr(simulation, "measure", bad)


def _default(duration_s=120.0):
    return dataclasses.replace(shipped_study("default"), duration_s=duration_s)


def _spec(study, name):
    spec = next(s for s in study.controllers if s.name == name)
    if name == "pid-paper":
        spec = dataclasses.replace(spec, settings={**spec.settings, **TUNED_PID})
    return spec


def _final_error_deg(res):
    c = res.columns
    return abs(SETPOINT_DEG - c["psi_float_deg"][-1])


@pytest.mark.compile
@pytest.mark.parametrize("name", ["pid-paper", "lqi", "nmpc"])
def test_one_nan_compass_sample_is_a_counted_fault_not_a_pinned_rudder(monkeypatch, name):
    study = _default()
    _inject(monkeypatch, "psi_float", at=5.0)
    res = simulate(study, _spec(study, name))
    m = result_metrics(res)
    assert m["sensor_faults"] == {"psi_float not finite": 1}
    assert m["faults"] == 0 and not m["failed"]  # 1 sample in 120 or 240 is within max_failure_fraction
    assert _final_error_deg(res) < 1.0, res.columns["psi_float_deg"][-1]  # on main: LQI 350 deg
    tail = res.columns["t_s"] > 90.0
    assert np.max(np.abs(res.columns["rudder_deg"][tail])) < 10.0  # not pinned at +-30 deg
    assert any("1 x psi_float not finite" in msg for msg in res.messages)
    assert any("sensor faults: 1 x psi_float not finite" in w for w in m["warnings"])
    if name == "nmpc":  # on main the EKF went non-finite: 115 of 120 samples without a valid plan
        assert res.solver["failures"] == 0


def test_a_bad_rudder_feedback_sample_is_a_fault_of_its_own(monkeypatch):
    study = _default()
    _inject(monkeypatch, "rudder", 10.0, at=20.0)
    res = simulate(study, _spec(study, "lqi"))
    assert res.sensor_faults == {"rudder out of range": 1}
    assert _final_error_deg(res) < 1.0


@pytest.mark.compile
def test_persistent_nan_compass_fails_the_nmpc_run_naming_the_sensor_but_it_keeps_control(monkeypatch):
    study = _default()
    _inject(monkeypatch, "psi_float", start=5.0)
    res = simulate(study, _spec(study, "nmpc"))
    m = result_metrics(res)
    assert m["sensor_faults"] == {"psi_float not finite": 115}
    assert m["failed"] and m["sensor_fault_fraction"] == pytest.approx(115 / 120)
    assert any("float compass (psi_float) was invalid in 115 of 120 samples" in msg for msg in res.messages)
    verdict = judge(m, study.criteria)
    assert not verdict["max_failure_fraction"] and not verdict["pass"]
    # the EKF steers on the glider compass, the gyros and the GPS (on main: 115 failed solves)
    assert _final_error_deg(res) < 2.0
    assert (res.solver or {}).get("failures", 0) == 0


STUDY = """
name = "{name}"
model = "ocean_rambler"
duration_s = {duration}
dt_s = 0.05
[waves]
height_m = 0.2
length_m = 8.0
[current]
speed_mps = 0.1
direction_deg = 0.0
[setpoint]
heading_deg = 30.0
"""
PID_ENTRY = '[[controllers]]\nname = "pid"\nconfig = "pid_paper"\nkp = 0.5\nkd = 2.0\nki = 0.005\n'
LQI_ENTRY = '[[controllers]]\nname = "lqi"\nconfig = "lqi"\n'


def _study_file(tmp_path, entries, duration=60.0, name="s"):
    p = tmp_path / f"{name}.toml"
    p.write_text(STUDY.format(name=name, duration=duration) + "".join(entries))
    return p


def test_persistent_nan_compass_fails_the_run_with_the_sensor_named_exit_1(tmp_path, monkeypatch, capsys):
    _inject(monkeypatch, "psi_float", start=5.0)
    out = tmp_path / "o"
    rc = main(["run", str(_study_file(tmp_path, [PID_ENTRY, LQI_ENTRY])), "--out", str(out), "--no-plots"])
    printed = capsys.readouterr()
    assert rc == 1, printed.err
    m = json.loads((out / "metrics.json").read_text())["controllers"]
    for name in ("pid", "lqi"):
        assert m[name]["failed"] and m[name]["sensor_faults"] == {"psi_float not finite": 110}
        assert not m[name]["criteria"]["max_failure_fraction"]
        assert any("float compass (psi_float)" in msg for msg in m[name]["messages"])
        assert f"FAILED: {name}: sensor float compass (psi_float) invalid in 110 of 120 samples" in printed.out
    assert "controller(s) failed: pid, lqi" in printed.err
    assert "Traceback" not in printed.err


GATED_PLUGIN = """
from wdr_control.controllers import Controller, wrap_pi
from wdr_control.controllers.sensor_gate import SensorGate

class Gated(Controller):
    def __init__(self, name, settings, context):
        super().__init__(name, settings, context)
        self.sensor_gate = SensorGate.for_context(context, ("psi_float",))

    def step(self, meas, setpoint):
        meas = self.sensor_gate.check(meas).meas
        return 0.5 * wrap_pi(setpoint.at(meas.t_s) - meas.psi_float)
"""


def test_a_plugin_with_a_sensor_gate_gets_its_faults_reported_run_after_run(tmp_path, monkeypatch):
    (tmp_path / "gated_ctl.py").write_text(GATED_PLUGIN)
    entry = '[[controllers]]\nname = "gated"\ntype = "python"\nclass = "gated_ctl:Gated"\n'
    study = load_study(_study_file(tmp_path, [entry], duration=10.0))
    ctl = simulation.make_controller(study.controllers[0], study)
    _inject(monkeypatch, "psi_float", 1e300, at=5.0)
    for _ in range(2):  # the gate is reset by the simulation: the second run counts its own faults
        res = simulate(study, ctl)
        assert res.sensor_faults == {"psi_float out of range": 1} and res.faults == 0


def test_the_sweep_row_has_the_sensor_faults_column(tmp_path, monkeypatch):
    _inject(monkeypatch, "r_float", math.inf, at=5.0)
    assert "sensor_faults" in METRIC_COLUMNS  # a runs.csv column
    rows = run_case(_study_file(tmp_path, [PID_ENTRY], duration=20.0))
    assert rows[0]["sensor_faults"] == "1 x r_float not finite"
    assert flatten({"sensor_faults": {}})["sensor_faults"] == ""
    assert flatten({"sensor_faults": {"b out of range": 1, "a not finite": 3}})["sensor_faults"] == (
        "3 x a not finite; 1 x b out of range"
    )


# ---------------------------------------------------------------- controllers that raise, bad commands
PLUGIN = """
from wdr_control.controllers import Controller

class Ctl(Controller):
    period_s = 0.5

    def step(self, meas, setpoint):
        if meas.t_s >= 2.0:
            {action}
        return 0.1
"""


def _plugin_study(tmp_path, module, action, duration=5.0):
    (tmp_path / f"{module}.py").write_text(textwrap.dedent(PLUGIN.format(action=action)))
    entry = f'[[controllers]]\nname = "mine"\ntype = "python"\nclass = "{module}:Ctl"\n'
    return _study_file(tmp_path, [entry], duration=duration, name=module)


def test_a_raising_controller_is_one_line_naming_it_exit_2(tmp_path, capsys):
    p = _plugin_study(tmp_path, "raising_ctl", "return 1 / 0")
    rc = main(["run", str(p), "--out", str(tmp_path / "o"), "--no-plots"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2, err
    assert len(err) == 1, err
    assert "controller 'mine' raised ZeroDivisionError in step() at t = 2.0 s" in err[0]
    assert not (tmp_path / "o").exists()
    with pytest.raises(ControllerError, match="'mine'"):
        simulate(load_study(p), load_study(p).controllers[0])


def test_a_raising_controller_in_a_sweep_is_a_failed_row_not_a_lost_vehicle(tmp_path):
    p = _plugin_study(tmp_path, "raising_sweep_ctl", "return 1 / 0")
    (row,) = run_case(p)
    assert "controller 'mine' raised ZeroDivisionError" in row["error"]
    assert row["pass"] is False and row["ok.max_failure_fraction"] is False and row["lost_control"] is False


def test_keyboard_interrupt_in_a_controller_still_propagates(tmp_path):
    p = _plugin_study(tmp_path, "interrupted_ctl", "raise KeyboardInterrupt")
    study = load_study(p)
    with pytest.raises(KeyboardInterrupt):
        simulate(study, study.controllers[0])
    assert main(["run", str(p), "--out", str(tmp_path / "o"), "--no-plots"]) == 130


@pytest.mark.parametrize(
    ("module", "value"),
    [("huge_cmd", "1e300"), ("bool_cmd", "True"), ("npbool_cmd", "__import__('numpy').bool_(True)")],
)
def test_a_command_beyond_any_rudder_angle_or_a_bool_is_a_fault(tmp_path, capsys, module, value):
    p = _plugin_study(tmp_path, module, f"return {value}")
    out = tmp_path / "o"
    rc = main(["run", str(p), "--out", str(out), "--no-plots"])
    assert rc == 1
    m = json.loads((out / "metrics.json").read_text())["controllers"]["mine"]
    assert m["faults"] == 6 and m["failed"]  # t = 2.0 .. 4.5 s
    assert m["rudder"]["max_abs_deg"] <= math.degrees(0.1) + 1e-9  # the previous command held, never +30 deg
    assert "not finite" in capsys.readouterr().out


def test_finite_command_bounds():
    bound = command_bound(math.radians(30.0))
    assert bound == pytest.approx(2 * math.pi)  # ten times 30 deg is less than a turn
    assert command_bound(1.0) == 10.0
    assert _finite_command(3.0, bound) == 3.0  # beyond the limit but an angle: the actuator clips it
    assert _finite_command(-6.0, bound) == -6.0
    for bad in (1e300, -7.0, True, False, np.bool_(True), math.nan, "x", None):
        assert _finite_command(bad, bound) is None, bad
