"""The model parameters ``wdr-control identify`` can fit, named by their dotted model-file keys
(as in a study's ``[plant.set]``), and how each maps onto :class:`~wdr_control.model.ModelParams`.

Every fittable key is one scalar coefficient of :data:`~wdr_control.model.params.RUNTIME_FIELDS`
(so the wave-averaged model takes it as a CasADi symbol, :func:`~wdr_control.model.params.with_runtime`)
plus two keys that are not a single number of the model file:

* ``thrust.table_n``: a factor on the whole Table 2 thrust table (the fitted file holds the
  scaled table);
* ``rudder.zero_offset_deg``: a constant offset added to the logged rudder angle (the model
  sees ``logged + offset``); no model-file key holds it -- it is a calibration of the rudder's
  angle sensor, reported in ``fit_report.json`` and the fitted file's header.

Parameters are fitted in relative units ``z``: ``value = nominal + scale z`` with ``scale`` the
nominal's magnitude (an absolute scale when the nominal is 0), so every unknown is O(1).
SI units and radians inside; model-file keys ending in ``_deg`` are degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ConfigError
from ..model.params import RUNTIME_FIELDS, ModelParams, runtime_values
from ..settings.model_file import BOUNDS

THRUST_KEY = "thrust.table_n"
OFFSET_KEY = "rudder.zero_offset_deg"

_BODY = {
    "surge_linear_nspm": "surge_linear",
    "surge_quadratic_nsspmm": "surge_quadratic",
    "sway_linear_nspm": "sway_linear",
    "sway_quadratic_nsspmm": "sway_quadratic",
    "heave_linear_nspm": "heave_linear",
    "heave_quadratic_nsspmm": "heave_quadratic",
    "lateral_center_aft_m": "lateral_center_aft",
    "yaw_linear_nmsprad": "yaw_linear",
    "yaw_quadratic_nms2prad2": "yaw_quadratic",
    "sideslip_moment_kg": "sideslip_moment",
}

#: dotted model-file key -> the RUNTIME_FIELDS entry it sets (the keys that shape the
#: wave-averaged heading and speed dynamics; actuator limits are not fitted: the log gives the
#: rudder's position)
KEY_FIELDS: dict[str, str] = {
    "vehicle.mass_float_kg": "m_F",
    "vehicle.mass_glider_kg": "m_G",
    "vehicle.float_cg_x_m": "x_F",
    "vehicle.yaw_inertia_float_kgm2": "Iz_F",
    "vehicle.yaw_inertia_glider_kgm2": "Iz_G",
    "vehicle.weight_in_water_glider_n": "W",
    "vehicle.umbilical_length_m": "L",
    "vehicle.rudder_area_m2": "S",
    "added_mass.horizontal_ratio": "added_horizontal",
    "added_mass.vertical_ratio": "added_vertical",
    "added_mass.yaw_ratio": "added_yaw",
    "added_mass.float_sway_ratio": "added_sway_float",
    "hydro.averaged_orbital_ratio": "averaged_orbital_ratio",
    "rudder.lift_slope_per_rad": "CL_slope",
    "rudder.drag_zero": "CD0",
    "rudder.drag_quadratic_per_rad2": "CD2",
    "rudder.arm_m": "rudder_arm",
    "rudder.stall_angle_deg": "rudder_stall",
    "thrust.operating_speed_mps": "thrust_u_op",
    "thrust.speed_sensitivity": "thrust_speed_k",
    "thrust.height_exponent": "thrust_height_exponent",
    "windage.surge_area_m2": "windage_surge",
    "windage.sway_area_m2": "windage_sway",
    "windage.center_of_effort_aft_m": "windage_aft",
    **{
        f"hydro.{b}.{k}": f"{body}_hydro.{f}"
        for b, body in (("float", "float"), ("glider", "glider"))
        for k, f in _BODY.items()
    },
}
assert all(f in RUNTIME_FIELDS for f in KEY_FIELDS.values())

#: the absolute scale (SI) of a parameter whose nominal value is 0
_ZERO_SCALE = {OFFSET_KEY: math.radians(1.0)}


@dataclass(frozen=True)
class FitParam:
    """One fitted parameter: its key, where it goes, its nominal value (SI/rad; the thrust
    table's factor: 1) and the scale of its relative unknown."""

    key: str
    #: index into RUNTIME_FIELDS, or -1 for the two special keys
    index: int
    nominal: float
    scale: float
    #: (min, max) in SI of the model file's bounds (None: unbounded)
    bounds: tuple[float, float] | None

    @property
    def degrees(self) -> bool:
        """Whether the model file gives this key in degrees (``_deg``)."""
        return self.key.endswith("_deg")

    def file_value(self, si: float) -> float:
        """The value as the model file writes it (degrees for ``_deg`` keys)."""
        return math.degrees(si) if self.degrees else si

    def value(self, z: float) -> float:
        """SI value of the relative unknown ``z``."""
        return self.nominal + self.scale * z


def fittable_keys() -> list[str]:
    """Every key ``--fit`` accepts."""
    return sorted(KEY_FIELDS) + [THRUST_KEY, OFFSET_KEY]


def parse_keys(keys: list[str], P: ModelParams, source: str | None = None) -> list[FitParam]:
    """The :class:`FitParam` of each ``--fit`` key at the nominal vehicle ``P``.

    Raises
    ------
    ConfigError
        A key that is not fittable (naming it and the keys that are), or given twice.
    """
    if not keys:
        raise ConfigError(
            source, "--fit", "name at least one model parameter to fit (e.g. --fit rudder.lift_slope_per_rad)"
        )
    seen: set[str] = set()
    out = []
    theta = runtime_values(P)
    for key in keys:
        if key in seen:
            raise ConfigError(source, "--fit", f"{key!r} is given twice")
        seen.add(key)
        if key == THRUST_KEY:
            out.append(FitParam(key, -1, 1.0, 1.0, (1e-3, 1e3)))
            continue
        if key == OFFSET_KEY:
            lim = P.rudder_max
            out.append(FitParam(key, -1, 0.0, _ZERO_SCALE[key], (-lim, lim)))
            continue
        if key not in KEY_FIELDS:
            hint = "; ".join(fittable_keys())
            raise ConfigError(
                source, "--fit", f"{key!r} is not a model parameter that can be fitted; expected one of: {hint}"
            )
        i = RUNTIME_FIELDS.index(KEY_FIELDS[key])
        nom = float(theta[i])
        b = _bounds(key)
        scale = abs(nom) if nom != 0 else 1.0
        out.append(FitParam(key, i, nom, scale, b))
    return out


def _bounds(key: str) -> tuple[float, float] | None:
    parts = key.split(".")
    bkey = f"hydro.<body>.{parts[2]}" if parts[0] == "hydro" and len(parts) == 3 else key
    lo_hi = BOUNDS.get(bkey)
    if lo_hi is None:
        return None
    lo, hi = (float(v) for v in lo_hi)
    return (math.radians(lo), math.radians(hi)) if key.endswith("_deg") else (lo, hi)
