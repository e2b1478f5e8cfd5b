"""The current oracle (estimation/current_oracle.py): the EKF told the true current."""

from __future__ import annotations

import numpy as np
import pytest

from wdr_control.estimation.ekf import IC, IM
from wdr_control.settings import ControllerSpec, load_study, read_toml
from wdr_control.simulation import make_controller, simulate

from .conftest import controller_file, study_file

pytestmark = pytest.mark.compile


def test_current_oracle_knows_the_current_from_the_first_sample_and_estimates_the_rest():
    st = load_study(study_file("default"))
    s = read_toml(controller_file("nmpc"))
    s.pop("type")
    s["estimator"] = "current-oracle"
    ctl = make_controller(ControllerSpec("nmpc", "nmpc", s, str(controller_file("nmpc"))), st)
    res = simulate(st, ctl)
    c = res.columns
    assert c["current_north_est_mps"][0] == pytest.approx(0.1, abs=1e-12)  # the study's 0.1 m/s toward north
    assert np.allclose(c["current_north_est_mps"], 0.1) and np.allclose(c["current_east_est_mps"], 0.0, atol=1e-12)
    est = ctl.estimator
    assert np.all(est.P[IC, :] == 0.0) and np.all(est.P[:, IM] == 0.0)  # known: no uncertainty
    assert np.any(est.z[IM + 1 :] != 0.0)  # the biases and model errors are still estimated
    tail = c["t_s"] >= 500.0
    assert np.max(np.abs(c["psi_float_deg"][tail] - 30.0)) < 1.0  # offset-free
