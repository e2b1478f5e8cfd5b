"""The condensed QP data of the NMPC (``controllers/nmpc/condensing.py``): equal to the earlier
single MX construction (kept here as the reference) to round-off, and one compiled horizon
step and one condensing function for every RK4 step count."""

import math

import casadi as ca
import numpy as np
import pytest

from wdr_control.controllers.nmpc.condensed import condensed_qp_function
from wdr_control.controllers.nmpc.condensing import condense, horizon_substep, stage_sensitivity
from wdr_control.controllers.nmpc.problem import CostWeights, RudderLimits
from wdr_control.controllers.nmpc.transcription import MultipleShooting
from wdr_control.estimation import RIX, PredictionModel
from wdr_control.estimation.disturbances import ModelInputs
from wdr_control.numerics.compile_cache import artefact_name
from wdr_control.settings import load_study
from wdr_control.simulation import study_envs

from .conftest import study_file


def _reference_interval(ms):
    """The earlier ``interval_with_sensitivity``: MX calling ``pred.f_jac`` per RK4 stage."""
    pred, nx = ms.pred, ms.nx
    h = ms.Ts / ms.substeps
    x0, d0, d1 = ca.MX.sym("x", nx), ca.MX.sym("d0"), ca.MX.sym("d1")
    c, b, e = ca.MX.sym("c", 2), ca.MX.sym("b", 3), ca.MX.sym("env", len(pred.env_nominal))
    x, S = x0, ca.horzcat(ca.MX.eye(nx), ca.MX.zeros(nx, 2))
    scale = ca.vertcat(*[1.0 + b[2] if i == RIX["r_F"] else ca.MX(1.0) for i in range(nx)])

    def stage(xs, Ss, a):
        f, A, B = pred.f_jac(xs, d0 + (d1 - d0) * a, c, b[:2], e)
        f, A, B = f * scale, A * ca.repmat(scale, 1, nx), B * scale
        return f, ca.mtimes(A, Ss) + ca.mtimes(B, ca.horzcat(ca.MX.zeros(1, nx), ca.MX(1.0 - a), ca.MX(a)))

    for i in range(ms.substeps):
        a0, am, a1 = i / ms.substeps, (i + 0.5) / ms.substeps, (i + 1) / ms.substeps
        k1, K1 = stage(x, S, a0)
        k2, K2 = stage(x + h / 2 * k1, S + h / 2 * K1, am)
        k3, K3 = stage(x + h / 2 * k2, S + h / 2 * K2, am)
        k4, K4 = stage(x + h * k3, S + h * K3, a1)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        S = S + h / 6 * (K1 + 2 * K2 + 2 * K3 + K4)
    return ca.Function("ref_interval_sens", [x0, d0, d1, c, b, e], [x, S])


def _reference_qp(ms, levenberg):
    """The earlier ``condensed_qp_function``: MX condensing and ``J = Jr M``, ``H = J'J``."""
    nx, N, w, X = ms.nx, ms.N, ms.w, ms.X
    Xn, Jall = _reference_interval(ms).map(N, "serial")(*ms._interval_args())
    S, s = ca.MX(nx, N), ms.x_hat - X[:, 0]
    Ss, ss, eye = [S], [s], ca.DM.eye(N)
    for k in range(N):
        Jk = Jall[:, (nx + 2) * k : (nx + 2) * (k + 1)]
        Sn = ca.mtimes(Jk[:, :nx], S) + ca.mtimes(ms.inputs.gain * Jk[:, nx + 1], eye[k, :])
        if k > 0:
            Sn = Sn + ca.mtimes(ms.inputs.gain * Jk[:, nx], eye[k - 1, :])
        s = ca.mtimes(Jk[:, :nx], s) + Xn[:, k] - X[:, k + 1]
        S = Sn
        Ss.append(S)
        ss.append(s)
    S_all, s_all = ca.vertcat(*Ss), ca.vertcat(*ss)
    ix, idd = ms.ix.ravel().tolist(), ms.id.tolist()
    M = ca.MX(ms.nw, N)
    M[ix, :] = S_all
    M[idd, :] = ca.DM.eye(N)
    w0 = ca.MX(ms.nw, 1)
    w0[ix] = s_all
    J = ca.mtimes(ms.residual_jacobian(), M)
    r0 = ca.substitute(ms.residuals, w, w + w0)
    H = ca.mtimes(J.T, J) + levenberg * ca.DM.eye(N)
    outs = [H, ca.mtimes(J.T, r0), ca.vec(X) + s_all, S_all]
    return ca.Function("ref_qp", [w, ms.p], [ca.densify(o) for o in outs])


