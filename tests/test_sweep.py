"""Robustness sweeps: engines agree, resume, reproducers, plant mismatch, bad keys, flat memory.

A small sweep (4 scenarios of 60 s, PID and LQI) keeps this file fast; the shipped
robustness sweep is measured in docs/experiments/ (dated records), not here.
"""

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from wdr_control.cli import main
from wdr_control.errors import ConfigError
from wdr_control.settings import load_study
from wdr_control.settings.sweep_file import load_sweep
from wdr_control.simulation import make_controller, simulate
from wdr_control.sweep import read_runs, run_case, scenario_values
from wdr_control.sweep.run import STOP_AFTER_ENV
from wdr_control.sweep.worker import MACHINE_COLUMNS

SWEEP = """
name = "small"
base = "default"
controllers = ["pid-paper", "lqi"]
samples = 2
seed = 3
[vary]
"duration_s" = [60.0]
"waves.height_m" = { uniform = [0.1, 0.3] }
"waves.direction_deg" = { uniform = [0.0, 360.0] }
"current.speed_mps" = { uniform = [0.0, 0.3] }
"current.acts_on" = { choice = ["float", "both"] }
"sensors.seed" = { integers = [0, 1000] }
"sensors.heading_std_deg" = { normal = [0.5, 0.1] }
"plant.scale.rudder.lift_slope_per_rad" = { uniform = [0.7, 1.3] }
"setpoint.heading_deg" = [30.0, 90.0]
[criteria]
settling_time_s = 45.0
"""


@pytest.fixture
def sweep_file(tmp_path):
    p = tmp_path / "small.toml"
    p.write_text(SWEEP)
    return p


def _rows(out):
    """runs.csv rows without the machine columns, in a canonical order."""
    rows = read_runs(Path(out) / "runs.csv")
    return sorted(
        ({k: v for k, v in r.items() if k not in MACHINE_COLUMNS} for r in rows),
        key=lambda r: (r["scenario"], r["controller"]),
    )


def _sweep(sweep_file, out, *extra):
    return main(["sweep", str(sweep_file), "--out", str(out), "--no-plots", "--no-progress", *extra])


@pytest.fixture
def reference(sweep_file, tmp_path):
    out = tmp_path / "ref"
    assert _sweep(sweep_file, out, "--workers", "1") == 0
    return out


def test_runs_csv_summary_and_columns(reference):
    rows = _rows(reference)
    assert len(rows) == 4 * 2
    assert {(r["scenario"], r["controller"]) for r in rows} == {(i, c) for i in range(4) for c in ("pid-paper", "lqi")}
    header = next(csv.reader((reference / "runs.csv").open()))
    for col in (
        "scenario",
        "controller",
        "waves.height_m",
        "plant.scale.rudder.lift_slope_per_rad",
        "float.iae_deg_s",
        "solver.failures",
        "pass",
        "ok.settling_time_s",
        "lost_control",
        "reach.settle_band_s",
        "reach.settling_unreachable",
    ):
        assert col in header
    s = json.loads((reference / "summary.json").read_text())
    assert s["criteria"]["settling_time_s"] == 45.0
    for name in ("pid-paper", "lqi"):
        c = s["controllers"][name]
        assert c["runs"] == 4 and 0.0 <= c["pass_rate"] <= 1.0
        assert c["iae_deg_s"]["p50"] <= c["iae_deg_s"]["p90"] <= c["iae_deg_s"]["max"]
        assert c["worst"][0]["study"] == f"cases/{c['worst'][0]['scenario']}.toml"
        assert c["passed_where_reachable"] <= c["passed"] and c["reachable_runs"] <= c["runs"]
    assert set(s["reach"]["settling_unreachable"]) <= set(range(4)) and s["reach"]["not_assessed"] == []
    # a worker compiles nothing new after its first scenario (sea state and plant scale are runtime inputs)
    raw = sorted(read_runs(reference / "runs.csv"), key=lambda r: r["scenario"])
    assert all(not r["builds"] for r in raw if r["scenario"] > 0), [r["builds"] for r in raw]
    # the umbilical's figures after the worker column, then the criteria's figures, the last columns
    from wdr_control.sweep.worker import CRITERIA_EXTRA_COLUMNS

    n = len(CRITERIA_EXTRA_COLUMNS)
    assert header[-n - 3 : -n] == ["worker", "min_tension_n", "slack_fraction"]
    assert header[-n:] == list(CRITERIA_EXTRA_COLUMNS)
    assert all(isinstance(r["min_tension_n"], float) and 0.0 <= r["slack_fraction"] <= 1.0 for r in raw)
    assert all(r["rudder.travel_deg_per_min"] > 0 and 0.0 <= r["rudder.rate_limited_fraction"] <= 1.0 for r in raw)
    assert all(r["wave_filter.corner_rads"] > 0 and r["float.overshoot_raw_deg"] >= 0 for r in raw)
    for name in ("pid-paper", "lqi"):
        c = s["controllers"][name]
        assert c["rudder_travel_deg_per_min"]["p50"] <= c["rudder_travel_deg_per_min"]["max"]
        assert "ok.rudder_travel_deg_per_min" in c["criteria_met"]


