"""Vehicle parameters (Table 1 of the paper plus the hydrodynamic closure) as frozen data.

The values come from a model file (``models/<name>.toml``) read by
:func:`wdr_control.settings.load_model_file`; nothing here reads files.

All values are SI and radians.  Derived quantities of the paper's particle model
(docs/model.md R6.1-5) are properties: ``d_F = m_G L / m``, ``d_G = m_F L / m``,
``I_x = I_y = m_F d_F^2 + m_G d_G^2`` (Eq. 48).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class BodyHydro:
    """Hydrodynamic coefficients of one body about its hinge (Ref. [26] stand-in)."""

    surge_linear: float = 0.0  # N s/m
    surge_quadratic: float = 0.0  # N s^2/m^2
    sway_linear: float = 0.0  # N s/m
    sway_quadratic: float = 0.0  # N s^2/m^2
    heave_linear: float = 0.0  # N s/m
    heave_quadratic: float = 0.0  # N s^2/m^2
    lateral_center_aft: float = 0.0  # m, centre of lateral resistance behind the hinge
    yaw_linear: float = 0.0  # N m s/rad
    yaw_quadratic: float = 0.0  # N m s^2/rad^2
    sideslip_moment: float = 0.0  # kg, Munk moment N = -c u_r v_r about the hinge (destabilising)


@dataclass(frozen=True)
class ModelParams:
    """Everything the WDR model needs, in SI units and radians."""

    name: str
    path: str
    m_F: float
    m_G: float
    x_F: float
    Iz_F: float
    Iz_G: float
    W: float
    L: float
    S: float
    rho: float
    added_horizontal: float
    added_vertical: float
    added_yaw: float
    added_sway_float: float  # sway added mass of the float / m_F, acting at its centre of lateral resistance
    float_hydro: BodyHydro
    glider_hydro: BodyHydro
    CL_slope: float
    CD0: float
    CD2: float
    rudder_arm: float
    rudder_max: float  # rad
    rudder_rate_max: float  # rad/s
    rudder_stall: float  # rad, |effective angle of attack| at which the rudder lift stops growing
    thrust_H_ref: float
    thrust_lengths: tuple[float, ...]
    thrust_umbilicals: tuple[float, ...]
    thrust_table: tuple[tuple[float, ...], ...]
    thrust_height_exponent: float
    thrust_u_op: float
    thrust_speed_k: float
    thrust_pulse: str
    thrust_lambda_ref: float = 8.0  # m, wave length at which the operating speed applies (with thrust_H_ref)
    averaged_orbital_ratio: float = 0.0  # relative / orbital surge flow amplitude at the float (averaged variant)
    #: the same ratio with and against the waves over the wave frequency (averaged variant):
    #: (wave frequencies rad/s increasing, ratios with the waves, ratios against them); None: the constant above
    averaged_orbital_table: tuple | None = None
    #: "foils": thrust from the glider's relative inflow (:mod:`~wdr_control.model.foils`);
    #: "table": the Table 2 mean thrust driven by the float's heave (the earlier closure)
    thrust_closure: str = "table"
    foil_area: float = 1.0  # m^2, planform of all foils together
    foil_pitch_stop: float = 0.35  # rad, pitch of a foil at its stop
    foil_lift_slope: float = 3.5  # 1/rad
    foil_lift_max: float = 1.0  # smooth stall: C_L = C_Lmax tanh(a alpha / C_Lmax)
    foil_drag_zero: float = 0.03
    foil_drag_induced: float = 0.1  # C_D = C_D0 + k C_L^2
    foil_body_heave_quadratic: float = 200.0  # N s^2/m^2, glider heave drag without its foils (foils closure)
    foil_phase_points: int = 8  # wave-averaged variant: quadrature points on half a wave cycle
    umbilical_stiffness: float = 2.0e4  # N/m, the stiff-when-taut link (umbilical.py)
    umbilical_damping: float = 2.0e3  # N s/m, when taut
    umbilical_thrust_tension: float = 20.0  # N, thrust passed on with tanh(F / this)
    wave_mean_time: float = 10.0  # s, low-pass of the float velocity that carries the wave-mean point
    #: "prescribed": the float heaves with the wave (the paper); "yielding": the wave-resolved
    #: plant lets the umbilical pull it into the wave (float_heave.py)
    float_heave: str = "prescribed"
    float_waterplane_area: float = 1.0  # m^2, A_wp: heave stiffness rho g A_wp
    float_heave_added_mass: float = 200.0  # kg, a_F
    float_heave_damping: float = 1000.0  # N s/m, c_F
    float_reserve_buoyancy: float = 1500.0  # N, buoyancy gained when the float goes fully under
    air_density: float = 1.225  # kg/m^3
    windage_surge: float = 0.0  # m^2, C_D A of the float above water, head-on
    windage_sway: float = 0.0  # m^2, C_D A of the float above water, broadside
    windage_aft: float = 0.0  # m, centre of effort of the windage behind the hinge
    coriolis_block: str = "paper"
    eq49_signs: str = "derived"
    z_in_translation: bool = True
    rudder_drag: str = "resists"

    # -- derived (docs/model.md R6.1-5, Eq. 48) --
    @property
    def m(self) -> float:
        return self.m_F + self.m_G

    @property
    def d_F(self) -> float:
        return self.m_G * self.L / self.m

    @property
    def d_G(self) -> float:
        return self.m_F * self.L / self.m

    @property
    def I_xy(self) -> float:
        return self.m_F * self.d_F**2 + self.m_G * self.d_G**2

    def with_options(self, **kw) -> ModelParams:
        """A copy with some fields replaced (e.g. ``x_F=-0.25`` or ``coriolis_block='consistent'``)."""
        return replace(self, **kw)

    def table_thrust(self, wave_length_m: float, umbilical_m: float | None = None) -> float:
        """Table 2 thrust (N) at the reference height, bilinear in wave length and umbilical length,
        clamped at the table's edges."""
        lam = np.clip(wave_length_m, self.thrust_lengths[0], self.thrust_lengths[-1])
        ul = np.clip(
            self.L if umbilical_m is None else umbilical_m, self.thrust_umbilicals[0], self.thrust_umbilicals[-1]
        )
        tab = np.asarray(self.thrust_table)
        col = np.array([np.interp(ul, self.thrust_umbilicals, row) for row in tab])
        return float(np.interp(lam, self.thrust_lengths, col))


