"""Nothing outside the results folder is deleted or written; sweeps survive killed workers,
killed parents, bad rows and full disks; the local Dask cluster is private (issue 20, sections
2, 3 Dask and 5).

Tiny studies (the paper PID, a few seconds) and tiny sweeps keep this file fast.
"""

import errno
import json
import os
import shlex
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from wdr_control.cli import main
from wdr_control.output import folders
from wdr_control.output.folders import LOCK, MARKER
from wdr_control.sweep import read_runs
from wdr_control.sweep.run import STOP_AFTER_ENV

from .conftest import SMALL_STUDY

STUDY = SMALL_STUDY
PID = '[[controllers]]\nname = "{name}"\nconfig = "pid_paper"\n'


def _study(tmp_path, name="s", duration=5.0, controllers=("pid-paper",)):
    p = tmp_path / f"{name}.toml"
    p.write_text(STUDY.format(name=name, duration=duration) + "".join(PID.format(name=c) for c in controllers))
    return p


def _sweep_file(tmp_path, samples=2, duration=5.0, controllers=("pid-paper",), name="tiny"):
    base = _study(tmp_path, name=f"{name}-base", duration=duration, controllers=controllers)
    p = tmp_path / f"{name}.toml"
    p.write_text(
        f'name = "{name}"\nbase = "{base}"\nsamples = {samples}\nseed = 3\n'
        '[vary]\n"sensors.seed" = { integers = [0, 1000] }\n"waves.height_m" = { uniform = [0.15, 0.25] }\n'
    )
    return p


def _sweep_argv(sweep, out, *extra):
    return ["sweep", str(sweep), "--out", str(out), "--no-plots", "--no-progress", *extra]


def _one_line_exit2(capsys, argv, *needles):
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2, err
    assert len(err) == 1, err
    for n in needles:
        assert n in err[0], err[0]
    return err[0]


def _env():
    return dict(os.environ, PYTHONUNBUFFERED="1")


def _cli(*argv, cwd, **kw):
    return subprocess.Popen(
        [sys.executable, "-m", "wdr_control.cli", *map(str, argv)],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
        start_new_session=True,
        **kw,
    )


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return True


