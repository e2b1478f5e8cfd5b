"""Ctrl-C that is not lost on its way out of a run.

Python turns SIGINT into a ``KeyboardInterrupt`` wherever the main thread happens to be; when
that is inside code that catches exceptions or reports a failure instead (a library, a
compiled CasADi call), the interrupt is lost and the run goes on.  The command line's
interrupt test saw that about once in 15-40 attempts (SIGINT at a random moment of an NMPC
run, exit 0 instead of 130); where it was lost is not pinned down.  :func:`install` (called
by the command line) replaces the SIGINT handler by one that also records the request, and
:func:`check`, called by the simulation loop after every controller sample, raises
``KeyboardInterrupt`` when one was recorded, whatever happened to the first one.  An error
that escapes while an interrupt is recorded (CasADi reports a Ctrl-C inside a compiled call
as a ``RuntimeError``) is an interrupt too: the command line exits 130 (:func:`take`).
"""

from __future__ import annotations

import signal

_requested = False


def _handler(signum, frame) -> None:
    global _requested
    _requested = True
    raise KeyboardInterrupt


def install() -> None:
    """Record Ctrl-C (SIGINT) as well as raising ``KeyboardInterrupt``; main thread only."""
    global _requested
    _requested = False
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _handler)


def take() -> bool:
    """True if Ctrl-C was pressed since :func:`install` and not yet raised by :func:`check`;
    the request is consumed (the command line has reported the interrupt)."""
    global _requested
    was, _requested = _requested, False
    return was


def check() -> None:
    """Raise ``KeyboardInterrupt`` if Ctrl-C was pressed since :func:`install` (once)."""
    global _requested
    if _requested:
        _requested = False
        raise KeyboardInterrupt
