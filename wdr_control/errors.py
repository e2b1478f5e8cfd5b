"""The one exception hierarchy of wdr-control.

Every error the toolkit raises on purpose derives from :class:`WdrControlError`, so a
script can catch them all at once; the CLI turns a :class:`ConfigError` (a user mistake
in an input file) into one line on stderr and exit status 2.
"""

from __future__ import annotations

from pathlib import Path


class WdrControlError(Exception):
    """Base class of the errors wdr-control raises on purpose."""


class ConfigError(WdrControlError):
    """A user mistake in an input file: which file, which key, what was expected.

    Parameters
    ----------
    path : str or Path or None
        The file the mistake is in (None for input that did not come from a file).
    key : str or None
        Dotted key within the file (e.g. ``"waves.height_m"``), or None for the whole file.
    message : str
        What was expected, in words.
    """

    def __init__(self, path: str | Path | None, key: str | None, message: str):
        self.path = str(path) if path is not None else None
        self.key = key
        self.message = message
        where = self.path or "<input>"
        if key:
            where += f": key '{key}'"
        super().__init__(f"{where}: {message}")

    def __reduce__(self):
        # rebuilt from its three parts: a sweep worker's error crosses a process boundary
        return (type(self), (self.path, self.key, self.message))


class TrimError(WdrControlError):
    """No steady straight running exists (or Newton's method could not find it)."""


class SimulationError(WdrControlError):
    """The simulated plant left the model's range of validity (e.g. the state diverged)."""


class ControllerError(SimulationError):
    """A controller raised an exception during a run (named with the controller and the time)."""


class OutputError(WdrControlError):
    """An output folder cannot be used safely (a file, a link elsewhere, unwritable, or a
    folder with data the toolkit did not write)."""
