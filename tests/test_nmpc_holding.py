"""Holding: while the heading holds its set point, the EKF's disturbance random walks slow
down, so less compass noise reaches the heading (docs/nmpc.md, "Holding: slower disturbance
walks")."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from wdr_control.estimation import CurrentEKF, PredictionModel
from wdr_control.metrics import result_metrics
from wdr_control.model import make_env
from wdr_control.settings import load_study
from wdr_control.simulation import simulate

from .conftest import shipped_model

#: robustness sweep, seed 17, scenario 33: a 30 deg step with a compass 2.9x noisier than
#: the README's in H 0.27 m waves; a p-p miss of the NMPC before the holding rule
STUDY = """
name = "s17-33"
model = "ocean_rambler"
duration_s = 300.0
dt_s = 0.05
[waves]
height_m = 0.2652091293932741
length_m = 10.068829752686565
direction_deg = 262.84376422599576
[current]
speed_mps = 0.147974979908031
direction_deg = 6.2070341081209035
acts_on = "float"
[setpoint]
target = "float"
heading_deg = 30.0
[sensors]
heading_std_deg = 1.4571314806376745
yaw_rate_std_deg_s = 0.14877032917578636
gps_velocity_std_mps = 0.031963093616096845
seed = 970274
[plant.scale]
"hydro.float.surge_quadratic_nsspmm" = 0.8976723169274254
"rudder.lift_slope_per_rad" = 1.0557204744521926
"vehicle.yaw_inertia_float_kgm2" = 1.311719258834956
[[controllers]]
name = "nmpc"
config = "nmpc"
[[controllers]]
name = "nmpc-walks-as-set"
config = "nmpc"
hold_walk_scale = 1.0
"""


@pytest.mark.compile
def test_scaling_the_walks_touches_only_the_disturbance_states():
    P = shipped_model()
    env = make_env(P, SimpleNamespace(height_m=0.2, length_m=8.0, direction_rad=0.0), None)
    ekf = CurrentEKF(PredictionModel(P, env), 1.0)
    q0 = ekf._Qd.copy()
    ekf.scale_disturbance_walks(0.3)
    assert np.array_equal(ekf._Qd[:10, :10], q0[:10, :10])
    assert np.allclose(ekf._Qd[10:, 10:], 0.09 * q0[10:, 10:])
    ekf.scale_disturbance_walks(1.0)
    assert np.array_equal(ekf._Qd, q0)


@pytest.mark.slow
@pytest.mark.compile
def test_holding_slows_the_walks_and_less_compass_noise_reaches_the_heading(tmp_path):
    """The walks are slowed only from 30 s after the estimate came within 2 deg (never in the
    turn) and stay slowed while the heading holds, and the turn settles.  What holding does to
    the p-p against walks as set (2.60 -> 2.34 deg when measured) is benchmarks/rule_ablation.py's."""
    p = tmp_path / "s17-33.toml"
    p.write_text(STUDY)
    st = load_study(p)
    held = simulate(st, st.controllers[0])  # the second entry: benchmarks/rule_ablation.py
    t, slowed = held.columns["t_s"], held.columns["disturbance_walks_slowed"]
    assert slowed[t < 30.0].max() == 0.0
    assert slowed[t > 200.0].min() == 1.0
    mh = result_metrics(held)["float"]
    assert mh["settling_time_s"] is not None and mh["settling_time_s"] <= st.criteria.settling_time_s
    assert math.isfinite(mh["iae_deg_s"]) and held.solver["failures"] == 0
