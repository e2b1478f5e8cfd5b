"""The WDR multi-body model of Li et al. (2019): parameters, equations, closure."""
from .params import ModelParams, load_model_file
from .wdr import ENV_NAMES, IX, OUTPUT_NAMES, STATE_NAMES, WDRModel, build_model, make_env

__all__ = ["ModelParams", "load_model_file", "WDRModel", "build_model", "make_env",
           "STATE_NAMES", "OUTPUT_NAMES", "ENV_NAMES", "IX"]
