"""The package stands on its own: shipped files, name resolution, one source for each value,
the notebook entry points and the README's Python examples."""

import re
import subprocess
import sys
from pathlib import Path

import control
import numpy as np
import pytest

from wdr_control import linear
from wdr_control.analysis import analyse_study, study_controller
from wdr_control.errors import ConfigError, WdrControlError
from wdr_control.settings import load_study, read_toml, resolve_named_file, shipped_file, shipped_names
from wdr_control.simulation import make_controller

from .conftest import shipped_study

README = Path(__file__).resolve().parent.parent / "README.md"


def test_shipped_files_are_package_data():
    assert {"default", "step_schedule", "paper_pid", "paper_steering", "paper_longitudinal"} <= set(
        shipped_names("studies")
    )
    assert {"pid_paper", "lqi", "nmpc"} <= set(shipped_names("controllers"))
    assert "ocean_rambler" in shipped_names("models")
    assert "wdr_control" in shipped_file("models", "ocean_rambler").parts


def test_working_folder_wins_over_shipped_files(tmp_path, monkeypatch):
    text = shipped_file("models", "ocean_rambler").read_text().replace("mass_float_kg = 55.0", "mass_float_kg = 60.0")
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "ocean_rambler.toml").write_text(text)
    monkeypatch.chdir(tmp_path)
    assert resolve_named_file("ocean_rambler", "models") == (tmp_path / "models" / "ocean_rambler.toml").resolve()
    assert load_study(shipped_file("studies", "default")).model.m_F == 60.0
    monkeypatch.chdir(tmp_path.parent)
    assert load_study(shipped_file("studies", "default")).model.m_F == 55.0


def test_unknown_name_lists_the_shipped_files():
    with pytest.raises(ConfigError, match="ocean_rambler"):
        resolve_named_file("no_such_boat", "models", None, "model")


def test_one_exception_hierarchy():
    assert issubclass(ConfigError, WdrControlError)
    assert issubclass(linear.TrimError, WdrControlError)


def test_pid_gains_come_from_the_controller_file_only(tmp_path):
    study = shipped_study("default")
    spec = next(s for s in study.controllers if s.type == "pid")
    pid = make_controller(spec, study)
    paper = read_toml(shipped_file("controllers", "pid_paper"))
    assert (pid.kp, pid.ki, pid.kd) == (paper["kp"], paper["ki"], paper["kd"])
    p = tmp_path / "s.toml"
    p.write_text(
        'duration_s = 5.0\n[setpoint]\nheading_deg = 1.0\n[[controllers]]\nname = "p"\ntype = "pid"\nki = 0.0\n'
        "kd = 0.5\n"
    )
    st = load_study(p)
    with pytest.raises(ConfigError, match="kp"):
        make_controller(st.controllers[0], st)


def test_lqi_analysed_is_the_lqi_run():
    """bode analyses the LQI that run simulates: same settings, same gain matrix."""
    study = shipped_study("default")
    spec = next(s for s in study.controllers if s.type == "lqi")
    run_lqi = make_controller(spec, study)
    A = analyse_study(study)
    np.testing.assert_array_equal(A.lqi.design.Kx, run_lqi.design.Kx)
    assert A.lqi.design.Kz == run_lqi.design.Kz
    np.testing.assert_array_equal(A.lqi.design.M, run_lqi.design.M)


def test_notebook_entry_points():
    study = shipped_study("default")
    G = linear.float_heading_plant(study)
    assert isinstance(G, control.StateSpace)
    assert G.input_labels == ["rudder"]
    assert G.output_labels == ["psi_float", "psi_glider", "r_float", "r_glider"]
    L = linear.float_heading_loop(study, study_controller(study, "pid"))
    assert linear.loop_margins(L).pm_deg == pytest.approx(A_margin(study), rel=1e-9)


def A_margin(study):
    return analyse_study(study).margins["pid_float"].pm_deg


def test_readme_python_examples_run(tmp_path, monkeypatch):
    """Every ```python block of the README runs as written (from an unrelated folder)."""
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks
    monkeypatch.chdir(tmp_path)
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {"__name__": "readme"})


@pytest.mark.slow
def test_console_script_runs_from_any_folder(tmp_path):
    """The installed entry point finds its shipped files without a checkout in the path."""
    r = subprocess.run(
        [sys.executable, "-m", "wdr_control.cli", "--version"], cwd=tmp_path, capture_output=True, text=True
    )
    assert r.returncode == 0 and "wdr-control" in r.stdout
    study = tmp_path / "tiny.toml"
    study.write_text(
        "duration_s = 2.0\n[waves]\nheight_m = 0.2\nlength_m = 8.0\n[setpoint]\nheading_deg = 5.0\n"
        '[[controllers]]\nname = "pid-paper"\nconfig = "pid_paper"\n'
    )
    r = subprocess.run(
        [sys.executable, "-m", "wdr_control.cli", "run", "tiny.toml", "--no-plots"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "results" / "tiny" / "metrics.json").is_file()


def test_readme_study_example_is_a_valid_study(tmp_path):
    """The study file shown in the README loads as written."""
    block = re.findall(r"```toml\n(.*?)```", README.read_text(), flags=re.S)[0]
    p = tmp_path / "readme.toml"
    p.write_text(block)
    st = load_study(p)
    assert [c.name for c in st.controllers] == ["pid-paper", "rudder-steps"]


def test_the_module_map_of_develop_md_names_every_module():
    """docs/develop.md's "Layers" table says what each module holds: every module of the
    package is named there (a new module is a new entry)."""
    import re
    from pathlib import Path

    root = Path(__file__).parents[1]
    doc = re.sub(r"```.*?```", "", (root / "docs" / "develop.md").read_text(), flags=re.S)  # no code blocks
    named = {w for t in re.findall(r"`([^`]+)`", doc) for w in re.findall(r"[A-Za-z_][A-Za-z0-9_]*", t)}
    modules = [p for p in (root / "wdr_control").rglob("*.py") if p.stem not in ("__init__", "__main__")]
    missing = sorted(str(p.relative_to(root)) for p in modules if p.stem not in named)
    assert not missing, missing
