"""The plant's speed-ups change no number: the exact common-subexpression elimination of the
RK4 step, the in-place :class:`~wdr_control.plant.compiled_plant.Stepper` and the noise drawn
for a whole run give bit for bit what the plain step, the block call and one draw per sample
give, and a closed loop equals the per-sample loop it replaced."""

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from wdr_control.controllers.sensor_gate import SensorGate
from wdr_control.model import OUT_IX, build_model, sea_phasors
from wdr_control.model.sea import plant_size
from wdr_control.model.wdr import make_env, sea_input
from wdr_control.numerics import compiler_flags
from wdr_control.numerics.compile_cache import compile_function
from wdr_control.numerics.rk4 import rk4
from wdr_control.plant import compiled_plant, measure
from wdr_control.plant.compiled_plant import (
    NX,
    NXA,
    augmented_next,
    exact_cse,
    initial_augmented,
    model_state,
    plant_step,
)
from wdr_control.plant.sensors import Measurement, draw_noise, noise_scales
from wdr_control.settings import Sensors, Waves, default_study_path, load_study
from wdr_control.simulation import _record, initial_state, make_controller, simulate, study_envs, study_plant


def _walk(fns, x0, inputs, steps, cmd=lambda k: 0.3 * math.sin(k / 7)):
    """Step every function in ``fns`` (SX, evaluated by CasADi's virtual machine) from ``x0``
    along the first one's trajectory; the largest difference of each from the first."""
    x, worst = np.array(x0, float), [0.0] * len(fns)
    for k in range(steps):
        outs = [np.array(f(x, cmd(k), *inputs)).ravel() for f in fns]
        worst = [max(w, float(np.max(np.abs(o - outs[0])))) for w, o in zip(worst, outs)]
        x = outs[0]
    return worst


def _cse_step(f: ca.Function) -> ca.Function:
    ins = f.sx_in()
    return ca.Function("cse", ins, [exact_cse(f.call(ins)[0])])


def test_exact_cse_of_the_regular_wave_step_is_bit_identical_and_smaller():
    study = load_study(default_study_path())
    f = plant_step(study.plant_model, "resolved", study.dt_s)
    g = _cse_step(f)
    assert g.n_instructions() < 0.95 * f.n_instructions()
    x0 = initial_augmented(study.plant_model, initial_state(study))
    x0[3] = 0.3  # turning from the start
    assert _walk([f, g], x0, [study_envs(study)[0]], 400) == [0.0, 0.0]


def test_exact_cse_of_the_irregular_sea_step_is_bit_identical():
    """The phasor step of the compiled irregular-sea plant (25 components), with and without
    the elimination, along 200 steps."""
    study = load_study(default_study_path())
    waves = Waves(0.2, 8.0, 0.0, spectrum="jonswap", significant_height_m=0.2, peak_period_s=2.26, gamma=3.3,
                  components=25, seed=1)  # fmt: skip
    P, dt, n = study.plant_model, study.dt_s, plant_size(25)
    model = build_model.__wrapped__(P, "resolved", n)
    xa = ca.SX.sym("xa", NXA)
    rot = ca.SX.sym("rot", 2 * n)
    k1, ref0 = ca.Function("f0", [*model.inputs], [model.xdot, model.sea_ref_expr])(
        model_state(xa), xa[NX], xa[NX + 1], model.env, model.sea
    )
    f_ref = ca.Function("f", [*model.inputs, model.sea_ref], [model.xdot_ref])
    half = sea_phasors.advance_in_time(ref0, rot[:n], rot[n:], n)
    full = sea_phasors.advance_in_time(ref0, *sea_phasors.double_time(rot[:n], rot[n:]), n)

    def rhs(x_, stage):
        if stage is None:
            return k1
        return f_ref(x_, xa[NX], stage[0], model.env, model.sea, stage[1])

    t = xa[NX + 1]
    x_new = rk4(rhs, model_state(xa), dt, None, (t + dt / 2, half), (t + dt, full))
    cmd = ca.SX.sym("cmd")
    # the rudder held: the sea part is what is checked
    out = augmented_next(xa, x_new, xa[NX] + 0 * cmd, t + dt, "resolved")
    f = ca.Function("step", [xa, cmd, model.env, model.sea, rot], [out])
    g = _cse_step(f)
    assert g.n_instructions() < f.n_instructions()
    sea = sea_input(waves, n).ravel()
    omega = sea.reshape(-1, n)[1]
    rots = np.concatenate([np.cos(omega * dt / 2), np.sin(omega * dt / 2)])
    x0 = initial_augmented(P, np.zeros(NX))
    x0[3], x0[NX] = 0.3, 0.1
    assert _walk([f, g], x0, [make_env(P, waves, None, None), sea, rots], 200) == [0.0, 0.0]