def _children(pid: int) -> list[int]:
    import psutil

    try:
        return [c.pid for c in psutil.Process(pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


# ---------------------------------------------------------------- the marker is untrusted
@pytest.mark.parametrize("form", ["legacy", "commands"])
@pytest.mark.parametrize("how", ["dotdot", "absolute", "through_link"])
def test_marker_never_deletes_outside_the_folder(tmp_path, capsys, how, form):
    p = _study(tmp_path)
    out = tmp_path / "o"
    assert main(["run", str(p), "--out", str(out), "--no-plots"]) == 0
    victim = tmp_path / "v.txt"
    victim.write_text("precious")
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "x").write_text("precious too")
    name = {"dotdot": "../v.txt", "absolute": str(victim), "through_link": "sub/x"}[how]
    if how == "through_link":
        (out / "sub").symlink_to(outside)
    files = [name, "metrics.json", "pid-paper.csv"]
    doc = {"files": files} if form == "legacy" else {"files": files, "commands": {"run": files}}
    (out / MARKER).write_text(json.dumps(doc))
    # a study with another controller: the old CSV is stale and removed, the crafted name never
    p2 = _study(tmp_path, controllers=("other",))
    capsys.readouterr()
    assert main(["run", str(p2), "--out", str(out), "--no-plots"]) == 0
    assert victim.read_text() == "precious" and (outside / "x").read_text() == "precious too"
    marker = json.loads((out / MARKER).read_text())
    assert name not in marker["files"] and "other.csv" in marker["files"]
    assert not (out / "pid-paper.csv").exists() or form == "legacy"  # an old marker's files are never removed


def test_a_result_name_that_is_a_link_is_replaced_not_written_through(tmp_path):
    p = _study(tmp_path)
    out = tmp_path / "o"
    assert main(["run", str(p), "--out", str(out), "--no-plots"]) == 0
    mine = tmp_path / "mine.json"
    mine.write_text("my data")
    (out / "metrics.json").unlink()
    (out / "metrics.json").symlink_to(mine)
    assert main(["run", str(p), "--out", str(out), "--no-plots"]) == 0
    assert mine.read_text() == "my data"
    assert not (out / "metrics.json").is_symlink() and json.loads((out / "metrics.json").read_text())["study"] == "s"


def test_marker_that_is_a_link_is_no_marker(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    fake = tmp_path / "fake"
    fake.write_text(json.dumps({"files": ["thesis.tex"]}))
    (out / MARKER).symlink_to(fake)
    (out / "thesis.tex").write_text("x")
    _one_line_exit2(capsys, ["run", str(_study(tmp_path)), "--out", str(out), "--no-plots"], "did not write")
    assert (out / "thesis.tex").read_text() == "x"


def test_symlinked_cases_folder_is_never_written_through(tmp_path, capsys):
    sweep = _sweep_file(tmp_path)
    out = tmp_path / "o"
    assert main(_sweep_argv(sweep, out, "--workers", "1")) == 0
    user = tmp_path / "user"
    user.mkdir()
    (user / "0.toml").write_text("my notes")
    for f in (out / "cases").iterdir():
        f.unlink()
    (out / "cases").rmdir()
    (out / "cases").symlink_to(user)
    capsys.readouterr()
    _one_line_exit2(capsys, _sweep_argv(sweep, out, "--workers", "1"), str(out / "cases"), "symbolic link")
    assert (user / "0.toml").read_text() == "my notes" and sorted(p.name for p in user.iterdir()) == ["0.toml"]


# ---------------------------------------------------------------- locks
_HOLD = """
import sys, time
from wdr_control.output.folders import results_folder
with results_folder(sys.argv[1], sys.argv[2]):
    print("held", flush=True)
    time.sleep(60)
"""


@pytest.mark.parametrize("command", ["sweep", "run"])
def test_a_second_command_into_a_locked_folder_stops_naming_the_holder(tmp_path, capsys, command):
    sweep = _sweep_file(tmp_path)
    out = tmp_path / "o"
    assert main(_sweep_argv(sweep, out, "--workers", "1")) == 0
    before = (out / "runs.csv").read_text()
    holder = subprocess.Popen([sys.executable, "-c", _HOLD, str(out), "sweep"], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        capsys.readouterr()
        argv = (
            _sweep_argv(sweep, out, "--workers", "1")
            if command == "sweep"
            else ["run", str(_study(tmp_path)), "--out", str(out), "--no-plots", "--force"]
        )
        line = _one_line_exit2(capsys, argv, "in use by another wdr-control", f"pid {holder.pid}")
        assert str(out) in line
    finally:
        holder.kill()
        holder.wait()
    assert (out / "runs.csv").read_text() == before  # no row written twice, none lost


@pytest.mark.slow
def test_two_sweeps_at_once_give_each_row_once(tmp_path):
    sweep = _sweep_file(tmp_path, samples=3)
    out = tmp_path / "o"
    a = _cli(*_sweep_argv(sweep, out, "--workers", "1"), cwd=tmp_path)
    b = _cli(*_sweep_argv(sweep, out, "--workers", "1"), cwd=tmp_path)
    ra, rb = a.communicate(timeout=300), b.communicate(timeout=300)
    codes = sorted([a.returncode, b.returncode])
    assert codes in ([0, 2], [0, 0]), (codes, ra[1][-2000:], rb[1][-2000:])
    if codes == [0, 2]:
        err = (ra if a.returncode == 2 else rb)[1].strip().splitlines()
        assert len(err) == 1 and "in use by another wdr-control" in err[0], err
    keys = [(r["scenario"], r["controller"]) for r in read_runs(out / "runs.csv")]
    assert sorted(keys) == [(i, "pid-paper") for i in range(3)]
    assert json.loads((out / "summary.json").read_text())["controllers"]["pid-paper"]["runs"] == 3


# ---------------------------------------------------------------- commands sharing a folder
@pytest.mark.slow
def test_rlocus_after_bode_keeps_the_bode_figures(tmp_path):
    out = tmp_path / "analysis"
    assert main(["bode", "--out", str(out)]) == 0
    assert main(["rlocus", "--out", str(out)]) == 0
    assert {"bode_float_lag.png", "bode_loops.png", "rlocus_pid.png"} <= {p.name for p in out.iterdir()}
    m = json.loads((out / MARKER).read_text())["commands"]
    assert m["bode"] == ["bode_float_lag.png", "bode_loops.png"] and m["rlocus"] == ["rlocus_pid.png"]


def test_commands_replace_only_their_own_files(tmp_path):
    """The rule behind the Bode test, without the analysis: each command's files are its own."""
    out = tmp_path / "o"
    for command, files in (("bode", ["a.png", "b.png"]), ("rlocus", ["c.png"]), ("bode", ["a.png"])):
        folders.use_command(command)
        try:
            with folders.staged_dir(out) as tmp:
                for f in files:
                    (tmp / f).write_text(command)
        finally:
            folders.use_command("run")
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["a.png", "c.png"]
    assert folders.read_marker(out) == {"bode": ["a.png"], "rlocus": ["c.png"]}


def test_run_into_a_sweep_folder_is_refused_without_force(tmp_path, capsys):
    sweep = _sweep_file(tmp_path)
    out = tmp_path / "o"
    assert main(_sweep_argv(sweep, out, "--workers", "1")) == 0
    keep = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file() and p.name not in (MARKER, LOCK)}
    capsys.readouterr()
    p = _study(tmp_path)
    _one_line_exit2(capsys, ["run", str(p), "--out", str(out), "--no-plots"], str(out), "wdr-control sweep", "--force")
    assert main(["run", str(p), "--out", str(out), "--no-plots", "--force"]) == 0
    for name, data in keep.items():  # the sweep's results are all kept
        assert (out / name).read_bytes() == data, name
    assert (out / "metrics.json").is_file() and len(list((out / "cases").iterdir())) == 2
    # and the sweep's resume still sees its rows
    capsys.readouterr()
    assert main(_sweep_argv(sweep, out, "--workers", "1", "--resume", "--force")) == 0
    assert "2 done, 0 to run" in capsys.readouterr().out


def test_a_failed_run_leaves_no_folder(tmp_path, capsys, monkeypatch):
    """A full disk while writing the results: one line, no results folder, no staging folder."""
    import wdr_control.runner as runner

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "x"))

    monkeypatch.setattr(runner, "write_json", full)
    monkeypatch.chdir(tmp_path)
    _one_line_exit2(capsys, ["run", str(_study(tmp_path)), "--no-plots"], "No space left on device", "disk is full")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


