"""CLI contracts: run outputs (files, JSON keys, CSV columns) and bad-input handling."""

import json
import subprocess
import sys

import pytest

from wdr_control.cli import main
from wdr_control.simulation import COLUMNS

BASE = """
name = "{name}"
model = "ocean_rambler"
duration_s = {duration}
dt_s = 0.05
[waves]
height_m = 0.2
length_m = 8.0
direction_deg = 0.0
[current]
speed_mps = 0.1
direction_deg = 0.0
acts_on = "float"
[setpoint]
target = "float"
heading_deg = 30.0
[[controllers]]
name = "pid-paper"
config = "pid_paper"
[[controllers]]
name = "rudder-steps"
type = "open-loop"
rudder_deg = [[0.0, 0.0], [10.0, 20.0]]
"""


def study(tmp_path, name="t", duration=60.0, extra="", replace=None):
    text = BASE.format(name=name, duration=duration) + extra
    if replace:
        text = text.replace(*replace)
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p


@pytest.mark.slow
def test_run_writes_results_and_json(tmp_path, capsys):
    out = tmp_path / "res"
    rc = main(["run", str(study(tmp_path)), "--out", str(out), "--json"])
    assert rc == 0
    m = json.loads(capsys.readouterr().out)
    assert m["study"] == "t"
    pid = m["controllers"]["pid-paper"]
    assert pid["target"] == "float"
    assert set(pid["float"]) == {
        "iae_deg_s",
        "settling_time_s",
        "overshoot_deg",
        "steady_error_deg",
        "oscillation_pp_deg",
        "not_judged",  # 60 s: shorter than the 100 s steady-state window
        # beside the judged figures (the heading below the wave band): the raw heading's and the
        # wave-frequency yaw (docs/sweep.md)
        "settling_time_raw_s",
        "overshoot_raw_deg",
        "steady_error_raw_deg",
        "oscillation_pp_raw_deg",
        "wave_yaw_std_deg",
        "wave_yaw_pp_deg",
    }
    assert pid["float"]["steady_error_deg"] is None and set(pid["float"]["not_judged"]) == {
        "steady_error_deg",
        "oscillation_pp_deg",
    }
    assert not pid["criteria"]["pass"] and "steady_error_deg" in pid["criteria"]["not_judged"]
    assert {"max_abs_deg", "max_rate_deg_s", "travel_deg", "travel_deg_per_min", "rate_limited_fraction"} <= set(
        pid["rudder"]
    )
    assert pid["solver"] is None and pid["wall_s"] > 0
    ol = m["controllers"]["rudder-steps"]
    assert ol["target"] is None and ol["float"] is None
    assert ol["rudder"]["max_abs_deg"] == pytest.approx(20.0)
    assert pid["rudder"]["max_rate_deg_s"] <= 10.0 + 1e-6  # actuator rate limit
    assert (out / "metrics.json").is_file() and (out / "headings.png").is_file()
    header = (out / "pid-paper.csv").read_text().splitlines()[0].split(",")
    assert header[: len(COLUMNS)] == list(COLUMNS)
    rows = (out / "pid-paper.csv").read_text().splitlines()[1:]
    assert len(rows) == 601  # every 0.1 s over 60 s
    assert float(rows[1].split(",")[0]) == pytest.approx(0.1)


def test_default_results_dir_is_results_study_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(study(tmp_path, name="named", duration=5.0)), "--no-plots"]) == 0
    assert (tmp_path / "results" / "named" / "metrics.json").is_file()


BAD = [
    ("unknown key", ("dt_s = 0.05", "dt_s = 0.05\ncolour = 3"), "colour"),
    ("wrong type", ("duration_s = 60.0", 'duration_s = "long"'), "duration_s"),
    ("negative duration", ("duration_s = 60.0", "duration_s = -5.0"), "duration_s"),
    ("missing model", ('model = "ocean_rambler"', 'model = "no_such_boat"'), "model"),
    ("missing controller file", ('config = "pid_paper"', 'config = "no_such_pid"'), "config"),
    (
        "schedule not increasing",
        ("heading_deg = 30.0", "schedule = [[0.0, 30.0], [300.0, -30.0], [200.0, 10.0]]"),
        "schedule",
    ),
    ("bad current acts_on", ('acts_on = "float"', 'acts_on = "glider"'), "acts_on"),
    ("negative gain", ('config = "pid_paper"', 'config = "pid_paper"\nkp = -1.0'), "kp"),
]


@pytest.mark.parametrize("label,rep,key", BAD, ids=[b[0] for b in BAD])
def test_bad_input_one_line_exit_2_no_results(tmp_path, capsys, label, rep, key):
    p = study(tmp_path, replace=rep)
    out = tmp_path / "res"
    rc = main(["run", str(p), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and str(p.name) in err[0] or "no_such" in err[0]
    assert key in err[0]
    assert not out.exists()


@pytest.mark.slow
def test_bad_input_subprocess_has_no_traceback(tmp_path):
    p = study(tmp_path, replace=("duration_s = 60.0", "duration_s = -1"))
    r = subprocess.run(
        [sys.executable, "-m", "wdr_control.cli", "run", str(p), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "duration_s" in r.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_help_mentions_units():
    r = subprocess.run([sys.executable, "-m", "wdr_control.cli", "run", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "metrics.json" in r.stdout


@pytest.mark.parametrize("config", ["lqi", "nmpc"])
def test_a_model_based_controller_in_calm_water_is_one_line_exit_2(tmp_path, capsys, config):
    """Calm water gives a wave glider no thrust, so there is no straight-running trim to design
    the LQI or the NMPC's safe controller at: one line saying so, exit 2, no results (the NMPC's
    set-up used to end in a numpy traceback)."""
    p = tmp_path / "calm.toml"
    p.write_text(
        f'name = "calm"\nduration_s = 30.0\n[setpoint]\nheading_deg = 30.0\n'
        f'[[controllers]]\nname = "c"\nconfig = "{config}"\n'
    )
    out = tmp_path / "res"
    assert main(["run", str(p), "--out", str(out), "--no-plots"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "calm water" in err[0] and "[waves]" in err[0], err
    assert not out.exists()