def test_stepper_gives_what_the_block_call_gives():
    study = load_study(default_study_path())
    plant = study_plant(study)
    env = study_envs(study)[0]
    block, stepper = plant.block(10), plant.stepper(10, env)
    xa = initial_augmented(study.plant_model, initial_state(study))
    stepper.xa[:] = xa
    for k in range(20):
        X, y = block(xa, 0.2 * math.sin(k), env)
        stepper.advance(0.2 * math.sin(k))
        assert np.array_equal(X, stepper.traj) and np.array_equal(np.ravel(y), stepper.y)
        assert np.array_equal(X[:, -1], stepper.xa)
        xa = X[:, -1].copy()


def test_noise_drawn_at_once_equals_one_draw_per_sample():
    sensors = Sensors(0.01, 0.002, 0.02, seed=3)
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    assert np.array_equal(draw_noise(sensors, a, 50), np.array([b.standard_normal(6) for _ in range(50)]))
    assert not np.any(draw_noise(None, a, 5))


def _reference_loop(study, spec):
    """The closed loop as it was written before the Stepper: one block call per sample with
    conversions and copies, six noise draws per sample; its recorded columns (the recording
    is :func:`~wdr_control.simulation._record` in both)."""
    ctl = make_controller(spec, study)
    plant, env = study_plant(study), study_envs(study)[0]
    n = round(ctl.period_s / study.dt_s)
    n_blocks = int(math.ceil(study.duration_s / (n * study.dt_s) - 1e-9))
    block = plant.block(n)
    rng = np.random.default_rng(study.sensors.seed if study.sensors else 0)
    traj, cmds = np.empty((NXA, n_blocks * n + 1)), np.empty(n_blocks)
    xa = initial_augmented(study.plant_model, initial_state(study))
    traj[:, 0] = xa
    y = np.asarray(plant.outputs_at(xa, env)).ravel()
    ctl.reset()
    for k in range(n_blocks):
        meas = measure(k * n * study.dt_s, xa, y, env, study.sensors, rng)
        cmds[k] = ctl.step(meas, study.setpoint)
        X, yv = block(xa, cmds[k], env)
        traj[:, 1 + k * n : 1 + (k + 1) * n] = X
        xa, y = X[:, -1].copy(), np.ravel(yv).copy()
    return _record(study, plant, traj, env, cmds, n, {})


def test_closed_loop_equals_the_per_sample_loop_with_noisy_sensors():
    study = load_study(default_study_path())
    study = replace(study, duration_s=30.0, sensors=Sensors(0.01, 0.002, 0.02, seed=3))
    spec = next(s for s in study.controllers if s.name == "pid-paper")
    want = _reference_loop(study, spec)
    got = simulate(study, spec).columns
    assert len(want["t_s"]) == 301
    for name, col in want.items():
        assert np.array_equal(got[name], col, equal_nan=True), name


def test_cpu_flags_of_x86_64_v3_are_read_from_cpuinfo(tmp_path):
    v3 = "flags\t\t: fpu sse2 avx avx2 bmi1 bmi2 f16c fma abm movbe xsave\n"
    (tmp_path / "yes").write_text(v3 + v3)
    (tmp_path / "one-lacks").write_text(v3 + v3.replace(" fma", ""))
    (tmp_path / "arm").write_text("Features\t: fp asimd\n")
    assert compiler_flags.cpu_supports_x86_64_v3(str(tmp_path / "yes"))
    assert not compiler_flags.cpu_supports_x86_64_v3(str(tmp_path / "one-lacks"))
    assert not compiler_flags.cpu_supports_x86_64_v3(str(tmp_path / "arm"))
    assert not compiler_flags.cpu_supports_x86_64_v3(str(tmp_path / "missing"))


