"""Reading and checking TOML input files.

Every user-facing file (study, model, controller) is read through :class:`TableReader`,
so that a mistake always produces one :class:`~wdr_control.errors.ConfigError` naming the
file, the key and what was expected.  Nothing below the settings layer reads files.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ..errors import ConfigError

#: Largest input file read (bytes): the toolkit's files are a few kB; a huge array is a mistake.
MAX_FILE_BYTES = 1 << 20

#: Longest name (bytes, UTF-8) of a study or controller (it becomes a file or folder name).
MAX_NAME_BYTES = 255

#: Deepest nesting of tables and arrays accepted (the toolkit's files nest 4 levels at most).
MAX_DEPTH = 32


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file, turning I/O, size, encoding and syntax problems into one
    :class:`ConfigError`."""
    p = Path(path)
    try:
        if not p.exists():
            raise ConfigError(p, None, "file not found")
        if p.is_dir():
            raise ConfigError(p, None, "is a folder, expected a .toml file")
        if not p.is_file():
            raise ConfigError(p, None, "is not a regular file (a device or a pipe?), expected a .toml file")
    except (OSError, ValueError) as exc:  # a name too long, a NUL
        raise ConfigError(p, None, f"cannot be read ({getattr(exc, 'strerror', None) or exc})") from None
    try:
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ConfigError(p, None, f"is {size / 1e6:.1f} MB; input files are limited to {MAX_FILE_BYTES >> 10} kB")
        raw = p.read_bytes()
    except OSError as exc:
        raise ConfigError(p, None, f"cannot be read ({exc.strerror or exc})") from None
    if raw.startswith(b"\xef\xbb\xbf"):
        raise ConfigError(p, None, "starts with a UTF-8 byte-order mark; save it as UTF-8 without BOM")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(p, None, f"is not UTF-8 text (byte {exc.start}); a TOML file must be UTF-8") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(p, None, f"not valid TOML ({exc})") from None
    except RecursionError:
        raise ConfigError(p, None, f"tables or arrays are nested too deeply (at most {MAX_DEPTH} levels)") from None
    where = _too_deep(data)
    if where is not None:
        raise ConfigError(p, where, f"tables or arrays are nested more than {MAX_DEPTH} levels deep")
    return data


