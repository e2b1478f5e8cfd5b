"""The wave-resolved plant as compiled CasADi functions.

Per controller sample there is one call into compiled code that advances the plant by
``period_s / dt_s`` steps (the C-compiled RK4 step with the rudder actuator, called that many
times in sequence), so there is no Python work per plant step; the closed loop makes that call
through a :class:`Stepper` (preallocated buffers, the state advanced in place).  Augmented
state ``xa = [x (STATE_NAMES); rudder (rad); t (s); AUX_NAMES]`` (the wave-resolved model's
extra states last, so that ``xa[:12]``, ``xa[12]``, ``xa[13]`` keep their meaning; the
wave-averaged variant carries them unchanged).

The environment (waves, current, thrust) and the vehicle's scalar coefficients
(:data:`~wdr_control.model.params.RUNTIME_FIELDS`, a vector ``theta``) are runtime inputs of
the compiled functions: one build serves every sea state and every ``[plant.scale]``
mismatch of a vehicle (only its thrust table, options, variant and ``dt`` are compiled in).
An irregular sea is one more runtime input, ``sea`` (its components, zero-padded to a fixed
``n_sea``): one build serves every spectrum, height, period and seed.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..model import ENV_NAMES, ModelParams, build_model
from ..model import sea_phasors as phasors
from ..model.params import RUNTIME_FIELDS, runtime_values, structure, with_runtime
from ..model.sea import SEA_INPUT_FIELDS
from ..model.signals import AUX_NAMES
from ..numerics.compile_cache import compile_function
from ..numerics.compiler_flags import fast_flags
from ..numerics.memo import memo
from ..numerics.rk4 import rk4
from .actuator import rudder_after_step

NX = 12
NAUX = len(AUX_NAMES)
NXA = NX + 2 + NAUX  #: augmented state: x, rudder angle, time, the resolved model's extra states


def model_state(xa, variant: str = "resolved"):
    """The model's state (the resolved variant: x and AUX_NAMES) inside an augmented state
    (any CasADi type or a numpy array, rows first)."""
    if variant != "resolved":
        return xa[:NX]
    if isinstance(xa, np.ndarray):
        return np.concatenate([xa[:NX], xa[NX + 2 :]], axis=0)
    return ca.vertcat(xa[:NX], xa[NX + 2 :])


def augmented_next(xa, x_new, d_new, t_new, variant: str):
    """The augmented state after a step from the model's new state ``x_new``."""
    aux = x_new[NX:] if variant == "resolved" else xa[NX + 2 :]
    return ca.vertcat(x_new[:NX], d_new, t_new, aux)


def initial_augmented(P: ModelParams, x0: np.ndarray) -> np.ndarray:
    """The augmented state at rest in the rudder at 0 and t = 0 from the model state ``x0``
    (12): the umbilical stretched by the glider's weight in water (W / k), the wave-mean
    velocity equal to the CG's horizontal velocity, the float on the wave surface."""
    x0 = np.asarray(x0, float)
    psi, u, v = x0[5], x0[6], x0[7]
    vn, ve = u * np.cos(psi) - v * np.sin(psi), u * np.sin(psi) + v * np.cos(psi)
    return np.concatenate([x0[:NX], [0.0, 0.0], [P.W / P.umbilical_stiffness, 0.0, vn, ve, 0.0, 0.0]])


def compile_flags() -> str:
    """The C compiler flags of the plant's functions on this machine
    (:func:`~wdr_control.numerics.compiler_flags.fast_flags` at ``-O2``)."""
    return fast_flags("-O2")


def plant_step(P: ModelParams, variant: str, dt: float) -> ca.Function:
    """One plant step with the actuator: ``(xa, cmd, env) -> xa_next`` over ``dt`` s.

    The rudder moves toward the command ``cmd`` (rad) within the model file's angle and
    rate limits (:func:`rudder_after_step`), then the model is integrated by one RK4 step
    with that rudder held.
    """
    model = build_model(P, variant)
    xa = ca.SX.sym("xa", NXA)
    cmd = ca.SX.sym("cmd")
    env = ca.SX.sym("env", len(ENV_NAMES))
    x, d, t = model_state(xa, variant), xa[NX], xa[NX + 1]
    d_new = rudder_after_step(P, d, cmd, dt)
    x_new = model.rk4_expr(x, d_new, t, env, dt)
    return ca.Function(
        "wdr_plant_step",
        [xa, cmd, env],
        [augmented_next(xa, x_new, d_new, t + dt, variant)],
        ["xa", "cmd", "env"],
        ["xa_next"],
    )


