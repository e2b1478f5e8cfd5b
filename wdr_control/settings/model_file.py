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


def _body(r: TableReader | None) -> BodyHydro:
    if r is None:
        return BodyHydro()
    nn = dict(nonnegative=True)
    b = BodyHydro(
        surge_linear=r.number("surge_linear_nspm", 0.0, **nn, unit="N s/m"),
        surge_quadratic=r.number("surge_quadratic_nsspmm", 0.0, **nn, unit="N s^2/m^2"),
        sway_linear=r.number("sway_linear_nspm", 0.0, **nn, unit="N s/m"),
        sway_quadratic=r.number("sway_quadratic_nsspmm", 0.0, **nn, unit="N s^2/m^2"),
        heave_linear=r.number("heave_linear_nspm", 0.0, **nn, unit="N s/m"),
        heave_quadratic=r.number("heave_quadratic_nsspmm", 0.0, **nn, unit="N s^2/m^2"),
        lateral_center_aft=r.number("lateral_center_aft_m", 0.0, unit="m"),
        yaw_linear=r.number("yaw_linear_nmsprad", 0.0, **nn, unit="N m s/rad"),
        yaw_quadratic=r.number("yaw_quadratic_nms2prad2", 0.0, **nn, unit="N m s^2/rad^2"),
        sideslip_moment=r.number("sideslip_moment_kg", 0.0, **nn, unit="kg"),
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

    A scaled key must hold a number in the model file; a set key must be a number and either
    exist in the file or be a key the model reader knows (checked when the file is read).
    Mistakes raise :class:`ConfigError` naming ``source`` (the study file) and the key
    ``plant.scale."<dotted key>"``.
    """
    out = copy.deepcopy(data)
    where = f"model file {model_path}" if model_path else "the model file"
    for table, values in (("scale", scale or {}), ("set", set or {})):
        for dotted, value in values.items():
            key = f'{prefix}.{table}."{dotted}"'
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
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
    pos = dict(positive=True)
    m_F = v.number("mass_float_kg", required=True, **pos, unit="kg")
    m_G = v.number("mass_glider_kg", required=True, **pos, unit="kg")
    x_F = v.number("float_cg_x_m", 0.0, unit="m")
    Iz_F = v.number("yaw_inertia_float_kgm2", required=True, **pos, unit="kg m^2")
    Iz_G = v.number("yaw_inertia_glider_kgm2", required=True, **pos, unit="kg m^2")
    W = v.number("weight_in_water_glider_n", required=True, **pos, unit="N")
    L = v.number("umbilical_length_m", required=True, **pos, unit="m")
    S = v.number("rudder_area_m2", required=True, **pos, unit="m^2")
    rho = v.number("water_density_kgm3", 1025.0, **pos, unit="kg/m^3")
    v.finish()

    am = top.table("added_mass")
    if am is not None:
        a_h = am.number("horizontal_ratio", 0.1, nonnegative=True)
        a_v = am.number("vertical_ratio", 2.1, nonnegative=True)
        a_y = am.number("yaw_ratio", 0.0, nonnegative=True)
        a_s = am.number("float_sway_ratio", a_h, nonnegative=True)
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
    orb_ratio = hy.number("averaged_orbital_ratio", 0.0, min=0.0, max=1.0)
    orb_table = _orbital_table(hy)
    hy.finish()

    rd = top.table("rudder", required=True)
    CL = rd.number("lift_slope_per_rad", required=True, **pos, unit="1/rad")
    CD0 = rd.number("drag_zero", 0.0, nonnegative=True)
    CD2 = rd.number("drag_quadratic_per_rad2", 0.0, nonnegative=True, unit="1/rad^2")
    arm = rd.number("arm_m", required=True, **pos, unit="m")
    dmax = rd.number("max_angle_deg", 30.0, positive=True, max=90.0, unit="deg")
    rmax = rd.number("max_rate_deg_s", 10.0, positive=True, unit="deg/s")
    stall = rd.number("stall_angle_deg", 40.0, positive=True, max=90.0, unit="deg")
    rd.finish()

    th = top.table("thrust", required=True)
    H_ref = th.number("reference_height_m", 0.2, **pos, unit="m")
    lam_ref = th.number("reference_length_m", 8.0, **pos, unit="m")
    lens = th.raw("wave_lengths_m")
    umbs = th.raw("umbilical_lengths_m")
    tab = th.raw("table_n")

    def _vec(val, key):
        if (
            not isinstance(val, list)
            or not val
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in val)
        ):
            raise th.error(key, "expected a non-empty array of finite numbers")
        out = tuple(float(x) for x in val)
        if any(b <= a for a, b in zip(out, out[1:])):
            raise th.error(key, "values must be strictly increasing")
        return out

    lens = _vec(lens, "wave_lengths_m")
    umbs = _vec(umbs, "umbilical_lengths_m")
    if (
        not isinstance(tab, list)
        or len(tab) != len(lens)
        or any(not isinstance(row, list) or len(row) != len(umbs) for row in tab)
    ):
        raise th.error("table_n", f"expected {len(lens)} rows (wave lengths) of {len(umbs)} values (umbilical lengths)")
    table = tuple(_vec_plain(row, th) for row in tab)
    n_exp = th.number("height_exponent", 2.0, nonnegative=True)
    u_op = th.number("operating_speed_mps", 0.3, **pos, unit="m/s")
    k_u = th.number("speed_sensitivity", 0.5, nonnegative=True)
    pulse = th.string("pulse", "mean", choices=("mean", "heave_squared"))
    th.finish()

    wa = top.table("windage")
    windage = {}
    if wa is not None:
        windage = dict(
            air_density=wa.number("air_density_kgm3", 1.225, **pos, unit="kg/m^3"),
            windage_surge=wa.number("surge_area_m2", 0.0, nonnegative=True, unit="m^2"),
            windage_sway=wa.number("sway_area_m2", 0.0, nonnegative=True, unit="m^2"),
            windage_aft=wa.number("center_of_effort_aft_m", 0.0, unit="m"),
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
        thrust_height_exponent=n_exp, thrust_u_op=u_op, thrust_speed_k=k_u, thrust_pulse=pulse, **windage, **opts
    )
    # fmt: on


def _vec_plain(row, th: TableReader) -> tuple[float, ...]:
    if any(isinstance(x, bool) or not isinstance(x, (int, float)) or not (0 <= x < math.inf) for x in row):
        raise th.error("table_n", "thrust values must be finite non-negative numbers (N)")
    return tuple(float(x) for x in row)


def _orbital_table(hy: TableReader) -> tuple | None:
    """``[hydro] averaged_orbital_ratio_table``: rows ``[wave length m, ratio with the waves,
    ratio against them]`` -> (wave frequencies rad/s increasing, ratios with, ratios against),
    deep-water ``omega = sqrt(2 pi g / lambda)``; None when absent."""
    rows = hy.raw("averaged_orbital_ratio_table")
    if rows is None:
        return None
    key = "averaged_orbital_ratio_table"
    ok = isinstance(rows, list) and len(rows) >= 1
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
    if any(v <= 0 for v in lens) or any(b <= a for a, b in zip(lens, lens[1:])):
        raise hy.error(key, "wave lengths must be positive and strictly increasing")
    if any(not 0.0 <= float(x) <= 2.0 for r in rows for x in r[1:]):
        raise hy.error(key, "ratios must lie in [0, 2]")
    rows = sorted(rows, key=lambda r: -float(r[0]))  # longer waves: lower frequency first
    omegas = tuple(math.sqrt(2 * math.pi * GRAVITY / float(r[0])) for r in rows)
    return omegas, tuple(float(r[1]) for r in rows), tuple(float(r[2]) for r in rows)
