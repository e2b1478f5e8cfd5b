"""benchmarks/report.py: benchmark JSON -> docs/benchmarks.md (synthetic results, no benchmark run)."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def report():
    spec = importlib.util.spec_from_file_location("bench_report", ROOT / "benchmarks" / "report.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _result(report, name="nmpc"):
    columns = [
        report.column("solver", "solver"),
        report.column("median_ms", "median", "ms"),
        report.column("du0_deg", "max |u0 - u0_rti|", "deg"),
    ]
    rows = [
        {"solver": "rti", "median_ms": 1.6049, "du0_deg": None},
        {"solver": "rti-qrqp", "median_ms": 8.0812, "du0_deg": 2.14e-6},
    ]
    return {
        "benchmark": name,
        "title": "NMPC solvers",
        "command": "python benchmarks/bench_nmpc.py",
        "date": "2026-12-21T15:00:00+00:00",
        "git_commit": "0123456789abcdef",
        "git_dirty": False,
        "machine": {"processor": "x86_64", "cores": 2, "python": "3.11.7", "note": "2 busy cores"},
        "settings": {"study": "default"},
        "tables": [{"title": "solve time", "columns": columns, "rows": rows}],
        "figures": [report.figure("cold build", 16.04, "s", "<= 20 s")],
    }


def test_a_result_renders_as_a_table_with_units_and_the_generated_line(report, tmp_path):
    (tmp_path / "nmpc.json").write_text(json.dumps(_result(report)))
    md = report.render(report.load(tmp_path))
    lines = md.splitlines()
    assert lines[0] == "# Benchmarks"
    assert report.GENERATED in md and "do not edit" in report.GENERATED
    assert "## NMPC solvers" in lines
    assert "- measured: 2026-12-21T15:00:00+00:00, commit `0123456789`" in lines
    assert any(line.startswith("- machine: x86_64, 2 cores") and "2 busy cores" in line for line in lines)
    header = lines.index("| solver | median (ms) | max \\|u0 - u0_rti\\| (deg) |")
    assert lines[header + 1] == "|---|---|---|"
    assert lines[header + 2] == "| rti | 1.6 | – |"
    assert lines[header + 3] == "| rti-qrqp | 8.08 | 2.1e-06 |"
    assert "| cold build | 16 | s | <= 20 s |" in lines
    # every table row has as many cells as its header
    for i in (header, header + 2, header + 3):
        assert lines[i].replace("\\|", "").count("|") == 4


def test_results_are_rendered_in_benchmark_order_and_check_finds_a_stale_page(report, tmp_path):
    res = tmp_path / "results"
    res.mkdir()
    (res / "z.json").write_text(json.dumps(_result(report, "nmpc")))
    (res / "a.json").write_text(json.dumps(_result(report, "simulation") | {"title": "Plant"}))
    page = tmp_path / "benchmarks.md"
    assert report.main(["--results", str(res), "--out", str(page)]) == 0
    text = page.read_text(encoding="utf-8")
    assert text.index("## NMPC solvers") < text.index("## Plant")
    assert report.main(["--results", str(res), "--out", str(page), "--check"]) == 0
    page.write_text(text + "edited by hand\n", encoding="utf-8")
    assert report.main(["--results", str(res), "--out", str(page), "--check"]) == 1


def test_write_result_records_machine_date_commit_and_units(report, tmp_path):
    path = report.write_result(
        "demo",
        "Demo",
        "python demo.py",
        [{"title": "", "columns": [report.column("x", "x", "ms")], "rows": [{"x": float("nan")}]}],
        [report.figure("speed", 7034.2, "x real time")],
        note="2 busy cores",
        out_dir=tmp_path,
    )
    data = json.loads(path.read_text(encoding="utf-8"))
    assert path.name == "demo.json"
    assert data["machine"]["cores"] and data["machine"]["note"] == "2 busy cores"
    assert data["date"].endswith("+00:00") and "git_commit" in data
    assert data["tables"][0]["rows"] == [{"x": None}]  # NaN is written as null, the JSON stays valid
    assert data["figures"] == [{"name": "speed", "value": 7034.2, "unit": "x real time"}]
    assert "| speed | 7,034 | x real time |  |" in report.render([data])