# -- runtime parameters of compiled functions --------------------------------------------
# The plant is compiled once per *structure* of the vehicle (thrust table, options) and takes
# the scalar coefficients below as a runtime vector ``theta``, so that a sweep over plant
# mismatch (``[plant.scale]``) reuses one compiled artefact.

_BODY_FIELDS = tuple(f for f in BodyHydro.__dataclass_fields__)
#: The scalar coefficients of ModelParams passed to the compiled plant at run time (``theta``).
RUNTIME_FIELDS: tuple[str, ...] = tuple(
    f for f, fd in ModelParams.__dataclass_fields__.items() if fd.type == "float"
) + tuple(f"{body}.{f}" for body in ("float_hydro", "glider_hydro") for f in _BODY_FIELDS)


def runtime_values(P: ModelParams) -> np.ndarray:
    """The values of :data:`RUNTIME_FIELDS` of a vehicle (SI, rad)."""
    out = []
    for f in RUNTIME_FIELDS:
        if "." in f:
            body, name = f.split(".")
            out.append(getattr(getattr(P, body), name))
        else:
            out.append(getattr(P, f))
    return np.array(out, dtype=float)


def with_runtime(P: ModelParams, values) -> ModelParams:
    """A copy of ``P`` whose :data:`RUNTIME_FIELDS` are ``values`` (numbers or CasADi symbols)."""
    top: dict = {}
    bodies: dict[str, dict] = {"float_hydro": {}, "glider_hydro": {}}
    for f, v in zip(RUNTIME_FIELDS, values):
        if "." in f:
            body, name = f.split(".")
            bodies[body][name] = v
        else:
            top[f] = v
    return replace(P, **top, **{b: replace(getattr(P, b), **kw) for b, kw in bodies.items()})


def structure(P: ModelParams) -> ModelParams:
    """``P`` with its runtime coefficients and its name/path neutralised: the key of what is
    compiled (two vehicles that differ only in :data:`RUNTIME_FIELDS` share it)."""
    return replace(with_runtime(P, [1.0] * len(RUNTIME_FIELDS)), name="", path="")
