"""Property: any input file made by mutating a valid one -- a study, a model (vehicle) file, a
controller file or a sweep file -- is either accepted or refused with one error that names the
file and the key; never a traceback, never a hang, never a leftover folder.

Each example is cheap: a study runs for 2 s of simulated time through the command line; a model
file is read; a controller file is read and its PID / LQI / open-loop controller built; a sweep
file is read and its first scenarios written and checked as studies (none is run).  The four
properties together exercise more than 1,000 generated files (``EXAMPLES``);
``benchmarks/fuzz_hostile.py`` runs the same checks at a larger size and reports the counts.
"""

from __future__ import annotations

import contextlib
import io
import math
import signal
import tempfile
import time
import tomllib
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from wdr_control.cli import main
from wdr_control.errors import ConfigError, WdrControlError
from wdr_control.settings import load_model_file, load_study, shipped_file
from wdr_control.settings.sweep_file import load_sweep

from .conftest import SMALL_STUDY

#: generated files per kind in the suite (benchmarks/fuzz_hostile.py takes more)
EXAMPLES = {"study": 350, "model": 500, "controller": 300, "sweep": 400}
#: longest an example may take (s) before it counts as a hang
HANG_S = 30.0
#: phrases of errors about a file as a whole (no key to name): syntax, encoding, size, nesting
WHOLE_FILE = ("not valid TOML", "not UTF-8", "byte-order mark", "nested too deeply", "input files are limited")

BASE = """name = "p"
duration_s = 2.0
dt_s = 0.05
record_dt_s = 0.1
[waves]
height_m = 0.2
length_m = 8.0
direction_deg = 10.0
[current]
speed_mps = 0.1
direction_deg = 90.0
acts_on = "float"
[initial]
heading_float_deg = 0.0
heading_glider_deg = 5.0
[setpoint]
target = "float"
heading_deg = 20.0
[sensors]
heading_std_deg = 0.5
seed = 3
[[controllers]]
name = "pid-paper"
config = "pid_paper"
[[controllers]]
name = "steps"
type = "open-loop"
rudder_deg = [[0.0, 0.0], [1.0, 10.0]]
"""

#: the sweep's base study: cheap to read (its scenarios are written and read, never run)
SWEEP_BASE = """name = "b"
duration_s = 2.0
dt_s = 0.05
[waves]
height_m = 0.2
length_m = 8.0
[current]
speed_mps = 0.1
[setpoint]
heading_deg = 20.0
[[controllers]]
name = "pid-paper"
config = "pid_paper"
[[controllers]]
name = "steps"
type = "open-loop"
rudder_deg = [[0.0, 0.0], [1.0, 10.0]]
"""

SWEEP = """name = "fz"
base = "b.toml"
controllers = ["pid-paper", "steps"]
samples = 2
seed = 5
[fixed]
"duration_s" = 2.0
[vary]
"waves.height_m" = { uniform = [0.1, 0.3] }
"waves.length_m" = { normal = [8.0, 1.0] }
"current.acts_on" = { choice = ["float", "both"] }
"sensors.seed" = { integers = [0, 1000] }
"setpoint.heading_deg" = [30.0, 90.0]
"plant.scale.rudder.lift_slope_per_rad" = { uniform = [0.7, 1.3] }
[criteria]
settling_time_s = 90.0
overshoot_deg = 3.0
max_failure_fraction = 0.01
"""

ODD = [
    "-1",
    "0",
    "1e-300",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-inf",
    '"abc"',
    '""',
    "true",
    "[]",
    "{}",
    "[1, 2]",
    "[[0.0, 1.0], [0.5, -1.0]]",
    '"\\u0000"',
    '"../.."',
    '"/tmp"',
    '"."',
    "3",
    "0.13",
    "2.5",
    "1e7",
    "-0.0",
    "12",
    "0.9",
    '"both"',
    '"glider"',
    '"nmpc"',
    '"python"',
    "1970-01-01",
    "[1.0, nan]",
    "1180591620717411303424",
    "[" * 40 + "]" * 40,
]
#: values a sweep file meets in [vary] in particular
SWEEP_ODD = ODD + [
    "{ uniform = [0.3, 0.1] }",
    "{ uniform = [-1e308, 1e308] }",
    "{ normal = [0.0, -1.0] }",
    "{ normal = [1e308, 1e308] }",
    "{ integers = [0, 1180591620717411303424] }",
    "{ integers = [0.5, 2] }",
    "{ choice = [] }",
    "{ choice = [1, nan] }",
    "{ gamma = [1.0, 2.0] }",
    "{ uniform = [0.1, 0.3], normal = [0, 1] }",
    '["float", "sideways"]',
    "[1e300, -1e300]",
]
RAW_BYTES = [b"\xff", b"\x00", b"\xef\xbb\xbf", b"\xc3", b"[", b"]]", b"=", b"\n[[controllers]]\n", b'"', b"\n[x]\n"]


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(v)


