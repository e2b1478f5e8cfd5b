"""Reading a vehicle file (``models/<name>.toml``) into :class:`~wdr_control.model.ModelParams`.

Table 1 of the paper under ``[vehicle]``, the hydrodynamic closure under ``[added_mass]``,
``[hydro]``, ``[rudder]``, ``[thrust]``, model options under ``[options]``.  Keys ending in
``_deg`` are degrees and become radians here.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..model.params import BodyHydro, ModelParams
from ..model.sea import GRAVITY
from .toml_reader import TableReader, read_toml

#: Physical bounds of every number of a model file, ``(min, max)`` by ``table.key`` (body tables
#: ``hydro.float`` and ``hydro.glider`` share ``hydro.<body>``).  Wide -- from a toy model to
#: a ship far larger than any wave glider -- but a value outside them (``1e308`` kg, a
#: ``1e-300`` m^2 rudder) is a mistake, refused here with the file and key instead of later as
#: a plant that "left the model's range".
BOUNDS: dict[str, tuple[float, float]] = {
    "vehicle.mass_float_kg": (0.01, 1e5),
    "vehicle.mass_glider_kg": (0.01, 1e5),
    "vehicle.float_cg_x_m": (-100.0, 100.0),
    "vehicle.yaw_inertia_float_kgm2": (1e-4, 1e7),
    "vehicle.yaw_inertia_glider_kgm2": (1e-4, 1e7),
    "vehicle.weight_in_water_glider_n": (0.01, 1e6),
    "vehicle.umbilical_length_m": (0.1, 100.0),
    "vehicle.rudder_area_m2": (1e-4, 100.0),
    "vehicle.water_density_kgm3": (500.0, 2000.0),
    "added_mass.horizontal_ratio": (0.0, 100.0),
    "added_mass.vertical_ratio": (0.0, 100.0),
    "added_mass.yaw_ratio": (0.0, 100.0),
    "added_mass.float_sway_ratio": (0.0, 100.0),
    "hydro.averaged_orbital_ratio": (0.0, 1.0),
    "hydro.<body>.surge_linear_nspm": (0.0, 1e7),
    "hydro.<body>.surge_quadratic_nsspmm": (0.0, 1e7),
    "hydro.<body>.sway_linear_nspm": (0.0, 1e7),
    "hydro.<body>.sway_quadratic_nsspmm": (0.0, 1e7),
    "hydro.<body>.heave_linear_nspm": (0.0, 1e7),
    "hydro.<body>.heave_quadratic_nsspmm": (0.0, 1e7),
    "hydro.<body>.lateral_center_aft_m": (-100.0, 100.0),
    "hydro.<body>.yaw_linear_nmsprad": (0.0, 1e8),
    "hydro.<body>.yaw_quadratic_nms2prad2": (0.0, 1e8),
    "hydro.<body>.sideslip_moment_kg": (0.0, 1e6),
    "rudder.lift_slope_per_rad": (1e-3, 20.0),
    "rudder.drag_zero": (0.0, 10.0),
    "rudder.drag_quadratic_per_rad2": (0.0, 100.0),
    "rudder.arm_m": (1e-3, 100.0),
    "rudder.max_angle_deg": (0.01, 90.0),
    "rudder.max_rate_deg_s": (0.01, 1000.0),
    "rudder.stall_angle_deg": (0.01, 90.0),
    "thrust.reference_height_m": (1e-3, 10.0),
    "thrust.reference_length_m": (0.1, 1e4),
    "thrust.wave_lengths_m": (0.1, 1e4),
    "thrust.umbilical_lengths_m": (0.1, 100.0),
    "thrust.table_n": (0.0, 1e6),
    "thrust.height_exponent": (0.0, 10.0),
    "thrust.operating_speed_mps": (1e-3, 10.0),
    "thrust.speed_sensitivity": (0.0, 100.0),
    "hydro.wave_mean_time_s": (0.5, 1e4),
    "foils.area_m2": (1e-4, 100.0),
    "foils.pitch_stop_deg": (0.5, 80.0),
    "foils.lift_slope_per_rad": (1e-3, 20.0),
    "foils.lift_max": (1e-3, 5.0),
    "foils.drag_zero": (0.0, 10.0),
    "foils.drag_induced": (0.0, 10.0),
    "foils.body_heave_quadratic_nsspmm": (0.0, 1e7),
    "foils.phase_points": (2, 64),
    "umbilical.stiffness_npm": (1.0, 1e7),
    "umbilical.damping_nspm": (0.0, 1e7),
    "umbilical.thrust_tension_n": (1e-3, 1e6),
    "float_heave.waterplane_area_m2": (1e-3, 100.0),
    "float_heave.added_mass_kg": (0.0, 1e6),
    "float_heave.damping_nspm": (0.0, 1e7),
    "float_heave.reserve_buoyancy_n": (1.0, 1e7),
    "windage.air_density_kgm3": (0.01, 10.0),
    "windage.surge_area_m2": (0.0, 100.0),
    "windage.sway_area_m2": (0.0, 100.0),
    "windage.center_of_effort_aft_m": (-100.0, 100.0),
    "hydro.averaged_orbital_ratio_table": (0.1, 1e4),  # wave lengths m (ratios: [0, 2])
}


def _num(r: TableReader, table: str, name: str, default: float | None = None, **kw) -> float:
    """``r.number`` within the key's :data:`BOUNDS`."""
    lo, hi = BOUNDS[f"{table}.{name}"]
    return r.number(name, default, min=lo, max=hi, **kw)


