"""The EKF's augmented state by named blocks, and its settings per block (units, bounds, aliases)."""

import dataclasses

import numpy as np
import pytest

from wdr_control.controllers.nmpc.ekf_settings import DEGREES, FLAGS, SPEC, read_ekf_settings
from wdr_control.errors import ConfigError
from wdr_control.estimation import EKFSettings
from wdr_control.estimation.augmented_state import BLOCKS, Z
from wdr_control.estimation.ekf import IB, IC, IJ, IK, IM, NZ
from wdr_control.settings.toml_reader import TableReader


def _read(ekf: dict) -> EKFSettings:
    return read_ekf_settings(TableReader({"ekf": ekf}, "nmpc.toml"))


def test_the_blocks_tile_the_augmented_state():
    assert NZ == Z.size == sum(b.size for b in BLOCKS) == 17
    assert (slice(10, 12), slice(12, 14), 14, 15, 16) == (IC, IB, IM, IK, IJ)
    walks = Z.per_entry(EKFSettings(q_current=0.7, q_float_yaw=0.3), "walk")
    assert walks[IC] == [0.7, 0.7] and walks[IJ] == 0.3 and len(walks) == NZ
    assert np.all(np.array(Z.per_entry(EKFSettings(), "initial")) > 0)


def test_every_ekf_setting_has_a_key_with_unit_and_bounds():
    covered = {k.field for t in SPEC.values() for k in t.values()} | {f for t in FLAGS.values() for f in t.values()}
    covered |= {d[1] for t in DEGREES.values() for d in t.values()}
    assert covered == {f.name for f in dataclasses.fields(EKFSettings)}


def test_a_block_sub_table_or_its_flat_alias():
    assert _read({"current": {"walk": 0.01}}).q_current == 0.01
    assert _read({"q_current": 0.02}).q_current == 0.02
    assert _read({"sensors": {"adapt_noise": False}}).adapt_noise is False
    with pytest.raises(ConfigError, match=r"ekf\.current\.walk.*twice"):
        _read({"q_current": 0.02, "current": {"walk": 0.01}})


@pytest.mark.parametrize(
    "ekf, key",
    [
        ({"noise_window_s": 0.0}, "ekf.noise_window_s"),  # it divided by zero
        ({"sensors": {"noise_window_s": -1.0}}, "ekf.sensors.noise_window_s"),
        ({"float_yaw_error": {"max": 1.0}}, "ekf.float_yaw_error.max"),  # 1 + j must stay > 0
        ({"current": {"initial_std": 0.0}}, "ekf.current.initial_std"),
        ({"max_noise_ratio": 0.5}, "ekf.max_noise_ratio"),
        ({"current": {"typo": 1.0}}, "ekf.current.typo"),
        ({"typo": 1.0}, "ekf.typo"),
        ({"wave_filter": "yes"}, "ekf.wave_filter"),
        ({"waves": {"filter": 1}}, "ekf.waves.filter"),
        ({"wave_filter_damping": 0.0}, "ekf.wave_filter_damping"),
        ({"waves": {"damping": 1.5}}, "ekf.waves.damping"),
        ({"wave_yaw_std_deg": 0.0}, "ekf.wave_yaw_std_deg"),
        ({"waves": {"yaw_std_deg": 45.0}}, "ekf.waves.yaw_std_deg"),
        ({"waves": {"std_deg": 1.0}}, "ekf.waves.std_deg"),
    ],
)
def test_bad_ekf_settings_name_the_file_and_key(ekf, key):
    with pytest.raises(ConfigError, match=rf"nmpc\.toml.*'{key}'"):
        _read(ekf)


def test_the_wave_filter_keys_in_degrees_or_by_their_sub_table():
    """``wave_yaw_std_deg`` is degrees at the interface, radians in the filter."""
    s = _read({"wave_filter": True, "wave_filter_damping": 0.3, "wave_yaw_std_deg": 0.5})
    assert s.wave_filter is True and s.wave_filter_damping == 0.3
    assert s.wave_yaw_std == pytest.approx(np.radians(0.5), rel=1e-15)
    t = _read({"waves": {"filter": False, "damping": 0.1, "yaw_std_deg": 2.0}})
    assert (t.wave_filter, t.wave_filter_damping, t.wave_yaw_std) == (False, 0.1, pytest.approx(np.radians(2.0)))
    with pytest.raises(ConfigError, match=r"ekf\.waves\.yaw_std_deg.*twice"):
        _read({"wave_yaw_std_deg": 0.5, "waves": {"yaw_std_deg": 1.0}})
