"""``wdr-control replay``: the toolkit's own run CSVs replayed on the same study give back their
headings and speed (the log's rudder and the plant are consistent), a perturbed vehicle does
not, and the per-window table is the run's table cut into windows."""

import json
import math
import types

import numpy as np
import pytest

from wdr_control.cli.main import main
from wdr_control.controllers.base import ControlContext
from wdr_control.errors import ConfigError
from wdr_control.identification.replay import LoggedRudder, initial_from_log, replay
from wdr_control.model import IX
from wdr_control.output.writers import write_csv
from wdr_control.settings import load_study
from wdr_control.settings.log_file import read_log
from wdr_control.simulation import simulate

STUDY = """
name = "{name}"
duration_s = 130.0
dt_s = 0.05
[waves]
height_m = 0.2
length_m = 8.0
[current]
speed_mps = 0.1
direction_deg = 90.0
[setpoint]
schedule = [[0.0, 30.0], [70.0, -20.0]]
[[controllers]]
name = "pid"
config = "pid_paper"
[[controllers]]
name = "open"
type = "open-loop"
rudder_deg = [[0.0, 0.0], [5.0, 15.0], [40.0, -20.0], [90.0, 5.0]]
{extra}
"""
PERTURBED = '[plant.scale]\n"rudder.lift_slope_per_rad" = 0.7\n'


def _study(folder, name, extra=""):
    p = folder / f"{name}.toml"
    p.write_text(STUDY.format(name=name, extra=extra))
    return load_study(p)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    return _study(tmp_path_factory.mktemp("study"), "nominal")


@pytest.fixture(scope="module")
def runs(tmp_path_factory, study):
    """The study, its perturbed twin and the run CSV of each controller (as ``run`` writes them)."""
    folder = tmp_path_factory.mktemp("replay")
    logs = {}
    for spec in study.controllers:
        res = simulate(study, spec)
        logs[spec.name] = folder / f"{spec.name}.csv"
        write_csv(logs[spec.name], res.columns)
    return types.SimpleNamespace(study=study, perturbed=_study(folder, "perturbed", PERTURBED), logs=logs, dir=folder)


def _deg(r, key):
    return r.overall()[key]


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["open", "pid"])
def test_own_run_replays_to_round_off(runs, controller):
    """Rudder held over each logged interval: the toolkit's own actuator (commands that change
    at logged times), so the replay is the run to round-off."""
    r = replay(read_log(runs.logs[controller]), runs.study)
    assert r.signals == ("psi_float", "psi_glider", "speed") and r.speed_kind == "u_float"
    for key in ("psi_float_max_deg", "psi_glider_max_deg"):
        assert _deg(r, key) < 1e-9
    assert r.overall()["speed_max_mps"] < 1e-10


@pytest.mark.slow
def test_linear_rudder_replays_within_a_tight_bound(runs):
    """Rudder interpolated linearly between the 0.1-s records: the PID's rate-limited ramps that
    stop between two records are cut short, a stated bound of 0.01 deg RMS, 0.05 deg max."""
    r = replay(read_log(runs.logs["pid"]), runs.study, rudder="linear")
    assert r.overall()["psi_float_rms_deg"] < 0.01
    assert r.overall()["psi_float_max_deg"] < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["open", "pid"])
def test_perturbed_vehicle_gives_a_clearly_larger_error(runs, controller):
    """The same log on a vehicle whose rudder lift slope is 0.7 of the truth: degrees, not 1e-9."""
    r = replay(read_log(runs.logs[controller]), runs.perturbed)
    assert r.overall()["psi_float_rms_deg"] > 1.0
    assert r.overall()["psi_float_max_deg"] > 3.0