@pytest.mark.slow
def test_engines_give_identical_metrics(sweep_file, reference, tmp_path):
    assert _sweep(sweep_file, tmp_path / "pool", "--workers", "2") == 0
    assert _rows(tmp_path / "pool") == _rows(reference)
    pytest.importorskip("distributed")
    assert _sweep(sweep_file, tmp_path / "dask", "--engine", "dask", "--workers", "2") == 0
    assert _rows(tmp_path / "dask") == _rows(reference)


def test_interrupt_then_resume_gives_the_same_rows(sweep_file, reference, tmp_path, monkeypatch, capsys):
    out = tmp_path / "resumed"
    monkeypatch.setenv(STOP_AFTER_ENV, "2")
    assert _sweep(sweep_file, out, "--workers", "1") == 130
    partial = _rows(out)
    assert len({r["scenario"] for r in partial}) == 2 and len(partial) == 4
    monkeypatch.delenv(STOP_AFTER_ENV)
    capsys.readouterr()
    assert _sweep(sweep_file, out, "--workers", "1", "--resume") == 0
    assert "2 done, 2 to run" in capsys.readouterr().out
    rows = _rows(out)
    assert rows == _rows(reference)
    keys = [(r["scenario"], r["controller"]) for r in rows]
    assert len(keys) == len(set(keys))  # none twice


def test_case_file_reproduces_its_row(reference, tmp_path, capsys):
    row = next(r for r in _rows(reference) if r["scenario"] == 3 and r["controller"] == "lqi")
    capsys.readouterr()
    assert (
        main(["run", str(reference / "cases" / "3.toml"), "--out", str(tmp_path / "rep"), "--json", "--no-plots"]) == 0
    )
    m = json.loads(capsys.readouterr().out)["controllers"]["lqi"]
    for body in ("float", "glider"):
        for k, v in m[body].items():
            if k != "not_judged":  # the reason a short run has no steady state: metrics.json only
                assert row[f"{body}.{k}"] == v, (body, k)
    for k, v in m["rudder"].items():
        if k != "not_judged":
            assert row[f"rudder.{k}"] == v


def test_scenarios_depend_only_on_seed_and_index(sweep_file):
    spec = load_sweep(sweep_file)
    a = [scenario_values(spec, i) for i in range(spec.n_scenarios)]
    assert [scenario_values(spec, i) for i in reversed(range(spec.n_scenarios))][::-1] == a
    assert a[0]["setpoint.heading_deg"] == 30.0 and a[2]["setpoint.heading_deg"] == 90.0  # grid-major order
    assert a[0]["waves.height_m"] != a[1]["waves.height_m"]
    assert all(0 <= v["sensors.seed"] <= 1000 and isinstance(v["sensors.seed"], int) for v in a)


def test_another_seed_draws_fresh_scenarios_from_the_same_ranges(sweep_file):
    """``--seed N`` (SweepSpec.with_seed): new draws, the same grid and ranges, its own name
    (results folder) and fingerprint (a resume never mixes the two sets)."""
    spec = load_sweep(sweep_file)
    other = spec.with_seed(spec.seed + 6)
    assert other.name == f"{spec.name}-seed{spec.seed + 6}" and other.n_scenarios == spec.n_scenarios
    assert other.fingerprint() != spec.fingerprint()
    a = [scenario_values(spec, i) for i in range(spec.n_scenarios)]
    b = [scenario_values(other, i) for i in range(spec.n_scenarios)]
    assert [v["setpoint.heading_deg"] for v in a] == [v["setpoint.heading_deg"] for v in b]
    assert all(x["waves.height_m"] != y["waves.height_m"] for x, y in zip(a, b))
    for key, v in ((v.key, v) for v in spec.vary if v.kind == "uniform"):
        low, high = v.args
        assert all(low <= s[key] <= high for s in b), key