@pytest.fixture(scope="module")
def pred():
    study = load_study(study_file("default"))
    _, env_nom = study_envs(study, study.model)
    return PredictionModel(study.model, env_nom, current_on_glider=0.5)


def _ms(pred, N, substeps, yaw_rate_weight=15.0, rudder_weight=0.5):
    weights = CostWeights(1.0, 2.0, rudder_weight, yaw_rate_weight, 10.0, 100.0)
    P = pred.params
    return MultipleShooting(
        pred, N, 1.0, substeps, RIX["psi_F"], RIX["r_F"], weights, RudderLimits(P.rudder_max, P.rudder_rate_max)
    )


#: an estimate, rudder and disturbance estimate of the default study's closed loop (t = 100 s)
RECORDED = {
    "x": [
        -8.78329e-03,
        5.71785e-02,
        5.24375e-01,
        3.83010e-01,
        3.50932e-01,
        -1.26600e-02,
        3.91663e-04,
        -1.13605e-04,
        8.24509e-04,
        -2.79239e-04,
    ],
    "d_meas": 2.91119e-02,
    "current": [1.05709e-01, -2.40219e-03],
    "dist": [-1.18003e-03, 2.40783e-04, 6.01407e-03],
    "env": [0.1, 0.785398, 2.775744, 0.0, 0.0, 0.0, 9.13917e-04, 2.18006e-02, 0.0, 0.0, 0.0],
    "gain": 1.049787,
}


def _points(ms, rng, n):
    """The recorded closed-loop state with its roll-out (no gaps) and the 30-deg set point,
    then random states, set points and rudder plans near it, with gaps between the intervals."""
    x0 = np.array(RECORDED["x"])
    for i in range(n):
        x, d, gain, sp = x0.copy(), RECORDED["d_meas"], RECORDED["gain"], math.radians(30.0)
        law = None
        if i:
            x[RIX["psi_F"]] += rng.uniform(-0.5, 0.5)
            x[RIX["psi_G"]] = x[RIX["psi_F"]] + rng.uniform(-0.2, 0.2)
            x[RIX["r_F"]], x[RIX["r_G"]] = rng.uniform(-0.02, 0.02, 2)
            d, gain, sp = rng.uniform(-0.2, 0.2), rng.uniform(0.8, 1.2), x[RIX["psi_F"]] + rng.uniform(-1.0, 1.0)
            law = lambda x_, d_, k: rng.uniform(-0.5, 0.5)  # noqa: E731
        inputs = ModelInputs(np.array(RECORDED["current"]), np.array(RECORDED["dist"]), np.array(RECORDED["env"]), gain)
        p = ms.params(x, d, sp * np.ones(ms.N), inputs)
        w = ms.rollout(p, law=law)
        if i > 1:
            w = w + rng.normal(0.0, 0.01, ms.nw)
        yield w, p


def _max_rel(new, ref):
    return max(float(np.max(np.abs(np.array(a) - np.array(b))) / np.max(np.abs(np.array(b)))) for a, b in zip(new, ref))


