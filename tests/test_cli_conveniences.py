"""Issue 25 section 5: the conveniences a user of the library and the command expects."""

import io
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from wdr_control.cli import common, main
from wdr_control.settings import load_study
from wdr_control.simulation import simulate

from .conftest import PID_PAPER_ENTRY, SMALL_STUDY

ROOT = Path(__file__).resolve().parents[1]
LQI_ENTRY = '[[controllers]]\nname = "lqi"\nconfig = "lqi"\n'
OPEN_LOOP_ENTRY = '[[controllers]]\nname = "rudder-steps"\ntype = "open-loop"\nrudder_deg = [[0.0, 0.0], [2.0, 5.0]]\n'
#: a study's own [criteria] that an LQI turn meets in 150 s (judged on the steady state: >= 100 s
#: after the change): these tests check that --check reads the study's criteria, not how good the LQI is
LENIENT = (
    "[criteria]\nsettling_time_s = 140.0\novershoot_deg = 90.0\nsteady_error_deg = 5.0\noscillation_pp_deg = 10.0\n"
)


def _study(tmp_path, duration=5.0, entries=PID_PAPER_ENTRY, extra="", name="c"):
    p = tmp_path / f"{name}.toml"
    p.write_text(SMALL_STUDY.format(name=name, duration=duration) + extra + entries)
    return p


def _env():
    return dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


# ---------------------------------------------------------------- SimResult.to_pandas
def test_to_pandas_has_the_csv_columns_and_values(tmp_path):
    pd = pytest.importorskip("pandas")
    st = load_study(_study(tmp_path))
    res = simulate(st, st.controllers[0])
    df = res.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns) == list(res.columns)  # the CSV's names and order, units in the names
    assert "psi_float_deg" in df.columns and "t_s" in df.columns
    assert len(df) == len(res.columns["t_s"]) == 51  # every 0.1 s over 5 s
    assert (df["psi_float_deg"].to_numpy() == res.columns["psi_float_deg"]).all()
    assert df.attrs == {"controller": "pid-paper", "target": "float"}


def test_to_pandas_without_pandas_names_the_extra(tmp_path, monkeypatch):
    st = load_study(_study(tmp_path, duration=1.0))
    res = simulate(st, st.controllers[0])
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now raises ImportError
    with pytest.raises(ImportError, match=r"wdr-control\[pandas\]"):
        res.to_pandas()


def test_pandas_is_an_optional_extra():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert any(d.startswith("pandas") for d in project["optional-dependencies"]["pandas"])
    assert not any(d.startswith("pandas") for d in project["dependencies"])


# ---------------------------------------------------------------- python -m wdr_control, no command
@pytest.mark.slow
def test_python_m_wdr_control_is_the_command(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "wdr_control", "--version"], cwd=tmp_path, capture_output=True, text=True, env=_env()
    )
    assert r.returncode == 0 and r.stdout.startswith("wdr-control ")
    r = subprocess.run([sys.executable, "-m", "wdr_control"], cwd=tmp_path, capture_output=True, text=True, env=_env())
    assert r.returncode == 2 and "usage: wdr-control" in r.stderr and "a command is required" in r.stderr
    assert list(tmp_path.iterdir()) == []  # no results/ written into the working folder