def test_worker_returns_only_scalars(reference):
    rows = run_case(reference / "cases" / "0.toml")
    assert len(rows) == 2
    for r in rows:  # no time series leave a scenario
        assert all(v is None or isinstance(v, (bool, int, float, str)) for v in r.values()), r


MISMATCH = """
name = "mismatch"
duration_s = 30.0
[waves]
height_m = 0.2
length_m = 8.0
[setpoint]
heading_deg = 30.0
[plant.scale]
"hydro.float.surge_quadratic_nsspmm" = 1.3
"rudder.lift_slope_per_rad" = 0.75
"vehicle.yaw_inertia_float_kgm2" = 1.5
[plant.set]
"added_mass.yaw_ratio" = 1.0
[[controllers]]
name = "lqi"
config = "lqi"
[[controllers]]
name = "nmpc"
config = "nmpc"
compile = false
"""


@pytest.mark.slow
def test_plant_scale_changes_the_plant_not_the_design(tmp_path):
    mis = tmp_path / "mismatch.toml"
    mis.write_text(MISMATCH)
    nom = tmp_path / "nominal.toml"
    nom.write_text(MISMATCH.split("[plant.scale]")[0] + "[[controllers]]" + MISMATCH.split("[[controllers]]", 1)[1])
    sm, sn = load_study(mis), load_study(nom)
    P, Pn = sm.plant_model, sn.plant_model
    assert P.float_hydro.surge_quadratic == pytest.approx(1.3 * Pn.float_hydro.surge_quadratic)
    assert P.CL_slope == pytest.approx(0.75 * Pn.CL_slope) and P.Iz_F == pytest.approx(1.5 * Pn.Iz_F)
    assert P.added_yaw == 1.0 and Pn.added_yaw != 1.0  # set, not scaled: the nominal file value is replaced
    assert sm.model == sn.model == Pn  # the controllers' design model is the nominal vehicle
    lm, ln = (make_controller(s.controllers[0], s) for s in (sm, sn))
    assert np.array_equal(lm.design.Kx, ln.design.Kx) and lm.design.Kz == ln.design.Kz
    nm, nn = (make_controller(s.controllers[1], s) for s in (sm, sn))
    assert nm.pred.params == nn.pred.params == Pn
    x = np.zeros(10)
    x[4] = 0.3
    em, en = nm.pred.env_nominal, nn.pred.env_nominal
    assert np.array_equal(em, en)
    fm = np.array(nm.pred.f(x, 0.1, [0.05, 0.0], [0.0, 0.0], em))
    assert np.array_equal(fm, np.array(nn.pred.f(x, 0.1, [0.05, 0.0], [0.0, 0.0], en)))
    # the same controller on the two plants: different trajectories
    rm, rn = simulate(sm, lm), simulate(sn, ln)
    assert np.max(np.abs(rm.columns["psi_float_deg"] - rn.columns["psi_float_deg"])) > 0.5