# ---------------------------------------------------------------- numeric-looking names
def test_controllers_named_nan_and_007_keep_their_rows(tmp_path, capsys, monkeypatch):
    sweep = _sweep_file(tmp_path, controllers=("nan", "007"))
    out = tmp_path / "o"
    monkeypatch.setenv(STOP_AFTER_ENV, "1")
    assert main(_sweep_argv(sweep, out, "--workers", "1")) == 130
    monkeypatch.delenv(STOP_AFTER_ENV)
    capsys.readouterr()
    assert main(_sweep_argv(sweep, out, "--workers", "1", "--resume", "--json")) == 0
    assert "1 done, 1 to run" in capsys.readouterr().err
    s = json.loads((out / "summary.json").read_text())["controllers"]
    assert s["nan"]["runs"] == 2 and s["007"]["runs"] == 2
    assert {r["controller"] for r in read_runs(out / "runs.csv")} == {"nan", "007"}


# ---------------------------------------------------------------- interrupts and killed processes
def test_resume_hint_after_ctrl_c_of_a_seed_sweep_resumes(tmp_path, capsys, monkeypatch):
    sweep = _sweep_file(tmp_path, samples=3)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv(STOP_AFTER_ENV, "1")
    argv = ["sweep", str(sweep), "--seed", "5", "--workers", "1", "--no-plots", "--no-progress", "--no-plugins"]
    assert main(argv) == 130
    out = capsys.readouterr().out
    hint = next(line for line in out.splitlines() if line.startswith("continue with: "))
    argv = shlex.split(hint[len("continue with: ") :])
    assert argv[:2] == ["wdr-control", "sweep"] and "--seed" in argv and argv[argv.index("--seed") + 1] == "5"
    assert "--no-plugins" in argv and argv[-1] == "--resume"
    monkeypatch.delenv(STOP_AFTER_ENV)
    assert main([*argv[1:], "--no-plots", "--no-progress"]) == 0
    assert "1 done, 2 to run" in capsys.readouterr().out
    rows = read_runs(tmp_path / "results" / "tiny-seed5" / "runs.csv")
    assert sorted(r["scenario"] for r in rows) == [0, 1, 2]


def _wait_for(cond, timeout, step=0.1):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if cond():
            return True
        time.sleep(step)
    return cond()


def _start_pool_sweep(tmp_path, samples=6, duration=300.0, *extra):
    sweep = _sweep_file(tmp_path, samples=samples, duration=duration)
    out = tmp_path / "o"
    proc = _cli(*_sweep_argv(sweep, out, "--workers", "2", *extra), cwd=tmp_path)
    assert _wait_for(lambda: len(_children(proc.pid)) >= 2 or proc.poll() is not None, 60), "no workers started"
    return proc, out


