"""Settings: the only layer that reads files.  Study, vehicle and controller files (TOML) are
checked here and become frozen dataclasses in SI units and radians; a mistake is one
:class:`~wdr_control.errors.ConfigError` naming the file and the key."""

from .locate import resolve_named_file, shipped_dir, shipped_file, shipped_names
from .model_file import load_model_file
from .study import (
    ControllerSpec,
    Criteria,
    Current,
    Initial,
    Sensors,
    Setpoint,
    Study,
    Waves,
    Wind,
    default_study_path,
    find_study,
    load_study,
    read_criteria,
    refuse_plugins,
)
from .toml_reader import TableReader, read_toml

__all__ = [
    "load_study",
    "find_study",
    "default_study_path",
    "load_model_file",
    "Study",
    "Waves",
    "Wind",
    "Current",
    "Initial",
    "Sensors",
    "Setpoint",
    "ControllerSpec",
    "Criteria",
    "read_criteria",
    "refuse_plugins",
    "TableReader",
    "read_toml",
    "resolve_named_file",
    "shipped_dir",
    "shipped_file",
    "shipped_names",
]
