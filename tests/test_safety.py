"""Lose no data, survive faults: output folders, the compile cache, interrupts, hostile files."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from wdr_control.cli import main
from wdr_control.numerics import compile_cache
from wdr_control.output.folders import MARKER

from .conftest import PID_PAPER_ENTRY, SMALL_STUDY

PID_STUDY = SMALL_STUDY + PID_PAPER_ENTRY


def _study(tmp_path, name="s", duration=5.0, extra="", fname=None):
    p = tmp_path / (fname or f"{name}.toml")
    p.write_text(PID_STUDY.format(name=name, duration=duration) + extra)
    return p


def _one_line_exit2(capsys, argv, *needles):
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2, err
    assert len(err) == 1, err
    for n in needles:
        assert n in err[0], err[0]
    return err[0]


# ---------------------------------------------------------------- 1. output folders
def test_out_folder_with_user_data_is_untouched(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    (out / "sub").mkdir()
    _one_line_exit2(capsys, ["run", str(_study(tmp_path)), "--out", str(out), "--no-plots"], "did not write")
    assert (out / "thesis.tex").read_text() == "precious" and (out / "sub").is_dir()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine", "s.toml"]  # no staging folder left


def test_out_dot_never_wipes_the_working_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    p = _study(tmp_path)
    _one_line_exit2(capsys, ["run", str(p), "--out", ".", "--no-plots"])
    assert p.is_file()


@pytest.mark.parametrize("name", ["/tmp/x", ".", "..", "../..", "a/b", "a\\\\b", "x\\u0000y", "n" * 256, ".hidden"])
def test_study_names_that_point_elsewhere_are_refused(tmp_path, capsys, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    p = tmp_path / "s.toml"
    p.write_text(PID_STUDY.replace('name = "{name}"', f'name = "{name}"').format(duration=5.0))
    _one_line_exit2(capsys, ["run", str(p), "--no-plots"], "name")
    assert not (tmp_path / "results").exists()


def test_controller_name_with_nul_or_too_long(tmp_path, capsys):
    for bad in ("a\\u0000b", "c" * 300):
        p = _study(tmp_path, extra=f'[[controllers]]\nname = "{bad}"\nconfig = "pid_paper"\n')
        _one_line_exit2(capsys, ["run", str(p), "--no-plots", "--out", str(tmp_path / "o")], "controllers[1].name")


def test_out_that_is_a_file_a_link_or_unwritable(tmp_path, capsys):
    p = _study(tmp_path)
    f = tmp_path / "afile"
    f.write_text("x")
    _one_line_exit2(capsys, ["run", str(p), "--out", str(f), "--no-plots"], "not a folder")
    target = tmp_path / "elsewhere"
    target.mkdir()
    link = tmp_path / "link"
    link.symlink_to(target)
    _one_line_exit2(capsys, ["run", str(p), "--out", str(link), "--no-plots"], "symbolic link")
    if os.geteuid() != 0:  # root can write anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        _one_line_exit2(capsys, ["run", str(p), "--out", str(ro / "res"), "--no-plots"], "not writable")
    assert not any(x.name.startswith(".") for x in tmp_path.iterdir())
    assert list(target.iterdir()) == []


def test_own_folder_is_reused_keeping_user_files(tmp_path):
    p = _study(tmp_path)
    out = tmp_path / "res"
    assert main(["run", str(p), "--out", str(out), "--no-plots"]) == 0
    assert (out / MARKER).is_file()
    (out / "notes.txt").write_text("mine")
    assert main(["run", str(p), "--out", str(out), "--no-plots"]) == 0
    assert (out / "notes.txt").read_text() == "mine"
    assert json.loads((out / MARKER).read_text())["files"] == ["metrics.json", "pid-paper.csv"]


def test_result_folders_have_normal_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        out = tmp_path / "res"
        assert main(["run", str(_study(tmp_path)), "--out", str(out), "--no-plots"]) == 0
        assert out.stat().st_mode & 0o777 == 0o755
    finally:
        os.umask(old)


@pytest.mark.parametrize("cmd", [["validate"], ["bode"], ["rlocus"]])
def test_other_commands_follow_the_same_rules(tmp_path, capsys, cmd):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    _one_line_exit2(capsys, [*cmd, "--out", str(out)], "did not write")
    assert (out / "keep.txt").read_text() == "x"


# ---------------------------------------------------------------- 2. compile cache
_BUILD_TINY = (
    "import sys, casadi as ca; from wdr_control.numerics import compile_cache; x = ca.SX.sym('x'); "
    "f = compile_cache.compile_function(ca.Function('wdr_test_fn', [x], [ca.sin(x) * float(sys.argv[1]) + x**2])); "
    "print(float(f(0.5)))"
)


@pytest.mark.parametrize("damage,tag", [("truncate", 2.0), ("empty", 3.0), ("garbage", 4.0)])
def test_damaged_cached_library_is_rebuilt(tmp_path, damage, tag):
    """A library damaged between runs (truncated, empty, garbage) is detected by its recorded
    size and checksum before it is loaded, rebuilt with one line on stderr, and gives the right
    numbers (each run is its own process, as for a user)."""
    env = dict(os.environ, WDR_CONTROL_CACHE=str(tmp_path))
    first = subprocess.run([sys.executable, "-c", _BUILD_TINY, str(tag)], env=env, capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    lib = next(tmp_path.glob("wdr_test_fn_*.so"))
    data = lib.read_bytes()
    lib.write_bytes({"truncate": data[: len(data) // 3], "empty": b"", "garbage": os.urandom(len(data))}[damage])
    again = subprocess.run([sys.executable, "-c", _BUILD_TINY, str(tag)], env=env, capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert again.stderr.count("is damaged (size or checksum); rebuilding") == 1
    assert float(again.stdout) == pytest.approx(tag * np.sin(0.5) + 0.25)


def test_cache_on_another_filesystem_than_tmpdir(tmp_path, monkeypatch):
    """Builds happen inside the cache folder, so no rename crosses file systems."""
    shm = Path("/dev/shm")
    if not shm.is_dir() or os.stat(shm).st_dev == os.stat(tmp_path).st_dev:
        pytest.skip("no second file system here")
    monkeypatch.setenv("TMPDIR", str(shm))
    monkeypatch.setenv("WDR_CONTROL_CACHE", str(tmp_path / "cache"))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)
    x = ca.SX.sym("x")
    f = compile_cache.compile_function(ca.Function("wdr_test_fs", [x], [ca.cos(x) * 5.0]))
    assert float(f(0.0)) == 5.0


@pytest.mark.slow
def test_unwritable_cache_runs_the_pid_study(tmp_path):
    """A cache that cannot be written (here: its parent is a file, which stops root too)
    falls back to a temporary cache with one warning line."""
    blocker = tmp_path / "blocker"
    blocker.write_text("a file, not a folder")
    env = dict(os.environ, WDR_CONTROL_CACHE=str(blocker / "cache"))
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "wdr_control.cli",
            "run",
            str(_study(tmp_path)),
            "--no-plots",
            "--out",
            str(tmp_path / "o"),
        ],
        env=env,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert r.stderr.count("not writable") == 1 and "Traceback" not in r.stderr


@pytest.mark.slow
def test_concurrent_cold_builds_compile_each_artefact_once(tmp_path):
    script = textwrap.dedent("""
        import casadi as ca, sys
        from wdr_control.numerics import compile_cache
        x = ca.SX.sym("x", 30)
        e = x
        for i in range(60):
            e = ca.sin(e) * ca.cos(e + i)
        f = compile_cache.compile_function(ca.Function("wdr_test_concurrent", [x], [ca.jacobian(e, x)]))
        print("BUILDS", compile_cache.BUILD_COUNT.get("wdr_test_concurrent", 0), float(f(ca.DM.ones(30))[0, 0]))
    """)
    env = dict(os.environ, WDR_CONTROL_CACHE=str(tmp_path / "shared"))
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", script], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=300) for p in procs]
    builds = [int(o[0].split()[1]) for o in outs]
    values = [o[0].split()[2] for o in outs]
    assert sorted(builds) == [0, 1], outs
    assert values[0] == values[1]


# ---------------------------------------------------------------- 3. interrupts and faults
def _sigint_default() -> None:
    """A child that can be interrupted even when this test process ignores SIGINT (a job
    started in the background by a non-interactive shell inherits SIG_IGN, and Python then
    installs no KeyboardInterrupt handler)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
