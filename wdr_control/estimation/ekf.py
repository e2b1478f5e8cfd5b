"""Extended Kalman filter for the WDR heading states, the current and yaw biases.

Augmented state (SI, rad)::

    z = [xr (10, REDUCED_NAMES), c_north (m/s), c_east (m/s), b_F (rad/s^2), b_G (rad/s^2),
         m (share of the current on the glider), k (rudder-effectiveness error),
         j (float yaw-response error)]

``b_F``, ``b_G`` are yaw-acceleration biases of the float and the glider (any unmodelled yaw
moment on either body: current on the glider, wrong drag, lift or inertia, a rudder offset;
see :class:`~wdr_control.estimation.PredictionModel`).  With the current they are four
integrating disturbances for the four measured channels that can hold a steady offset (two
compasses, two GPS velocity components), so the filter's steady state has zero innovation
and the controller that uses it is offset-free (the argument is in ``docs/nmpc.md``).
``k`` scales the rudder the model sees (``1 + k``): a rudder lift or a glider yaw response
unlike the model's.  It is observable while the rudder works (turns); a constant bias in its
place would be right while accelerating into a turn and wrong, by twice as much, while
braking out of it.  The disturbance states are bounded (projected onto
``|c| <= max_current_mps``, ``|b_F| <= max_yaw_bias_float``, ``|b_G| <= max_yaw_bias_glider``,
``0 <= m <= 1``, ``|k| <= max_rudder_gain_error``, ``|j| <= max_float_yaw_error``).
``j`` scales the float's yaw acceleration (``1 + j``): a float yaw inertia unlike the
model's, which a constant bias would misrepresent the same way.

Prediction over one control period ``Ts`` uses the wave-averaged model with the plant's
actuator (the rudder moves from its measured angle toward the command at the maximum
rate); the current and the yaw biases are random walks.  Measurement update with
``y = [psi_F, psi_G, r_F, r_G, float_vn, float_ve]`` (compasses, gyros, float GPS
velocity).  Discrete covariance propagation ``P+ = F P F' + Q Ts`` with ``F`` the exact
Jacobian of the discretised model (forward sensitivities through the RK4 stages), the
prediction, its covariance and the update being CasADi functions compiled to C
(:mod:`~wdr_control.estimation.ekf_functions`) called on preallocated buffers; the update
with some channels invalid is numpy.  The environment (waves, mean
thrust) is a runtime input of the compiled functions (one build for every sea state).

The filter knows only what a controller on a real WDR knows: it starts from the first
measurement (headings, yaw rates; surge from the GPS speed; the other states zero) and its
measurement noise is the controller's assumption about its sensors
(:class:`EKFSettings`: ``heading_std``, ``yaw_rate_std``, ``gps_velocity_std``), never the
simulation's true initial state or the study's ``[sensors]`` noise.  With ``adapt_noise`` the
measurement noise in use is the filter's own estimate from its innovations (at least the
assumed, at most ``max_noise_ratio`` times it): a noisier compass, gyro or GPS than assumed,
or the wave-frequency motion the averaged model does not predict, is then filtered instead of
steered.

With ``wave_filter`` (and waves in the study's sea) the filter also carries the float's and
the glider's wave-frequency yaw, two oscillators appended to ``z``
(:mod:`~wdr_control.estimation.wave_states`): the compasses and gyros measure the
low-frequency state plus them, and the estimate the controller plans from
(:meth:`CurrentEKF.estimate`) is the low-frequency part only.  Without it (or in calm water)
the filter is exactly the one above.

A sample some of whose sensors the controller found invalid (not finite, out of range: the
controller's :class:`~wdr_control.controllers.sensor_gate.SensorGate`) is passed with those
channels named (``invalid``, :data:`MEAS_CHANNELS`): the update uses the valid channels only
(none valid: predict only), and the noise statistics skip that sample.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.linalg as sla

from ..model import ENV_IX
from ..numerics.compile_cache import compile_function
from ..numerics.compiler_flags import fast_flags
from .augmented_state import Z
from .disturbances import Disturbances
from .ekf_functions import (
    NY,
    innovation_function,
    measurement_function,
    predict_function,
    update_function,
)
from .prediction import RIX, PredictionModel, reduce_state
from .wave_model import for_sea
from .wave_states import NWAVE, WaveStates

NZ = Z.size
IX = Z.xr  # the reduced state in z
ID = slice(IX.stop, Z.size)  # the disturbance blocks in z
IC = Z.current  # current (north, east) in z
IB = Z.yaw_bias  # yaw-acceleration biases (float, glider) in z
IM = Z.index("current_share")  # share of the current acting on the glider (0..1) in z
IK = Z.index("rudder_gain_error")  # k: the model sees (1 + k) times the rudder
IJ = Z.index("float_yaw_error")  # j: r_F_dot is (1 + j) times the model's
#: the Measurement fields of the update's channels, in the order of ``y``
MEAS_CHANNELS = ("psi_float", "psi_glider", "r_float", "r_glider", "float_vn", "float_ve")


def _fortran(flat: np.ndarray) -> np.ndarray:
    """The (NZ, NZ) matrix view of a flat column-major buffer."""
    return flat.reshape((NZ, NZ), order="F")


class _Bound:
    """A CasADi function evaluated on fixed numpy buffers (``Function.buffer``): calling it
    reads ``args`` and writes ``results`` in place."""

    def __init__(self, fn: ca.Function, args, results):
        self._buf, self._eval = fn.buffer()
        self._arrays = (*args, *results)  # kept alive: the buffer holds pointers into them
        for i, a in enumerate(args):
            self._buf.set_arg(i, memoryview(a))
        for i, a in enumerate(results):
            self._buf.set_res(i, memoryview(a))

    def __call__(self) -> None:
        self._eval()


@dataclass
class Estimate:
    """What a model-based controller needs: the reduced state (REDUCED_NAMES; SI, rad) and
    the estimated disturbances (:class:`~wdr_control.estimation.disturbances.Disturbances`)."""

    xr: np.ndarray
    disturbances: Disturbances

    @property
    def current_ne(self) -> np.ndarray:
        """m/s, the current (north, east)."""
        return self.disturbances.current_ne

    @property
    def yaw_bias(self) -> np.ndarray:
        """rad/s^2, yaw-acceleration biases (float, glider)."""
        return self.disturbances.yaw_bias

    @property
    def current_on_glider(self) -> float:
        return self.disturbances.current_on_glider

    @property
    def rudder_gain_error(self) -> float:
        return self.disturbances.rudder_gain_error

    @property
    def float_yaw_error(self) -> float:
        return self.disturbances.float_yaw_error


@dataclass
class EKFSettings:
    """Process and measurement noise (standard deviations; SI, rad).

    Process noise is per sqrt(second) (random-walk intensity).  ``heading_std``,
    ``yaw_rate_std``, ``gps_velocity_std`` are the sensor noise the filter assumes (defaults:
    a typical WDR compass 0.5 deg, gyro 0.2 deg/s, GPS velocity 0.02 m/s, as in the README);
    the floors are the smallest standard deviations used (they also cover the wave-frequency
    motion that the averaged model does not predict)."""

    q_attitude: float = 1e-3  # rad/sqrt(s), phi and theta
    q_heading: float = 1e-3  # rad/sqrt(s)
    q_velocity: float = 5e-3  # m/s/sqrt(s), u and v
    q_rate: float = 2e-3  # rad/s/sqrt(s), p, q, r_F, r_G
    q_current: float = 2e-3  # m/s/sqrt(s)
    q_yaw_bias: float = 2e-4  # rad/s^2/sqrt(s)
    heading_std_floor: float = math.radians(0.2)  # rad
    yaw_rate_std_floor: float = math.radians(0.1)  # rad/s
    gps_std_floor: float = 0.03  # m/s
    heading_std: float = math.radians(0.5)  # rad, assumed compass noise
    yaw_rate_std: float = math.radians(0.2)  # rad/s, assumed gyro noise
    gps_velocity_std: float = 0.02  # m/s, assumed GPS velocity noise
    initial_current_std: float = 0.2  # m/s
    initial_yaw_bias_std: float = 5e-3  # rad/s^2
    q_current_share: float = 2e-3  # 1/sqrt(s), share of the current acting on the glider
    initial_current_share_std: float = 0.3
    max_current_mps: float = 2.0  # m/s, strongest ocean surface currents
    max_yaw_bias_float: float = 0.1  # rad/s^2, see docs/nmpc.md
    max_yaw_bias_glider: float = 0.1  # rad/s^2, see docs/nmpc.md
    q_rudder_gain: float = 2e-3  # 1/sqrt(s), rudder-effectiveness error k
    initial_rudder_gain_std: float = 0.15
    max_rudder_gain_error: float = 0.5  # |k|: half to one and a half times the model's rudder
    q_float_yaw: float = 2e-3  # 1/sqrt(s), float yaw-response error j
    initial_float_yaw_std: float = 0.15
    max_float_yaw_error: float = 0.5  # |j|: a float yaw inertia 2/3 to 2 times the model's
    adapt_noise: bool = True  # estimate the measurement noise from the innovations (never below the assumed)
    noise_window_s: float = 60.0  # s, time constant of the innovation statistics
    max_noise_ratio: float = 5.0  # the estimated noise std is at most this times the assumed
    wave_filter: bool = True  # carry the wave-frequency yaw of both bodies (wave_states.py; calm water: none)
    wave_filter_damping: float = 0.2  # zeta of the wave yaw oscillators
    wave_yaw_std: float = math.radians(0.3)  # rad, stationary std of the wave yaw (both bodies)


#: RK4 steps per period of the EKF's prediction (the NMPC raises it in a fast sea)
EKF_SUBSTEPS = 4


def ekf_functions(
    pred: PredictionModel, period_s: float, substeps: int = EKF_SUBSTEPS, compile: bool = True
) -> tuple[ca.Function, ca.Function, ca.Function, ca.Function]:
    """The filter's functions (compiled to C when ``compile``; module ``ekf_functions``): the
    prediction over ``period_s`` s in ``substeps`` RK4 steps (``ekf_predict``: z, P -> z, F P F'
    + Qd, F), the innovation (``ekf_innovation``) and the all-channels update (``ekf_update``;
    ``ekf_update_wave``: of the state with the wave filter's states); they depend on the design
    model of ``pred`` only (not on its ``env_nominal``)."""
    functions = (
        predict_function(pred, float(period_s), substeps),
        innovation_function(measurement_function(pred)),
        update_function(),
        update_function(NZ + NWAVE, "ekf_update_wave"),
    )
    # -O1 for the prediction: about 3 s of gcc CPU; -O2 builds twice as long for 15 % faster code
    opts = ("-O1", "-O2", "-O2", "-O2")
    return tuple(
        (compile_function(f, opt=fast_flags(o)) if compile else f) for f, o in zip(functions, opts, strict=True)
    )


class CurrentEKF:
    """EKF on the prediction model augmented with the current and the yaw biases.

    Call :meth:`reset` with the first measurement, then every control period
    :meth:`step(meas, cmd_prev)` (``cmd_prev``: rudder command sent at the previous sample, rad).
    """

    def __init__(
        self,
        pred: PredictionModel,
        period_s: float,
        settings: EKFSettings | None = None,
        substeps: int = EKF_SUBSTEPS,
        compile: bool = True,
        functions: tuple[ca.Function, ca.Function, ca.Function, ca.Function] | None = None,
    ):
        self.pred = pred
        self.Ts = float(period_s)
        self.s = settings or EKFSettings()
        self.env = np.asarray(pred.env_nominal, float)
        predict, innovation, update, update_wave = functions or ekf_functions(pred, self.Ts, substeps, compile)
        # preallocated buffers of the functions (CasADi buffer calls, no conversions; flat
        # column-major as CasADi stores matrices, with (NZ, NZ) Fortran-order views)
        self._zb, self._Pb = np.zeros(NZ), np.zeros(NZ * NZ)  # z, P in
        self._zp, self._Pp, self._Fb = np.zeros(NZ), np.zeros(NZ * NZ), np.zeros(NZ * NZ)  # predicted z, P; F
        self._zu, self._Pu = np.zeros(NZ), np.zeros(NZ * NZ)  # updated z, P
        self._deltab, self._cmdb = np.zeros(1), np.zeros(1)  # rudder angle at the last sample, command
        self._envb, self._Qdb, self._yb = self.env.copy(), np.zeros(NZ * NZ), np.zeros(NY)
        self._rudderb = np.zeros(1)  # the measured rudder angle of the update
        self._nu, self._H, self._hph, self._Rb = np.zeros(NY), np.zeros(NY * NZ), np.zeros(NY), np.zeros(NY * NY)
        self._predict = _Bound(
            predict,
            (self._zb, self._deltab, self._cmdb, self._envb, self._Pb, self._Qdb),
            (self._zp, self._Pp, self._Fb),
        )
        self._innovation = _Bound(
            innovation, (self._zb, self._Pb, self._yb, self._rudderb, self._envb), (self._nu, self._H, self._hph)
        )
        self._update_all = _Bound(update, (self._zb, self._Pb, self._nu, self._H, self._Rb), (self._zu, self._Pu))
        self._Qd = np.diag(self._q() ** 2 * self.Ts)
        self._Qd_full = self._Qd.copy()
        s = self.s
        sd = (
            [max(s.heading_std, s.heading_std_floor)] * 2
            + [max(s.yaw_rate_std, s.yaw_rate_std_floor)] * 2
            + [max(s.gps_velocity_std, s.gps_std_floor)] * 2
        )
        #: the assumed measurement noise covariance (the floor of the one in use)
        self.R = np.diag(np.square(sd))
        #: the measurement noise covariance in use (the innovation estimate, see _adapt)
        self.R_used = self.R.copy()
        self._nu_prev: np.ndarray | None = None
        self._nu_var = np.diag(self.R).copy()
        s = self.s
        wave = for_sea(self.env, s.wave_filter_damping, s.wave_yaw_std) if s.wave_filter else None
        #: the wave-frequency states (None: no wave filter, or calm water)
        self.wave = WaveStates(wave, self.Ts, NZ, NY) if wave is not None else None
        #: length of the filter's state: z, and the wave states after it
        self.n = NZ + (NWAVE if self.wave is not None else 0)
        self.z = np.zeros(self.n)
        self.P = np.eye(self.n)
        self._delta_prev = 0.0
        if self.wave is not None:  # the all-channels update of the longer state, on its own buffers
            n = self.n
            self._wz, self._wP, self._wnu, self._wH = np.zeros(n), np.zeros(n * n), np.zeros(NY), np.zeros(NY * n)
            self._wzu, self._wPu = np.zeros(n), np.zeros(n * n)
            self._update_wave = _Bound(
                update_wave, (self._wz, self._wP, self._wnu, self._wH, self._Rb), (self._wzu, self._wPu)
            )

    def _q(self) -> np.ndarray:
        """Random-walk intensities of every entry of z (per sqrt(s)), from the blocks."""
        return np.array(Z.per_entry(self.s, "walk"))

    def reset(self, meas, keep_noise: bool = False, invalid: Collection[str] = ()) -> None:
        """Initialise from the first measurement alone (headings, yaw rates, GPS speed);
        ``keep_noise`` keeps the innovation statistics (a restart within a run); ``invalid``:
        the channels of ``meas`` not to update from (their values are the controller's
        substitutes)."""
        if not keep_noise:
            self.R_used = self.R.copy()
            self._nu_prev = None
            self._nu_var = np.diag(self.R).copy()
        z = np.zeros(self.n)
        z[RIX["psi_F"]], z[RIX["psi_G"]] = meas.psi_float, meas.psi_glider
        z[RIX["r_F"]], z[RIX["r_G"]] = meas.r_float, meas.r_glider
        z[RIX["u"]] = math.hypot(meas.float_vn, meas.float_ve)
        z[IM] = self.pred.current_on_glider
        self.z = z
        p0 = np.array(Z.per_entry(self.s, "initial"))  # initial standard deviations, from the blocks
        self.P = np.diag(p0**2)
        if self.wave is not None:
            self.P = sla.block_diag(self.P, self.wave.initial_covariance())
        self._delta_prev = meas.rudder
        self._update(meas, invalid)

    def scale_disturbance_walks(self, scale: float) -> None:
        """Random walks of the disturbance states (current, yaw biases, m, k, j) at ``scale``
        times their settings' intensity (1: as set)."""
        self._Qd = self._Qd_full.copy()
        self._Qd[IC.start :, IC.start :] *= scale**2  # the disturbance blocks: the current and all after it

    def reset_model_errors(self) -> None:
        """Put the model-error states (the current's share on the glider ``m``, the rudder
        effectiveness error ``k``, the float yaw-response error ``j``) back to their priors,
        uncorrelated with the rest: the NMPC's progress check found the model steering the
        wrong way (``controllers/nmpc/progress_check.py``).  State, current and biases stay."""
        s = self.s
        for i, value, std in (
            (IM, self.pred.current_on_glider, s.initial_current_share_std),
            (IK, 0.0, s.initial_rudder_gain_std),
            (IJ, 0.0, s.initial_float_yaw_std),
        ):
            self.z[i] = value
            self.P[i, :] = 0.0
            self.P[:, i] = 0.0
            self.P[i, i] = std**2

    def _update(self, meas, invalid: Collection[str] = ()) -> None:
        """Measurement update with every channel, or with the valid ones only when ``invalid``
        names some (none valid: no update); the innovation statistics skip such a sample (the
        next one starts a new difference)."""
        y = np.array([meas.psi_float, meas.psi_glider, meas.r_float, meas.r_glider, meas.float_vn, meas.float_ve])
        keep = [i for i, c in enumerate(MEAS_CHANNELS) if c not in invalid] if invalid else None
        if keep is not None:
            self._nu_prev = None
            if not keep:
                return
        self._zb[:], self._envb[:] = self.z[:NZ], self.env
        np.copyto(_fortran(self._Pb), self.P[:NZ, :NZ])
        self._yb[:] = y
        self._rudderb[0] = meas.rudder
        self._innovation()  # nu, H, diag(H P H') of z
        H = self._H.reshape((NY, NZ), order="F")
        if self.wave is not None:  # of the full state: z and the wave states
            nu, H, hph = self.wave.innovation(self.z, self.P, self._nu, H)
            if keep is not None:
                self._update_channels(keep, nu, H)
            else:
                if self.s.adapt_noise:
                    self._adapt(nu, hph)
                self._update_wave_all(nu, H)
        elif keep is None:
            if self.s.adapt_noise:
                self._adapt(self._nu.copy(), self._hph.copy())
            self._Rb[:] = self.R_used.ravel(order="F")
            self._update_all()
            self.z, self.P = self._zu.copy(), _fortran(self._Pu).copy()
        else:
            self._update_channels(keep, self._nu, H)
        self._bound()

    def _update_wave_all(self, nu: np.ndarray, H: np.ndarray) -> None:
        """The all-channels update of the state with the wave states (compiled, ``ekf_update_wave``)."""
        n = self.n
        self._wz[:], self._wnu[:], self._Rb[:] = self.z, nu, self.R_used.ravel(order="F")
        np.copyto(self._wP.reshape((n, n), order="F"), self.P)
        np.copyto(self._wH.reshape((NY, n), order="F"), H)
        self._update_wave()
        self.z, self.P = self._wzu.copy(), self._wPu.reshape((n, n), order="F").copy()

    def _update_channels(self, keep: list[int], nu: np.ndarray, H: np.ndarray) -> None:
        """The update (numpy) with the channels ``keep`` of the innovation ``nu`` and its
        Jacobian ``H`` (NY x the state's length)."""
        H = H[keep]
        nu = nu[keep]
        HPH = H @ self.P @ H.T
        R = self.R_used[np.ix_(keep, keep)]
        S = HPH + R
        K = np.linalg.solve(S, H @ self.P).T
        self.z = self.z + K @ nu
        I_KH = np.eye(self.n) - K @ H
        self.P = I_KH @ self.P @ I_KH.T + K @ R @ K.T  # Joseph form
        self.P = 0.5 * (self.P + self.P.T)

    def _adapt(self, nu: np.ndarray, hph: np.ndarray) -> None:
        """Innovation-based estimate of the measurement noise (per channel): half the mean
        square of the innovation's change from one sample to the next (a slowly varying model
        error, e.g. during a turn, cancels in the difference; white noise and the wave-frequency
        motion the averaged model does not predict do not), less the predicted part ``H P H'``,
        as an exponential average over ``noise_window_s``.  The covariance in use is that
        estimate clipped to [assumed, (max_noise_ratio * assumed std)^2]."""
        a = min(1.0, self.Ts / self.s.noise_window_s)
        if self._nu_prev is not None:
            self._nu_var = (1 - a) * self._nu_var + a * (0.5 * (nu - self._nu_prev) ** 2 - hph)
            r0 = self.R.diagonal()
            # np.clip's arithmetic (and NaN propagation), without its overhead
            self.R_used = np.diag(np.minimum(np.maximum(self._nu_var, r0), r0 * self.s.max_noise_ratio**2))
        self._nu_prev = nu

    def _bound(self) -> None:
        """Project the disturbance states onto their physical ranges (and a non-finite
        estimate back to the last finite one)."""
        s = self.s
        c = self.z[IC]
        speed = math.hypot(c[0], c[1])
        if speed > s.max_current_mps:
            self.z[IC] = c * (s.max_current_mps / speed)
        lim = (s.max_yaw_bias_float, s.max_yaw_bias_glider)
        self.z[IB] = np.minimum(np.maximum(self.z[IB], (-lim[0], -lim[1])), lim)  # np.clip, cheaper
        self.z[IM] = min(1.0, max(0.0, self.z[IM]))
        self.z[IK] = min(s.max_rudder_gain_error, max(-s.max_rudder_gain_error, self.z[IK]))
        self.z[IJ] = min(s.max_float_yaw_error, max(-s.max_float_yaw_error, self.z[IJ]))

    def step(self, meas, cmd_prev: float, invalid: Collection[str] = ()) -> Estimate:
        """Predict from the previous sample with the command sent then, update with ``meas``
        (but for its ``invalid`` channels, :data:`MEAS_CHANNELS`).  A non-finite prediction or
        update restarts the filter from ``meas`` (keeping the disturbance estimates)."""
        z_old, P_old = self.z, self.P  # replaced below, never changed in place
        self._zb[:], self._envb[:] = self.z[:NZ], self.env
        np.copyto(_fortran(self._Pb), self.P[:NZ, :NZ])
        np.copyto(_fortran(self._Qdb), self._Qd)
        self._deltab[0], self._cmdb[0] = self._delta_prev, cmd_prev
        self._predict()  # z, F P F' + Qd, F
        if self.wave is None:
            self.z, self.P = self._zp.copy(), _fortran(self._Pp).copy()
        else:
            self.z, self.P = self.wave.predict(z_old, P_old, self._zp, _fortran(self._Pp), _fortran(self._Fb))
        if np.isfinite(self.z).all() and np.isfinite(self.P).all():
            self._update(meas, invalid)
        if not (np.isfinite(self.z).all() and np.isfinite(self.P).all()):
            self.reset(meas, keep_noise=True, invalid=invalid)
            self.z[ID] = z_old[ID] if np.isfinite(z_old[ID]).all() else 0.0
            self.P[ID, ID] = P_old[ID, ID] if np.isfinite(P_old).all() else self.P[ID, ID]
        self._delta_prev = meas.rudder
        return self.estimate()

    def estimate(self) -> Estimate:
        z = self.z
        return Estimate(
            z[IX].copy(), Disturbances(z[IC].copy(), z[IB].copy(), float(z[IM]), float(z[IK]), float(z[IJ]))
        )


class OracleEstimator:
    """The true state and current from the simulation (for comparison only)."""

    def __init__(self, *args, **kwargs):
        self._est = None

    def reset(self, meas, invalid: Collection[str] = ()) -> None:
        self._est = self._from(meas)

    @staticmethod
    def _from(meas) -> Estimate:
        env = np.asarray(meas.env, dtype=float)
        speed, direction = env[ENV_IX["current_speed_mps"]], env[ENV_IX["current_dir_rad"]]
        c = speed * np.array([math.cos(direction), math.sin(direction)])
        return Estimate(
            reduce_state(meas.x_true), Disturbances(c, np.zeros(2), float(env[ENV_IX["current_on_glider"]]))
        )

    def step(self, meas, cmd_prev: float, invalid: Collection[str] = ()) -> Estimate:
        self._est = self._from(meas)
        return self._est

    def estimate(self) -> Estimate:
        return self._est
