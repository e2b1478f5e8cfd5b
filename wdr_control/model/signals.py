"""Names, units and index maps of the model's vectors: state, environment, outputs.

Naming convention (see ``docs/develop.md``): inside the package a quantity is named by its
paper symbol (``psi_F``, ``r_G``, ``u``), in SI units and radians.  Names that leave the
package -- CSV columns, python-control signal labels, JSON keys -- are the spelled-out
name of :data:`SIGNALS` plus, where the value is shown in another unit than SI, that unit
(``psi_float_deg``).  No other spelling is used, and vectors are indexed only through the
maps below (``IX["psi_F"]``, ``ENV_IX["current_speed_mps"]``, ``OUT_IX["thrust"]``).
"""

from __future__ import annotations

#: State of Eq. (1): positions of the CG (north, east), umbilical roll and pitch, float and
#: glider headings, surge/sway of the CG, roll/pitch rates, float and glider yaw rates.
STATE_NAMES = ("xi", "eta", "phi", "theta", "psi_F", "psi_G", "u", "v", "p", "q", "r_F", "r_G")
IX = {n: i for i, n in enumerate(STATE_NAMES)}
#: The wave-resolved plant's extra states, after :data:`STATE_NAMES`: the umbilical's
#: extension (m, > 0 stretched, < 0 slack) and its rate (m/s), and the low-passed horizontal
#: velocity of the float hinge (north, east; m/s) that carries the wave-mean point at which
#: the sea is sampled (docs/model.md, "Stokes drift once"); the float's heave below the wave
#: surface (m, down positive) and its rate (m/s), zero unless the float yields
#: (docs/model.md, "A float that yields").
AUX_NAMES = ("e_U", "de_U", "v_mean_n", "v_mean_e", "s_F", "ds_F")
AUX_IX = {n: len(STATE_NAMES) + i for i, n in enumerate(AUX_NAMES)}

#: Environment vector (constant over a run), SI units and radians.  ``wave_*`` is the regular
#: wave (for an irregular sea: the equivalent regular wave of ``sea.equivalent_regular``,
#: which only the wave-averaged variant uses); ``stokes_*`` the surface Stokes drift (acts on
#: the float); the wind blows *toward* ``wind_dir_rad``.
# fmt: off
ENV_NAMES = ("wave_amp_m", "wave_number_radpm", "wave_freq_rads", "wave_dir_rad",
             "current_speed_mps", "current_dir_rad", "current_on_glider",
             "stokes_north_mps", "stokes_east_mps", "wind_speed_mps", "wind_dir_rad")
# fmt: on
ENV_IX = {n: i for i, n in enumerate(ENV_NAMES)}

#: Model outputs (``WDRModel.outputs``), SI units and radians.
# fmt: off
OUTPUT_NAMES = ("psi_F", "psi_G", "r_F", "r_G", "u_F", "v_F", "u_G", "v_G", "theta", "phi",
                "north", "east", "float_north", "float_east", "zeta_F", "thrust",
                "float_vn", "float_ve", "w", "u_F_rel", "u_G_rel", "wave_elevation", "tension",
                "rudder_inflow_angle", "Z_F", "slack", "w_G_rel")
# fmt: on
OUT_IX = {n: i for i, n in enumerate(OUTPUT_NAMES)}

#: The heading-relevant states (positions dropped; they do not feed back in the
#: wave-averaged model): the prediction and estimation state.
REDUCED_NAMES = ("phi", "theta", "psi_F", "psi_G", "u", "v", "p", "q", "r_F", "r_G")
RIX = {n: i for i, n in enumerate(REDUCED_NAMES)}
#: Indices of the reduced state in the full state.
FULL_FROM_REDUCED = tuple(IX[n] for n in REDUCED_NAMES)

#: Measured outputs of a real WDR (compasses, gyros, float GPS velocity), in this order.
MEAS_NAMES = ("psi_F", "psi_G", "r_F", "r_G", "float_vn", "float_ve")

#: Paper symbol -> (spelled-out name, SI unit) for the signals that leave the package.
SIGNALS = {
    "psi_F": ("psi_float", "rad"),
    "psi_G": ("psi_glider", "rad"),
    "r_F": ("r_float", "rad/s"),
    "r_G": ("r_glider", "rad/s"),
    "delta": ("rudder", "rad"),
    "u_F": ("u_float", "m/s"),
    "u_G": ("u_glider", "m/s"),
    "theta": ("theta", "rad"),
    "phi": ("phi", "rad"),
    "north": ("north", "m"),
    "east": ("east", "m"),
    "float_north": ("float_north", "m"),
    "float_east": ("float_east", "m"),
    "zeta_F": ("heave_float", "m"),
    "thrust": ("thrust", "N"),
    "wave_elevation": ("wave_elevation", "m"),
    "tension": ("tension", "N"),
    "slack": ("umbilical_slack", "m"),
    "w_G_rel": ("glider_heave_rel", "m/s"),
    "rudder_inflow_angle": ("rudder_inflow_angle", "rad"),
}


def signal_name(symbol: str) -> str:
    """Spelled-out name of a paper symbol (``"psi_F"`` -> ``"psi_float"``)."""
    return SIGNALS[symbol][0]