@pytest.mark.parametrize("components", [0, 25])
def test_instruction_set_flags_change_no_number(components):
    """The block built with the x86-64-v3 flags (vector registers, no FMA contraction) gives
    bit for bit what the block built with the base flags gives, in regular waves and in a
    JONSWAP sea, along 40 blocks (skipped where the CPU or compiler lacks x86-64-v3)."""
    plain = f"-O2 {compiler_flags.BASE_FLAGS}"
    if compiled_plant.compile_flags() == plain:
        pytest.skip("no x86-64-v3 here")
    study = load_study(default_study_path())
    if components:
        waves = Waves(0.2, 8.0, 0.0, spectrum="jonswap", significant_height_m=0.2, peak_period_s=2.26, gamma=3.3,
                      components=components, seed=1)  # fmt: skip
        study = replace(study, waves=waves)
    plant, env = study_plant(study), study_envs(study)[0]
    fn = plant._c.block_function(10)
    flags = (plain, f"{plain} {compiler_flags.X86_64_V3_FLAGS}")
    extra = [plant.sea, plant.sea_rot, plant.theta] if plant.n_sea else [plant.theta]
    steppers = [compiled_plant.Stepper(compile_function(fn, opt=f), env, extra) for f in flags]
    for st in steppers:
        st.xa[:] = initial_augmented(study.plant_model, initial_state(study))
    for k in range(40):
        for st in steppers:
            st.advance(0.3 * math.sin(k / 3))
        assert np.array_equal(steppers[0].traj, steppers[1].traj) and np.array_equal(steppers[0].y, steppers[1].y)


def test_measure_equals_the_scalar_formula_channel_by_channel():
    """The six channels as one array expression are the numbers (and numpy types) of
    ``y[row] + std * draw`` written per channel, and the offsets of a whole run's draws are
    the draws scaled one by one."""
    sensors = Sensors(0.01, 0.002, 0.02, seed=3)
    rng = np.random.default_rng(5)
    y, xa, env = rng.normal(size=40), rng.normal(size=14), np.zeros(3)
    draws = draw_noise(sensors, np.random.default_rng(3), 20)
    offsets = noise_scales(sensors) * draws
    stds = [sensors.heading_std_rad] * 2 + [sensors.yaw_rate_std_rads] * 2 + [sensors.gps_velocity_std_mps] * 2
    rows = [OUT_IX[k] for k in ("psi_F", "psi_G", "r_F", "r_G", "float_vn", "float_ve")]
    names = ("psi_float", "psi_glider", "r_float", "r_glider", "float_vn", "float_ve")
    for k in range(20):
        a = measure(1.0, xa, y, env, sensors, offsets=offsets[k])
        b = measure(1.0, xa, y, env, sensors, noise=draws[k])
        for j, name in enumerate(names):
            want = y[rows[j]] + stds[j] * draws[k][j]
            assert getattr(a, name) == want and getattr(b, name) == want
            assert type(getattr(a, name)) is type(want)
    perfect = measure(1.0, xa, -0.0 * y, env, None)
    assert all(math.copysign(1, getattr(perfect, n)) == 1 for n in names)  # y + 0.0, as before


def test_sensor_gate_fast_path_agrees_with_reason():
    gate = SensorGate(("psi_float", "r_float"))
    for value in (0.1, -3.0, np.float64(2.5), 10.0, 10.000001, -11.0, math.inf, -math.inf, math.nan, np.float64("nan"),
                  True, np.True_, 1, np.float32(0.5), 1e300):  # fmt: skip
        gate.reset()
        meas = Measurement(0.0, 0.0, 0.0, value, 0.0, 0.0, 0.0, 0.0, np.zeros(12), np.zeros(3))
        got = gate.check(meas)
        want = gate.reason("r_float", value)
        assert (got.invalid == ("r_float",)) == (want is not None), value
        assert gate.faults == ({want: 1} if want else {}), value
