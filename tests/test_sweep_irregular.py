"""Sweeps of irregular seas and wind on the shipped regular-wave base study (issue 24): the
sweep's ``waves.*`` keys decide the kind of sea (``settings/sweep_waves.py``), a contradiction
is refused naming the sweep file and key, and ``wind.*`` can be fixed and varied."""

from pathlib import Path

import pytest

from wdr_control.errors import ConfigError
from wdr_control.settings import load_study, read_toml
from wdr_control.settings.study import default_study_path
from wdr_control.settings.sweep_file import load_sweep
from wdr_control.sweep import run_sweep
from wdr_control.sweep.run import prepare_cases

IRREGULAR = """
name = "irregular"
base = "default"
controllers = ["pid-paper"]
samples = 3
seed = 5
[fixed]
"duration_s" = 20.0
"waves.spectrum" = "jonswap"
"waves.components" = 25
"wind.speed_mps" = 6.0
[vary]
"waves.significant_height_m" = { uniform = [0.1, 0.35] }
"waves.peak_period_s" = { uniform = [2.0, 5.0] }
"waves.spreading_deg" = { uniform = [0.0, 30.0] }
"waves.seed" = { integers = [0, 1000000] }
"wind.direction_deg" = { uniform = [0.0, 360.0] }
"""


