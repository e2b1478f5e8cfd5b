"""A controller file with new values: the original text (comments, order, ``[tune]`` table
kept), each tuned top-level setting's value replaced in place, and a header saying how the
values were found (lines starting with :data:`HEADER_PREFIX`; a file tuned again gets a new
header instead of two)."""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path
from typing import Any

#: the lines of the header a tuned file starts with
HEADER_PREFIX = "#| "
#: the header line ``compare`` reads to say how a controller was tuned
TUNED_LINE = HEADER_PREFIX + "tuned: "
_TABLE = re.compile(r"^\s*\[")


def format_value(value: float | int) -> str:
    """A TOML number that reads back to ``value`` exactly (an integer stays an integer)."""
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"not a finite number: {v}")
    return repr(v)


def round_significant(value: float, digits: int = 6) -> float:
    """``value`` rounded to ``digits`` significant digits (what a tuned file holds, and what is scored)."""
    if value == 0 or not math.isfinite(value):
        return value
    return float(f"{value:.{digits - 1}e}")


def _replace_value(line: str, left: dict[str, Any]) -> str:
    """``line`` with its value replaced if it sets a key of ``left`` (which it then leaves)."""
    m = re.match(r"^(\s*)([A-Za-z0-9_-]+)(\s*=\s*)([^\s#]+)(.*)$", line, re.DOTALL)
    if not m or m.group(2) not in left:
        return line
    old, new = m.group(4), format_value(left.pop(m.group(2)))
    rest = m.group(5)
    pad = len(old) - len(new)  # keep a comment where it was when there is room
    if pad > 0 and rest.startswith(" "):
        rest = " " * pad + rest
    elif pad < 0 and rest.startswith(" " * (1 - pad)):
        rest = rest[-pad:]
    return f"{m.group(1)}{m.group(2)}{m.group(3)}{new}{rest}"


def tuned_text(original: str, values: dict[str, Any], header: list[str]) -> str:
    """``original`` with each top-level ``key = number`` of ``values`` given its new value
    (the rest of the line, e.g. a comment, kept), the old tune header dropped and ``header``
    (lines of text) written first.

    Raises
    ------
    KeyError
        A key of ``values`` that is not written as a top-level setting of ``original``.
    """
    lines = original.splitlines(keepends=True)
    while lines and lines[0].startswith(HEADER_PREFIX.rstrip()):
        lines.pop(0)
    left = dict(values)
    out = []
    top = True
    for line in lines:
        top = top and not _TABLE.match(line)
        out.append(_replace_value(line, left) if top and left else line)
    if left:
        raise KeyError(next(iter(left)))
    text = "".join(HEADER_PREFIX + h.rstrip() + "\n" for h in header) + "".join(out)
    check = tomllib.loads(text)
    for k, v in values.items():
        if check.get(k) != v:
            raise KeyError(k)
    return text


def tuned_note(path: str | Path) -> str | None:
    """How a controller file was tuned (its :data:`TUNED_LINE`), None for a file as shipped."""
    try:
        with open(path, encoding="utf-8") as f:
            for line in f:
                if not line.startswith(HEADER_PREFIX.rstrip()):
                    return None
                if line.startswith(TUNED_LINE):
                    return line[len(TUNED_LINE) :].strip()
    except OSError:
        return None
    return None
