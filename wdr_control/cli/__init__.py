"""Command line: ``wdr-control run|validate|bode|rlocus`` (a thin layer: parse, call, print).

Angles on the command line, in files and in outputs are degrees clockwise from north;
everything inside is SI and radians.  A user mistake (bad file, bad key) prints one line
naming the file and key and exits with status 2; nothing is left half-written.  Nothing in
the package imports this module.
"""

from .main import build_parser, main

__all__ = ["main", "build_parser"]