@pytest.mark.parametrize(
    "table, key",
    [("scale", "hydro.float.no_such_coefficient"), ("set", "rudder.no_such_key"), ("scale", "nosuchtable.x")],
)
def test_unknown_dotted_plant_key_is_one_line_exit_2(tmp_path, capsys, table, key):
    p = tmp_path / "bad.toml"
    p.write_text(MISMATCH.split("[plant.scale]")[0] + f'[plant.{table}]\n"{key}" = 1.2\n')
    with pytest.raises(ConfigError, match=key):
        load_study(p)
    assert main(["run", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(p) in err[0] and key in err[0], err


def test_bad_sweep_keys_are_one_line_exit_2(tmp_path, capsys):
    for bad, needle in [
        (SWEEP.replace('"duration_s" = [60.0]', '"waves.nope_m" = [1.0]'), "nope_m"),
        (SWEEP.replace("normal = [0.5, 0.1]", "gamma = [1.0, 2.0]"), "gamma"),
        (SWEEP.replace('"duration_s" = [60.0]', '"colour" = [1.0]'), "colour"),
        (SWEEP.replace('"pid-paper", "lqi"', '"pid-paper", "mpc"'), "mpc"),
        (SWEEP.replace("uniform = [0.1, 0.3]", "uniform = [-1.0, -0.5]"), "waves.height_m"),
    ]:
        p = tmp_path / "bad.toml"
        p.write_text(bad)
        assert main(["sweep", str(p), "--out", str(tmp_path / "o"), "--no-progress"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], err


def test_sweep_refuses_a_foreign_folder(sweep_file, tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("x")
    assert _sweep(sweep_file, out, "--workers", "1") == 2
    assert (out / "thesis.tex").read_text() == "x" and not (out / "runs.csv").exists()


def test_lost_control_definition():
    from wdr_control.metrics import lost_control

    t = np.arange(0, 400, 0.5)
    sp = np.full_like(t, 30.0)
    psi = np.full_like(t, 30.0)
    psi[(t >= 130) & (t < 200)] = 0.0  # 30 deg off for 70 s, after the 120 s grace
    assert lost_control(t, psi, sp, (0.0,))
    psi2 = np.full_like(t, 30.0)
    psi2[t < 110] = 0.0  # off for 110 s, but inside the grace after the change at 0
    assert not lost_control(t, psi2, sp, (0.0,))
    psi3 = np.full_like(t, 30.0)
    psi3[(t >= 130) & (t < 180)] = 0.0  # off for 50 s only
    assert not lost_control(t, psi3, sp, (0.0,))
    assert not math.isnan(float(lost_control(t, psi, sp, (0.0, 100.0))))


def test_table_shows_no_reach_counts_when_nothing_was_assessed():
    """A sweep of set-point schedules is not assessed by the reach instrument: the table shows
    "-" for "pass where reachable" and "lost not forced", not "0 of 0" and 0."""
    from wdr_control.cli.sweep import format_table

    def summary(not_assessed):
        c = {
            "runs": 2,
            "preview_s": 0.0,
            "pass_rate": 0.5,
            "passed_where_reachable": 1,
            "reachable_runs": 0 if not_assessed else 2,
            "lost_control": 1,
            "lost_control_rate": 0.5,
            "lost_control_not_forced": 0,
            "iae_deg_s": {"p50": 1.0, "p90": 2.0, "max": 3.0},
        }
        return {"scenarios": 2, "controllers": {"x": c}, "reach": {"not_assessed": [0, 1] if not_assessed else []}}

    row = format_table(summary(True)).splitlines()[-1].split()
    assert row[3:6] == ["50", "%", "-"] and row[9] == "-", row  # pass rate, where reachable; not forced
    assert "1 of 2" in format_table(summary(False))


@pytest.mark.slow
def test_a_kept_pool_serves_several_sweeps_and_is_stopped_by_an_interrupt(sweep_file, reference, tmp_path, monkeypatch):
    """``tune`` keeps one process pool for its whole search (:class:`LocalPool`): two sweeps on
    it run on the same worker processes and give the reference rows; an interrupted sweep
    stops it, and the next sweep on it starts fresh workers."""
    from wdr_control.sweep import run_sweep
    from wdr_control.sweep.engines import LocalPool

    spec = load_sweep(sweep_file)
    quiet = {"plots": False, "progress": False, "log": lambda *a: None, "workers": 2}
    with LocalPool(2) as pool:
        a = run_sweep(spec, tmp_path / "a", pool=pool, **quiet)
        b = run_sweep(spec, tmp_path / "b", pool=pool, **quiet)
        assert _rows(tmp_path / "a") == _rows(reference) == _rows(tmp_path / "b")
        pids = {r["worker"] for r in a.rows}
        assert pids == {r["worker"] for r in b.rows} and len(pids) <= 2
        monkeypatch.setenv(STOP_AFTER_ENV, "1")
        with pytest.raises(KeyboardInterrupt):
            run_sweep(spec, tmp_path / "c", pool=pool, **quiet)
        monkeypatch.delenv(STOP_AFTER_ENV)
        d = run_sweep(spec, tmp_path / "d", pool=pool, **quiet)
        assert not pids & {r["worker"] for r in d.rows}
        assert _rows(tmp_path / "d") == _rows(reference)