def _body(r: TableReader | None) -> BodyHydro:
    if r is None:
        return BodyHydro()
    t = "hydro.<body>"
    b = BodyHydro(
        surge_linear=_num(r, t, "surge_linear_nspm", 0.0, unit="N s/m"),
        surge_quadratic=_num(r, t, "surge_quadratic_nsspmm", 0.0, unit="N s^2/m^2"),
        sway_linear=_num(r, t, "sway_linear_nspm", 0.0, unit="N s/m"),
        sway_quadratic=_num(r, t, "sway_quadratic_nsspmm", 0.0, unit="N s^2/m^2"),
        heave_linear=_num(r, t, "heave_linear_nspm", 0.0, unit="N s/m"),
        heave_quadratic=_num(r, t, "heave_quadratic_nsspmm", 0.0, unit="N s^2/m^2"),
        lateral_center_aft=_num(r, t, "lateral_center_aft_m", 0.0, unit="m"),
        yaw_linear=_num(r, t, "yaw_linear_nmsprad", 0.0, unit="N m s/rad"),
        yaw_quadratic=_num(r, t, "yaw_quadratic_nms2prad2", 0.0, unit="N m s^2/rad^2"),
        sideslip_moment=_num(r, t, "sideslip_moment_kg", 0.0, unit="kg"),
    )
    r.finish()
    return b


def apply_overrides(
    data: dict[str, Any],
    scale: Mapping[str, Any] | None = None,
    set: Mapping[str, Any] | None = None,
    source: str | Path | None = None,
    prefix: str = "plant",
    model_path: str | Path | None = None,
) -> dict[str, Any]:
    """A copy of a parsed model file with ``[plant.scale]`` factors and ``[plant.set]`` values
    applied to its dotted keys (``"hydro.float.surge_quadratic_nsspmm"``).

    A scaled key must hold a number in the model file; a set key must be a number (or a text
    for a choice key such as ``"thrust.closure"``) and either exist in the file or be a key the
    model reader knows (checked when the file is read).
    Mistakes raise :class:`ConfigError` naming ``source`` (the study file) and the key
    ``plant.scale."<dotted key>"``.
    """
    out = copy.deepcopy(data)
    where = f"model file {model_path}" if model_path else "the model file"
    for table, values in (("scale", scale or {}), ("set", set or {})):
        for dotted, value in values.items():
            key = f'{prefix}.{table}."{dotted}"'
            if table == "set" and isinstance(value, str):  # a choice key such as "thrust.closure"
                pass
            elif isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
                raise ConfigError(source, key, f"expected a finite number, got {value!r}")
            if table == "scale" and value <= 0:
                raise ConfigError(source, key, f"a scale factor must be > 0, got {value!r}")
            parts = dotted.split(".")
            node: Any = out
            for part in parts[:-1]:
                if not isinstance(node, dict) or not isinstance(node.get(part), dict):
                    raise ConfigError(source, key, f"unknown key: {where} has no table [{part}] on this path")
                node = node[part]
            leaf = parts[-1]
            cur = node.get(leaf) if isinstance(node, dict) else None
            if table == "scale":
                if cur is None:
                    raise ConfigError(source, key, f"unknown key: {where} has no value {dotted!r} to scale")
                if isinstance(cur, bool) or not isinstance(cur, (int, float)):
                    raise ConfigError(source, key, f"{dotted!r} is not a number in {where} ({cur!r})")
                node[leaf] = float(cur) * float(value)
            elif isinstance(value, str):
                if cur is not None and not isinstance(cur, str):
                    raise ConfigError(source, key, f"{dotted!r} is a number in {where}, got the text {value!r}")
                node[leaf] = value
            else:
                if cur is not None and (isinstance(cur, bool) or not isinstance(cur, (int, float))):
                    raise ConfigError(source, key, f"{dotted!r} is not a number in {where} ({cur!r})")
                node[leaf] = float(value)
    return out