def _workers_of(pid):
    import psutil

    out = []
    for c in _children(pid):
        try:
            if "spawn_main" in " ".join(psutil.Process(c).cmdline()):
                out.append(c)
        except psutil.NoSuchProcess:
            pass
    return out


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["local", "dask"])
def test_workers_exit_when_the_sweep_is_killed(tmp_path, engine):
    if engine == "dask":
        pytest.importorskip("distributed")
    proc, _ = _start_pool_sweep(tmp_path, 6, 300.0, "--engine", engine)
    assert _wait_for(lambda: len(_workers_of(proc.pid)) == 2, 60), _workers_of(proc.pid)
    time.sleep(1.0)  # the workers are running scenarios
    workers = _workers_of(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=30)
    assert _wait_for(lambda: not any(_alive(w) for w in workers), 10), [w for w in workers if _alive(w)]


@pytest.mark.slow
def test_sigterm_is_handled_like_ctrl_c(tmp_path):
    proc, out = _start_pool_sweep(tmp_path, samples=8, duration=60.0)
    assert _wait_for(lambda: len(read_runs(out / "runs.csv")) >= 1 or proc.poll() is not None, 120)
    workers = _workers_of(proc.pid)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143, (proc.returncode, stderr[-3000:])
    assert "Traceback" not in stderr and "continue with: wdr-control sweep" in stdout
    assert len(read_runs(out / "runs.csv")) >= 1
    assert _wait_for(lambda: not any(_alive(w) for w in workers), 10)


@pytest.mark.slow
def test_sigterm_of_run_leaves_nothing_and_exits_143(tmp_path):
    p = _study(tmp_path, duration=60000.0)
    proc = _cli("run", p, "--no-plots", cwd=tmp_path)
    assert "running pid-paper" in proc.stdout.readline()
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, (proc.returncode, err[-3000:])
    assert "Traceback" not in err
    assert sorted(x.name for x in tmp_path.iterdir()) == ["s.toml"]  # no results, no staging folder


@pytest.mark.slow
def test_a_killed_worker_keeps_the_finished_rows(tmp_path):
    proc, out = _start_pool_sweep(tmp_path, samples=8, duration=60.0)
    assert _wait_for(lambda: len(read_runs(out / "runs.csv")) >= 1 or proc.poll() is not None, 120)
    workers = _workers_of(proc.pid)
    assert workers
    os.kill(workers[0], signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=60)
    err = stderr.strip().splitlines()
    assert proc.returncode == 2, (proc.returncode, stderr[-3000:])
    assert len(err) == 1 and "a worker process died" in err[0] and "--resume" in err[0], err
    assert "continue with: wdr-control sweep" in stdout
    rows = read_runs(out / "runs.csv")
    assert len(rows) >= 1 and len({r["scenario"] for r in rows}) == len(rows)
    assert _wait_for(lambda: not any(_alive(w) for w in workers), 10)


# ---------------------------------------------------------------- resume on a damaged runs.csv
def test_resume_drops_bad_rows_with_a_warning_and_runs_them_again(tmp_path, capsys):
    sweep = _sweep_file(tmp_path, samples=4)
    out = tmp_path / "o"
    assert main(_sweep_argv(sweep, out, "--workers", "1")) == 0
    good = read_runs(out / "runs.csv")
    lines = (out / "runs.csv").read_text().splitlines(keepends=True)
    header, rows = lines[0], lines[1:]
    by_scenario = {int(line.split(",")[0]): line for line in rows}
    damaged = [
        header,
        by_scenario[0],
        by_scenario[1].rstrip("\n").rsplit(",", 3)[0] + "\n",  # short
        by_scenario[2].rstrip("\n") + ",extra,cells\n",  # extra
        'garbage\x00,"unclosed\n',  # garbage
        "x" + by_scenario[3],  # scenario 'x3'
    ]
    (out / "runs.csv").write_text("".join(damaged))
    capsys.readouterr()
    assert main(_sweep_argv(sweep, out, "--workers", "1", "--resume")) == 0
    cap = capsys.readouterr()
    warnings = [w for w in cap.err.splitlines() if "warning" in w]
    assert len(warnings) >= 3 and all(str(out / "runs.csv") in w and "line " in w for w in warnings), cap.err
    assert "1 done, 3 to run" in cap.out
    key = ("scenario", "controller")
    assert sorted(tuple(r[k] for k in key) for r in read_runs(out / "runs.csv")) == sorted(
        tuple(r[k] for k in key) for r in good
    )


