"""``wdr-control identify``: on logs made by the wave-averaged model itself with known
parameters the fit recovers them; standard errors shrink with more data; a parameter the log
does not excite is flagged and held; bad keys are one-line errors; the written model file loads
and carries the fitted values."""

import math

import numpy as np
import pytest

from wdr_control.cli.main import main
from wdr_control.errors import ConfigError
from wdr_control.identification.fit import FitOptions, identify
from wdr_control.identification.keys import parse_keys
from wdr_control.identification.trial_design import sequence, simulate
from wdr_control.output.writers import write_csv
from wdr_control.settings import load_study
from wdr_control.settings.log_file import TrialLog
from wdr_control.settings.model_file import load_model_file

STUDY = """
name = "ident"
duration_s = 200.0
dt_s = 0.05
[waves]
height_m = 0.2
length_m = 8.0
[current]
speed_mps = 0.1
direction_deg = 90.0
[initial]
speed_mps = 0.3
[sensors]
heading_std_deg = 0.5
yaw_rate_std_deg_s = 0.2
[[controllers]]
name = "open"
type = "open-loop"
rudder_deg = [[0.0, 0.0], [10.0, 20.0]]
"""
KEYS = ["rudder.lift_slope_per_rad", "vehicle.yaw_inertia_float_kgm2"]
TRUTH = np.array([0.2, -0.2])  # relative: lift slope x 1.2, float yaw inertia x 0.8


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    p = tmp_path_factory.mktemp("ident") / "ident.toml"
    p.write_text(STUDY)
    return load_study(p)


def synthetic_log(study, duration_s, seed=3, noise_seed=None, keys=KEYS, truth=TRUTH):
    """A log of the averaged model with the parameters ``truth`` (relative) driven by the
    sequence of ``seed`` (a longer log continues a shorter one of the same seed) and the
    study's sensor noise on headings and yaw rates (draws of ``noise_seed``)."""
    params = parse_keys(keys, study.model)
    sched = sequence(duration_s, math.radians(20.0), 10.0, seed)
    _, dat, _ = simulate(study, params, truth, sched, duration_s, FitOptions())
    rng = np.random.default_rng(seed if noise_seed is None else noise_seed)
    sig = np.array([study.sensors.heading_std_rad] * 2 + [study.sensors.yaw_rate_std_rads] * 2)
    y = dat.y + rng.standard_normal(dat.y.shape) * sig
    opt = {"psi_glider": y[:, 1], "r_float": y[:, 2], "r_glider": y[:, 3]}
    return TrialLog(f"synthetic-{duration_s:g}", dat.t, y[:, 0], dat.log.rudder, {}, opt)


@pytest.fixture(scope="module")
def fit_short(study):
    log = synthetic_log(study, 150.0)
    return log, identify([log], study, parse_keys(KEYS, study.model))


def test_recovers_known_parameters(study, fit_short):
    _, res = fit_short
    nominal = np.array([p.nominal for p in res.params])
    truth = nominal * (1 + TRUTH)
    assert all(res.fitted)
    err = np.abs(res.values - truth)
    assert np.all(err < 0.02 * truth), (res.values, truth)
    assert np.all(err < 4 * res.std_errors), (err, res.std_errors)
    # the current (0.1 m/s toward east) is recovered too
    assert res.currents[0][1] == pytest.approx(0.1, abs=0.01)
    assert abs(res.currents[0][0]) < 0.01
    assert res.converged


@pytest.mark.slow
def test_standard_errors_shrink_with_more_data(study, fit_short):
    _, short = fit_short
    # the same sequence continued to twice the length
    long = identify([synthetic_log(study, 300.0, noise_seed=4)], study, parse_keys(KEYS, study.model))
    assert np.all(long.std_errors < 0.85 * short.std_errors), (long.std_errors, short.std_errors)
    # two logs of the same sequence at once (independent noise): about 1/sqrt(2)
    both = identify([fit_short[0], synthetic_log(study, 150.0, noise_seed=5)], study, parse_keys(KEYS, study.model))
    assert np.all(both.std_errors < 0.85 * short.std_errors), (both.std_errors, short.std_errors)