def load_model_file(
    path: str | Path,
    scale: Mapping[str, Any] | None = None,
    set: Mapping[str, Any] | None = None,
    source: str | Path | None = None,
) -> ModelParams:
    """Read and check a vehicle file; raises :class:`ConfigError` naming file and key.

    Parameters
    ----------
    path : path
        The model file.
    scale, set : mapping, optional
        ``[plant.scale]`` factors and ``[plant.set]`` values on dotted keys of the file
        (:func:`apply_overrides`), applied before the file's checks, so bounds still hold.
    source : path, optional
        The study file that gave ``scale``/``set`` (for error messages).
    """
    path = Path(path)
    data = read_toml(path)
    if scale or set:
        data = apply_overrides(data, scale, set, source, model_path=path)
        try:
            return _load_model(data, path)
        except ConfigError as exc:
            # a set key the reader does not know, or a value out of bounds: name the study key too
            for table, values in (("scale", scale or {}), ("set", set or {})):
                if exc.key in values:
                    raise ConfigError(source, f'plant.{table}."{exc.key}"', f"{exc.message} (in {path})") from None
            raise
    return _load_model(data, path)


def _load_model(data: dict[str, Any], path: Path) -> ModelParams:
    top = TableReader(data, path)
    name = top.string("name", path.stem)
    v = top.table("vehicle", required=True)
    m_F = _num(v, "vehicle", "mass_float_kg", required=True, unit="kg")
    m_G = _num(v, "vehicle", "mass_glider_kg", required=True, unit="kg")
    x_F = _num(v, "vehicle", "float_cg_x_m", 0.0, unit="m")
    Iz_F = _num(v, "vehicle", "yaw_inertia_float_kgm2", required=True, unit="kg m^2")
    Iz_G = _num(v, "vehicle", "yaw_inertia_glider_kgm2", required=True, unit="kg m^2")
    W = _num(v, "vehicle", "weight_in_water_glider_n", required=True, unit="N")
    L = _num(v, "vehicle", "umbilical_length_m", required=True, unit="m")
    S = _num(v, "vehicle", "rudder_area_m2", required=True, unit="m^2")
    rho = _num(v, "vehicle", "water_density_kgm3", 1025.0, unit="kg/m^3")
    v.finish()

    am = top.table("added_mass")
    if am is not None:
        a_h = _num(am, "added_mass", "horizontal_ratio", 0.1)
        a_v = _num(am, "added_mass", "vertical_ratio", 2.1)
        a_y = _num(am, "added_mass", "yaw_ratio", 0.0)
        a_s = _num(am, "added_mass", "float_sway_ratio", a_h)
        am.finish()
    else:
        a_h, a_v, a_y, a_s = 0.1, 2.1, 0.0, 0.1

    hy = top.table("hydro", required=True)
    if hy.has("averaged_orbital_ratio") and hy.has("averaged_orbital_ratio_table"):
        raise hy.error(
            "averaged_orbital_ratio_table", "give averaged_orbital_ratio or averaged_orbital_ratio_table, not both"
        )
    fl = _body(hy.table("float", required=True))
    gl = _body(hy.table("glider", required=True))
    orb_ratio = _num(hy, "hydro", "averaged_orbital_ratio", 0.0)
    orb_table = _orbital_table(hy)
    wave_mean = _num(hy, "hydro", "wave_mean_time_s", 10.0, unit="s")
    hy.finish()

    rd = top.table("rudder", required=True)
    CL = _num(rd, "rudder", "lift_slope_per_rad", required=True, unit="1/rad")
    CD0 = _num(rd, "rudder", "drag_zero", 0.0)
    CD2 = _num(rd, "rudder", "drag_quadratic_per_rad2", 0.0, unit="1/rad^2")
    arm = _num(rd, "rudder", "arm_m", required=True, unit="m")
    dmax = _num(rd, "rudder", "max_angle_deg", 30.0, unit="deg")
    rmax = _num(rd, "rudder", "max_rate_deg_s", 10.0, unit="deg/s")
    stall = _num(rd, "rudder", "stall_angle_deg", 40.0, unit="deg")
    rd.finish()

    th = top.table("thrust", required=True)
    H_ref = _num(th, "thrust", "reference_height_m", 0.2, unit="m")
    lam_ref = _num(th, "thrust", "reference_length_m", 8.0, unit="m")
    lens = th.raw("wave_lengths_m")
    umbs = th.raw("umbilical_lengths_m")
    tab = th.raw("table_n")

    def _vec(val, key, unit):
        lo, hi = BOUNDS[f"thrust.{key}"]
        if (
            not isinstance(val, list)
            or not val
            or len(val) > 1000
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in val)
        ):
            raise th.error(key, "expected a non-empty array of at most 1000 finite numbers")
        out = tuple(float(x) for x in val)
        if any(not lo <= x <= hi for x in out):
            raise th.error(key, f"values must lie in [{lo:g}, {hi:g}] {unit}")
        if any(b <= a for a, b in zip(out, out[1:])):
            raise th.error(key, "values must be strictly increasing")
        return out

    lens = _vec(lens, "wave_lengths_m", "m")
    umbs = _vec(umbs, "umbilical_lengths_m", "m")
    if (
        not isinstance(tab, list)
        or len(tab) != len(lens)
        or any(not isinstance(row, list) or len(row) != len(umbs) for row in tab)
    ):
        raise th.error("table_n", f"expected {len(lens)} rows (wave lengths) of {len(umbs)} values (umbilical lengths)")
    table = tuple(_vec_plain(row, th) for row in tab)
    n_exp = _num(th, "thrust", "height_exponent", 2.0)
    u_op = _num(th, "thrust", "operating_speed_mps", 0.3, unit="m/s")
    k_u = _num(th, "thrust", "speed_sensitivity", 0.5)
    pulse = th.string("pulse", "mean", choices=("mean", "heave_squared"))
    closure = th.string("closure", "table", choices=("table", "foils"))
    th.finish()
    foils = _foils(top, closure)
    umbilical = _umbilical(top)
    float_heave = _float_heave(top)

    wa = top.table("windage")
    windage = {}
    if wa is not None:
        windage = dict(
            air_density=_num(wa, "windage", "air_density_kgm3", 1.225, unit="kg/m^3"),
            windage_surge=_num(wa, "windage", "surge_area_m2", 0.0, unit="m^2"),
            windage_sway=_num(wa, "windage", "sway_area_m2", 0.0, unit="m^2"),
            windage_aft=_num(wa, "windage", "center_of_effort_aft_m", 0.0, unit="m"),
        )
        wa.finish()

    op = top.table("options")
    opts = {}
    if op is not None:
        opts = dict(
            coriolis_block=op.string("coriolis_block", "paper", choices=("paper", "consistent")),
            eq49_signs=op.string("eq49_signs", "derived", choices=("derived", "extracted")),
            z_in_translation=op.boolean("z_in_translation", True),
            rudder_drag=op.string("rudder_drag", "resists", choices=("resists", "paper")),
        )
        op.finish()
    top.finish()
    # fmt: off
    return ModelParams(
        name=name, path=str(path), m_F=m_F, m_G=m_G, x_F=x_F, Iz_F=Iz_F, Iz_G=Iz_G, W=W, L=L, S=S, rho=rho,
        added_horizontal=a_h, added_vertical=a_v, added_yaw=a_y, added_sway_float=a_s, float_hydro=fl,
        glider_hydro=gl, CL_slope=CL,
        CD0=CD0, CD2=CD2, rudder_arm=arm, rudder_max=math.radians(dmax), rudder_rate_max=math.radians(rmax),
        rudder_stall=math.radians(stall), thrust_lambda_ref=lam_ref, averaged_orbital_ratio=orb_ratio,
        averaged_orbital_table=orb_table,
        thrust_H_ref=H_ref, thrust_lengths=lens, thrust_umbilicals=umbs, thrust_table=table,
        thrust_height_exponent=n_exp, thrust_u_op=u_op, thrust_speed_k=k_u, thrust_pulse=pulse, thrust_closure=closure,
        wave_mean_time=wave_mean, **foils, **umbilical, **float_heave, **windage, **opts
    )
    # fmt: on