# ---------------------------------------------------------------- full disk, big grids, workers
def test_a_full_disk_during_a_sweep_is_one_line_and_no_torn_row(tmp_path, capsys, monkeypatch):
    import wdr_control.sweep.run as sweep_run

    sweep = _sweep_file(tmp_path)
    out = tmp_path / "o"

    def full(fd, data):
        os.write(fd, data[: len(data) // 2])  # half the row, then the disk is full
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(sweep_run, "_write", full)
    _one_line_exit2(capsys, _sweep_argv(sweep, out, "--workers", "1"), "No space left on device")
    text = (out / "runs.csv").read_text()
    assert text.count("\n") == 1 and text.endswith("\n")  # the header alone: nothing half-written


@pytest.mark.slow
def test_a_huge_grid_starts_running_at_once(tmp_path, capsys, monkeypatch):
    """100 000 scenarios: the case files are written as scenarios are submitted, not all first."""
    sweep = _sweep_file(tmp_path, samples=100)
    sweep.write_text(sweep.read_text() + '"initial.heading_float_deg" = ' + str([i * 0.36 for i in range(1000)]) + "\n")
    out = tmp_path / "o"
    monkeypatch.setenv(STOP_AFTER_ENV, "1")
    t0 = time.perf_counter()
    assert main(_sweep_argv(sweep, out, "--workers", "1")) == 130
    wall = time.perf_counter() - t0
    assert "100000 scenarios" in capsys.readouterr().out
    assert len(list((out / "cases").iterdir())) <= 2
    assert wall < 15, wall  # writing and checking every case file first took minutes


@pytest.mark.parametrize("n", ["100000", str(4 * len(os.sched_getaffinity(0)) + 1)])
def test_workers_has_an_upper_bound(tmp_path, capsys, n):
    _one_line_exit2(capsys, _sweep_argv(_sweep_file(tmp_path), tmp_path / "o", "--workers", n), "--workers", n)
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------- Dask
@pytest.mark.slow
def test_bad_schedulers_fail_fast_in_one_line(tmp_path, capsys):
    pytest.importorskip("distributed")
    sweep = _sweep_file(tmp_path)
    t0 = time.perf_counter()
    _one_line_exit2(capsys, _sweep_argv(sweep, tmp_path / "a", "--scheduler", "tcp://127.0.0.1:9"), "--scheduler")
    assert time.perf_counter() - t0 < 20
    _one_line_exit2(capsys, _sweep_argv(sweep, tmp_path / "b", "--scheduler", "foo"), "--scheduler", "foo")


_PLAIN_CLIENT = textwrap.dedent(
    """
    import sys, os
    from distributed import Client
    try:
        c = Client(sys.argv[1], timeout=5)
        print("RAN", c.run(os.getpid))
    except Exception as exc:
        print("REFUSED", type(exc).__name__)
    """
)


@pytest.mark.slow
def test_local_dask_cluster_is_tls_and_serves_no_dashboard():
    pytest.importorskip("distributed")
    psutil = pytest.importorskip("psutil")
    from wdr_control.sweep.engines import local_cluster

    cluster = local_cluster(1)
    try:
        addr = cluster.scheduler_address
        assert addr.startswith("tls://127.0.0.1:"), addr
        for other in (addr.replace("tls://", "tcp://"), addr):  # plain TCP; TLS without the certificate
            argv = [sys.executable, "-c", _PLAIN_CLIENT, other]
            res = subprocess.run(argv, capture_output=True, text=True, timeout=60)
            assert "REFUSED" in res.stdout and "RAN" not in res.stdout, (other, res.stdout, res.stderr[-2000:])
        mine = {os.getpid(), *(p.pid for p in psutil.Process().children(recursive=True))}
        ports = {c.laddr.port for c in psutil.net_connections("tcp") if c.status == "LISTEN" and c.pid in mine}
        assert 8787 not in ports, ports
    finally:
        cluster.close()


def test_local_dask_cluster_start_is_tried_again_once(monkeypatch):
    """distributed's event-loop thread gets 10 s to start and asserts after that (seen once on a
    busy machine): the local cluster is started once more, then the failure is one clear error."""
    distributed = pytest.importorskip("distributed")
    from wdr_control.errors import WdrControlError
    from wdr_control.sweep.engines import CLUSTER_ATTEMPTS, local_cluster

    calls = []

    def flaky(**options):
        calls.append(options)
        if len(calls) < 2:
            raise AssertionError
        return "cluster"

    monkeypatch.setattr(distributed, "LocalCluster", flaky)
    assert local_cluster(1) == "cluster" and len(calls) == 2

    def broken(**options):
        raise AssertionError

    monkeypatch.setattr(distributed, "LocalCluster", broken)
    with pytest.raises(WdrControlError, match=f"did not start \\({CLUSTER_ATTEMPTS} attempts\\)"):
        local_cluster(1)