def exact_cse(expr: ca.SX) -> ca.SX:
    """``expr`` with identical operations on identical operands evaluated once (CasADi's
    common-subexpression elimination), with CasADi's on-the-fly simplifications switched off
    while it rebuilds the graph: merged nodes can form patterns such as ``(a - b) + b`` that
    the simplifier would fold to ``a``, which is not the same floating-point arithmetic.  The
    result evaluates bit for bit as ``expr`` does (``tests/test_plant_speed_equivalence.py``).
    The switch is CasADi's process-wide option: not for use while another thread builds
    expressions (the toolkit builds in one thread per process)."""
    before = ca.GlobalOptions.getSimplificationOnTheFly()
    ca.GlobalOptions.setSimplificationOnTheFly(False)
    try:
        return ca.cse(expr)
    finally:
        ca.GlobalOptions.setSimplificationOnTheFly(before)


class _CompiledPlant:
    """The compiled functions of one vehicle *structure* (:func:`structure`), variant and dt,
    with ``theta`` (:data:`RUNTIME_FIELDS`) as their last input."""

    def __init__(self, S: ModelParams, variant: str, dt: float, n_sea: int = 0):
        theta = ca.SX.sym("theta", len(RUNTIME_FIELDS))
        Ps = with_runtime(S, [theta[i] for i in range(len(RUNTIME_FIELDS))])
        model = build_model.__wrapped__(Ps, variant, n_sea)  # symbolic coefficients: not memoised
        self.n_sea, self.variant = n_sea, variant
        xa = ca.SX.sym("xa", NXA)
        cmd = ca.SX.sym("cmd")
        env = model.env
        sea = [model.sea] if n_sea else []
        x, d, t = model_state(xa, variant), xa[NX], xa[NX + 1]
        d_new = rudder_after_step(Ps, d, cmd, dt)
        if n_sea:
            x_new, rot = self._rk4_irregular(model, theta, x, d_new, t, dt)
            sea.append(rot)
        else:
            f = ca.Function("wdr_f_theta", [*model.inputs, theta], [model.xdot])
            x_new = rk4(lambda x_, tt: f(x_, d_new, tt, env, theta), x, dt, t, t + dt / 2, t + dt)
        # exact_cse merges identical operations on identical operands (the same arithmetic, evaluated
        # once): the RK4 stages' repeated sines and cosines of the headings and attitude angles
        # (regular waves: 206 -> 58 per step) and repeated products
        self._step = ca.Function(
            "wdr_plant_step_theta",
            [xa, cmd, env, *sea, theta],
            [exact_cse(augmented_next(xa, x_new, d_new, t + dt, variant))],
        )
        sfx = f"_sea{n_sea}" if n_sea else ""
        self._out_sx = ca.Function(
            f"wdr_y_theta{sfx}",
            [*model.inputs, theta],
            [exact_cse(model.outputs)],
            [*model.input_names, "theta"],
            ["y"],
        )
        self.outputs = compile_function(self._out_sx, opt=compile_flags())
        self._blocks: dict[int, ca.Function] = {}

    @staticmethod
    def _rk4_irregular(model, theta, x, delta, t, dt):
        """One RK4 step in an irregular sea with the sea's phasors evaluated once, at the step's
        start, and carried to the stages by exact time rotations and the displacement series
        (:mod:`~wdr_control.model.sea_phasors`).  Returns the new state and the symbolic input
        ``rot`` = [cos, sin] of omega_i dt/2 (2 n_sea; :meth:`Plant.set_sea` computes it)."""
        n = model.n_sea
        rot = ca.SX.sym("sea_rot", 2 * n)
        f = ca.Function("wdr_f_ref_theta", [*model.inputs, model.sea_ref, theta], [model.xdot_ref])
        # the first stage is at the reference point itself: exact xdot and the reference share
        # their trigonometry
        f0 = ca.Function("wdr_f_theta", [*model.inputs, theta], [model.xdot, model.sea_ref_expr])
        k1, ref0 = f0(x, delta, t, model.env, model.sea, theta)
        c_half, s_half = rot[:n], rot[n:]
        ref_half = phasors.advance_in_time(ref0, c_half, s_half, n)
        ref_full = phasors.advance_in_time(ref0, *phasors.double_time(c_half, s_half), n)

        def rhs(x_, stage):
            if stage is None:  # rk4's first stage: the state x itself, evaluated above
                return k1
            tt, ref = stage
            return f(x_, delta, tt, model.env, model.sea, ref, theta)

        return rk4(rhs, x, dt, None, (t + dt / 2, ref_half), (t + dt, ref_full)), rot

    def block(self, n: int) -> ca.Function:
        """:meth:`block_function` compiled (cached per ``n``)."""
        if n not in self._blocks:
            self._blocks[n] = compile_function(self.block_function(n), opt=compile_flags())
        return self._blocks[n]

    def block_function(self, n: int) -> ca.Function:
        """``(xa, cmd, env, [sea, sea_rot,] theta) -> (trajectory NXA x n, outputs at the end)``:
        n plant steps (CasADi, not compiled)."""
        xa = ca.MX.sym("xa", NXA)
        cmd = ca.MX.sym("cmd")
        env = ca.MX.sym("env", len(ENV_NAMES))
        sea = [ca.MX.sym("sea", len(SEA_INPUT_FIELDS) * self.n_sea)] if self.n_sea else []
        rot = [ca.MX.sym("sea_rot", 2 * self.n_sea)] if self.n_sea else []
        th = ca.MX.sym("theta", len(RUNTIME_FIELDS))
        # n calls of the step in sequence (not mapaccum, which copies the constant inputs
        # sea, rot, theta, env n times per call)
        cols, x = [], xa
        for _ in range(n):
            x = self._step(x, cmd, env, *sea, *rot, th)
            cols.append(x)
        y = self._out_sx(model_state(x, self.variant), x[NX], x[NX + 1], env, *sea, th)
        sfx = f"_sea{self.n_sea}" if self.n_sea else ""
        return ca.Function(f"wdr_block{n}{sfx}", [xa, cmd, env, *sea, *rot, th], [ca.horzcat(*cols), y])


