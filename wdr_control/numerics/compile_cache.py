"""The on-disk compile cache: CasADi functions compiled to C shared libraries.

The cache key is a hash of the function's serialized expression graph (which contains the
model parameters and settings), so a changed model or controller setting builds anew and
an unchanged one loads at once.  Cache folder: ``$WDR_CONTROL_CACHE`` or
``~/.cache/wdr-control``.  Falls back to the (slower) CasADi virtual machine when no C
compiler is available, with a warning on stderr.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca

_warned = False
LAST_BUILD_S: dict[str, float] = {}


def cache_dir() -> Path:
    d = Path(os.environ.get("WDR_CONTROL_CACHE", Path.home() / ".cache" / "wdr-control"))
    d.mkdir(parents=True, exist_ok=True)
    return d


def compiler() -> str | None:
    for cc in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if cc and shutil.which(cc):
            return cc
    return None


def compile_function(fn: ca.Function, *, opt: str = "-O2", extra: list[ca.Function] | None = None) -> ca.Function:
    """Return ``fn`` compiled to C (from cache if built before), or ``fn`` itself without a compiler.

    The build time of a fresh compilation is recorded in ``LAST_BUILD_S[fn.name()]``.
    """
    global _warned
    cc = compiler()
    if cc is None or os.environ.get("WDR_CONTROL_NO_COMPILE"):
        if not _warned and cc is None:
            print("wdr-control: no C compiler found; using the CasADi virtual machine (slower)", file=sys.stderr)
            _warned = True
        return fn
    h = hashlib.sha256(fn.serialize().encode() + opt.encode() + ca.__version__.encode()).hexdigest()[:20]
    name = fn.name()
    lib = cache_dir() / f"{name}_{h}.so"
    if not lib.is_file():
        t0 = time.perf_counter()
        print(
            f"wdr-control: compiling {name} to C ({opt}; first run only, cached in {cache_dir()}) ...",
            file=sys.stderr,
            flush=True,
        )
        with tempfile.TemporaryDirectory() as tmp:
            src = f"{name}_{h}.c"
            cg = ca.CodeGenerator(src, {"with_header": False})
            cg.add(fn)
            cg.generate(tmp + os.sep)
            out = Path(tmp) / (lib.name + ".part")
            subprocess.run(
                [cc, opt, "-shared", "-fPIC", "-o", str(out), str(Path(tmp) / src), "-lm"],
                check=True,
                capture_output=True,
            )
            os.replace(out, lib)  # atomic: a half-built library is never picked up
        LAST_BUILD_S[name] = time.perf_counter() - t0
        if LAST_BUILD_S[name] > 5:
            print(f"wdr-control: compiled {name} in {LAST_BUILD_S[name]:.0f} s", file=sys.stderr, flush=True)
    return ca.external(name, str(lib))
