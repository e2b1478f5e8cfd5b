"""A user's own controller class plugs into a study file through the documented interface."""

from wdr_control.controllers import Controller, wrap_pi
from wdr_control.metrics import result_metrics
from wdr_control.settings import load_study
from wdr_control.simulation import simulate


class GliderP(Controller):
    """Proportional control of the glider heading (test fixture)."""

    target = "glider"
    period_s = 1.0

    def __init__(self, name, settings, context):
        super().__init__(name, settings, context)
        self.k = settings.get("gain", 2.0)

    def step(self, meas, setpoint):
        return self.k * wrap_pi(setpoint.at(meas.t_s) - meas.psi_glider)


def test_python_controller_in_study(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("""
duration_s = 200.0
[waves]
height_m = 0.2
length_m = 8.0
[setpoint]
target = "glider"
heading_deg = 20.0
[[controllers]]
name = "mine"
type = "python"
class = "tests.test_user_controller:GliderP"
gain = 1.5
""")
    st = load_study(p)
    res = simulate(st, st.controllers[0])
    m = result_metrics(res)
    assert m["target"] == "glider"
    assert abs(m["glider"]["steady_error_deg"]) < 0.5