@pytest.mark.compile
def test_sigint_during_nmpc_run_exits_130_without_results(tmp_path):
    p = tmp_path / "n.toml"
    p.write_text(
        # long enough that the signal arrives inside the solve loop (a 600 s run takes ~2 s)
        PID_STUDY.format(name="n", duration=6000.0).replace(
            'name = "pid-paper"\nconfig = "pid_paper"', 'name = "nmpc"\nconfig = "nmpc"'
        )
    )
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "wdr_control.cli", "run", str(p), "--no-plots"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        preexec_fn=_sigint_default,
    )
    t0 = time.time()
    line = ""
    while "running nmpc" not in line and time.time() - t0 < 300:
        line = proc.stdout.readline()
        if not line and proc.poll() is not None:
            break
    time.sleep(1.5)  # inside the solve loop
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (proc.returncode, out[-2000:], err[-4000:])
    assert "Traceback" not in err
    assert not (tmp_path / "results").exists()


def test_nan_command_is_a_counted_reported_fault(tmp_path, capsys):
    (tmp_path / "nanctl.py").write_text(
        textwrap.dedent("""
        from wdr_control.controllers import Controller
        class NaNCtl(Controller):
            period_s = 0.5
            def step(self, meas, setpoint):
                return float("nan") if meas.t_s >= 2.0 else 0.1
    """)
    )
    p = _study(tmp_path, extra='[[controllers]]\nname = "nan"\ntype = "python"\nclass = "nanctl:NaNCtl"\n')
    out = tmp_path / "o"
    rc = main(["run", str(p), "--out", str(out), "--no-plots"])
    assert rc == 1
    m = json.loads((out / "metrics.json").read_text())["controllers"]["nan"]
    assert m["faults"] == 6 and m["failed"] and m["warnings"]
    c = np.genfromtxt(out / "nan.csv", delimiter=",", names=True)
    assert np.all(np.isfinite(c["rudder_cmd_deg"]))
    assert "not finite" in capsys.readouterr().out