@pytest.mark.slow
def test_non_excited_parameter_is_flagged_and_held(study, fit_short):
    log, _ = fit_short
    keys = [*KEYS, "windage.sway_area_m2"]  # no wind in the study: the log cannot depend on it
    res = identify([log], study, parse_keys(keys, study.model))
    assert res.flags()["not_excited"] == ["windage.sway_area_m2"]
    assert res.fitted == [True, True, False]
    assert res.values[2] == res.params[2].nominal
    assert any("not excited" in w and "windage.sway_area_m2" in w for w in res.warnings)


def test_bad_fit_key_is_a_config_error(study):
    with pytest.raises(ConfigError, match="rudder.lift_slop"):
        parse_keys(["rudder.lift_slop"], study.model)
    with pytest.raises(ConfigError, match="given twice"):
        parse_keys(KEYS + KEYS[:1], study.model)
    with pytest.raises(ConfigError, match="rudder.max_angle_deg"):  # a limit, not a fitted coefficient
        parse_keys(["rudder.max_angle_deg"], study.model)


def _write_log_csv(log, path):
    write_csv(
        path,
        {
            "t_s": log.t,
            "psi_float_deg": np.degrees(log.psi_float),
            "psi_glider_deg": np.degrees(log.get("psi_glider")),
            "r_float_deg_s": np.degrees(log.get("r_float")),
            "r_glider_deg_s": np.degrees(log.get("r_glider")),
            "rudder_deg": np.degrees(log.rudder),
        },
    )


@pytest.mark.slow
def test_cli_writes_a_model_file_that_loads(study, fit_short, tmp_path, capsys):
    log, res = fit_short
    csv = tmp_path / "trial.csv"
    _write_log_csv(log, csv)
    out = tmp_path / "fitted.toml"
    args = ["identify", str(csv), "--study", study.path, "--out", str(out), "--report", str(tmp_path / "rep"), "-q"]
    args += [a for k in KEYS for a in ("--fit", k)]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "rudder.lift_slope_per_rad" in printed and "95 % interval" in printed
    P = load_model_file(out)
    assert P.CL_slope == pytest.approx(res.value(KEYS[0]), rel=1e-3)
    assert P.Iz_F == pytest.approx(res.value(KEYS[1]), rel=1e-3)
    assert P.glider_hydro.yaw_linear == study.model.glider_hydro.yaw_linear  # not fitted: unchanged
    assert out.read_text().startswith("# Identified by wdr-control identify")
    assert {"fit_report.json", "fit_series_1.csv", "fit.png"} <= {p.name for p in (tmp_path / "rep").iterdir()}


def test_cli_bad_key_is_one_line(study, fit_short, tmp_path, capsys):
    csv = tmp_path / "trial.csv"
    _write_log_csv(fit_short[0], csv)
    code = main(
        ["identify", str(csv), "--study", study.path, "--fit", "hydro.glider.yaw_lin", "--report", str(tmp_path / "r")]
    )
    err = capsys.readouterr().err
    assert code == 2 and "hydro.glider.yaw_lin" in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_rudder_zero_offset_is_recovered(study):
    keys = ["rudder.lift_slope_per_rad", "rudder.zero_offset_deg"]
    log = synthetic_log(study, 120.0, keys=keys, truth=np.array([0.0, 2.0]))  # the model sees logged + 2 deg
    res = identify([log], study, parse_keys(keys, study.model))
    assert math.degrees(res.value("rudder.zero_offset_deg")) == pytest.approx(2.0, abs=0.1)
    assert res.value("rudder.lift_slope_per_rad") == pytest.approx(2.5, rel=0.02)
