"""`wdr-control tune`: the [tune] table, the tuned file, the score, and the search on a tiny
sweep (2 scenarios of 60 s): files written, same seed -> same tuned file, --resume continues."""

import csv
import sys
import tomllib

import pytest

from wdr_control.cli import main
from wdr_control.errors import ConfigError
from wdr_control.settings import ControllerSpec, load_study, read_toml
from wdr_control.simulation import make_controller
from wdr_control.tuning.score import Score, from_summary, scalar
from wdr_control.tuning.space import read_tune_space
from wdr_control.tuning.tune import STUDY_NAME, _storage, require_optuna
from wdr_control.tuning.tuned_file import TUNED_LINE, tuned_note, tuned_text

from .conftest import controller_file

TINY = """
name = "tiny"
base = "default"
samples = 1
seed = 11
[fixed]
"duration_s" = 60.0
[vary]
"waves.height_m" = { uniform = [0.1, 0.3] }
"current.speed_mps" = { uniform = [0.0, 0.2] }
"setpoint.heading_deg" = [20.0, 60.0]
[criteria]
settling_time_s = 45.0
"""

LQI = """# a small LQI for the tests
type = "lqi"
period_s = 0.5
q_heading = 1.0            # 1/rad^2
q_rate = 1.0
q_integral = 0.01
r_rudder = 1.0
integrator_band_deg = 30.0

[tune]
q_heading = { min = 0.1, max = 10.0, log = true }
integrator_band_deg = { min = 5.0, max = 60.0 }
"""


@pytest.fixture
def files(tmp_path):
    (tmp_path / "tiny.toml").write_text(TINY)
    (tmp_path / "lqi_small.toml").write_text(LQI)
    return tmp_path / "tiny.toml", tmp_path / "lqi_small.toml"


def test_shipped_tune_tables():
    lqi = read_tune_space(controller_file("lqi"))
    assert [p.key for p in lqi.params] == [
        "q_heading",
        "q_rate",
        "q_integral",
        "integrator_band_deg",
        "reference_bandwidth_rad_s",
        "reference_rate_max_deg_s",
    ]
    assert all(p.contains(lqi.settings[p.key]) for p in lqi.params)  # the shipped values are the first trial
    assert {p.key for p in lqi.params if p.log} == {"q_heading", "q_rate", "q_integral", "reference_bandwidth_rad_s"}
    cascade = read_tune_space(controller_file("cascade_pid"))
    assert {"inner_kp", "inner_kd", "outer_kp", "outer_ki"} <= {p.key for p in cascade.params}
    with pytest.raises(ConfigError, match="no \\[tune\\] table"):
        read_tune_space(controller_file("pid_paper"))  # the paper's gains are not tuned


def test_controller_reader_ignores_the_tune_table():
    study = load_study(controller_file("lqi").parents[1] / "studies" / "default.toml")
    spec = next(c for c in study.controllers if c.name == "lqi")
    assert "tune" not in spec.settings
    make_controller(spec, study)  # the LQI's own reader (which refuses unknown keys) accepts the file
    raw = {k: v for k, v in read_toml(controller_file("lqi")).items() if k != "type"}
    assert "tune" in raw
    make_controller(ControllerSpec("lqi", "lqi", raw, str(controller_file("lqi"))), study)  # built from the raw file


@pytest.mark.parametrize(
    "table, key, words",
    [
        ("q_heading = 3.0", "tune.q_heading", "expected a table"),
        ('q_heading = { min = 0.1, max = 10.0, scale = "log" }', "tune.q_heading.scale", "unknown key"),
        ("q_nope = { min = 0.1, max = 10.0 }", "tune.q_nope", "sets no 'q_nope'"),
        ("type = { min = 0.1, max = 10.0 }", "tune.type", "not a number"),
        ("q_heading = { max = 10.0 }", "tune.q_heading.min", "missing"),
        ('q_heading = { min = "a", max = 10.0 }', "tune.q_heading.min", "finite number"),
        ("q_heading = { min = 10.0, max = 1.0 }", "tune.q_heading", "min < max"),
        ("q_heading = { min = 0.0, max = 1.0, log = true }", "tune.q_heading.min", "min > 0"),
        ('q_heading = { min = 0.1, max = 1.0, log = "yes" }', "tune.q_heading.log", "true or false"),
    ],
)
def test_tune_table_errors_name_file_and_key(tmp_path, table, key, words):
    p = tmp_path / "c.toml"
    p.write_text(LQI.split("[tune]")[0] + "[tune]\n" + table + "\n")
    with pytest.raises(ConfigError) as err:
        read_tune_space(p)
    assert err.value.key == key and str(p) in str(err.value) and words in str(err.value)