@memo(maxsize=8)
def _compiled(S: ModelParams, variant: str, dt: float, n_sea: int = 0) -> _CompiledPlant:
    return _CompiledPlant(S, variant, dt, n_sea)


class Plant:
    """Compiled plant functions for one (vehicle, variant, dt, sea size); get one with
    :meth:`get`.

    The compiled code is shared by every vehicle of the same :func:`structure`; this object
    holds the vehicle's coefficients ``theta`` and the sea input (``n_sea > 0``: set it with
    :meth:`set_sea`) and passes them on each call."""

    def __init__(self, P: ModelParams, variant: str, dt: float, n_sea: int = 0):
        self.P, self.variant, self.dt, self.n_sea = P, variant, dt, n_sea
        self._c = _compiled(structure(P), variant, round(dt, 12), n_sea)
        self.theta = runtime_values(P)
        self.sea = np.zeros(len(SEA_INPUT_FIELDS) * n_sea)
        self.sea_rot = np.tile([1.0, 0.0], (n_sea, 1)).T.ravel()  # cos, sin of omega dt / 2
        self._blocks: dict[int, _Bound] = {}
        self._maps: dict[int, _Buffered] = {}

    @staticmethod
    def get(P: ModelParams, variant: str, dt: float, n_sea: int = 0) -> Plant:
        """The (memoised) plant of a vehicle, variant, step ``dt`` (s) and sea size (0: the
        regular wave of the environment vector; n: an irregular sea of n components)."""
        return _plant(P, variant, round(dt, 12), n_sea)

    def set_sea(self, sea: np.ndarray) -> None:
        """The sea input (:func:`~wdr_control.model.wdr.sea_input`) of the next calls."""
        self.sea[...] = np.asarray(sea, float).ravel()
        omega = self.sea.reshape(len(SEA_INPUT_FIELDS), self.n_sea)[SEA_INPUT_FIELDS.index("freq_rads")]
        self.sea_rot[...] = np.concatenate([np.cos(omega * self.dt / 2), np.sin(omega * self.dt / 2)])

    def _extra(self):
        return [self.sea, self.theta] if self.n_sea else [self.theta]

    def outputs(self, x, delta, t, env):
        """Model outputs (OUTPUT_NAMES) at one model state (:func:`model_state`)."""
        return self._c.outputs(x, delta, t, env, *self._extra())

    def outputs_at(self, xa, env):
        """Model outputs (OUTPUT_NAMES) at one augmented state (NXA)."""
        return self.outputs(model_state(np.asarray(xa, float), self.variant), xa[NX], xa[NX + 1], env)

    def initial(self, x0) -> np.ndarray:
        """The augmented state (NXA) at t = 0 from a model state ``x0`` (12): :func:`initial_augmented`."""
        return initial_augmented(self.P, x0)

    def stepper(self, n: int, env: np.ndarray) -> Stepper:
        """A new :class:`Stepper`: n plant steps per call in the environment ``env`` (a copy)."""
        extra = [self.sea, self.sea_rot, self.theta] if self.n_sea else [self.theta]
        return Stepper(self._c.block(n), env, extra)

    def block(self, n: int) -> _Bound:
        """``(xa, cmd, env) -> (trajectory NXA x n, outputs at the end)``: n plant steps."""
        if n not in self._blocks:
            extra = [self.sea, self.sea_rot, self.theta] if self.n_sea else [self.theta]
            self._blocks[n] = _Bound(_Buffered(self._c.block(n)), extra)
        return self._blocks[n]

    def outputs_over(self, traj: np.ndarray, env: np.ndarray) -> np.ndarray:
        """Outputs (OUTPUT_NAMES x N) along a trajectory of augmented states (NXA x N)."""
        n = traj.shape[1]
        if n not in self._maps:
            self._maps[n] = _Buffered(self._c.outputs.map(n))
        return self._maps[n](model_state(traj, self.variant), traj[NX], traj[NX + 1], env, *self._extra())[0].copy()