def _foils(top: TableReader, closure: str) -> dict[str, Any]:
    """``[foils]``: the foil closure's coefficients (required with ``[thrust] closure = "foils"``)."""
    fo = top.table("foils", required=closure == "foils")
    if fo is None:
        return {}
    pp_lo, pp_hi = BOUNDS["foils.phase_points"]
    out = dict(
        foil_area=_num(fo, "foils", "area_m2", required=True, unit="m^2"),
        foil_pitch_stop=math.radians(_num(fo, "foils", "pitch_stop_deg", required=True, unit="deg")),
        foil_lift_slope=_num(fo, "foils", "lift_slope_per_rad", required=True, unit="1/rad"),
        foil_lift_max=_num(fo, "foils", "lift_max", required=True),
        foil_drag_zero=_num(fo, "foils", "drag_zero", 0.03),
        foil_drag_induced=_num(fo, "foils", "drag_induced", 0.1),
        foil_body_heave_quadratic=_num(fo, "foils", "body_heave_quadratic_nsspmm", 200.0, unit="N s^2/m^2"),
        foil_phase_points=fo.integer("phase_points", 8, min=pp_lo, max=pp_hi),
    )
    fo.finish()
    return out


def _umbilical(top: TableReader) -> dict[str, Any]:
    """``[umbilical]``: the stiff-when-taut link of the wave-resolved plant (optional)."""
    um = top.table("umbilical")
    if um is None:
        return {}
    out = dict(
        umbilical_stiffness=_num(um, "umbilical", "stiffness_npm", 2.0e4, unit="N/m"),
        umbilical_damping=_num(um, "umbilical", "damping_nspm", 2.0e3, unit="N s/m"),
        umbilical_thrust_tension=_num(um, "umbilical", "thrust_tension_n", 20.0, unit="N"),
    )
    um.finish()
    return out