def _sweep(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "sw.toml"
    p.write_text(text)
    return p


def _cases(tmp_path: Path, text: str) -> list[Path]:
    spec = load_sweep(_sweep(tmp_path, text))
    (tmp_path / "out").mkdir()
    return list(prepare_cases(spec, tmp_path / "out", list(range(spec.n_scenarios))).values())


def test_default_base_is_regular():
    assert {"height_m", "length_m"} <= set(read_toml(default_study_path())["waves"])


def test_irregular_sweep_on_the_regular_default_base_draws_valid_cases(tmp_path):
    cases = _cases(tmp_path, IRREGULAR)
    assert len(cases) == 3
    periods = set()
    for path in cases:
        waves = read_toml(path)["waves"]
        assert "height_m" not in waves and "length_m" not in waves  # the base's regular wave replaced
        assert waves["direction_deg"] == 0.0  # the base's direction, common to both kinds, kept
        study = load_study(path)
        assert study.waves.spectrum == "jonswap" and study.waves.components == 25
        assert 0.1 <= study.waves.significant_height_m <= 0.35
        periods.add(study.waves.peak_period_s)
    assert len(periods) == 3  # drawn per scenario


def test_wind_fixed_and_varied_in_a_sweep(tmp_path):
    studies = [load_study(p) for p in _cases(tmp_path, IRREGULAR)]
    assert all(s.wind is not None and s.wind.speed_mps == 6.0 for s in studies)
    directions = [s.wind.direction_rad for s in studies]
    assert len(set(directions)) == 3 and all(0.0 <= d <= 6.3 for d in directions)


def test_wind_varied_as_a_grid(tmp_path):
    text = IRREGULAR.replace('"wind.speed_mps" = 6.0\n', "").replace(
        "[vary]\n", '[vary]\n"wind.speed_mps" = [2.0, 8.0]\n'
    )
    studies = [load_study(p) for p in _cases(tmp_path, text)]
    assert sorted({s.wind.speed_mps for s in studies}) == [2.0, 8.0]


def test_a_regular_wave_on_an_irregular_base_drops_the_spectrum(tmp_path):
    base = tmp_path / "irregular_base.toml"
    base.write_text(
        read_toml(default_study_path())
        and default_study_path()
        .read_text()
        .replace(
            "height_m = 0.2\nlength_m = 8.0",
            'spectrum = "jonswap"\nsignificant_height_m = 0.2\npeak_period_s = 3.0\ngamma = 2.0',
        )
    )
    assert load_study(base).waves.spectrum == "jonswap"
    text = (
        f'base = "{base}"\ncontrollers = ["pid-paper"]\nsamples = 2\n[fixed]\n"duration_s" = 20.0\n'
        '[vary]\n"waves.height_m" = { uniform = [0.1, 0.3] }\n"waves.length_m" = { uniform = [4.0, 25.0] }\n'
    )
    for path in _cases(tmp_path, text):
        waves = read_toml(path)["waves"]
        assert set(waves) == {"direction_deg", "height_m", "length_m"}
        assert load_study(path).waves.spectrum == "regular"


@pytest.mark.parametrize(
    "old, new, key, words",
    [
        # a regular wave's key with a JONSWAP spectrum
        ('"waves.seed"', '"waves.height_m"', 'vary."waves.height_m"', "not a key of a JONSWAP sea"),
        # irregular keys on the regular base without a spectrum: which sea?
        ('"waves.spectrum" = "jonswap"\n', "", 'fixed."waves.components"', "waves.spectrum"),
        # a required key of the sweep's kind of sea set by no one
        ('"waves.peak_period_s" = { uniform = [2.0, 5.0] }\n', "", 'fixed."waves.spectrum"', "peak_period_s"),
        # gamma is not a key of a Pierson-Moskowitz sea
        (
            '"waves.spectrum" = "jonswap"',
            '"waves.spectrum" = "pierson-moskowitz"\n"waves.gamma" = 2.0',
            'fixed."waves.gamma"',
            "not a key of a Pierson-Moskowitz sea",
        ),
    ],
)
def test_a_contradiction_names_the_sweep_file_and_key(tmp_path, old, new, key, words):
    assert old in IRREGULAR
    path = _sweep(tmp_path, IRREGULAR.replace(old, new))
    with pytest.raises(ConfigError) as err:
        load_sweep(path)
    assert err.value.path == str(path) and err.value.key == key
    assert words in err.value.message


def test_a_varied_spectrum_is_checked_for_every_choice(tmp_path):
    text = IRREGULAR.replace('"waves.spectrum" = "jonswap"\n', "").replace(
        "[vary]\n", '[vary]\n"waves.spectrum" = { choice = ["pierson-moskowitz", "regular"] }\n'
    )
    path = _sweep(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_sweep(path)
    assert err.value.path == str(path) and "not a key of a regular wave" in err.value.message


def test_a_drawn_value_out_of_range_names_the_sweep_key(tmp_path):
    text = IRREGULAR.replace("uniform = [0.1, 0.35]", "uniform = [2.0, 3.0]")  # Hs above 1 m
    with pytest.raises(ConfigError) as err:
        _cases(tmp_path, text)
    assert err.value.path == str(tmp_path / "sw.toml") and err.value.key == 'vary."waves.significant_height_m"'


@pytest.mark.slow
def test_a_one_scenario_irregular_sweep_with_wind_runs(tmp_path):
    spec = load_sweep(_sweep(tmp_path, IRREGULAR.replace("samples = 3", "samples = 1")))
    res = run_sweep(spec, out=tmp_path / "out", workers=1, plots=False, log=lambda s: None, progress=False)
    (row,) = res.rows
    assert row["controller"] == "pid-paper" and not row["error"]
    assert row["waves.peak_period_s"] >= 2.0 and row["wind.direction_deg"] >= 0.0


def test_a_spectrum_that_is_not_a_name_is_refused_naming_the_sweep_key(tmp_path):
    path = _sweep(tmp_path, IRREGULAR.replace('"waves.spectrum" = "jonswap"', '"waves.spectrum" = [1]'))
    with pytest.raises(ConfigError) as err:
        load_sweep(path)
    assert err.value.path == str(path) and err.value.key == 'fixed."waves.spectrum"'


def test_a_wind_table_created_by_the_sweep_needs_its_speed(tmp_path):
    path = _sweep(tmp_path, IRREGULAR.replace('"wind.speed_mps" = 6.0\n', ""))  # the default study has no [wind]
    with pytest.raises(ConfigError) as err:
        load_sweep(path)
    assert err.value.path == str(path) and err.value.key == 'vary."wind.direction_deg"'
    assert '"wind.speed_mps"' in err.value.message


def test_a_bad_fixed_value_after_an_irregular_sea_names_the_fixed_key(tmp_path):
    # [sensors] is read after [waves]: the varied sea stands in with one of its values
    path = _sweep(tmp_path, IRREGULAR.replace("[vary]\n", '"sensors.heading_std_deg" = -1.0\n[vary]\n'))
    with pytest.raises(ConfigError) as err:
        load_sweep(path)
    assert err.value.path == str(path) and err.value.key == 'fixed."sensors.heading_std_deg"'


def test_the_shipped_irregular_sweep_draws_both_spectra_wind_and_the_regular_sweeps_mismatch(tmp_path):
    from wdr_control.settings.sweep_file import find_sweep

    spec = load_sweep(find_sweep("irregular"))
    regular = load_sweep(find_sweep("robustness"))
    assert spec.n_scenarios == 75
    assert spec.criteria == regular.criteria  # judged as the regular-wave sweep is
    (tmp_path / "out").mkdir()
    cases = prepare_cases(spec, tmp_path / "out", list(range(spec.n_scenarios)))
    studies = [load_study(p) for p in cases.values()]
    assert {s.waves.spectrum for s in studies} == {"jonswap", "pierson-moskowitz"}
    assert all(0.1 <= s.waves.significant_height_m <= 0.35 and 2.0 <= s.waves.peak_period_s <= 5.0 for s in studies)
    assert len({s.waves.seed for s in studies}) > 70  # a drawn sea per scenario
    assert all(s.wind is not None and 0.0 <= s.wind.speed_mps <= 8.0 for s in studies)
    assert all(s.duration_s == 300.0 for s in studies)