@pytest.mark.parametrize("N, substeps", [(6, 2), (6, 5), (40, 2)])
def test_qp_data_equal_the_earlier_construction(pred, N, substeps):
    ms = _ms(pred, N, substeps, yaw_rate_weight=15.0 if N == 40 else 0.0)
    new, ref = condensed_qp_function(ms, 1e-6), _reference_qp(ms, 1e-6)
    rng = np.random.default_rng(N + substeps)
    for w, p in _points(ms, rng, 4):
        outs_new, outs_ref = new(w, p), ref(w, p)
        assert np.isfinite(np.array(outs_ref[0])).all()
        assert _max_rel(outs_new, outs_ref) < 1e-11  # round-off: the sums are ordered differently


def test_the_sensitivity_is_the_jacobian_of_the_expanded_interval(pred):
    ms = _ms(pred, 3, 2)
    step = horizon_substep(ms)
    rng = np.random.default_rng(1)
    w, p = next(_points(ms, rng, 1))
    x = ms.unpack(ca.DM(w))[0][:, : ms.N]
    S = np.tile(np.hstack([np.eye(ms.nx), np.zeros((ms.nx, 2))]), (1, ms.N))
    h = ms.Ts / ms.substeps
    for i in range(ms.substeps):
        a = [i / ms.substeps, (i + 0.5) / ms.substeps, (i + 1) / ms.substeps, h]
        x, S = step(w, p, x, S, a)
    Xn, Jall = ms.interval_jac.map(ms.N)(*[ca.Function("a", [ms.w, ms.p], [v])(w, p) for v in ms._interval_args()])
    assert np.allclose(np.array(x), np.array(Xn), rtol=1e-13, atol=1e-15)
    assert np.max(np.abs(np.array(S) - np.array(Jall))) <= 1e-11 * np.max(np.abs(np.array(Jall)))


def test_every_step_count_shares_the_compiled_pieces(pred):
    """The horizon's RK4 step and the condensing do not depend on the step count: an NMPC
    that may use several compiles each once (artefact names are the cache keys)."""
    step_names = {artefact_name(horizon_substep(_ms(pred, 5, n)), "-O2") for n in (2, 3, 8)}
    cond_names = {artefact_name(condense(_ms(pred, 5, n), 1e-6), "-O1") for n in (2, 3, 8)}
    assert len(step_names) == 1 and len(cond_names) == 1
    # the generated code holds the model Jacobian once: one stage, a loop over the horizon
    assert stage_sensitivity(pred).n_instructions() < 15_000
    assert horizon_substep(_ms(pred, 40, 2)).n_instructions() < 200


@pytest.mark.compile
def test_the_machine_flags_change_no_number(pred):
    """The QP data on pieces built with this machine's fast flags (x86-64-v3 vector registers,
    no FMA contraction) equal, bit for bit, the data on pieces built at the plain optimisation
    levels (skipped where the CPU or compiler lacks x86-64-v3)."""
    from wdr_control.controllers.nmpc import condensed
    from wdr_control.numerics import compiler_flags
    from wdr_control.numerics.compile_cache import compile_functions

    if compiler_flags.fast_flags("-O2") == f"-O2 {compiler_flags.BASE_FLAGS}":
        pytest.skip("no x86-64-v3 here")
    ms = _ms(pred, 6, 2)
    step, cond = condensed._horizon_substep(condensed._Horizon(ms)), condense(ms, 1e-6)
    x, S0 = ms.X[:, : ms.N], ca.DM(np.tile(np.hstack([np.eye(ms.nx), np.zeros((ms.nx, 2))]), (1, ms.N)))
    built = []
    for flags in (("-O2", "-O1"), (compiler_flags.fast_flags("-O2"), compiler_flags.fast_flags("-O1"))):
        st, co = compile_functions([step, cond], list(flags))
        xs, S = x, S0
        for a in condensed.substep_schedule(ms.substeps, ms.Ts):
            xs, S = st(ms.w, ms.p, xs, S, ca.DM(a))
        built.append(ca.Function("qp", [ms.w, ms.p], co(ms.w, ms.p, xs, S)))
    for w, p in _points(ms, np.random.default_rng(5), 4):
        for a, b in zip(built[0](w, p), built[1](w, p)):
            assert np.array_equal(np.array(a), np.array(b))
