"""Linear analysis of the float heading lag (issue 3): trim, linearisation, float lag,
loop margins of the paper PID on either heading, and the LQI baseline design.

Notebook use::

    from wdr_control.analysis import trim, linearize, float_lag, loop_margins, pid_loop
    T = trim(P, env)                      # steady straight running (wave-averaged model)
    lin = linearize(T)                    # control.StateSpace, named signals
    lag = float_lag(lin); lag.delay0_s    # low-frequency delay of psi_F behind psi_G (s)
    loop_margins(pid_loop(lin, "float"))  # gm, pm, crossovers, closed-loop poles
"""
from .lag import FloatLag, float_lag, pole_table
from .linearize import LATERAL_STATES, LIN_STATES, OUTPUTS, coupling, jacobians, lateral_model, linearize, yaw_subsystem
from .loops import PAPER_PID, LoopMargins, PIDGains, critical_gain, kp_locus_system, loop_margins, pid_loop
from .lqi_design import LQIDesign, LQIWeights, design_lqi
from .trim import Trim, TrimError, trim

__all__ = ["trim", "Trim", "TrimError", "linearize", "lateral_model", "yaw_subsystem", "jacobians",
           "coupling", "LIN_STATES", "LATERAL_STATES", "OUTPUTS", "float_lag", "FloatLag", "pole_table",
           "loop_margins", "LoopMargins", "pid_loop", "PIDGains", "PAPER_PID", "critical_gain",
           "kp_locus_system", "design_lqi", "LQIDesign", "LQIWeights"]
