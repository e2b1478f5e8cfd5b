"""Linear analysis of the float heading lag: trim, linearisation (CasADi Jacobians of the one
model), float lag, loops and margins, as python-control objects with named signals.

Notebook use::

    from wdr_control.settings import load_study, default_study_path
    from wdr_control import linear
    study = load_study(default_study_path())
    G = linear.float_heading_plant(study)     # control.StateSpace, input 'rudder'
    T = linear.trim(study.model, linear.study_env(study))
    lag = linear.float_lag(G); lag.delay0_s   # low-frequency delay of psi_F behind psi_G (s)
"""

from .heading import float_heading_loop, float_heading_plant, study_env, study_heading
from .lag import FloatLag, float_lag, pole_table
from .linearize import LATERAL_STATES, LIN_STATES, OUTPUTS, coupling, jacobians, lateral_model, linearize, yaw_subsystem
from .loops import LoopMargins, PIDGains, critical_gain, kp_locus_system, loop_margins, pid_loop
from .trim import Trim, TrimError, trim

__all__ = [
    "float_heading_plant",
    "float_heading_loop",
    "study_env",
    "study_heading",
    "trim",
    "Trim",
    "TrimError",
    "linearize",
    "lateral_model",
    "yaw_subsystem",
    "jacobians",
    "coupling",
    "LIN_STATES",
    "LATERAL_STATES",
    "OUTPUTS",
    "float_lag",
    "FloatLag",
    "pole_table",
    "loop_margins",
    "LoopMargins",
    "pid_loop",
    "PIDGains",
    "critical_gain",
    "kp_locus_system",
]
