"""The on-disk compile cache: CasADi functions compiled to C shared libraries.

The cache key is a hash of the function's serialized expression graph (which contains the
model parameters and settings), the compiler flags and the CasADi version, so a changed
model or setting builds anew and an unchanged one loads at once.  Cache folder:
``$WDR_CONTROL_CACHE`` or ``~/.cache/wdr-control``.

Robustness:

* a library is built inside the cache folder and renamed into place (atomic, and never
  across file systems);
* each library has a sidecar ``.json`` with its size and SHA-256, written after the build;
  a library whose size or checksum does not match (truncated, empty, garbage) is rebuilt,
  with one line on stderr, before it is ever loaded;
* one lock file per artefact (``filelock``): a second process building the same function
  waits for the first and loads its result;
* an unwritable cache (read-only folder, no home) falls back to a temporary cache for this
  process, with one warning line; without a C compiler the CasADi virtual machine is used.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
from filelock import FileLock

_warned: set[str] = set()
_fallback_dir: Path | None = None
#: seconds of each fresh build in this process, by function name
LAST_BUILD_S: dict[str, float] = {}
#: number of fresh builds in this process, by function name
BUILD_COUNT: dict[str, int] = {}


def _warn_once(key: str, text: str) -> None:
    if key not in _warned:
        _warned.add(key)
        print(f"wdr-control: {text}", file=sys.stderr, flush=True)


def _writable_dir(d: Path) -> bool:
    try:
        d.mkdir(parents=True, exist_ok=True)
        probe = d / f".write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
        return True
    except OSError:
        return False


def cache_dir() -> Path:
    """The compile-cache folder (created if needed); a temporary one if that is not writable."""
    global _fallback_dir
    env = os.environ.get("WDR_CONTROL_CACHE")
    try:
        d = Path(env) if env else Path.home() / ".cache" / "wdr-control"
    except RuntimeError:  # no home folder
        d = None
    if d is not None and _writable_dir(d):
        return d
    if _fallback_dir is None:
        _fallback_dir = Path(tempfile.mkdtemp(prefix="wdr-control-cache-"))
    _warn_once(
        "fallback",
        f"compile cache {d} is not writable; using {_fallback_dir} for this run "
        "(set WDR_CONTROL_CACHE to a writable folder to keep compiled code)",
    )
    return _fallback_dir


def compiler() -> str | None:
    """The C compiler to use ($CC, gcc, cc or clang), or None."""
    for cc in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if cc and shutil.which(cc):
            return cc
    return None


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _verified(lib: Path) -> bool:
    """True when ``lib`` exists and matches the size and checksum recorded at its build."""
    meta = lib.with_suffix(".json")
    if not lib.is_file() or not meta.is_file():
        return False
    try:
        rec = json.loads(meta.read_text())
        return lib.stat().st_size == rec["size"] and _sha256(lib) == rec["sha256"]
    except (OSError, ValueError, KeyError, TypeError):
        return False


def _build(fn: ca.Function, cc: str, opt: str, lib: Path) -> None:
    name = fn.name()
    folder = lib.parent
    t0 = time.perf_counter()
    print(
        f"wdr-control: compiling {name} to C ({opt}; first run only, cached in {folder}) ...",
        file=sys.stderr,
        flush=True,
    )
    with tempfile.TemporaryDirectory(dir=folder, prefix=f".build-{name}-") as tmp:
        src = f"{lib.stem}.c"
        cg = ca.CodeGenerator(src, {"with_header": False})
        cg.add(fn)
        cg.generate(tmp + os.sep)
        part = Path(tmp) / (lib.name + ".part")
        subprocess.run(
            [cc, opt, "-shared", "-fPIC", "-o", str(part), str(Path(tmp) / src), "-lm"], check=True, capture_output=True
        )
        meta = {
            "size": part.stat().st_size,
            "sha256": _sha256(part),
            "function": name,
            "flags": opt,
            "casadi": ca.__version__,
        }
        os.replace(part, lib)  # same folder: atomic, a half-built library is never picked up
        meta_part = Path(tmp) / "meta.json"
        meta_part.write_text(json.dumps(meta) + "\n")
        os.replace(meta_part, lib.with_suffix(".json"))
    LAST_BUILD_S[name] = time.perf_counter() - t0
    BUILD_COUNT[name] = BUILD_COUNT.get(name, 0) + 1
    if LAST_BUILD_S[name] > 5:
        print(f"wdr-control: compiled {name} in {LAST_BUILD_S[name]:.0f} s", file=sys.stderr, flush=True)


def compile_function(fn: ca.Function, *, opt: str = "-O2") -> ca.Function:
    """``fn`` compiled to C (from the cache if built before), or ``fn`` itself when no C
    compiler is available (or ``WDR_CONTROL_NO_COMPILE`` is set).

    Parameters
    ----------
    fn : casadi.Function
        The function (its name names the artefact).
    opt : str
        Optimisation flag for the C compiler.

    Returns
    -------
    casadi.Function
        The compiled function (``casadi.external``), same inputs and outputs as ``fn``.
    """
    cc = compiler()
    if os.environ.get("WDR_CONTROL_NO_COMPILE"):
        return fn
    if cc is None:
        _warn_once("nocc", "no C compiler found; using the CasADi virtual machine (slower)")
        return fn
    h = hashlib.sha256(fn.serialize().encode() + opt.encode() + ca.__version__.encode()).hexdigest()[:20]
    name = fn.name()
    folder = cache_dir()
    lib = folder / f"{name}_{h}.so"
    if not _verified(lib):
        with FileLock(str(folder / f"{lib.name}.lock")):
            if not _verified(lib):  # another process may have built it while we waited
                if lib.exists():
                    print(
                        f"wdr-control: cached {lib.name} is damaged (size or checksum); rebuilding",
                        file=sys.stderr,
                        flush=True,
                    )
                    lib.unlink()
                _build(fn, cc, opt, lib)
    return ca.external(name, str(lib))
