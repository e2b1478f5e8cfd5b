"""Property: any study file made by mutating a valid one either runs (exit 0, complete
results) or is refused with one line and exit 2 -- never a traceback, never a leftover folder."""

import contextlib
import io
import tomllib
from pathlib import Path

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from wdr_control.cli import main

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
LINES = BASE.splitlines()
VALUE_LINES = [i for i, ln in enumerate(LINES) if " = " in ln]

ODD_VALUES = st.sampled_from(
    [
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
    ]
)
RAW_BYTES = st.sampled_from([b"\xff", b"\x00", b"\xef\xbb\xbf", b"\xc3", b"[", b"]]", b"=", b"\n[[controllers]]\n"])


@st.composite
def mutated_study(draw) -> bytes:
    lines = list(LINES)
    for _ in range(draw(st.integers(1, 2))):
        kind = draw(st.sampled_from(["value", "drop", "dup", "key", "table"]))
        i = draw(st.sampled_from(VALUE_LINES))
        key = lines[i].split(" = ")[0]
        if kind == "value":
            lines[i] = f"{key} = {draw(ODD_VALUES)}"
        elif kind == "drop":
            lines[i] = ""
        elif kind == "dup":
            lines.insert(i, lines[i])
        elif kind == "key":
            lines[i] = lines[i].replace(key, key + draw(st.sampled_from(["_x", "s", "_deg"])), 1)
        else:
            lines.insert(i, draw(st.sampled_from(["[waves]", "[plant]", "[[controllers]]", "[setpoint.x]"])))
    data = "\n".join(lines).encode()
    if draw(st.integers(0, 3)) == 0:
        pos = draw(st.integers(0, len(data)))
        data = data[:pos] + draw(RAW_BYTES) + data[pos:]
    return data


@settings(
    max_examples=320,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=mutated_study())
def test_mutated_studies_run_or_fail_cleanly(tmp_path_factory, data):
    folder = tmp_path_factory.mktemp("h")
    study = folder / "s.toml"
    study.write_bytes(data)
    out = folder / "out"
    err, std = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
        rc = main(["run", str(study), "--out", str(out), "--no-plots", "--no-plugins"])
    lines = [ln for ln in err.getvalue().splitlines() if not ln.startswith("wdr-control: compil")]
    assert "Traceback" not in err.getvalue()
    event(f"exit {rc}")
    if rc == 0:
        names = {p.name for p in out.iterdir()}
        assert "metrics.json" in names
        ctl = list(tomllib.loads(data.decode())["controllers"])
        assert {f"{c['name']}.csv" for c in ctl} <= names
    else:
        assert rc == 2, (rc, err.getvalue())
        assert len(lines) == 1 and lines[0].startswith("wdr-control: error: "), err.getvalue()
        assert not out.exists()
    leftovers = [p.name for p in Path(folder).iterdir() if p.name not in ("s.toml", "out")]
    assert leftovers == []
