"""The NMPC's ``[ekf]`` table: one sub-table per block of the EKF's augmented state
(:mod:`wdr_control.estimation.augmented_state`) and one for the sensors, each key with its unit
and bounds; the flat ``[ekf]`` keys (the :class:`~wdr_control.estimation.EKFSettings` field
names, e.g. ``q_current``) stay as aliases.

=====================  ======================  ===================  =============  ==============
sub-table              key                     alias (flat)         unit           bounds
=====================  ======================  ===================  =============  ==============
``[ekf.state]``        ``attitude_walk``       ``q_attitude``       rad/sqrt(s)    0 .. 1
                       ``heading_walk``        ``q_heading``        rad/sqrt(s)    0 .. 1
                       ``velocity_walk``       ``q_velocity``       m/s/sqrt(s)    0 .. 1
                       ``rate_walk``           ``q_rate``           rad/s/sqrt(s)  0 .. 1
``[ekf.current]``      ``walk``                ``q_current``        m/s/sqrt(s)    0 .. 1
                       ``initial_std``         ...                  m/s            > 0 .. 10
                       ``max``                 ``max_current_mps``  m/s            > 0 .. 10
=====================  ======================  ===================  =============  ==============

and likewise ``[ekf.yaw_bias]`` (rad/s^2), ``[ekf.current_share]``, ``[ekf.rudder_gain_error]``,
``[ekf.float_yaw_error]`` and ``[ekf.sensors]`` (:data:`SPEC` is the full list).

The wave filter (:mod:`wdr_control.estimation.wave_states`) is ``[ekf.waves]``: ``filter``
(alias ``wave_filter``, true/false), ``damping`` (alias ``wave_filter_damping``, zeta, > 0 .. 1)
and ``yaw_std_deg`` (alias ``wave_yaw_std_deg``: the stationary std of the wave yaw in
**degrees**, > 0 .. 30; the filter holds it in radians, ``EKFSettings.wave_yaw_std``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ...estimation import EKFSettings
from ...settings.toml_reader import TableReader
from .rules.keys import RuleKeys


class Key(NamedTuple):
    """One setting: its EKFSettings field (the flat alias), unit, bounds."""

    field: str
    unit: str
    min: float = 0.0
    max: float = 1.0
    positive: bool = False


#: sub-table -> {key: Key}
SPEC: dict[str, dict[str, Key]] = {
    "state": {
        "attitude_walk": Key("q_attitude", "rad/sqrt(s)"),
        "heading_walk": Key("q_heading", "rad/sqrt(s)"),
        "velocity_walk": Key("q_velocity", "m/s/sqrt(s)"),
        "rate_walk": Key("q_rate", "rad/s/sqrt(s)"),
    },
    "current": {
        "walk": Key("q_current", "m/s/sqrt(s)"),
        "initial_std": Key("initial_current_std", "m/s", max=10.0, positive=True),
        "max": Key("max_current_mps", "m/s", max=10.0, positive=True),
    },
    "yaw_bias": {
        "walk": Key("q_yaw_bias", "rad/s^2/sqrt(s)"),
        "initial_std": Key("initial_yaw_bias_std", "rad/s^2", max=10.0, positive=True),
        "max_float": Key("max_yaw_bias_float", "rad/s^2", max=10.0, positive=True),
        "max_glider": Key("max_yaw_bias_glider", "rad/s^2", max=10.0, positive=True),
    },
    "current_share": {
        "walk": Key("q_current_share", "1/sqrt(s)"),
        "initial_std": Key("initial_current_share_std", "", positive=True),
    },
    "rudder_gain_error": {
        "walk": Key("q_rudder_gain", "1/sqrt(s)"),
        "initial_std": Key("initial_rudder_gain_std", "", positive=True),
        "max": Key("max_rudder_gain_error", "", max=0.99, positive=True),
    },
    "float_yaw_error": {
        "walk": Key("q_float_yaw", "1/sqrt(s)"),
        "initial_std": Key("initial_float_yaw_std", "", positive=True),
        "max": Key("max_float_yaw_error", "", max=0.99, positive=True),
    },
    "sensors": {
        "heading_std": Key("heading_std", "rad", max=1.6, positive=True),
        "yaw_rate_std": Key("yaw_rate_std", "rad/s", max=1.6, positive=True),
        "gps_velocity_std": Key("gps_velocity_std", "m/s", max=10.0, positive=True),
        "heading_std_floor": Key("heading_std_floor", "rad", max=1.6),
        "yaw_rate_std_floor": Key("yaw_rate_std_floor", "rad/s", max=1.6),
        "gps_std_floor": Key("gps_std_floor", "m/s", max=10.0),
        "noise_window_s": Key("noise_window_s", "s", max=1e5, positive=True),
        "max_noise_ratio": Key("max_noise_ratio", "", min=1.0, max=100.0),
    },
    "waves": {
        "damping": Key("wave_filter_damping", "", max=1.0, positive=True),
    },
}
#: boolean keys: sub-table -> {key: EKFSettings field}
FLAGS = {"sensors": {"adapt_noise": "adapt_noise"}, "waves": {"filter": "wave_filter"}}
#: keys in degrees: sub-table -> {key: (flat alias, EKFSettings field in radians, max in degrees)}
DEGREES = {"waves": {"yaw_std_deg": ("wave_yaw_std_deg", "wave_yaw_std", 30.0)}}
#: flat aliases that are not the field's name
ALIASES = {"waves": {"filter": "wave_filter", "damping": "wave_filter_damping"}}


def read_ekf_settings(r: TableReader) -> EKFSettings:
    """The ``[ekf]`` table of the NMPC's settings ``r`` (defaults: :class:`EKFSettings`)."""
    ekf = EKFSettings()
    er = r.table("ekf")
    if er is None:
        return ekf
    for table in sorted(SPEC.keys() | FLAGS.keys()):
        spec, flags, degrees = SPEC.get(table, {}), FLAGS.get(table, {}), DEGREES.get(table, {})
        aliases = {**{n: key.field for n, key in spec.items()}, **flags, **{n: d[0] for n, d in degrees.items()}}
        k = RuleKeys(er, table, {**aliases, **ALIASES.get(table, {})})
        for name, key in spec.items():
            bound = {"positive": True} if key.positive else {"min": key.min}
            value = k.number(name, getattr(ekf, key.field), max=key.max, unit=key.unit, **bound)
            setattr(ekf, key.field, value)
        for name, field in flags.items():
            setattr(ekf, field, k.boolean(name, getattr(ekf, field)))
        for name, (_, field, max_deg) in degrees.items():
            value = k.number(name, math.degrees(getattr(ekf, field)), positive=True, max=max_deg, unit="deg")
            setattr(ekf, field, math.radians(value))
        k.finish()
    er.finish()
    return ekf
