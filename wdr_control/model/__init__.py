"""The WDR multi-body model of Li et al. (2019): parameters, equations, closure (CasADi only, no I/O)."""

from .params import BodyHydro, ModelParams
from .signals import (
    ENV_IX,
    ENV_NAMES,
    FULL_FROM_REDUCED,
    IX,
    MEAS_NAMES,
    OUT_IX,
    OUTPUT_NAMES,
    REDUCED_NAMES,
    RIX,
    STATE_NAMES,
)
from .wdr import GRAVITY, WDRModel, build_model, make_env

__all__ = [
    "ModelParams",
    "BodyHydro",
    "WDRModel",
    "build_model",
    "make_env",
    "GRAVITY",
    "STATE_NAMES",
    "IX",
    "ENV_NAMES",
    "ENV_IX",
    "OUTPUT_NAMES",
    "OUT_IX",
    "REDUCED_NAMES",
    "RIX",
    "FULL_FROM_REDUCED",
    "MEAS_NAMES",
]