def test_no_command_prints_usage_exits_2_and_runs_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main([]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: wdr-control") and "COMMAND" in err
    assert not (tmp_path / "results").exists()


# ---------------------------------------------------------------- progress and --quiet
class _Stream(io.StringIO):
    def __init__(self, tty):
        super().__init__()
        self.tty = tty

    def isatty(self):
        return self.tty


def _progress_text(monkeypatch, tty, quiet=False):
    clock = iter(range(0, 1000, 3))  # 3 s between calls: always past the 2 s before the first line
    monkeypatch.setattr(common.time, "perf_counter", lambda: next(clock))
    stream = _Stream(tty)
    monkeypatch.setattr(common.sys, "stderr", stream)
    cb = common.progress("pid", quiet)
    for k in range(1, 21):  # simulate() reports about every 5 %
        cb(k / 20)
    return stream.getvalue()


def test_progress_without_a_terminal_is_one_line_per_10_percent(monkeypatch):
    text = _progress_text(monkeypatch, tty=False)
    assert "\r" not in text
    assert text.splitlines() == [f"  pid: {p:3d} %" for p in range(0, 101, 10)[1:]]


def test_progress_on_a_terminal_updates_one_line_and_quiet_prints_nothing(monkeypatch):
    text = _progress_text(monkeypatch, tty=True)
    assert text.count("\r") == 20 and text.endswith("100.0 %\n") and text.count("\n") == 1
    assert _progress_text(monkeypatch, tty=False, quiet=True) == ""


def test_run_quiet_prints_the_table_and_verdict_only_and_simulates_the_same(tmp_path, capsys):
    p = _study(tmp_path)
    assert main(["run", str(p), "--out", str(tmp_path / "a"), "--no-plots"]) == 0
    loud = capsys.readouterr().out
    assert main(["run", str(p), "--out", str(tmp_path / "b"), "--no-plots", "--quiet"]) == 0
    cap = capsys.readouterr()
    assert "running pid-paper" in loud and "running pid-paper" not in cap.out
    # 5 s in waves: shorter than the wave filter's two edges, nothing of the heading is judged (docs/sweep.md)
    assert "results written" not in cap.out and "IAE deg s" in cap.out and "pid-paper: NOT JUDGED" in cap.out
    assert cap.err == ""
    # what is printed never changes what is simulated
    assert (tmp_path / "a" / "pid-paper.csv").read_bytes() == (tmp_path / "b" / "pid-paper.csv").read_bytes()


def test_sweep_and_run_share_quiet_and_no_progress():
    from wdr_control.cli import build_parser

    p = build_parser()
    for cmd in (["run"], ["sweep", "x"]):
        a = p.parse_args([*cmd, "--quiet", "--no-progress"])
        assert a.quiet and a.no_progress


# ---------------------------------------------------------------- verdict and --check
def test_run_prints_the_verdict_and_check_exits_1_on_a_miss(tmp_path, capsys):
    p = _study(tmp_path, entries=PID_PAPER_ENTRY + OPEN_LOOP_ENTRY)
    assert main(["run", str(p), "--out", str(tmp_path / "o"), "--no-plots"]) == 0  # without --check: 0
    out = capsys.readouterr().out
    assert "criteria (the defaults): settling into +-2 deg within 90 s" in out
    assert "pid-paper: NOT JUDGED (not judged: settling_time_s" in out and "rudder-steps: not judged (open loop)" in out
    # 5 s: the steady state is not judged, and said so, in the table and the verdict
    assert "not judged" in out.split("criteria (")[0]
    assert "steady_error_deg, oscillation_pp_deg" in out and "only 5.0 s after the last set-point change" in out
    assert main(["run", str(p), "--out", str(tmp_path / "o"), "--no-plots", "--check"]) == 1
    assert "--check: criteria not met by pid-paper" in capsys.readouterr().err


@pytest.mark.slow
def test_check_passes_a_run_that_meets_the_study_criteria(tmp_path, capsys):
    p = _study(tmp_path, duration=150.0, entries=LQI_ENTRY, extra=LENIENT)
    rc = main(["run", str(p), "--out", str(tmp_path / "o"), "--no-plots", "--check"])
    out = capsys.readouterr().out
    assert "criteria (the study's [criteria]): settling into +-2 deg within 140 s" in out
    assert rc == 0 and "  lqi: pass" in out, out
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["controllers"]["lqi"]["criteria"]["pass"] is True


def test_a_run_too_short_for_the_steady_state_fails_check_as_not_judged(tmp_path, capsys):
    p = _study(tmp_path, duration=60.0, entries=LQI_ENTRY, extra=LENIENT.replace("140.0", "50.0"))
    rc = main(["run", str(p), "--out", str(tmp_path / "o"), "--no-plots", "--check"])
    out = capsys.readouterr().out
    v = json.loads((tmp_path / "o" / "metrics.json").read_text())["controllers"]["lqi"]["criteria"]
    if v["settling_time_s"] and v["overshoot_deg"]:  # every criterion it could judge is met
        assert "  lqi: NOT JUDGED (not judged: steady_error_deg, oscillation_pp_deg" in out
    assert (
        rc == 1
        and v["pass"] is False
        and set(v["not_judged"])
        == {
            "steady_error_deg",
            "oscillation_pp_deg",
            "rudder_travel_deg_per_min",  # the rudder's steady state is not judged either
            "rate_limited_fraction",
        }
    )


# ---------------------------------------------------------------- bode and rlocus name their controllers
@pytest.mark.slow
def test_bode_names_the_shipped_pid_it_falls_back_to(tmp_path, capsys):
    p = _study(tmp_path, entries=OPEN_LOOP_ENTRY)
    assert main(["bode", str(p), "--no-plots", "--json"]) == 0
    cap = capsys.readouterr()
    data = json.loads(cap.out)["controllers_analysed"]
    assert data["pid"]["shipped_fallback"] and data["pid"]["source"].endswith("pid_paper.toml")
    assert data["lqi"]["shipped_fallback"] and data["lqi"]["source"].endswith("lqi.toml")
    assert "the study has no pid controller, so the shipped pid_paper is analysed" in cap.err


@pytest.mark.slow
def test_rlocus_names_the_study_pid_it_analyses(tmp_path, capsys):
    p = _study(tmp_path, entries=PID_PAPER_ENTRY)
    assert main(["rlocus", str(p), "--no-plots"]) == 0
    out = capsys.readouterr().out
    assert "analysing PID 'pid-paper' of the study, settings from" in out and "pid_paper.toml" in out
    assert "LQI" not in out.split("trim:")[0]  # rlocus analyses the PID only


# ---------------------------------------------------------------- README: compiler, WDR_CONTROL_NO_COMPILE
def test_readme_documents_the_compiler_and_no_compile(monkeypatch, tmp_path):
    import casadi as ca

    from wdr_control.numerics import compile_cache

    text = (ROOT / "README.md").read_text()
    assert "C compiler" in text and "WDR_CONTROL_NO_COMPILE" in text
    # what the README says it does: the CasADi function is used as it is, nothing is built or cached
    monkeypatch.setenv("WDR_CONTROL_NO_COMPILE", "1")
    monkeypatch.setenv("WDR_CONTROL_CACHE", str(tmp_path / "cache"))
    x = ca.SX.sym("x")
    fn = ca.Function("conveniences_probe", [x], [2 * x])
    assert compile_cache.compile_function(fn) is fn
    assert not (tmp_path / "cache").exists() or not any((tmp_path / "cache").iterdir())