def test_tuned_text_replaces_values_keeps_comments_and_one_header():
    text = tuned_text(LQI, {"q_heading": 2.5, "integrator_band_deg": 12.0}, ["how", "tuned: 3 trials on x"])
    data = tomllib.loads(text)
    assert data["q_heading"] == 2.5 and data["integrator_band_deg"] == 12.0 and data["q_rate"] == 1.0
    assert "q_heading = 2.5            # 1/rad^2" in text  # the comment stays in its column
    assert data["tune"]["q_heading"]["max"] == 10.0  # the [tune] table is kept, untouched
    again = tuned_text(text, {"q_heading": 4.0}, ["tuned: 5 trials on y"])
    assert again.count(TUNED_LINE) == 1 and "5 trials on y" in again and "how" not in again
    with pytest.raises(KeyError):
        tuned_text(LQI, {"q_difference": 1.0}, [])  # not written in the file


def test_tuned_note(tmp_path):
    p = tmp_path / "t.toml"
    p.write_text(tuned_text(LQI, {"q_heading": 2.0}, ["first line", "tuned: 50 trials on sweep train"]))
    assert tuned_note(p) == "50 trials on sweep train"
    assert tuned_note(controller_file("lqi")) is None


def test_score_is_lexicographic():
    base = Score(runs=10, lost=0, passed=5, judged=8, iae_p50_deg_s=300.0)
    one_lost = Score(10, 1, 8, 8, 1.0)  # every reachable run passes, tiny IAE, but one lost run
    one_pass_less = Score(10, 0, 4, 8, 1.0)
    higher_iae = Score(10, 0, 5, 8, 5000.0)
    assert scalar(base) < scalar(higher_iae) < scalar(one_pass_less) < scalar(one_lost)
    assert scalar(Score(10, 0, 5, 8, None)) > scalar(higher_iae)  # no IAE at all is the worst IAE
    # the criteria missed are reported, not ranked
    assert scalar(Score(10, 0, 5, 8, 300.0, 40, 70)) == scalar(Score(10, 0, 5, 8, 300.0, 3, 70))


def test_score_counts_the_criteria_missed_from_the_summary():
    summary = {
        "scenarios": 4,
        "reach": {"not_assessed": []},
        "controllers": {
            "c": {
                "runs": 4,
                "passed": 1,
                "lost_control": 0,
                "reachable_runs": 3,
                "passed_where_reachable": 1,
                "lost_control_not_forced": 0,
                "iae_deg_s": {"p50": 800.0},
                "criteria_met": {"ok.settling_time_s": 4, "ok.overshoot_deg": 2, "ok.rudder_travel_deg_per_min": 1},
            }
        },
    }
    s = from_summary(summary, "c")
    assert (s.criteria_missed, s.criteria_judged, s.passed, s.judged) == (0 + 2 + 3, 12, 1, 3)
    assert s.value == pytest.approx(2 + 800 / 1800)


def test_missing_optuna_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "optuna", None)
    with pytest.raises(ConfigError, match=r"wdr-control\[tune\]"):
        require_optuna()


def _tune(sweep, ctl, out, *extra):
    return main(["tune", str(ctl), "--sweep", str(sweep), "--out", str(out), "--seed", "4", *extra])


def _trials(out):
    return list(csv.DictReader((out / "trials.csv").open()))


