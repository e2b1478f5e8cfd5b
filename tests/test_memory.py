"""Memory of long runs (issue 24): the records of an irregular-sea run are kept in bounded
memory, bit for bit the values of one call over the whole run, and the study reader refuses,
before anything runs, a study whose computed estimate exceeds the 2 GiB the README promises."""

import tracemalloc

import numpy as np
import pytest

from wdr_control import simulation
from wdr_control.errors import ConfigError
from wdr_control.output.writers import write_csv
from wdr_control.settings import load_study
from wdr_control.settings.study import MAX_RUN_BYTES, run_memory_bytes

STUDY = """
name = "{name}"
duration_s = {duration}
dt_s = 0.05
[waves]
spectrum = "jonswap"
significant_height_m = 0.3
peak_period_s = 4.0
spreading_deg = 20.0
components = 100
[current]
speed_mps = 0.1
[setpoint]
heading_deg = 30.0
{controllers}
"""
PID = '[[controllers]]\nname = "{n}"\nconfig = "pid_paper"\n'


def _study(tmp_path, duration, controllers=1, name="mem"):
    text = STUDY.format(
        name=name, duration=duration, controllers="".join(PID.format(n=f"pid{i}") for i in range(controllers))
    )
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def test_the_estimate_counts_every_controller_and_refuses_beyond_2_gib(tmp_path):
    # 150 000 s at dt 0.05 s, recorded every 0.1 s: 1.6 GiB for one controller, 2.5 GiB for three
    assert run_memory_bytes(150_000.0, 0.05, 0.1, 1) < MAX_RUN_BYTES < run_memory_bytes(150_000.0, 0.05, 0.1, 3)
    assert load_study(_study(tmp_path, 150_000.0, 1, "one")).duration_s == 150_000.0
    path = _study(tmp_path, 150_000.0, 3, "three")
    with pytest.raises(ConfigError) as err:
        load_study(path)  # refused when read: computed, before any run
    assert err.value.path == str(path) and err.value.key == "duration_s"
    assert "GiB" in err.value.message and "dt_s" in err.value.message and "3 controller" in err.value.message


def test_a_coarser_record_interval_lowers_the_estimate():
    assert run_memory_bytes(3600.0, 0.05, 1.0, 3) < run_memory_bytes(3600.0, 0.05, 0.1, 3)


def _peak_bytes(study) -> int:
    """Largest traced allocation (bytes) above the start during one run of the study's PID."""
    tracemalloc.reset_peak()
    start = tracemalloc.get_traced_memory()[0]
    simulation.simulate(study, study.controllers[0])
    return tracemalloc.get_traced_memory()[1] - start


@pytest.mark.slow
def test_an_irregular_run_allocates_no_more_per_second_than_the_estimate(tmp_path):
    short, long_ = (load_study(_study(tmp_path, d, 1, f"d{int(d)}")) for d in (200.0, 400.0))
    simulation.simulate(load_study(_study(tmp_path, 150.0, 1, "warm")), short.controllers[0])  # compiled, buffers made
    tracemalloc.start()
    try:
        grow = _peak_bytes(long_) - _peak_bytes(short)
    finally:
        tracemalloc.stop()
    estimate = run_memory_bytes(400.0, 0.05, 0.1, 1) - run_memory_bytes(200.0, 0.05, 0.1, 1)
    # one call over the whole run broadcast the sea (600 floats) to every record: ~5 kB per record
    assert 0 < grow <= estimate


@pytest.mark.slow
def test_records_in_chunks_equal_one_call_over_the_run_bit_for_bit(tmp_path, monkeypatch):
    study = load_study(_study(tmp_path, 30.0))  # 301 records
    monkeypatch.setattr(simulation, "OUTPUT_CHUNK", 10**9)  # one call: the previous implementation
    whole = simulation.simulate(study, study.controllers[0]).columns
    monkeypatch.setattr(simulation, "OUTPUT_CHUNK", 7)  # 43 calls, the last one padded
    chunked = simulation.simulate(study, study.controllers[0]).columns
    assert list(chunked) == list(whole)
    for name in whole:
        assert chunked[name].dtype == np.float64 and chunked[name].tobytes() == whole[name].tobytes(), name
    write_csv(tmp_path / "whole.csv", whole)
    write_csv(tmp_path / "chunked.csv", chunked)
    assert (tmp_path / "chunked.csv").read_bytes() == (tmp_path / "whole.csv").read_bytes()
    assert np.ptp(whole["wave_elevation_m"]) > 0.1  # an irregular sea of Hs 0.3 m was recorded
