"""The one in-memory cache of the package: built CasADi models and functions, compiled plants.

Building a symbolic model or compiling a function is expensive and depends only on hashable
inputs (the frozen :class:`~wdr_control.model.ModelParams`, a variant name, a step), so each
such builder is decorated with :func:`memo`.  Every memo is bounded (least recently used
entries are dropped) and :func:`clear` empties them all (tests, long sweeps).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache
from typing import TypeVar

F = TypeVar("F", bound=Callable)
_MEMOS: list = []


def memo(maxsize: int = 16) -> Callable[[F], F]:
    """Decorator: remember up to ``maxsize`` results of a function of hashable arguments."""

    def wrap(fn: F) -> F:
        cached = lru_cache(maxsize=maxsize)(fn)
        _MEMOS.append(cached)
        return cached  # type: ignore[return-value]

    return wrap


def clear() -> None:
    """Forget every memoised result."""
    for m in _MEMOS:
        m.cache_clear()
