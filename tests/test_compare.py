"""`wdr-control compare`: the paired IAE ratio and its bootstrap interval on constructed IAE
values (known answers), and the command on a tiny sweep (2 scenarios of 60 s)."""

import csv
import json

import numpy as np
import pytest

from wdr_control.cli import main
from wdr_control.errors import ConfigError
from wdr_control.tuning.compare import bootstrap_median, paired_ratios, run_compare
from wdr_control.tuning.tuned_file import tuned_text

from .conftest import controller_file
from .test_tune import TINY


def test_paired_ratios_pair_by_scenario_and_drop_missing():
    ref = {0: 100.0, 1: 200.0, 2: 50.0, 3: None, 4: 0.0, 5: 10.0}
    iae = {0: 50.0, 1: 100.0, 2: 25.0, 3: 80.0, 4: 5.0, 5: None, 6: 1.0}
    assert paired_ratios(iae, ref).tolist() == [0.5, 0.5, 0.5]  # 3: no reference, 4: zero, 5: no run, 6: unpaired
    assert paired_ratios(ref, ref).tolist() == [1.0, 1.0, 1.0, 1.0]


def test_bootstrap_median_known_answers():
    r = bootstrap_median(np.full(7, 0.8), n=500, seed=1)
    assert (r.n, r.median, r.low, r.high) == (7, 0.8, 0.8, 0.8)
    # [1, 2, 3]: a resample's median is 1 or 3 with probability 7/27 each (> 5 %), else 2
    r = bootstrap_median(np.array([3.0, 1.0, 2.0]), n=4000, seed=2)
    assert (r.median, r.low, r.high) == (2.0, 1.0, 3.0)
    # [1, 1, 1, 1, 1, 1, 1, 1, 1, 2]: a resample's median is 2 only with probability ~0.002 (< 5 %)
    r = bootstrap_median(np.array([1.0] * 9 + [2.0]), n=4000, seed=3)
    assert (r.median, r.low, r.high) == (1.0, 1.0, 1.0)
    a, b = bootstrap_median(np.arange(1.0, 30.0), seed=9), bootstrap_median(np.arange(1.0, 30.0), seed=9)
    assert a == b and a.low < a.median == 15.0 < a.high
    assert bootstrap_median(np.array([])).median is None


def test_compare_refuses_bad_controller_lists(tmp_path):
    sweep = tmp_path / "tiny.toml"
    sweep.write_text(TINY)
    from wdr_control.settings.sweep_file import load_sweep

    spec = load_sweep(sweep)
    with pytest.raises(ConfigError, match="two controllers are named 'lqi'"):
        run_compare(spec, ["lqi", "lqi"], out=tmp_path / "o")
    with pytest.raises(ConfigError, match="'nmpc' is not one of the controllers"):
        run_compare(spec, ["lqi", "pid_paper"], reference="nmpc", out=tmp_path / "o")


@pytest.mark.slow
def test_compare_on_a_tiny_sweep_writes_its_table(tmp_path, capsys):
    sweep = tmp_path / "tiny.toml"
    sweep.write_text(TINY)
    tuned = tmp_path / "lqi_tuned.toml"
    note = "3 trials on training sweep 'x' (x.toml, seed 2, 4 scenarios)"
    text = controller_file("lqi").read_text()
    tuned.write_text(tuned_text(text, {"q_heading": 2.0}, ["test file", f"tuned: {note}"]))
    out = tmp_path / "cmp"
    argv = ["compare", str(sweep), "--controllers", "lqi", f"tuned={tuned}", "pid_paper", "--out", str(out)]
    assert main([*argv, "--workers", "1", "--no-plots", "--no-progress", "--bootstrap", "200"]) == 0
    printed = capsys.readouterr().out
    assert "IAE / IAE[lqi] median [90 % CI]" in printed and note in printed
    doc = json.loads((out / "compare.json").read_text())
    assert doc["reference"] == "lqi" and doc["scenarios"] == 2
    rows = {r["controller"]: r for r in doc["controllers"]}
    assert list(rows) == ["lqi", "tuned", "pid_paper"]
    assert rows["lqi"]["iae_ratio"] == {"n": 2, "median": 1.0, "low": 1.0, "high": 1.0}
    assert rows["lqi"]["tuned"] == "as shipped" and rows["tuned"]["tuned"] == note
    assert rows["lqi"]["knew"]["design_model"].startswith("linearised ")
    assert rows["pid_paper"]["knew"] == {"preview": "none", "state": "measurements", "design_model": "none"}
    # the paired ratio is the runs' own: per scenario IAE over the reference's IAE
    runs = list(csv.DictReader((out / "runs.csv").open()))
    iae = {(r["controller"], r["scenario"]): float(r[f"{r['target']}.iae_deg_s"]) for r in runs}
    ratios = sorted(iae[("pid_paper", s)] / iae[("lqi", s)] for s in ("0", "1"))
    assert rows["pid_paper"]["iae_ratio"]["median"] == pytest.approx(np.median(ratios))
    assert ratios[0] <= rows["pid_paper"]["iae_ratio"]["low"] <= rows["pid_paper"]["iae_ratio"]["high"] <= ratios[1]
    table = list(csv.DictReader((out / "compare.csv").open()))
    assert [r["controller"] for r in table] == ["lqi", "tuned", "pid_paper"]
    assert table[2]["passed_where_reachable"] != "" or table[2]["reachable_runs"] == ""


@pytest.mark.slow
def test_compare_report_leads_with_the_compare_table(tmp_path, capsys):
    """report.html of a compare: the compare table (paired ratio, what each knew, how it was
    tuned) before the sweep's own tables and figures, in one self-contained file."""
    sweep = tmp_path / "tiny.toml"
    sweep.write_text(TINY)
    out = tmp_path / "cmp"
    argv = ["compare", str(sweep), "--controllers", "lqi", "pid_paper", "--out", str(out), "--workers", "1"]
    assert main([*argv, "--quiet", "--format", "svg", "--bootstrap", "200"]) == 0
    printed = capsys.readouterr()
    assert "IAE / IAE[lqi]" in printed.out and "results in" not in printed.out and printed.err == ""
    assert sorted(p.name for p in out.glob("*.svg")) and not list(out.glob("*.png"))
    html = (out / "report.html").read_text()
    assert "<title>wdr-control compare: " in html or "wdr-control compare: " in html
    i_cmp, i_sweep = html.index("IAE / IAE[lqi] median [90 % CI]"), html.index("Per controller (pass where reachable")
    assert i_cmp < i_sweep
    assert "knew: preview; state; design model" in html and "as shipped" in html
    assert html.count("<img") >= 3 and "https://" not in html
