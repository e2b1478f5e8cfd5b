"""A simulated closed loop is a pure function of its inputs: no wall-clock time, machine load or
cache state changes what a controller commands (docs/nmpc.md, safe solve loop)."""

import itertools
import math

import numpy as np
import pytest

from wdr_control.controllers.nmpc import controller as nmpc_module
from wdr_control.controllers.nmpc.rules.deadline import DeadlineSettings
from wdr_control.errors import ConfigError
from wdr_control.settings import load_study
from wdr_control.simulation import make_controller, simulate

from .test_nmpc_substeps import CURRENT_AT_START

SHORT_NMPC = """
name = "short-nmpc"
duration_s = 40.0
[waves]
height_m = 0.2
length_m = 8.0
[current]
speed_mps = 0.1
direction_deg = 0.0
[setpoint]
heading_deg = 30.0
[sensors]
heading_std_deg = 0.5
yaw_rate_std_deg_s = 0.2
[[controllers]]
name = "nmpc"
config = "nmpc"
"""


def _study(tmp_path, text: str, name: str = "study.toml"):
    p = tmp_path / name
    p.write_text(text)
    return load_study(p)


class _SlowClock:
    """A ``time.perf_counter`` whose every call is ``step_s`` later than the one before: each
    solve looks as slow as a machine under any load."""

    def __init__(self, step_s: float):
        self._ticks = itertools.count()
        self.step_s = step_s

    def __call__(self) -> float:
        return next(self._ticks) * self.step_s


@pytest.fixture(scope="module")
def nmpc_run(tmp_path_factory):
    """The short NMPC study, its controller (built once) and its closed loop on a normal clock."""
    study = _study(tmp_path_factory.mktemp("det"), SHORT_NMPC)
    ctl = make_controller(study.controllers[0], study)
    return study, ctl, simulate(study, ctl)


@pytest.mark.slow
@pytest.mark.compile
def test_a_slow_clock_does_not_change_the_closed_loop(nmpc_run, monkeypatch):
    """Every solve made to look 700 ms long (the former 500-ms solve limit handed such a
    sample to the LQI): the same commands, headings and estimates to the last bit, and no
    failure counted."""
    study, ctl, normal = nmpc_run
    monkeypatch.setattr(nmpc_module.time, "perf_counter", _SlowClock(0.7))
    slow = simulate(study, ctl)
    assert slow.solver["median_ms"] > 600.0  # the clock did make every solve slow
    for key in ("rudder_cmd_deg", "psi_float_deg", "current_north_est_mps", "safe_controller"):
        np.testing.assert_array_equal(slow.columns[key], normal.columns[key], err_msg=key)
    assert slow.solver["failures"] == normal.solver["failures"] == 0
    assert slow.solver["deadline_misses"] == 0  # no deadline is set by default


@pytest.mark.compile
def test_a_deadline_is_counted_never_acted_on(nmpc_run, monkeypatch):
    """With ``deadline_ms`` set, the solves slower than it are counted and reported, and the
    commands are those of the run without a deadline."""
    study, ctl, normal = nmpc_run
    monkeypatch.setattr(nmpc_module.time, "perf_counter", _SlowClock(0.7))
    monkeypatch.setattr(ctl.rules.deadline, "s", DeadlineSettings(100.0))
    slow = simulate(study, ctl)
    np.testing.assert_array_equal(slow.columns["rudder_cmd_deg"], normal.columns["rudder_cmd_deg"])
    assert slow.solver["deadline_misses"] == slow.solver["solves"] > 0
    assert any("deadline_ms = 100 ms" in m and "commands are unchanged" in m for m in slow.messages)


@pytest.mark.slow
@pytest.mark.compile
def test_max_solve_ms_is_read_as_the_deadline(tmp_path):
    """The former key names the same deadline (report only); both keys at once are refused
    with the file and key named."""
    study = _study(tmp_path, SHORT_NMPC.replace('config = "nmpc"', 'config = "nmpc"\nmax_solve_ms = 250.0'))
    assert make_controller(study.controllers[0], study).rules.deadline.s.deadline_ms == 250.0
    both = _study(
        tmp_path, SHORT_NMPC.replace('config = "nmpc"', 'config = "nmpc"\nmax_solve_ms = 1.0\ndeadline_ms = 2.0'), "b"
    )
    with pytest.raises(ConfigError, match="max_solve_ms.*deadline_ms only"):
        make_controller(both.controllers[0], both)


#: seed-13 scenario 52 of the robustness sweep, shortened: the step count is raised at t = 2 s
RAISES_STEPS = CURRENT_AT_START.replace("duration_s = 300.0", "duration_s = 20.0").split("[[controllers]]")[0] + (
    '[[controllers]]\nname = "nmpc"\nconfig = "nmpc"\nekf = {wave_filter = false}\n'
)


@pytest.mark.slow
@pytest.mark.compile
def test_every_step_count_is_built_before_the_first_sample(tmp_path, monkeypatch):
    """The transcriptions of every RK4 step count from the set-up count to ``max_substeps``
    exist after set-up; a run that changes the count (at t = 2 s here) builds nothing."""
    study = _study(tmp_path, RAISES_STEPS)
    ctl = make_controller(study.controllers[0], study)
    assert sorted(ctl._predictions) == list(range(ctl.substeps, ctl.max_substeps + 1))

    def no_build(*args, **kwargs):
        raise AssertionError("a prediction was built during the run")

    for name in ("MultipleShooting", "CondensedRTI", "RTISolver", "IpoptSolver"):
        monkeypatch.setattr(nmpc_module, name, no_build)
    res = simulate(study, ctl)
    assert any("RK4 steps per period of the prediction changed" in m for m in res.messages), res.messages


def test_csv_time_stamps_are_whole_steps(tmp_path):
    """The recorded time is i * record_dt_s exactly (the plant's running clock drifts by
    round-off), so ``t < 150`` selects the rows before a set-point change at 150 s."""
    study = _study(
        tmp_path,
        """
name = "stamps"
duration_s = 200.0
dt_s = 0.05
[waves]
height_m = 0.2
length_m = 8.0
[setpoint]
schedule = [[0.0, 30.0], [150.0, 60.0]]
[[controllers]]
name = "pid"
config = "pid_paper"
""",
    )
    c = simulate(study, study.controllers[0]).columns
    t = c["t_s"]
    step = study.record_dt_s
    np.testing.assert_array_equal(t, np.arange(len(t)) * step)
    before, after = c["setpoint_deg"][t < 150.0], c["setpoint_deg"][t >= 150.0]
    assert np.all(before == before[0]) and np.all(after == after[0])
    assert math.isclose(before[0], 30.0) and math.isclose(after[0], 60.0)
    assert math.isclose(t[-1], study.duration_s)


def test_plant_blocks_are_shared_by_controller_periods():
    """A 1-s controller steps the plant in two compiled 10-step calls, as a 0.5-s controller
    does (one compiled block per sea size; the same RK4 steps in the same order)."""
    from wdr_control.simulation import block_steps

    assert block_steps(10) == 10 and block_steps(20) == 10 and block_steps(40) == 10
    assert block_steps(7) == 7 and block_steps(15) == 5 and block_steps(1) == 1