@pytest.mark.slow
def test_window_table_cuts_the_run(runs):
    r = replay(read_log(runs.logs["open"]), runs.perturbed, window_s=60.0)
    table = r.window_table()
    np.testing.assert_allclose(table["t_start_s"], [0.0, 60.0, 120.0])
    np.testing.assert_allclose(table["t_end_s"], [60.0, 120.0, 130.0])
    assert table["samples"].sum() == len(r.t)  # every row in exactly one window
    # the run's mean square is the windows' mean squares weighted by their samples
    for s in ("psi_float", "psi_glider"):
        ms = np.sum(table[f"{s}_rms_deg"] ** 2 * table["samples"]) / table["samples"].sum()
        assert math.isclose(math.sqrt(ms), r.overall()[f"{s}_rms_deg"], rel_tol=1e-9)
        assert math.isclose(table[f"{s}_max_deg"].max(), r.overall()[f"{s}_max_deg"], rel_tol=1e-12)


@pytest.mark.slow
def test_cli_writes_the_folder(runs, capsys):
    out = runs.dir / "out"
    args = ["replay", str(runs.logs["open"]), "--study", str(runs.perturbed.path), "--out", str(out), "--json"]
    assert main(args + ["--format", "svg", "--window-s", "50"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert {p.name for p in out.iterdir() if not p.name.startswith(".")} == {
        "replay.json",
        "replay.csv",
        "replay_series.csv",
        "replay.svg",
    }
    assert json.loads((out / "replay.json").read_text()) == summary
    assert [w["t_start_s"] for w in summary["windows"]] == [0.0, 50.0, 100.0]
    assert summary["overall"]["psi_float_rms_deg"] > 1.0
    series = read_log(out / "replay_series.csv", {"psi_float_deg": "psi_float_predicted_deg"})
    assert len(series.t) == summary["samples"]


def _context(study):
    return ControlContext(
        params=study.model,
        dt_s=0.05,
        duration_s=1.0,
        env_nominal=np.zeros(11),
        env_true=np.zeros(11),
        x0=np.zeros(12),
        setpoint=None,
    )


def test_logged_rudder_hold_and_linear(study):
    t, d = np.array([0.0, 0.1, 0.2]), np.array([0.0, 0.1, 0.3])
    hold = LoggedRudder(t, d, "hold", _context(study))
    lin = LoggedRudder(t, d, "linear", _context(study))
    assert hold.period_s == 0.05 and hold.target is None

    def at(c, ts):
        return c.step(types.SimpleNamespace(t_s=ts), None)

    # the step from 0 to 0.05 s and the one from 0.05 to 0.1 s both move toward the angle logged at 0.1 s
    assert [at(hold, x) for x in (0.0, 0.05, 0.1, 0.15, 0.2)] == [0.1, 0.1, 0.3, 0.3, 0.3]
    assert [at(lin, x) for x in (0.0, 0.05, 0.1)] == pytest.approx([0.05, 0.1, 0.2])


def test_initial_state_from_the_log(study, tmp_path):
    p = tmp_path / "trial.csv"
    p.write_text("t_s,psi_float_deg,rudder_deg,r_float_deg_s,float_v_north_mps,float_v_east_mps\n")
    with p.open("a") as f:
        f.write("1000,90,2,1.5,0.1,0.5\n1001,91,2,1.5,0.1,0.5\n1002,92,2,1.5,0.1,0.5\n")
    x0, src = initial_from_log(read_log(p), study)
    assert x0[IX["psi_F"]] == pytest.approx(math.pi / 2) and x0[IX["psi_G"]] == pytest.approx(math.pi / 2)
    assert src["psi_G"] == "log: float heading"
    assert x0[IX["r_F"]] == pytest.approx(math.radians(1.5)) and x0[IX["r_G"]] == 0.0
    assert x0[IX["u"]] == pytest.approx(0.5)  # the GPS velocity along the float heading (east)


def test_bad_replay_options(study, tmp_path):
    p = tmp_path / "short.csv"
    p.write_text("t_s,psi_float_deg,rudder_deg\n0,0,0\n0.01,0,0\n")
    log = read_log(p)
    with pytest.raises(ConfigError, match="--window-s"):
        replay(log, study, window_s=0.0)
    with pytest.raises(ConfigError, match="--rudder"):
        replay(log, study, rudder="spline")
    with pytest.raises(ConfigError, match="less than the study's plant step"):
        replay(log, study)
