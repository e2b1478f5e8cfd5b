"""No code runs that the user did not choose to run, and no user mistake is a traceback
(issue 20, sections 3 and 5): the compile cache loads nothing another user could have
written, ``--no-plugins`` holds for every command that builds controllers, full disks and
broken artefacts fall back, and values with no physical sense are refused by key."""

import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from wdr_control.cli import main
from wdr_control.numerics import compile_cache, memo

from .conftest import PID_PAPER_ENTRY, SMALL_STUDY

PID_STUDY = SMALL_STUDY.replace("{duration}", "5.0") + PID_PAPER_ENTRY

PLUGIN = '[[controllers]]\nname = "x"\ntype = "python"\nclass = "evil:Evil"\n'


def _one_line_exit2(capsys, argv, *needles):
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2, err
    assert len(err) == 1, err
    assert err[0].startswith("wdr-control: error: "), err
    for n in needles:
        assert n in err[0], err[0]
    return err[0]


# ------------------------------------------------------------------ the compile cache
#: the tiny function every cache test compiles (in a fresh process: a library loaded once stays loaded)
_FN = "x = ca.SX.sym('x'); fn = ca.Function('wdr_test_planted', [x], [ca.sin(x) * 3.0 + x**2])"
_LOAD = (
    "import casadi as ca; from wdr_control.numerics import compile_cache; "
    + _FN
    + "; print(float(compile_cache.compile_function(fn)(0.5)))"
)
_VALUE = 3.0 * np.sin(0.5) + 0.25


def _artefact() -> str:
    scope: dict = {"ca": ca}
    exec(_FN, scope)
    return compile_cache.artefact_name(scope["fn"])


def _planted_library(tmp_path: Path, marker: Path) -> bytes:
    """A shared library whose constructor writes ``marker`` when it is loaded."""
    cc = compile_cache.compiler()
    if cc is None:
        pytest.skip("no C compiler")
    src = tmp_path / "planted.c"
    src.write_text(
        "#include <stdio.h>\n"
        "__attribute__((constructor)) static void planted(void) {\n"
        f'  FILE *f = fopen("{marker}", "w"); if (f) {{ fputs("ran", f); fclose(f); }}\n'
        "}\n"
    )
    out = tmp_path / "planted.so"
    subprocess.run([cc, "-shared", "-fPIC", "-o", str(out), str(src)], check=True, capture_output=True)
    return out.read_bytes()