@pytest.mark.slow
def test_tune_writes_files_is_deterministic_and_resumes(files, tmp_path, capsys):
    sweep, ctl = files
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    assert _tune(sweep, ctl, a, "--trials", "3") == 0
    for name in ("lqi_small.toml", "trials.csv", "convergence.png", "tune.json", "optuna.log"):
        assert (a / name).is_file(), name
    rows = _trials(a)
    assert [r["trial"] for r in rows] == ["0", "1", "2"]
    assert float(rows[0]["q_heading"]) == 1.0 and float(rows[0]["integrator_band_deg"]) == 30.0  # the file's own
    assert all(0.1 <= float(r["q_heading"]) <= 10.0 and 5.0 <= float(r["integrator_band_deg"]) <= 60.0 for r in rows)
    tuned = (a / "lqi_small.toml").read_text()
    assert "3 trials on training sweep 'tiny'" in tuned_note(a / "lqi_small.toml")
    best = min(rows, key=lambda r: (float(r["score"]), int(r["trial"])))
    assert tomllib.loads(tuned)["q_heading"] == float(best["q_heading"])  # the best trial's values, as scored
    assert float(rows[-1]["best_so_far"]) == float(best["score"])
    # same seed, another folder: the same tuned file and trials
    assert _tune(sweep, ctl, b, "--trials", "3") == 0
    assert (b / "lqi_small.toml").read_text() == tuned
    assert (b / "trials.csv").read_text() == (a / "trials.csv").read_text()
    # 2 trials, then --resume to 3: the trials an uninterrupted search of 3 runs
    assert _tune(sweep, ctl, c, "--trials", "2") == 0
    assert len(_trials(c)) == 2
    # a trial cut short (a process killed mid-trial leaves it RUNNING in the journal): drawn again
    optuna = require_optuna()
    study = optuna.load_study(study_name=STUDY_NAME, storage=_storage(optuna, c / "optuna.log"))
    study.ask()
    assert _tune(sweep, ctl, c, "--trials", "3", "--resume") == 0
    assert "2 of 3 trials done" in capsys.readouterr().err
    assert (c / "trials.csv").read_text() == (a / "trials.csv").read_text()
    assert (c / "lqi_small.toml").read_text() == tuned


@pytest.mark.slow
def test_resume_refuses_another_seed_and_an_empty_folder(files, tmp_path, capsys):
    sweep, ctl = files
    out = tmp_path / "r"
    assert _tune(sweep, ctl, out, "--trials", "1") == 0
    assert main(["tune", str(ctl), "--sweep", str(sweep), "--out", str(out), "--seed", "5", "--resume"]) == 2
    assert "another controller file, training sweep or seed" in capsys.readouterr().err
    assert _tune(sweep, ctl, tmp_path / "empty", "--resume") == 2
    assert "no search to resume" in capsys.readouterr().err


@pytest.mark.slow
def test_a_trial_with_the_known_reach_scores_and_rows_as_one_that_computes_it(files, tmp_path):
    """The constant-rudder reach depends on the scenario only: ``tune`` computes it in its first
    trial and passes it to the others; a trial given it has the same score and the same rows
    (every column but the machine's) as one that computes it."""
    from wdr_control.settings.sweep_file import load_sweep
    from wdr_control.sweep import known_reach
    from wdr_control.sweep.worker import MACHINE_COLUMNS, REACH_COLUMNS
    from wdr_control.tuning.tune import evaluate

    sweep, ctl = files
    spec, space = load_sweep(sweep), read_tune_space(ctl)
    values = {"q_heading": 2.0, "integrator_band_deg": 20.0}
    first, rows = evaluate(space, spec, values, tmp_path / "a", 1, "local")
    reach = known_reach(rows)
    assert sorted(reach) == [0, 1] and all(r["settle_band_s"] is not None for r in reach.values())
    again, rows2 = evaluate(space, spec, values, tmp_path / "b", 1, "local", reach)
    assert again == first
    keep = [c for c in rows[0] if c not in MACHINE_COLUMNS + ("study",)]
    assert [{c: r[c] for c in keep} for r in rows] == [{c: r[c] for c in keep} for r in rows2]
    assert all(r[c] == rows[i][c] for i, r in enumerate(rows2) for c in REACH_COLUMNS)