def test_no_plugins_refuses_python_controllers(tmp_path, capsys):
    p = _study(tmp_path, extra='[[controllers]]\nname = "x"\ntype = "python"\nclass = "nanctl:NaNCtl"\n')
    _one_line_exit2(capsys, ["run", str(p), "--no-plugins", "--out", str(tmp_path / "o")], "--no-plugins")


@pytest.mark.slow
def test_plugin_beside_the_study_imports_from_the_command_line(tmp_path):
    (tmp_path / "mymodule.py").write_text(
        textwrap.dedent("""
        from wdr_control.controllers import Controller, wrap_pi
        class MyController(Controller):
            def step(self, meas, setpoint):
                return 2.0 * wrap_pi(setpoint.at(meas.t_s) - meas.psi_float)
    """)
    )
    p = _study(tmp_path, extra='[[controllers]]\nname = "mine"\ntype = "python"\nclass = "mymodule:MyController"\n')
    other = tmp_path / "elsewhere"
    other.mkdir()
    r = subprocess.run(
        [sys.executable, "-m", "wdr_control.cli", "run", str(p), "--no-plots", "--out", str(tmp_path / "o")],
        cwd=other,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr


# ---------------------------------------------------------------- 4. hostile input
HOSTILE = [
    ("binary", None, b"\x00\xff\xfe binary \x89PNG", "UTF-8"),
    ("latin-1", None, 'name = "caf\xe9"\n'.encode("latin-1"), "UTF-8"),
    ("bom", None, b"\xef\xbb\xbf" + PID_STUDY.format(name="b", duration=5.0).encode(), "byte-order mark"),
    ("huge duration", ("duration_s = 5.0", "duration_s = 1e308"), None, "duration_s"),
    ("huge record", ("dt_s = 0.05", "dt_s = 0.05\nrecord_dt_s = 1e308"), None, "record_dt_s"),
    ("tiny dt", ("dt_s = 0.05", "dt_s = 1e-300"), None, "dt_s"),
    ("record not a multiple", ("dt_s = 0.05", "dt_s = 0.05\nrecord_dt_s = 0.13"), None, "record_dt_s"),
    ("memory", ("duration_s = 5.0", "duration_s = 1e7"), None, "GiB"),
    ("steep waves", ("height_m = 0.2\nlength_m = 8.0", "height_m = 0.9\nlength_m = 4.0"), None, "steepness"),
    ("high waves", ("height_m = 0.2", "height_m = 3.0"), None, "height_m"),
    ("model is a folder", ("dt_s = 0.05", 'dt_s = 0.05\nmodel = "adir.toml"'), None, "folder"),
    ("model is a device", ("dt_s = 0.05", 'dt_s = 0.05\nmodel = "/dev/null"'), None, "regular file"),
    (
        "nmpc period",
        (
            'config = "pid_paper"',
            'config = "pid_paper"\n[[controllers]]\nname = "n"\nconfig = "nmpc"\nperiod_s = 1e308',
        ),
        None,
        "period_s",
    ),
]


@pytest.mark.parametrize("label,rep,raw,needle", HOSTILE, ids=[h[0] for h in HOSTILE])
def test_hostile_study_files(tmp_path, capsys, label, rep, raw, needle):
    (tmp_path / "adir.toml").mkdir()
    p = tmp_path / "h.toml"
    if raw is not None:
        p.write_bytes(raw)
    else:
        text = PID_STUDY.format(name="h", duration=5.0)
        assert rep[0] in text
        p.write_text(text.replace(*rep))
    _one_line_exit2(capsys, ["run", str(p), "--out", str(tmp_path / "o"), "--no-plots"], needle)
    assert not (tmp_path / "o").exists()


def test_oversized_study_file_is_refused_quickly(tmp_path, capsys):
    p = tmp_path / "big.toml"
    p.write_text(PID_STUDY.format(name="big", duration=5.0) + "junk = [" + "1.0, " * 3_000_000 + "]\n")
    t0 = time.perf_counter()
    _one_line_exit2(capsys, ["run", str(p), "--out", str(tmp_path / "o")], "limited")
    assert time.perf_counter() - t0 < 5.0


@pytest.mark.parametrize(
    "bad,needle",
    [("table_n = [[16.12, nan, 16.83],", "table_n"), ("wave_lengths_m = [6.0, 8.0, inf]", "wave_lengths_m")],
)
def test_non_finite_thrust_tables_are_refused(tmp_path, capsys, bad, needle):
    from wdr_control.settings import shipped_file

    text = shipped_file("models", "ocean_rambler").read_text()
    key = bad.split(" =")[0]
    lines = [bad if ln.startswith(key + " =") else ln for ln in text.splitlines()]
    (tmp_path / "boat.toml").write_text("\n".join(lines) + "\n")
    p = _study(tmp_path, extra="")
    p.write_text(p.read_text().replace("dt_s = 0.05", 'dt_s = 0.05\nmodel = "boat.toml"'))
    _one_line_exit2(capsys, ["run", str(p), "--out", str(tmp_path / "o")], needle)


@pytest.mark.parametrize(
    "table",
    [
        "averaged_orbital_ratio_table = [[4.0, 0.6], [8.0, 0.6, 1.0]]",
        "averaged_orbital_ratio_table = [[4.0, 0.6, 3.0], [8.0, 0.6, 1.0]]",
        "averaged_orbital_ratio_table = [[8.0, 0.6, 1.0], [4.0, 0.6, 1.0]]",
        "averaged_orbital_ratio_table = [[4.0, 0.6, 1.0]]\naveraged_orbital_ratio = 0.59",
    ],
)
def test_bad_orbital_ratio_tables_are_refused(tmp_path, capsys, table):
    import re

    from wdr_control.settings import shipped_file

    text = shipped_file("models", "ocean_rambler").read_text()
    text, n = re.subn(r"averaged_orbital_ratio_table = \[.*?\]\]\n", table + "\n", text, flags=re.S)
    assert n == 1
    (tmp_path / "boat.toml").write_text(text)
    p = _study(tmp_path, extra="")
    p.write_text(p.read_text().replace("dt_s = 0.05", 'dt_s = 0.05\nmodel = "boat.toml"'))
    _one_line_exit2(capsys, ["run", str(p), "--out", str(tmp_path / "o")], "averaged_orbital_ratio_table")


@pytest.mark.parametrize("gain", ['"abc"', "-50.0"])
def test_rlocus_checks_gains_like_run(tmp_path, capsys, gain):
    p = _study(tmp_path, extra="")
    p.write_text(p.read_text().replace('config = "pid_paper"', f'config = "pid_paper"\nkp = {gain}'))
    _one_line_exit2(capsys, ["rlocus", str(p), "--no-plots", "--json"], "kp")
    rc = main(["run", str(p), "--no-plots", "--out", str(tmp_path / "o")])
    assert rc == 2


# ---------------------------------------------------------------- 6. precision
def test_csv_round_trips_values(tmp_path):
    from wdr_control.output.writers import write_csv

    cols = {"t_s": np.array([123456.7, 123456.8]), "north_m": np.array([12345.678901234, 1e-17])}
    write_csv(tmp_path / "c.csv", cols)
    back = np.genfromtxt(tmp_path / "c.csv", delimiter=",", names=True)
    assert back["t_s"].tolist() == cols["t_s"].tolist()
    assert back["north_m"].tolist() == cols["north_m"].tolist()


def test_a_lost_interrupt_still_stops_the_run(tmp_path):
    """A Ctrl-C whose KeyboardInterrupt is swallowed (here on purpose) stops the run at the
    next controller sample once the command line's handler is installed."""
    import wdr_control.interrupts as interrupts
    from wdr_control.settings import load_study
    from wdr_control.simulation import simulate

    p = tmp_path / "s.toml"
    p.write_text(PID_STUDY.format(name="s", duration=60.0))
    st = load_study(p)
    old = signal.getsignal(signal.SIGINT)
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal
        interrupts.install()
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.1)
        except KeyboardInterrupt:
            pass  # swallowed, as by a library that catches it
        with pytest.raises(KeyboardInterrupt):
            simulate(st, st.controllers[0])
        simulate(st, st.controllers[0])  # the request is consumed: the next run is not stopped
    finally:
        signal.signal(signal.SIGINT, old)


