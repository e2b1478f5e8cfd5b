"""The log format (docs/logs.md): units from the column names, the column mapping, and one-line
errors naming the file, the column and the data row for every kind of bad log."""

import numpy as np
import pytest

from wdr_control.cli.main import main
from wdr_control.errors import ConfigError
from wdr_control.settings.log_file import known_names, parse_mapping, read_log


def _write(tmp_path, text, name="trial.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


GOOD = "t_s,psi_float_deg,rudder_deg,r_float_deg_s,u_float_mps\n0,10,0,1,0.2\n0.5,11,5,2,0.3\n1.0,12,-5,3,0.4\n"


def test_a_log_in_degrees_reads_in_radians(tmp_path):
    log = read_log(_write(tmp_path, GOOD))
    np.testing.assert_allclose(log.t, [0, 0.5, 1.0])
    np.testing.assert_allclose(log.psi_float, np.radians([10, 11, 12]))
    np.testing.assert_allclose(log.rudder, np.radians([0, 5, -5]))
    np.testing.assert_allclose(log.get("r_float"), np.radians([1, 2, 3]))
    np.testing.assert_allclose(log.get("u_float"), [0.2, 0.3, 0.4])
    assert log.present == ("r_float", "u_float")
    assert log.get("psi_glider") is None


def test_other_units_and_unknown_columns(tmp_path):
    text = "t_ms,psi_float_rad,rudder_rad,u_float_kn,note\n0,0.1,0,1,a\n200,0.2,0.1,2,b\n400,0.3,0,2,c\n"
    log = read_log(_write(tmp_path, text))
    np.testing.assert_allclose(log.t, [0, 0.2, 0.4])
    np.testing.assert_allclose(log.psi_float, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(log.get("u_float"), [1852 / 3600, 2 * 1852 / 3600, 2 * 1852 / 3600])
    assert "note" not in log.columns.values()


def test_compass_headings_are_unwrapped(tmp_path):
    text = "t_s,psi_float_deg,psi_glider_deg,rudder_deg\n0,350,355,0\n1,359,2,0\n2,5,8,0\n3,20,-350,0\n"
    log = read_log(_write(tmp_path, text))
    np.testing.assert_allclose(np.degrees(log.psi_float), [350, 359, 365, 380])
    np.testing.assert_allclose(np.degrees(log.get("psi_glider")), [355, 362, 368, 370])


def test_column_mapping(tmp_path):
    text = "# exported by a logger\nTime,hdg,rud,psi_float_deg\n0,10,1,99\n1,20,2,99\n2,30,3,99\n"
    log = read_log(_write(tmp_path, text), parse_mapping("t_s=Time, psi_float_deg=hdg,rudder_deg=rud"))
    np.testing.assert_allclose(log.psi_float, np.radians([10, 20, 30]))  # the mapped column, not psi_float_deg
    assert log.columns == {"t": "Time", "psi_float": "hdg", "rudder": "rud"}


def test_every_known_name_is_recognised(tmp_path):
    names = [n for n in known_names() if not n.startswith(("t_", "psi_float_", "rudder_"))]
    # one unit per channel
    seen, cols = set(), ["t_s", "psi_float_deg", "rudder_deg"]
    for n in names:
        base = n.rsplit("_", 2 if n.endswith(("_deg_s", "_rad_s")) else 1)[0]
        if base not in seen:
            seen.add(base)
            cols.append(n)
    text = ",".join(cols) + "\n" + "\n".join(",".join([str(k)] + ["1"] * (len(cols) - 1)) for k in range(3)) + "\n"
    log = read_log(_write(tmp_path, text))
    assert len(log.present) == len(cols) - 3


def _error(tmp_path, text, columns=None, **kw) -> str:
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        read_log(p, parse_mapping(columns) if columns else None, **kw)
    msg = str(exc.value)
    assert str(p) in msg and "\n" not in msg
    return msg


@pytest.mark.parametrize(
    "header, expected",
    [
        ("t_s,rudder_deg", "psi_float_deg or psi_float_rad"),
        ("t_s,psi_float_deg", "rudder_deg or rudder_rad"),
        ("time,psi_float_deg,rudder_deg", "t_s or t_ms"),
    ],
)
def test_missing_required_column(tmp_path, header, expected):
    rows = "\n".join(",".join(["1"] * len(header.split(","))) for _ in range(3))
    msg = _error(tmp_path, f"{header}\n{rows}\n")
    assert "missing required column" in msg and expected in msg and "--columns" in msg


@pytest.mark.parametrize(
    "cell, what", [("nan", "'nan' is not a finite number"), ("inf", "'inf'"), ("abc", "'abc'"), ("", "empty")]
)
def test_non_finite_value_names_column_and_row(tmp_path, cell, what):
    text = f"# header comment\nt_s,psi_float_deg,rudder_deg\n0,1,0\n0.1,1,0\n0.2,{cell},0\n0.3,1,0\n"
    msg = _error(tmp_path, text)
    assert "column 'psi_float_deg', data row 3 (line 5)" in msg and what in msg


def test_non_finite_optional_channel(tmp_path):
    msg = _error(tmp_path, "t_s,psi_float_deg,rudder_deg,r_glider_deg_s\n0,1,0,0\n0.1,1,0,nan\n")
    assert "column 'r_glider_deg_s', data row 2" in msg


def test_unsorted_time(tmp_path):
    msg = _error(tmp_path, "t_s,psi_float_deg,rudder_deg\n0,1,0\n0.2,1,0\n0.1,1,0\n0.3,1,0\n")
    assert "column 't_s', data row 3 (line 4)" in msg and "earlier than the previous row" in msg and "sorted" in msg


def test_duplicated_time(tmp_path):
    msg = _error(tmp_path, "t_s,psi_float_deg,rudder_deg\n0,1,0\n0.1,1,0\n0.1,1,0\n0.2,1,0\n")
    assert "column 't_s', data row 3" in msg and "repeats the previous row's time" in msg


def test_gap_in_time(tmp_path):
    rows = "".join(f"{0.1 * k:.1f},1,0\n" for k in range(10)) + "1.5,1,0\n1.6,1,0\n"
    text = "t_s,psi_float_deg,rudder_deg\n" + rows
    msg = _error(tmp_path, text)
    assert "column 't_s', data row 11 (line 12)" in msg and "gap of 0.6" in msg and "5 x the median step 0.1" in msg
    read_log(_write(tmp_path, text), max_gap_factor=10.0)  # a looser factor accepts it


@pytest.mark.parametrize(
    "text, expected",
    [
        ("", "empty log"),
        ("t_s,psi_float_deg,rudder_deg\n0,1,0\n", "1 data row(s)"),
        ("t_s,psi_float_deg,rudder_deg\n0,1,0\n1,1\n", "data row 2 (line 3) has 2 fields, the header has 3"),
        ("t_s,psi_float_deg,rudder_deg,t_s\n0,1,0,0\n1,1,0,1\n", "column 't_s' appears more than once"),
        ("t_s,psi_float_deg,psi_float_rad,rudder_deg\n0,1,0,0\n1,1,0,0\n", "both hold the float heading"),
    ],
)
def test_malformed_logs(tmp_path, text, expected):
    assert expected in _error(tmp_path, text)


def test_mapping_errors(tmp_path):
    assert "column 'hdg' (mapped with psi_float_deg=hdg) is not in the header" in _error(
        tmp_path, GOOD, "psi_float_deg=hdg"
    )
    for bad, expected in (("heading=hdg", "'heading' is not a channel with a unit"), ("t_s", "CHANNEL_UNIT=COLUMN")):
        with pytest.raises(ConfigError, match=expected):
            parse_mapping(bad)
    with pytest.raises(ConfigError, match="mapped twice"):
        parse_mapping("psi_float_deg=a,psi_glider_deg=a")


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="no such log file"):
        read_log(tmp_path / "none.csv")


def test_cli_bad_log_is_one_line(tmp_path, capsys):
    p = _write(tmp_path, "t_s,psi_float_deg,rudder_deg\n0,1,0\n0.1,x,0\n")
    assert main(["replay", str(p), "--study", "default", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"wdr-control: error: {p}: column 'psi_float_deg', data row 2 (line 3): 'x' is not a finite number"
    assert not (tmp_path / "out").exists()
