"""``wdr-control design-trial``: the written study loads, its open-loop rudder stays within the
model's limit, and the predicted standard errors fall with the trial's length."""

import json
import math

import numpy as np

from wdr_control.cli.main import main
from wdr_control.identification.keys import parse_keys
from wdr_control.identification.trial_design import predict, rate_limited, sequence
from wdr_control.settings import find_study, load_study

KEYS = ["rudder.lift_slope_per_rad", "vehicle.yaw_inertia_float_kgm2"]


def test_design_trial_writes_a_study_within_the_limits(tmp_path, capsys):
    out = tmp_path / "dt"
    args = ["design-trial", "--study", "default", "--duration-s", "120", "--out", str(out)]
    args += [a for k in KEYS for a in ("--fit", k)]
    assert main(args) == 0
    assert "relative" in capsys.readouterr().out
    st = load_study(out / "trial.toml")
    assert st.duration_s == 120.0 and len(st.controllers) == 1 and st.controllers[0].type == "open-loop"
    sched = st.controllers[0].settings["rudder_deg"]
    lim = math.degrees(st.model.rudder_max)
    assert max(abs(d) for _, d in sched) <= lim
    assert len({d for _, d in sched}) >= 3  # steps of both signs, not a constant
    rep = json.loads((out / "trial_design.json").read_text())
    assert [r["key"] for r in rep["predicted"]] == KEYS
    assert all(0 < r["relative_std_error"] < 1 for r in rep["predicted"])


def test_amplitude_beyond_the_limit_is_refused(tmp_path, capsys):
    code = main(
        ["design-trial", "--study", "default", "--fit", KEYS[0], "--amplitude-deg", "45", "--out", str(tmp_path / "x")]
    )
    assert code == 2 and "--amplitude-deg" in capsys.readouterr().err


def test_rate_limit_and_longer_trials():
    sched = sequence(300.0, math.radians(20.0), 10.0, 1)
    t = np.arange(0, 300.0, 0.25)
    a = rate_limited(sched, t, math.radians(10.0), 0.25)
    assert np.max(np.abs(np.diff(a))) <= math.radians(10.0) * 0.25 + 1e-12
    assert np.max(np.abs(a)) <= math.radians(20.0) + 1e-12
    st = load_study(find_study("default"))
    params = parse_keys(KEYS, st.model)
    _, rel_short = predict(st, params, sequence(150.0, math.radians(20.0), 10.0, 1), 150.0)
    _, rel_long = predict(st, params, sequence(400.0, math.radians(20.0), 10.0, 1), 400.0)
    assert np.all(rel_long < rel_short)