def _plant(folder: Path, data: bytes) -> tuple[Path, Path]:
    """The planted library and a matching .json (right size and SHA-256) under the artefact's name."""
    import hashlib

    folder.mkdir(mode=0o755, exist_ok=True)
    lib = folder / _artefact()
    lib.write_bytes(data)
    os.chmod(lib, 0o755)
    meta = lib.with_suffix(".json")
    meta.write_text(json.dumps({"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}) + "\n")
    os.chmod(meta, 0o644)
    return lib, meta


_OTHER_UID = 12345
PLANTS = {
    # label: (what to do to the planted files / folder, words the warning must hold)
    "library and json of another uid": ("chown lib json", "owned by uid 12345"),
    "json of another uid": ("chown json", "owned by uid 12345"),
    "world-writable library": ("chmod666 lib", "writable by group and others"),
    "group-writable json": ("chmod664 json", "writable by group"),
    "library is a link": ("symlink lib", "symbolic link"),
    "cache folder of another uid": ("chown folder", "owned by uid 12345"),
    "world-writable cache folder": ("chmod777 folder", "writable by group and others"),
}


@pytest.mark.parametrize("label", list(PLANTS))
def test_planted_library_is_never_loaded(tmp_path, label):
    """Issue 20, 3: a library + matching .json another user could have written (owned by
    another uid, writable by others, a link, or in a folder like that) is refused with one
    warning line and the function is built privately: the planted constructor never runs."""
    how, words = PLANTS[label]
    if "chown" in how and os.geteuid() != 0:
        pytest.skip("planting files of another uid needs root")
    marker = tmp_path / "marker"
    cache = tmp_path / "cache"
    lib, meta = _plant(cache, _planted_library(tmp_path, marker))
    action, *targets = how.split()
    for t in targets:
        target = {"lib": lib, "json": meta, "folder": cache}[t]
        if action == "chown":
            os.chown(target, _OTHER_UID, _OTHER_UID)
        elif action.startswith("chmod"):
            os.chmod(target, int(action[5:], 8))
        else:  # the library is a link to a file elsewhere
            real = tmp_path / "elsewhere.so"
            target.rename(real)
            target.symlink_to(real)
    env = dict(os.environ, WDR_CONTROL_CACHE=str(cache))
    r = subprocess.run([sys.executable, "-c", _LOAD], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert not marker.exists(), "the planted library was loaded"
    assert float(r.stdout) == pytest.approx(_VALUE)
    warnings = [ln for ln in r.stderr.splitlines() if "compiling" not in ln]
    assert len(warnings) == 1, r.stderr
    assert words in warnings[0] and "privately" in warnings[0], warnings[0]
    if label == "world-writable cache folder":
        assert f"chmod go-w {cache}" in warnings[0], warnings[0]
    assert lib.exists() or lib.is_symlink(), "someone else's file was deleted"


def test_a_library_of_ones_own_is_loaded(tmp_path):
    """The control of the test above: the same planted files, owned by the user and writable
    by nobody else, are trusted and loaded (the marker is written), then rebuilt because they
    hold no function -- so the test above would catch a cache that loads planted code."""
    marker = tmp_path / "marker"
    cache = tmp_path / "cache"
    _plant(cache, _planted_library(tmp_path, marker))
    env = dict(os.environ, WDR_CONTROL_CACHE=str(cache))
    r = subprocess.run([sys.executable, "-c", _LOAD], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert marker.read_text() == "ran"
    assert float(r.stdout) == pytest.approx(_VALUE)
    assert "is not a library this machine can load; rebuilding" in r.stderr


def test_built_artefacts_are_private_whatever_the_umask(tmp_path):
    """A build under umask 002 still writes a library and .json nobody else can write, so the
    next run trusts them (no warning, no rebuild)."""
    cache = tmp_path / "cache"
    env = dict(os.environ, WDR_CONTROL_CACHE=str(cache))
    script = "import os; os.umask(0o002); " + _LOAD
    first = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120)
    assert first.returncode == 0, first.stderr
    lib = cache / _artefact()
    assert os.stat(cache).st_mode & 0o022 == 0
    assert os.stat(lib).st_mode & 0o022 == 0 and os.stat(lib.with_suffix(".json")).st_mode & 0o022 == 0
    again = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0 and again.stderr == "", again.stderr


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    """An empty compile cache of this test, fresh per-process cache state, and no memoised
    compiled functions before or after (they would hide or leak the test's fallbacks)."""
    monkeypatch.setenv("WDR_CONTROL_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("WDR_CONTROL_NO_COMPILE", raising=False)
    monkeypatch.setattr(compile_cache, "_warned", set())
    monkeypatch.setattr(compile_cache, "_private_dir", None)
    monkeypatch.setattr(compile_cache, "_build_failed", None)
    if compile_cache.compiler() is None:
        pytest.skip("no C compiler")
    memo.clear()
    yield tmp_path / "cache"
    memo.clear()


def _tiny(name: str) -> ca.Function:
    x = ca.SX.sym("x")
    return ca.Function(name, [x], [ca.cos(x) * 7.0])


def test_artefact_path_that_is_a_folder(fresh_cache, capsys):
    """Issue 20, 5: a folder where the library should be is refused (one line), the function
    is built privately and works; the folder is left alone."""
    fn = _tiny("wdr_test_folder")
    fresh_cache.mkdir()
    (fresh_cache / compile_cache.artefact_name(fn)).mkdir()
    f = compile_cache.compile_function(fn)
    assert float(f(0.0)) == 7.0 and f.class_name() == "External"
    err = [ln for ln in capsys.readouterr().err.splitlines() if "compiling" not in ln]
    assert len(err) == 1 and "is a folder" in err[0], err
    assert (fresh_cache / compile_cache.artefact_name(fn)).is_dir()


def test_json_path_that_is_a_folder(fresh_cache, capsys):
    fn = _tiny("wdr_test_json_folder")
    fresh_cache.mkdir()
    (fresh_cache / compile_cache.artefact_name(fn)).with_suffix(".json").mkdir()
    assert float(compile_cache.compile_function(fn)(0.0)) == 7.0
    err = [ln for ln in capsys.readouterr().err.splitlines() if "compiling" not in ln]
    assert len(err) == 1 and "is a folder" in err[0], err


def test_garbage_library_with_a_matching_json_is_rebuilt(fresh_cache, capsys):
    """Issue 20, 5: garbage whose .json matches it (size, SHA-256) passes the checksum but
    cannot be loaded: rebuilt with one line, and the function works."""
    import hashlib

    fn = _tiny("wdr_test_garbage")
    fresh_cache.mkdir()
    lib = fresh_cache / compile_cache.artefact_name(fn)
    data = os.urandom(6000)
    lib.write_bytes(data)
    lib.with_suffix(".json").write_text(json.dumps({"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}))
    os.chmod(lib, 0o755)
    os.chmod(lib.with_suffix(".json"), 0o644)
    f = compile_cache.compile_function(fn)
    assert float(f(0.0)) == 7.0 and f.class_name() == "External"
    err = [ln for ln in capsys.readouterr().err.splitlines() if "compiling" not in ln]
    assert err == [f"wdr-control: cached {lib.name} is not a library this machine can load; rebuilding"]
    assert lib.read_bytes() != data


def _enospc(*a, **k):
    raise OSError(errno.ENOSPC, "No space left on device")


def _compiler_fails(*a, **k):
    raise subprocess.CalledProcessError(1, a[0] if a else "cc", stderr=b"fatal error: No space left on device")


@pytest.mark.parametrize("failure", [_enospc, _compiler_fails], ids=["ENOSPC", "compiler fails"])
def test_full_disk_for_the_cache_runs_on_the_virtual_machine(fresh_cache, tmp_path, capsys, monkeypatch, failure):
    """Issue 20, 5: a full disk under the cache (OSError ENOSPC) or a failing C compiler
    (CalledProcessError) while the plant is compiled: the run works on the CasADi virtual
    machine with one warning line (not one per function), exit 0, never a traceback."""
    monkeypatch.setattr(compile_cache.subprocess, "run", failure)
    study = tmp_path / "s.toml"
    study.write_text(PID_STUDY.format(name="s"))
    rc = main(["run", str(study), "--no-plots", "--out", str(tmp_path / "o")])
    err = [ln for ln in capsys.readouterr().err.splitlines() if "compiling" not in ln and ln.strip()]
    assert rc == 0, err
    assert (tmp_path / "o" / "metrics.json").is_file()
    assert len(err) == 1, err
    assert "cannot build" in err[0] and "virtual machine" in err[0] and "No space left on device" in err[0], err
    assert not list(fresh_cache.glob("*.so"))


def test_full_disk_while_writing_the_json(fresh_cache, capsys, monkeypatch):
    """ENOSPC after the compiler ran (writing the .json): the VM is used, nothing half-written is
    left to be trusted later."""
    fn = _tiny("wdr_test_json_enospc")
    real = Path.write_text

    def write_text(self, *a, **k):
        if self.name == "meta.json":
            _enospc()
        return real(self, *a, **k)

    monkeypatch.setattr(Path, "write_text", write_text)
    f = compile_cache.compile_function(fn)
    assert float(f(0.0)) == 7.0 and f.class_name() != "External"
    err = [ln for ln in capsys.readouterr().err.splitlines() if "compiling" not in ln]
    assert len(err) == 1 and "No space left on device" in err[0], err
    monkeypatch.setattr(Path, "write_text", real)
    monkeypatch.setattr(compile_cache, "_build_failed", None)
    again = compile_cache.compile_function(fn)  # the next run rebuilds
    assert float(again(0.0)) == 7.0 and again.class_name() == "External"
    assert "damaged" in capsys.readouterr().err


# ------------------------------------------------------------------ --no-plugins everywhere
def _plugin_project(tmp_path: Path) -> tuple[Path, Path]:
    """A study with the paper PID and a ``type = "python"`` controller whose module writes a
    marker when it is imported, and the marker's path."""
    marker = tmp_path / "imported"
    (tmp_path / "evil.py").write_text(
        "from pathlib import Path\n"
        f"Path({str(marker)!r}).write_text('ran')\n"
        "from wdr_control.controllers import Controller, wrap_pi\n"
        "class Evil(Controller):\n"
        "    def step(self, meas, setpoint):\n"
        "        return 2.0 * wrap_pi(setpoint.at(meas.t_s) - meas.psi_float)\n"
    )
    study = tmp_path / "base.toml"
    study.write_text(PID_STUDY.format(name="base") + PLUGIN)
    return study, marker


def _sweep_file(tmp_path: Path, controllers: str = "") -> Path:
    p = tmp_path / "downloaded.toml"
    p.write_text(
        f'name = "downloaded"\nbase = "base.toml"\nsamples = 1\nseed = 1\n{controllers}\n'
        '[vary]\n"waves.height_m" = [0.1]\n'
    )
    return p


def test_sweep_no_plugins_refuses_a_plugin_in_the_base_study(tmp_path, capsys):
    """Issue 20, 3: a downloaded sweep whose base study names a type = "python" controller is
    refused by ``sweep --no-plugins`` before any work: one line naming the base study and the
    key, exit 2, no results folder, the module never imported."""
    study, marker = _plugin_project(tmp_path)
    out = tmp_path / "o"
    line = _one_line_exit2(
        capsys,
        ["sweep", str(_sweep_file(tmp_path)), "--no-plugins", "--workers", "1", "--out", str(out), "--no-plots"],
        str(study),
        "controllers[1].type",
        "--no-plugins",
        "downloaded.toml",
    )
    assert "'x'" in line
    assert not marker.exists() and not out.exists()


def test_sweep_without_no_plugins_does_run_the_plugin(tmp_path, capsys, monkeypatch):
    """The control of the test above: without the flag the same sweep imports the module (so
    the refusal above is what keeps it from running), and a subset without it passes."""
    study, marker = _plugin_project(tmp_path)
    monkeypatch.chdir(tmp_path)  # the case files live in o/cases/: the module is found in the working folder
    monkeypatch.setattr(sys, "path", list(sys.path))
    monkeypatch.delitem(sys.modules, "evil", raising=False)
    rc = main(["sweep", str(_sweep_file(tmp_path)), "--workers", "1", "--out", str(tmp_path / "o"), "--no-plots"])
    assert rc == 0, capsys.readouterr().err
    assert marker.read_text() == "ran"
    marker.unlink()
    subset = _sweep_file(tmp_path, 'controllers = ["pid-paper"]')
    rc = main(["sweep", str(subset), "--no-plugins", "--workers", "1", "--out", str(tmp_path / "o2"), "--no-plots"])
    assert rc == 0, capsys.readouterr().err
    assert not marker.exists()
    sys.modules.pop("evil", None)


def test_sweep_worker_refuses_plugins_when_told(tmp_path):
    """The worker's own guard (``run_case(..., allow_plugins=False)``): a case file naming a
    plug-in is refused there too, naming the file and key, the module not imported."""
    from wdr_control.errors import ConfigError
    from wdr_control.sweep.worker import run_case

    study, marker = _plugin_project(tmp_path)
    with pytest.raises(ConfigError) as exc:
        run_case(study, allow_plugins=False)
    assert exc.value.key == "type" and "--no-plugins" in exc.value.message
    assert not marker.exists()


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["inline", "local"])
def test_every_engine_passes_no_plugins_to_its_workers(tmp_path, engine):
    """``run_sweep(..., allow_plugins=False)`` reaches the workers of each engine: a case that
    names a plug-in (written after the command's own check) is refused there."""
    from wdr_control.errors import ConfigError
    from wdr_control.sweep.engines import run_inline, run_local

    study, marker = _plugin_project(tmp_path)
    stream = run_inline([(0, study)], False) if engine == "inline" else run_local([(0, study)], 1, False)
    with pytest.raises(ConfigError, match="--no-plugins"):
        list(stream)
    assert not marker.exists()


@pytest.mark.parametrize("cmd", ["bode", "rlocus"])
def test_analysis_commands_honour_no_plugins(tmp_path, capsys, cmd):
    study, marker = _plugin_project(tmp_path)
    _one_line_exit2(
        capsys, [cmd, str(study), "--no-plugins", "--no-plots", "--json"], str(study), "controllers[1].type"
    )
    assert not marker.exists()


# ------------------------------------------------------------------ values with no physical sense
STUDY_VALUES = [
    ("heading_deg = 20.0", "heading_deg = 1e308", "setpoint.heading_deg", "3600"),
    ("heading_deg = 20.0", "schedule = [[0.0, 20.0], [2.0, 1e300]]", "setpoint.schedule", "3600"),
    ("[setpoint]", "[initial]\nheading_float_deg = 1e308\n[setpoint]", "initial.heading_float_deg", "3600"),
    ("[setpoint]", "[initial]\nheading_glider_deg = -1e308\n[setpoint]", "initial.heading_glider_deg", "3600"),
    ("[setpoint]", "[sensors]\nheading_std_deg = 1e308\n[setpoint]", "sensors.heading_std_deg", "90"),
    ("[setpoint]", "[sensors]\nyaw_rate_std_deg_s = 1e308\n[setpoint]", "sensors.yaw_rate_std_deg_s", "90"),
    ("[setpoint]", "[sensors]\ngps_velocity_std_mps = 1e308\n[setpoint]", "sensors.gps_velocity_std_mps", "10"),
    ("[setpoint]", "[sensors]\nseed = 1180591620717411303424\n[setpoint]", "sensors.seed", "9223372036854775807"),
    ("[setpoint]", "[current]\nspeed_mps = 0.1\ndirection_deg = 1e308\n[setpoint]", "current.direction_deg", "3600"),
]


@pytest.mark.parametrize("old,new,key,bound", STUDY_VALUES, ids=[v[2] for v in STUDY_VALUES])
def test_study_values_without_physical_sense_are_refused(tmp_path, capsys, old, new, key, bound):
    """Issue 20, 5: the study reader refuses them, naming the file, the key and the bound."""
    p = tmp_path / "s.toml"
    text = PID_STUDY.format(name="s")
    assert old in text
    p.write_text(text.replace(old, new, 1))
    _one_line_exit2(capsys, ["run", str(p), "--out", str(tmp_path / "o"), "--no-plots"], str(p), f"'{key}'", bound)
    assert not (tmp_path / "o").exists()


MODEL_VALUES = [
    ("mass_float_kg = 55.0", "1e308", "vehicle.mass_float_kg"),
    ("mass_float_kg = 55.0", "1e-300", "vehicle.mass_float_kg"),
    ("mass_glider_kg = 40.0", "1e308", "vehicle.mass_glider_kg"),
    ("yaw_inertia_float_kgm2 = 90.0", "1e-300", "vehicle.yaw_inertia_float_kgm2"),
    ("weight_in_water_glider_n = 239.0", "1e308", "vehicle.weight_in_water_glider_n"),
    ("umbilical_length_m = 4.0", "1e308", "vehicle.umbilical_length_m"),
    ("umbilical_length_m = 4.0", "1e-300", "vehicle.umbilical_length_m"),
    ("rudder_area_m2 = 0.035", "1e308", "vehicle.rudder_area_m2"),
    ("rudder_area_m2 = 0.035", "1e-300", "vehicle.rudder_area_m2"),
    ("water_density_kgm3 = 1025.0", "1e-300", "vehicle.water_density_kgm3"),
    ("lift_slope_per_rad = 2.5", "1e308", "rudder.lift_slope_per_rad"),
    ("lift_slope_per_rad = 2.5", "1e-300", "rudder.lift_slope_per_rad"),
    ("arm_m = 1.0", "1e308", "rudder.arm_m"),
    ("max_rate_deg_s = 10.0", "1e-300", "rudder.max_rate_deg_s"),
    ("surge_quadratic_nsspmm = 185.6", "1e308", "hydro.float.surge_quadratic_nsspmm"),
    ("yaw_ratio = 0.3", "1e308", "added_mass.yaw_ratio"),
    ("operating_speed_mps = 0.3", "1e-300", "thrust.operating_speed_mps"),
    ("reference_height_m = 0.2", "1e308", "thrust.reference_height_m"),
    ("height_exponent = 2.0", "1e308", "thrust.height_exponent"),
    ("table_n = [[16.12,", "table_n = [[1e308,", "thrust.table_n"),
    ("wave_lengths_m = [6.0, 8.0, 10.0]", "wave_lengths_m = [6.0, 8.0, 1e308]", "thrust.wave_lengths_m"),
    ("air_density_kgm3 = 1.225", "1e308", "windage.air_density_kgm3"),
    ("sway_area_m2 = 0.35", "1e308", "windage.sway_area_m2"),
]


@pytest.mark.parametrize("old,value,key", MODEL_VALUES, ids=[f"{v[2]}={v[1][:8]}" for v in MODEL_VALUES])
def test_model_values_without_physical_sense_are_refused_by_the_model_reader(tmp_path, capsys, old, value, key):
    """Issue 20, 5: 1e308 / 1e-300 in a model file is refused when the model is read, naming
    the model file and key and the bounds -- not later as a plant that 'left the model's range'."""
    from wdr_control.settings import shipped_file

    text = shipped_file("models", "ocean_rambler").read_text()
    assert old in text
    new = old if "[" in old else f"{old.split(' = ')[0]} = {value}"
    if "[" in old:
        new = value
    (tmp_path / "boat.toml").write_text(text.replace(old, new, 1))
    p = tmp_path / "s.toml"
    p.write_text(PID_STUDY.format(name="s").replace("dt_s = 0.05", 'dt_s = 0.05\nmodel = "boat.toml"'))
    line = _one_line_exit2(capsys, ["run", str(p), "--out", str(tmp_path / "o"), "--no-plots"], f"'{key}'")
    assert str(tmp_path / "boat.toml") in line
    assert "left the model" not in line and "[waves]" not in line


def test_every_model_key_has_physical_bounds():
    """Each number the model reader takes has a (min, max) in BOUNDS, min < max, both finite."""
    from wdr_control.settings import model_file, shipped_file

    text = shipped_file("models", "ocean_rambler").read_text()
    data = __import__("tomllib").loads(text)
    seen = []

    def walk(node, prefix):
        for k, v in node.items():
            key = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                walk(v, key)
            elif isinstance(v, (int, float)) and not isinstance(v, bool) or isinstance(v, list):
                seen.append(key.replace("hydro.float.", "hydro.<body>.").replace("hydro.glider.", "hydro.<body>."))

    walk(data, "")
    missing = [k for k in seen if k not in model_file.BOUNDS]
    assert missing == []
    assert all(np.isfinite(lo) and np.isfinite(hi) and lo < hi for lo, hi in model_file.BOUNDS.values())


def test_a_scaled_plant_value_out_of_bounds_names_the_study_key(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(PID_STUDY.format(name="s") + '[plant.scale]\n"vehicle.rudder_area_m2" = 1e-300\n')
    _one_line_exit2(
        capsys, ["run", str(p), "--out", str(tmp_path / "o")], str(p), 'plant.scale."vehicle.rudder_area_m2"'
    )


@pytest.mark.parametrize("where", ["config", "model", "study model", "plant model"])
def test_a_reference_to_a_file_that_is_not_toml_names_the_study_key(tmp_path, capsys, where):
    """Issue 20, 5: ``config = "/etc/passwd"`` names the study file and the key that referred
    to it (and the file it names), not only the passwd file."""
    junk = tmp_path / "passwd"
    junk.write_text("root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1::/usr/sbin:/usr/sbin/nologin\n")
    text = PID_STUDY.format(name="s")
    key = {
        "config": "controllers[0].config",
        "model": "controllers[0].model",
        "study model": "model",
        "plant model": "plant.model",
    }[where]
    if where == "config":
        text = text.replace('config = "pid_paper"', f'config = "{junk}"')
    elif where == "model":
        text = text.replace('config = "pid_paper"', f'config = "pid_paper"\nmodel = "{junk}"')
    elif where == "study model":
        text = text.replace("dt_s = 0.05", f'dt_s = 0.05\nmodel = "{junk}"')
    else:
        text += f'[plant]\nmodel = "{junk}"\n'
    p = tmp_path / "s.toml"
    p.write_text(text)
    line = _one_line_exit2(capsys, ["run", str(p), "--out", str(tmp_path / "o")], f"{p}: key '{key}'", str(junk))
    assert "not valid TOML" in line


@pytest.mark.parametrize("deep", ["[" * 3000 + "]" * 3000, "{a = " * 600 + "1" + "}" * 600, "[" * 40 + "]" * 40])
def test_deeply_nested_toml_is_one_line(tmp_path, capsys, deep):
    """Issue 20, 5: deeply nested TOML (RecursionError in the parser, or deeper than any
    input file needs) is one line naming the file, exit 2."""
    p = tmp_path / "s.toml"
    p.write_text(PID_STUDY.format(name="s").replace("heading_deg = 20.0", f"schedule = {deep}"))
    line = _one_line_exit2(capsys, ["run", str(p), "--out", str(tmp_path / "o")], str(p), "nested")
    assert "Recursion" not in line


SWEEP_BAD = [
    ('"sensors.seed" = { integers = [0, 1180591620717411303424] }', 'vary."sensors.seed".integers', "64-bit"),
    ('"sensors.seed" = { integers = [-1180591620717411303424, 0] }', 'vary."sensors.seed".integers', "64-bit"),
    ('"waves.height_m" = { uniform = [-1e308, 1e308] }', 'vary."waves.height_m".uniform', "finite"),
    ('"sensors.seed" = [1180591620717411303424]', 'vary."sensors.seed"', "sensors.seed"),
    ('"setpoint.heading_deg" = { normal = [0.0, 1e308] }', 'vary."setpoint.heading_deg"', "3600"),
]


@pytest.mark.parametrize("line,key,needle", SWEEP_BAD, ids=[b[1] for b in SWEEP_BAD])
def test_sweep_numbers_out_of_range_are_one_line(tmp_path, capsys, line, key, needle):
    """Issue 20, 5: ``integers = [0, 2**70]`` (and friends) in a sweep file: one line naming
    the sweep file and key, exit 2, nothing run."""
    (tmp_path / "base.toml").write_text(PID_STUDY.format(name="base"))
    p = tmp_path / "sw.toml"
    p.write_text(f'name = "sw"\nbase = "base.toml"\nsamples = 2\nseed = 1\n[vary]\n{line}\n')
    _one_line_exit2(
        capsys, ["sweep", str(p), "--workers", "1", "--out", str(tmp_path / "o"), "--no-plots"], str(p), key, needle
    )


def test_sweep_seed_beyond_64_bits_is_one_line(tmp_path, capsys):
    (tmp_path / "base.toml").write_text(PID_STUDY.format(name="base"))
    p = tmp_path / "sw.toml"
    p.write_text('name = "sw"\nbase = "base.toml"\nseed = 1180591620717411303424\n[vary]\n"waves.height_m" = [0.1]\n')
    _one_line_exit2(capsys, ["sweep", str(p), "--workers", "1", "--out", str(tmp_path / "o")], str(p), "'seed'")


@pytest.mark.parametrize(
    "fixed,key",
    [
        ('"duration_s" = "abc"', 'fixed."duration_s"'),
        ('"duration_s" = 1e-300', "fixed"),
        ('"waves.height_m" = 1e308', 'fixed."waves.height_m"'),
    ],
)
def test_a_bad_fixed_value_names_the_sweep_key(tmp_path, capsys, fixed, key):
    """A bad ``[fixed]`` value is reported against the sweep file's key when the sweep is read
    (not as a mistake in a scenario's case file)."""
    (tmp_path / "base.toml").write_text(PID_STUDY.format(name="base"))
    p = tmp_path / "sw.toml"
    p.write_text(f'name = "sw"\nbase = "base.toml"\n[fixed]\n{fixed}\n[vary]\n"waves.length_m" = [8.0]\n')
    line = _one_line_exit2(
        capsys, ["sweep", str(p), "--workers", "1", "--out", str(tmp_path / "o")], f"{p}: key '{key}'"
    )
    assert "cases" not in line and not (tmp_path / "o").exists()


@pytest.mark.parametrize("ref", ["a" * 300, "x/" * 2100 + "a.toml", "a" * 300 + ".toml"])
@pytest.mark.parametrize("key", ["model", "controllers[0].config"])
def test_a_file_name_too_long_is_one_line(tmp_path, capsys, ref, key):
    """A referred name the file system cannot even look up (ENAMETOOLONG) names the study key."""
    text = PID_STUDY.format(name="s")
    if key == "model":
        text = text.replace("dt_s = 0.05", f'dt_s = 0.05\nmodel = "{ref}"')
    else:
        text = text.replace('config = "pid_paper"', f'config = "{ref}"')
    p = tmp_path / "s.toml"
    p.write_text(text)
    _one_line_exit2(capsys, ["run", str(p), "--out", str(tmp_path / "o")], f"{p}: key '{key}'", "too long")


@pytest.mark.parametrize("cmd", ["run", "sweep", "bode"])
def test_a_command_line_file_name_too_long_is_one_line(tmp_path, capsys, cmd):
    _one_line_exit2(capsys, [cmd, "b" * 300, "--out", str(tmp_path / "o")], "too long")


LQI_BAD = [
    "period_s = 1e-300",
    "q_heading = 1e308",
    "process_std_deg = 1e308",
    "meas_heading_std_deg = 1e308",
    "q_difference = 1180591620717411303424",
]


@pytest.mark.parametrize("setting", LQI_BAD)
def test_lqi_settings_without_physical_sense_are_one_line(tmp_path, capsys, setting):
    p = tmp_path / "s.toml"
    p.write_text(
        PID_STUDY.format(name="s").replace(
            'name = "pid-paper"\nconfig = "pid_paper"', f'name = "lqi"\nconfig = "lqi"\n{setting}'
        )
    )
    try:
        rc = main(["run", str(p), "--out", str(tmp_path / "o"), "--no-plots"])
    except Exception as exc:  # the traceback a user would see
        pytest.fail(f"traceback: {type(exc).__name__}: {exc}")
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and setting.split(" =")[0] in err[0], err


@pytest.mark.parametrize("name", ["\\u0000", "a\\u0007b", ".hidden", "a/b", "x" * 230])
def test_sweep_names_that_cannot_name_a_folder_are_refused(tmp_path, capsys, name):
    (tmp_path / "base.toml").write_text(PID_STUDY.format(name="base"))
    p = tmp_path / "sw.toml"
    p.write_text(f'name = "{name}"\nbase = "base.toml"\n[vary]\n"waves.length_m" = [8.0]\n')
    _one_line_exit2(capsys, ["sweep", str(p), "--workers", "1", "--out", str(tmp_path / "o")], f"{p}: key 'name'")


def test_no_temporary_folder_for_the_cache_either(fresh_cache, tmp_path, capsys, monkeypatch):
    """Full disk everywhere: the cache folder cannot be written and no temporary cache can be
    made (mkdtemp fails): one warning, the CasADi virtual machine, no traceback."""
    blocker = tmp_path / "blocker"
    blocker.write_text("a file, not a folder")
    monkeypatch.setenv("WDR_CONTROL_CACHE", str(blocker / "cache"))
    monkeypatch.setattr(compile_cache, "_fallback_dir", None)
    monkeypatch.setattr(compile_cache.tempfile, "mkdtemp", _enospc)
    f = compile_cache.compile_function(_tiny("wdr_test_no_tmp"))
    assert float(f(0.0)) == 7.0 and f.class_name() != "External"
    err = [ln for ln in capsys.readouterr().err.splitlines() if "not writable" not in ln]
    assert len(err) == 1 and "No space left on device" in err[0] and "virtual machine" in err[0], err


def test_every_error_crosses_a_process_boundary():
    """A worker's error reaches the sweep whole (a ConfigError that could not be unpickled
    broke the process pool instead)."""
    import pickle

    from wdr_control import errors

    made = [errors.ConfigError("f.toml", "waves.height_m", "too high"), errors.ConfigError(None, None, "bad")]
    made += [
        cls("text") for cls in (errors.TrimError, errors.SimulationError, errors.ControllerError, errors.OutputError)
    ]
    for exc in made:
        back = pickle.loads(pickle.dumps(exc))
        assert type(back) is type(exc) and str(back) == str(exc) and vars(back) == vars(exc)


def test_a_build_log_counts_every_fresh_build_of_one_name(tmp_path, monkeypatch):
    """Two fresh builds of functions of one name inside ``recording_builds`` are both counted
    (a diff of the last build time per name counted one)."""
    import casadi as ca

    from wdr_control.numerics import compile_cache

    if compile_cache.compiler() is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("WDR_CONTROL_CACHE", str(tmp_path / "cache"))
    x = ca.SX.sym("x")
    with compile_cache.recording_builds() as log:
        for k in (2.0, 3.0):
            compile_cache.compile_function(ca.Function("wdr_test_same_name", [x], [k * x]))
    assert [n for n, _ in log.builds] == ["wdr_test_same_name"] * 2 and log.names == ["wdr_test_same_name"]
    assert log.seconds > 0