def flat_toml(doc: dict, prefix: str = "") -> str:
    """A parsed TOML document written one ``key = value`` per line (no comments, no multi-line
    arrays), so that each line can be mutated on its own."""
    scalars = [f"{k} = {_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    head = [f"[{prefix}]"] if prefix and scalars else []
    out = head + scalars
    for k, v in doc.items():
        if isinstance(v, dict):
            out.append(flat_toml(v, f"{prefix}.{k}" if prefix else k))
    return "\n".join(out)


def _flat_file(kind: str, name: str) -> str:
    return flat_toml(tomllib.loads(shipped_file(kind, name).read_text())) + "\n"


MODEL = _flat_file("models", "ocean_rambler")
CONTROLLERS = {"pid": _flat_file("controllers", "pid_paper"), "lqi": _flat_file("controllers", "lqi")}
CONTROLLERS["open-loop"] = 'type = "open-loop"\nrudder_deg = [[0.0, 0.0], [1.0, 10.0]]\nperiod_s = 0.5\n'

TABLES = {
    "study": ["[waves]", "[plant]", "[[controllers]]", "[setpoint.x]", "[plant.scale]", "[sensors]"],
    "model": ["[vehicle]", "[hydro]", "[hydro.float]", "[rudder]", "[thrust]", "[options]", "[windage]", "[x]"],
    "controller": ["[x]", "[lqi]", "[[controllers]]", "[type]"],
    "sweep": ["[vary]", "[fixed]", "[criteria]", "[vary.x]", '[vary."waves.height_m"]', "[[vary]]"],
}


@st.composite
def mutated(draw, text: str, kind: str, odd: list[str] = ODD) -> bytes:
    """``text`` with 1-2 line mutations (a value replaced, a line dropped or repeated, a key
    renamed, a table header inserted) and sometimes a raw byte inserted."""
    lines = text.splitlines()
    value_lines = [i for i, ln in enumerate(lines) if " = " in ln]
    for _ in range(draw(st.integers(1, 2))):
        what = draw(st.sampled_from(["value", "value", "drop", "dup", "key", "table"]))
        i = draw(st.sampled_from(value_lines))
        key = lines[i].split(" = ")[0]
        if what == "value":
            lines[i] = f"{key} = {draw(st.sampled_from(odd))}"
        elif what == "drop":
            lines[i] = ""
        elif what == "dup":
            lines.insert(i, lines[i])
        elif what == "key":
            lines[i] = lines[i].replace(key, key + draw(st.sampled_from(["_x", "s", "_deg", '"', "."])), 1)
        else:
            lines.insert(i, draw(st.sampled_from(TABLES[kind])))
    data = "\n".join(lines).encode()
    if draw(st.integers(0, 4)) == 0:
        pos = draw(st.integers(0, len(data)))
        data = data[:pos] + draw(st.sampled_from(RAW_BYTES)) + data[pos:]
    return data


class HangError(Exception):
    """An example ran longer than :data:`HANG_S`."""


@contextlib.contextmanager
def bounded(seconds: float = HANG_S) -> Iterator[None]:
    """Raise :class:`HangError` in the block after ``seconds`` (SIGALRM; main thread only)."""

    def alarm(signum, frame):
        raise HangError(f"example took longer than {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def assert_names_file_and_key(exc: WdrControlError, files: tuple[Path, ...]) -> None:
    """A refusal of a hostile file: a :class:`ConfigError` naming one of ``files`` and a key,
    or the file alone for a problem with the file as a whole (syntax, encoding, size)."""
    assert isinstance(exc, ConfigError), f"{type(exc).__name__}: {exc}"
    assert exc.path is not None and Path(exc.path).resolve() in {f.resolve() for f in files}, str(exc)
    assert exc.key or any(w in exc.message for w in WHOLE_FILE), str(exc)
    assert "\n" not in str(exc), str(exc)


# ------------------------------------------------------------------ the checks (also for the benchmark)
def check_study(data: bytes, folder: Path) -> str:
    """Run a mutated study for 2 s through the command line: exit 0 with complete results, or
    exit 2 with one line naming the file and a key, and no results folder."""
    study = folder / "s.toml"
    study.write_bytes(data)
    out = folder / "out"
    err, std = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std), bounded():
        rc = main(["run", str(study), "--out", str(out), "--no-plots", "--no-plugins"])
    lines = [ln for ln in err.getvalue().splitlines() if not ln.startswith("wdr-control: compil")]
    assert "Traceback" not in err.getvalue()
    if rc == 0:
        names = {p.name for p in out.iterdir()}
        assert "metrics.json" in names
        ctl = list(tomllib.loads(data.decode())["controllers"])
        assert {f"{c['name']}.csv" for c in ctl} <= names
        outcome = "accepted"
    else:
        assert rc == 2, (rc, err.getvalue())
        assert len(lines) == 1 and lines[0].startswith("wdr-control: error: "), err.getvalue()
        line = lines[0]
        where = line[len("wdr-control: error: ") :].split(": ")[0]
        assert Path(where).is_file(), line  # the study, or a file it names
        assert ": key '" in line or any(w in line for w in WHOLE_FILE), line
        assert not out.exists()
        outcome = "refused"
    leftovers = [p.name for p in folder.iterdir() if p.name not in ("s.toml", "out")]
    assert leftovers == []
    return outcome


def check_model(data: bytes, folder: Path) -> str:
    """Read a mutated model file: a model with finite parameters, or a ConfigError naming it."""
    path = folder / "boat.toml"
    path.write_bytes(data)
    try:
        with bounded():
            m = load_model_file(path)
    except WdrControlError as exc:
        assert_names_file_and_key(exc, (path,))
        return "refused"
    for f in ("m_F", "m_G", "Iz_F", "Iz_G", "W", "L", "S", "rho", "CL_slope", "rudder_arm"):
        v = getattr(m, f)
        assert math.isfinite(v) and v > 0, (f, v)
    return "accepted"


CONTROLLER_STUDY = SMALL_STUDY.format(name="c", duration=2.0) + '[[controllers]]\nname = "c"\nconfig = "ctl.toml"\n'


def check_controller(data: bytes, folder: Path) -> str:
    """Read a study whose controller file is mutated and build its controller (PID, LQI or
    open loop; an NMPC is read, not built: it compiles C): the controller, or a ConfigError
    naming the controller file or the study, and a key."""
    from wdr_control.simulation import make_controller

    ctl, study = folder / "ctl.toml", folder / "s.toml"
    ctl.write_bytes(data)
    study.write_text(CONTROLLER_STUDY)
    try:
        with bounded():
            s = load_study(study)
            spec = s.controllers[0]
            if spec.type == "nmpc":
                event("nmpc: read only")
                return "accepted"
            make_controller(spec, s, allow_plugins=False)
    except WdrControlError as exc:
        assert_names_file_and_key(exc, (ctl, study))
        return "refused"
    return "accepted"


def check_sweep(data: bytes, folder: Path) -> str:
    """Read a mutated sweep file and write and check its first two scenarios as studies (none is
    run): a sweep, or a ConfigError naming the sweep file (or its base study) and a key."""
    from wdr_control.sweep.run import prepare_cases

    base, path = folder / "b.toml", folder / "sw.toml"
    base.write_text(SWEEP_BASE)
    path.write_bytes(data)
    out = folder / "out"
    out.mkdir()
    try:
        with bounded():
            spec = load_sweep(path)
            prepare_cases(spec, out, list(range(min(spec.n_scenarios, 2))))
    except WdrControlError as exc:
        assert_names_file_and_key(exc, (path, base))
        return "refused"
    return "accepted"


CHECKS = {"study": check_study, "model": check_model, "controller": check_controller, "sweep": check_sweep}


def strategy(kind: str):
    """The hostile files of one kind."""
    if kind == "study":  # no "nmpc": a 2 s closed loop of it would compile C on a cold cache
        return mutated(BASE, "study", [v for v in ODD if v != '"nmpc"'])
    if kind == "model":
        return mutated(MODEL, "model")
    if kind == "controller":
        return st.sampled_from(sorted(CONTROLLERS)).flatmap(lambda t: mutated(CONTROLLERS[t], "controller"))
    return mutated(SWEEP, "sweep", SWEEP_ODD)


def run_one(kind: str, data: bytes) -> tuple[str, float]:
    """One example in a fresh temporary folder: (outcome, seconds)."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"wdr-fuzz-{kind}-") as tmp:
        outcome = CHECKS[kind](data, Path(tmp))
    return outcome, time.perf_counter() - t0


# ------------------------------------------------------------------ the properties
def _settings(kind: str):
    return settings(
        max_examples=EXAMPLES[kind],
        deadline=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
    )


@pytest.mark.slow
@_settings("study")
@given(data=strategy("study"))
def test_mutated_studies_run_or_fail_cleanly(data):
    event(run_one("study", data)[0])


@pytest.mark.slow
@_settings("model")
@given(data=strategy("model"))
def test_mutated_model_files_load_or_fail_cleanly(data):
    event(run_one("model", data)[0])


@pytest.mark.slow
@_settings("controller")
@given(data=strategy("controller"))
def test_mutated_controller_files_build_or_fail_cleanly(data):
    event(run_one("controller", data)[0])


@pytest.mark.slow
@_settings("sweep")
@given(data=strategy("sweep"))
def test_mutated_sweep_files_load_or_fail_cleanly(data):
    event(run_one("sweep", data)[0])


def test_the_fuzz_covers_more_than_1000_files_of_every_kind():
    """The suite's budget: at least 1,000 hostile files over the four kinds, each kind fuzzed."""
    assert sum(EXAMPLES.values()) >= 1000 and min(EXAMPLES.values()) >= 300
    for _kind, text in (("model", MODEL), ("sweep", SWEEP), *((f"controller {t}", c) for t, c in CONTROLLERS.items())):
        tomllib.loads(text)  # the bases themselves are valid TOML ...
    base = Path(tempfile.mkdtemp(prefix="wdr-fuzz-base-"))
    try:  # ... and valid files: a refusal of a mutant is about the mutation
        assert check_model(MODEL.encode(), base) == "accepted"
        for c in CONTROLLERS.values():
            assert check_controller(c.encode(), base) == "accepted"
        assert check_sweep(SWEEP.encode(), base) == "accepted"
    finally:
        import shutil

        shutil.rmtree(base)
