"""One-call linear models of a study's float-heading loop (notebook entry points)."""

from __future__ import annotations

from typing import Any

import control
import numpy as np

from ..model import make_env
from ..settings.study import Study
from .linearize import linearize
from .trim import trim


def study_env(study: Study) -> np.ndarray:
    """True environment vector of a study (waves and current; ``ENV_NAMES``)."""
    return make_env(study.model, study.waves, study.current, study.wind)


def study_heading(study: Study) -> float:
    """Float heading (rad) at which the study is analysed: the final float set point, else 0."""
    sp = study.setpoint
    if sp is not None and sp.target == "float":
        return sp.schedule[-1][1]
    return 0.0


def float_heading_plant(study: Study) -> control.StateSpace:
    """The linearised WDR of a study, as a python-control ``StateSpace``.

    Trimmed at steady straight running on the float heading set point in the study's waves
    and current (wave-averaged model), linearised by CasADi's exact Jacobians.

    Parameters
    ----------
    study : Study
        From :func:`wdr_control.settings.load_study`.

    Returns
    -------
    control.StateSpace
        States ``phi, theta, psi_F, psi_G, u, v, p, q, r_F, r_G`` (deviations, SI/rad),
        input ``rudder`` (rad), outputs ``psi_float``, ``psi_glider`` (rad), ``r_float``,
        ``r_glider`` (rad/s).

    Raises
    ------
    TrimError
        When no steady straight running exists (no waves, or a current too strong).
    """
    return linearize(trim(study.model, study_env(study), study_heading(study)), name="wdr_float_heading")


def float_heading_loop(study: Study, controller: Any) -> control.StateSpace:
    """Loop transfer function of ``controller`` on the study's linearised plant, broken at
    the rudder (negative feedback: the closed loop is ``1 + L = 0``).

    Parameters
    ----------
    study : Study
    controller : Controller
        Built for the study (e.g. ``wdr_control.simulation.make_controller(spec, study)``);
        must have a linear equivalent (PID, LQI).

    Returns
    -------
    control.StateSpace
        SISO, rad -> rad (continuous for the PID with a half-sample delay, discrete for the LQI).
    """
    L = controller.linear_loop(float_heading_plant(study))
    if L is None:
        raise TypeError(f"controller {getattr(controller, 'name', controller)!r} has no linear equivalent")
    return L