def _too_deep(data: dict[str, Any]) -> str | None:
    """The first dotted key whose value nests deeper than :data:`MAX_DEPTH` (None: none does);
    iterative, so no depth can overflow the stack here."""
    stack: list[tuple[Any, int, str]] = [(data, 0, "")]
    while stack:
        node, depth, key = stack.pop()
        if depth > MAX_DEPTH:
            return key.split("[")[0] or None
        if isinstance(node, dict):
            stack.extend((v, depth + 1, f"{key}.{k}" if key else str(k)) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((v, depth + 1, f"{key}[{i}]") for i, v in enumerate(node))
    return None


def check_name(value: Any, path: str | Path | None, key: str) -> str:
    """A study or controller name, used as a file or folder name: a non-empty string of at
    most :data:`MAX_NAME_BYTES` bytes with no path separator, no NUL, not ``.`` or ``..`` and
    not starting with a dot."""
    if not isinstance(value, str) or not value.strip():
        raise ConfigError(path, key, f"expected a non-empty name, got {value!r}")
    if any(c in value for c in "/\\\0") or value.startswith(".") or value in (".", ".."):
        raise ConfigError(path, key, f"{value!r} must not contain path separators or NUL, nor start with '.'")
    if len(value.encode("utf-8")) > MAX_NAME_BYTES:
        raise ConfigError(path, key, f"name is {len(value.encode())} bytes; at most {MAX_NAME_BYTES}")
    if any(ord(c) < 32 for c in value):
        raise ConfigError(path, key, f"{value!r} must not contain control characters")
    return value


class TableReader:
    """Typed access to one TOML table; remembers which keys were read.

    Call :meth:`finish` at the end: any key that was not read is reported as unknown.
    """

    def __init__(self, data: dict[str, Any], path: str | Path | None, prefix: str = ""):
        if not isinstance(data, dict):
            raise ConfigError(path, prefix or None, "expected a table")
        self.data = data
        self.path = path
        self.prefix = prefix
        self._seen: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def error(self, name: str | None, message: str) -> ConfigError:
        return ConfigError(self.path, self.key(name) if name else (self.prefix or None), message)

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, default: Any = None) -> Any:
        self._seen.add(name)
        return self.data.get(name, default)

    def _get(self, name: str, default: Any, required: bool) -> Any:
        self._seen.add(name)
        if name not in self.data:
            if required:
                raise self.error(name, "missing (required)")
            return default
        return self.data[name]

    def number(
        self,
        name: str,
        default: float | None = None,
        *,
        required: bool = False,
        min: float | None = None,
        max: float | None = None,
        positive: bool = False,
        nonnegative: bool = False,
        unit: str = "",
    ) -> float:
        value = self._get(name, default, required and default is None)
        if value is None:
            return None  # type: ignore[return-value]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(
                name, f"expected a number{' in ' + unit if unit else ''}, got {type(value).__name__} {value!r}"
            )
        value = float(value)
        if not math.isfinite(value):
            raise self.error(name, f"expected a finite number, got {value}")
        u = f" {unit}" if unit else ""
        if positive and value <= 0:
            raise self.error(name, f"must be > 0{u}, got {value:g}")
        if nonnegative and value < 0:
            raise self.error(name, f"must be >= 0{u}, got {value:g}")
        if min is not None and max is not None and not min <= value <= max:
            raise self.error(name, f"must lie in [{min:g}, {max:g}]{u}, got {value:g}")
        if min is not None and value < min:
            raise self.error(name, f"must be >= {min:g}{u}, got {value:g}")
        if max is not None and value > max:
            raise self.error(name, f"must be <= {max:g}{u}, got {value:g}")
        return value

    def integer(
        self,
        name: str,
        default: int | None = None,
        *,
        required: bool = False,
        min: int | None = None,
        max: int | None = None,
    ) -> int:
        value = self._get(name, default, required and default is None)
        if value is None:
            return None  # type: ignore[return-value]
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"expected an integer, got {type(value).__name__} {value!r}")
        if min is not None and value < min:
            raise self.error(name, f"must be >= {min}, got {value}")
        if max is not None and value > max:
            raise self.error(name, f"must be <= {max}, got {value}")
        return value

    def string(
        self, name: str, default: str | None = None, *, required: bool = False, choices: Iterable[str] | None = None
    ) -> str:
        value = self._get(name, default, required and default is None)
        if value is None:
            return None  # type: ignore[return-value]
        if not isinstance(value, str):
            raise self.error(name, f"expected a string, got {type(value).__name__} {value!r}")
        if choices is not None:
            choices = list(choices)
            if value not in choices:
                raise self.error(name, f"expected one of {', '.join(repr(c) for c in choices)}, got {value!r}")
        return value

    def boolean(self, name: str, default: bool | None = None, *, required: bool = False) -> bool:
        value = self._get(name, default, required and default is None)
        if value is None:
            return None  # type: ignore[return-value]
        if not isinstance(value, bool):
            raise self.error(name, f"expected true or false, got {value!r}")
        return value

    def table(self, name: str, *, required: bool = False) -> TableReader | None:
        value = self._get(name, None, required)
        if value is None:
            return None
        if not isinstance(value, dict):
            raise self.error(name, f"expected a table [{self.key(name)}], got {type(value).__name__}")
        return TableReader(value, self.path, self.key(name))

    def pairs(
        self, name: str, *, required: bool = False, increasing: bool = True, unit: tuple[str, str] = ("s", "")
    ) -> list[tuple[float, float]] | None:
        """An array of [time, value] pairs with strictly increasing, non-negative times."""
        value = self._get(name, None, required)
        if value is None:
            return None
        bad = self.error(name, f"expected an array of [time {unit[0]}, value{' ' + unit[1] if unit[1] else ''}] pairs")
        if not isinstance(value, list) or not value:
            raise bad
        out: list[tuple[float, float]] = []
        for item in value:
            if (
                not isinstance(item, list)
                or len(item) != 2
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in item)
                or not all(math.isfinite(float(x)) for x in item)
            ):
                raise bad
            out.append((float(item[0]), float(item[1])))
        if out[0][0] < 0:
            raise self.error(name, f"times must be >= 0 s, got {out[0][0]:g}")
        if increasing:
            for (t0, _), (t1, _) in zip(out, out[1:]):
                if t1 <= t0:
                    raise self.error(name, f"times must be strictly increasing, got {t0:g} then {t1:g}")
        return out

    def finish(self, allowed_extra: Iterable[str] = ()) -> None:
        """Reject keys that were never read (typos, unsupported options)."""
        extra = set(allowed_extra)
        unknown = [k for k in self.data if k not in self._seen and k not in extra]
        if unknown:
            k = unknown[0]
            known = sorted(self._seen | extra)
            raise self.error(k, f"unknown key (known keys here: {', '.join(known) if known else 'none'})")