def test_an_error_raised_by_an_interrupt_exits_130(tmp_path, capsys):
    """CasADi reports a Ctrl-C inside a compiled call as a RuntimeError; with the interrupt
    recorded by the command line's handler that error is an interrupt: exit 130, one line, no
    results folder, no traceback."""
    import wdr_control.interrupts as interrupts

    (tmp_path / "ctrlc.py").write_text(
        textwrap.dedent("""
        import os, signal, time
        from wdr_control.controllers import Controller
        class CtrlC(Controller):
            period_s = 0.5
            def step(self, meas, setpoint):
                if meas.t_s >= 2.0:
                    try:
                        os.kill(os.getpid(), signal.SIGINT)
                        time.sleep(0.1)
                    except KeyboardInterrupt:
                        raise RuntimeError("Error in Function::call: KeyboardInterrupt") from None
                return 0.0
    """)
    )
    p = _study(tmp_path, extra='[[controllers]]\nname = "c"\ntype = "python"\nclass = "ctrlc:CtrlC"\n')
    out = tmp_path / "o"
    old = signal.getsignal(signal.SIGINT)
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal
        rc = main(["run", str(p), "--out", str(out), "--no-plots"])
    finally:
        signal.signal(signal.SIGINT, old)
    assert rc == 130
    assert capsys.readouterr().err.strip().splitlines()[-1] == "wdr-control: interrupted"
    assert not out.exists()
    assert not interrupts.take()  # reported, so consumed: a later run in this process goes on