@memo(maxsize=8)
def _plant(P: ModelParams, variant: str, dt: float, n_sea: int = 0) -> Plant:
    return Plant(P, variant, dt, n_sea)


class Stepper:
    """The closed loop's plant: n steps per :meth:`advance` through CasADi's buffer interface,
    the augmented state :attr:`xa` (NXA) kept in place, nothing converted or allocated per call.

    After ``advance(cmd)``: :attr:`traj` (NXA x n, column-major) holds the states after each
    of the n steps, :attr:`xa` the last of them and :attr:`y` (OUTPUT_NAMES) the model outputs
    there; all three are overwritten by the next call.  The runtime inputs (environment, sea,
    ``theta``) are read from the arrays given here at every call.
    """

    def __init__(self, fn: ca.Function, env: np.ndarray, extra: list[np.ndarray]):
        self._buf, self._call = fn.buffer()
        n = fn.size2_out(0)
        self.xa = np.zeros(NXA)
        self._cmd = np.zeros(1)
        self._args = [self.xa, self._cmd, np.array(env, float).ravel(), *extra]  # referenced by the buffer
        for i, a in enumerate(self._args):
            if a.dtype != np.float64 or not a.flags.c_contiguous or a.size != fn.nnz_in(i):
                raise ValueError(f"input {i} of {fn.name()}: {a.size} contiguous doubles expected")
            self._buf.set_arg(i, memoryview(a))
        self.traj = np.zeros((NXA, n), order="F")
        self.y = np.zeros(fn.nnz_out(1))
        self._buf.set_res(0, memoryview(self.traj.reshape(-1, order="F")))
        self._buf.set_res(1, memoryview(self.y))

    def advance(self, cmd: float) -> None:
        """n plant steps from :attr:`xa` with the rudder command ``cmd`` (rad) held."""
        self._cmd[0] = cmd
        self._call()
        self.xa[:] = self.traj[:, -1]


class _Bound:
    """A buffered block with the plant's runtime inputs (sea, ``theta``) appended to every call."""

    def __init__(self, fn: _Buffered, extra: list):
        self.fn, self.extra = fn, extra

    def __call__(self, xa, cmd, env):
        return self.fn(xa, cmd, env, *self.extra)


class _Buffered:
    """Call a compiled Function through CasADi's buffer interface: inputs and outputs live
    in preallocated column-major numpy arrays (no per-call conversions)."""

    def __init__(self, fn: ca.Function):
        self.fn = fn
        buf, self._call = fn.buffer()
        self._buf = buf
        self._in = [np.zeros(fn.size_in(i), order="F") for i in range(fn.n_in())]
        self._flat_out = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        self.out = [f.reshape(fn.size_out(i), order="F") for i, f in enumerate(self._flat_out)]
        self._flat_in = [a.reshape(-1, order="F") for a in self._in]
        for i, a in enumerate(self._flat_in):
            buf.set_arg(i, memoryview(a))
        for i, a in enumerate(self._flat_out):
            buf.set_res(i, memoryview(a))

    def __call__(self, *args):
        for dst, a in zip(self._in, args):
            a = np.asarray(a, float)
            if a.size == dst.size:
                dst[...] = a.reshape(dst.shape, order="F")
            else:  # broadcast a column over mapped columns
                dst[...] = a.reshape(-1, 1)
        self._call()
        return self.out