def _float_heave(top: TableReader) -> dict[str, Any]:
    """``[float_heave]``: a float that yields to the umbilical in the wave-resolved plant
    (optional; without it, or with ``model = "prescribed"``, the float heaves with the wave)."""
    fh = top.table("float_heave")
    if fh is None:
        return {}
    out = dict(
        float_heave=fh.string("model", "prescribed", choices=("prescribed", "yielding")),
        float_waterplane_area=_num(fh, "float_heave", "waterplane_area_m2", 1.0, unit="m^2"),
        float_heave_added_mass=_num(fh, "float_heave", "added_mass_kg", 200.0, unit="kg"),
        float_heave_damping=_num(fh, "float_heave", "damping_nspm", 1000.0, unit="N s/m"),
        float_reserve_buoyancy=_num(fh, "float_heave", "reserve_buoyancy_n", 1500.0, unit="N"),
    )
    fh.finish()
    return out


def _vec_plain(row, th: TableReader) -> tuple[float, ...]:
    lo, hi = BOUNDS["thrust.table_n"]
    if any(isinstance(x, bool) or not isinstance(x, (int, float)) or not (lo <= x <= hi) for x in row):
        raise th.error("table_n", f"thrust values must be finite numbers in [{lo:g}, {hi:g}] N")
    return tuple(float(x) for x in row)


def _orbital_table(hy: TableReader) -> tuple | None:
    """``[hydro] averaged_orbital_ratio_table``: rows ``[wave length m, ratio with the waves,
    ratio against them]`` -> (wave frequencies rad/s increasing, ratios with, ratios against),
    deep-water ``omega = sqrt(2 pi g / lambda)``; None when absent."""
    rows = hy.raw("averaged_orbital_ratio_table")
    if rows is None:
        return None
    key = "averaged_orbital_ratio_table"
    ok = isinstance(rows, list) and 1 <= len(rows) <= 1000
    ok = ok and all(
        isinstance(r, list)
        and len(r) == 3
        and all(not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) for x in r)
        for r in rows
    )
    if not ok:
        raise hy.error(
            key, "expected an array of [wave length m, ratio with the waves, ratio against them] rows of finite numbers"
        )
    lens = [float(r[0]) for r in rows]
    lo, hi = BOUNDS["hydro.averaged_orbital_ratio_table"]
    if any(v <= 0 for v in lens) or any(b <= a for a, b in zip(lens, lens[1:])):
        raise hy.error(key, "wave lengths must be positive and strictly increasing")
    if any(not lo <= v <= hi for v in lens):
        raise hy.error(key, f"wave lengths must lie in [{lo:g}, {hi:g}] m")
    if any(not 0.0 <= float(x) <= 2.0 for r in rows for x in r[1:]):
        raise hy.error(key, "ratios must lie in [0, 2]")
    rows = sorted(rows, key=lambda r: -float(r[0]))  # longer waves: lower frequency first
    omegas = tuple(math.sqrt(2 * math.pi * GRAVITY / float(r[0])) for r in rows)
    return omegas, tuple(float(r[1]) for r in rows), tuple(float(r[2]) for r in rows)
