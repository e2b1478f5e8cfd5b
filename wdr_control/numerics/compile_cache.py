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
  process, with one warning line; without a C compiler the CasADi virtual machine is used;
* a library is code that runs when it is loaded, so nothing another user could have written
  is ever loaded (as ssh treats its keys): the cache folder must be owned by the current
  user and not writable by group or others, and so must each folder above it up to the first
  one the user owns (those may also be root's, and a world-writable one must have the sticky
  bit, like ``/tmp``); a library or its ``.json`` that is not a regular file of the user's,
  unwritable by others, is refused with one warning line, and the function is built
  privately in a temporary cache for this process instead.  The ``.json`` (size, SHA-256)
  is itself checked before it is trusted;
* a build that fails (full disk: ``OSError``; the compiler fails: ``CalledProcessError``) or
  an artefact path that is a folder gives one warning line and a fallback (a temporary
  cache, or the CasADi virtual machine), never a traceback; a verified library that cannot
  be loaded (garbage with a matching ``.json``) is rebuilt, with one line;
* :func:`compile_functions` builds several functions concurrently (one compiler process
  each, threads waiting on them): each goes through :func:`compile_function`, with its own
  lock, temporary folder, atomic rename and checksum as above; CasADi itself (hashing,
  code generation, loading) is called by one thread at a time (:data:`_CASADI`: it releases
  Python's lock and is not thread-safe), only the compilers run side by side.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import stat
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path

import casadi as ca
from filelock import FileLock

_warned: set[str] = set()
_fallback_dir: Path | None = None
_private_dir: Path | None = None
#: why a build failed in this process (full disk, compiler error): no further builds are tried
_build_failed: str | None = None
#: seconds of each fresh build in this process, by function name (the last one of a name)
LAST_BUILD_S: dict[str, float] = {}
#: number of fresh builds in this process, by function name
BUILD_COUNT: dict[str, int] = {}
#: held around every CasADi call of this module (see the module docstring)
_CASADI = threading.RLock()


class BuildLog:
    """The fresh builds made while it was open (:func:`recording_builds`): ``(name, s)`` each,
    several of one name counted each."""

    def __init__(self):
        self.builds: list[tuple[str, float]] = []

    @property
    def seconds(self) -> float:
        return sum(s for _, s in self.builds)

    @property
    def names(self) -> list[str]:
        return sorted({n for n, _ in self.builds})


_open_logs: list[BuildLog] = []


@contextmanager
def recording_builds() -> Iterator[BuildLog]:
    """``with recording_builds() as log:`` -- the fresh builds made inside the block."""
    log = BuildLog()
    _open_logs.append(log)
    try:
        yield log
    finally:
        _open_logs.remove(log)


def _warn_once(key: str, text: str) -> None:
    if key not in _warned:
        _warned.add(key)
        print(f"wdr-control: {text}", file=sys.stderr, flush=True)


def _writable_dir(d: Path) -> bool:
    try:
        d.mkdir(mode=0o700, parents=True, exist_ok=True)
        probe = d / f".write-test-{os.getpid()}-{threading.get_ident()}"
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
        why = unsafe_folder(d)
        if why is None:
            return d
        folder = private_dir()
        _warn_once(
            f"unsafe:{d}",
            f"compile cache {d} is not safe to load code from ({why}); building privately in {folder} "
            "for this run (use a cache folder only you can write"
            + (f", e.g. chmod go-w {d}" if "writable by" in why and str(d.resolve()) in why else "")
            + ")",
        )
        return folder
    if _fallback_dir is None:
        _fallback_dir = Path(tempfile.mkdtemp(prefix="wdr-control-cache-"))
    _warn_once(
        "fallback",
        f"compile cache {d} is not writable; using {_fallback_dir} for this run "
        "(set WDR_CONTROL_CACHE to a writable folder to keep compiled code)",
    )
    return _fallback_dir


def private_dir() -> Path:
    """A temporary cache of this process only (mode 0700), for artefacts that cannot be
    trusted or built in the cache folder."""
    global _private_dir
    if _private_dir is None or not _private_dir.is_dir():
        _private_dir = Path(tempfile.mkdtemp(prefix="wdr-control-private-cache-"))
    return _private_dir


def _mode_problem(st: os.stat_result, what: str) -> str | None:
    """Why a folder or file with status ``st`` could have been written by another user (None: it could not)."""
    uid = os.geteuid()
    if st.st_uid != uid:
        return f"{what} is owned by uid {st.st_uid}, not by you (uid {uid})"
    if st.st_mode & 0o022:
        who = {0o020: "group", 0o002: "others", 0o022: "group and others"}[st.st_mode & 0o022]
        return f"{what} is writable by {who} (mode {stat.S_IMODE(st.st_mode):04o})"
    return None


def unsafe_folder(folder: Path) -> str | None:
    """Why code in ``folder`` cannot be trusted (None: it can).

    The folder must be owned by the current user and not writable by group or others;
    each folder above it, up to and including the first one owned by the user, must be the
    user's or root's and not writable by others (a world-writable folder with the sticky
    bit, like ``/tmp``, is fine: nobody else can rename what is in it).
    """
    try:
        real = folder.resolve()
        why = _mode_problem(os.stat(real), f"folder {real}")
        if why is not None:
            return why
        uid = os.geteuid()
        for parent in real.parents:
            st = os.stat(parent)
            if st.st_uid not in (uid, 0):
                return f"folder {parent} above it is owned by uid {st.st_uid}"
            if st.st_mode & 0o022 and not st.st_mode & stat.S_ISVTX:
                return f"folder {parent} above it is writable by others (mode {stat.S_IMODE(st.st_mode):04o})"
            if st.st_uid == uid:
                break
    except (OSError, RuntimeError) as exc:
        return f"cannot check {folder} ({exc})"
    return None


def unsafe_file(path: Path) -> str | None:
    """Why the artefact ``path`` (a library or its ``.json``) cannot be trusted; None when it
    is absent or a regular file of the current user that nobody else can write."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return None
    except OSError as exc:
        return f"cannot check {path.name} ({exc.strerror or exc})"
    if stat.S_ISLNK(st.st_mode):
        return f"{path.name} is a symbolic link"
    if stat.S_ISDIR(st.st_mode):
        return f"{path.name} is a folder, not a file"
    if not stat.S_ISREG(st.st_mode):
        return f"{path.name} is not a regular file"
    return _mode_problem(st, path.name)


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
    """True when ``lib`` exists and matches the size and checksum recorded at its build
    (call :func:`unsafe_file` on both first: this trusts the ``.json``)."""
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
        with _CASADI:
            cg = ca.CodeGenerator(src, {"with_header": False})
            cg.add(fn)
            cg.generate(tmp + os.sep)
        part = Path(tmp) / (lib.name + ".part")
        subprocess.run(
            [cc, *opt.split(), "-shared", "-fPIC", "-o", str(part), str(Path(tmp) / src), "-lm"],
            check=True,
            capture_output=True,
        )
        os.chmod(part, 0o755)  # whatever the umask: a group-writable library would be refused next time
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
        os.chmod(meta_part, 0o644)
        os.replace(meta_part, lib.with_suffix(".json"))
    LAST_BUILD_S[name] = time.perf_counter() - t0
    BUILD_COUNT[name] = BUILD_COUNT.get(name, 0) + 1
    for log in _open_logs:
        log.builds.append((name, LAST_BUILD_S[name]))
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
        Optimisation flags for the C compiler (several separated by spaces).

    Returns
    -------
    casadi.Function
        The compiled function (``casadi.external``), same inputs and outputs as ``fn``.
    """
    global _build_failed
    cc = compiler()
    if os.environ.get("WDR_CONTROL_NO_COMPILE"):
        return fn
    if cc is None:
        _warn_once("nocc", "no C compiler found; using the CasADi virtual machine (slower)")
        return fn
    name = fn.name()
    with _CASADI:
        lib = Path(tempfile.gettempdir()) / artefact_name(fn, opt)  # named in a warning if no cache can be made
    try:
        lib = cache_dir() / lib.name
        why = _refused(lib)
        if why is None:
            try:
                return _load_or_build(fn, cc, opt, lib)
            except _UnsafeError as exc:
                why = str(exc)
        private = private_dir() / lib.name
        _warn_once(
            f"refused:{lib}",
            f"not loading from the compile cache: {why}; building {name} privately in {private.parent} for this run "
            "(a library is code: only your own files, writable by you alone, are loaded)",
        )
        lib = private
        return _load_or_build(fn, cc, opt, lib)
    except _NoBuildError:
        return fn
    except (OSError, subprocess.CalledProcessError) as exc:
        _build_failed = _reason(exc)
        _warn_once(
            "build-failed",
            f"cannot build {name} in {lib.parent} ({_build_failed}); using the CasADi virtual machine (slower) "
            "for the functions not yet compiled in this run",
        )
        return fn


def compile_functions(fns: Sequence[ca.Function], opts: Sequence[str]) -> list[ca.Function]:
    """:func:`compile_function` of each of ``fns`` with the flag ``opts[i]``, the missing ones
    built concurrently (up to one compiler per CPU): a cold cache waits for the slowest build,
    not for their sum.  Same results, fallbacks and warnings as one call each."""
    if len(fns) != len(opts):
        raise ValueError("compile_functions: one optimisation flag per function")
    workers = max(1, min(len(fns), os.cpu_count() or 1))
    with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="wdr-compile") as pool:
        return list(pool.map(lambda fo: compile_function(fo[0], opt=fo[1]), zip(fns, opts)))


def artefact_name(fn: ca.Function, opt: str = "-O2") -> str:
    """File name of the library of ``fn`` in the cache (``<name>_<hash>.so``)."""
    h = hashlib.sha256(fn.serialize().encode() + opt.encode() + ca.__version__.encode()).hexdigest()[:20]
    return f"{fn.name()}_{h}.so"


def _refused(lib: Path) -> str | None:
    """Why the library ``lib`` or its ``.json`` must not be trusted (None: they may)."""
    for p in (lib, lib.with_suffix(".json")):
        why = unsafe_file(p)
        if why is not None:
            return why
    return None


def _reason(exc: BaseException) -> str:
    if isinstance(exc, subprocess.CalledProcessError):
        err = (exc.stderr or b"").decode(errors="replace").strip().splitlines()
        return f"the C compiler failed with status {exc.returncode}" + (f": {err[-1][:200]}" if err else "")
    if isinstance(exc, OSError):
        return exc.strerror or str(exc)
    return str(exc)


def _load_or_build(fn: ca.Function, cc: str, opt: str, lib: Path) -> ca.Function:
    """Load ``lib`` if it is verified, else build it (under its lock) and load it."""
    name = fn.name()
    folder = lib.parent
    if not _verified(lib):
        with FileLock(str(folder / f"{lib.name}.lock")):
            why = _refused(lib)  # another process may have put something there while we waited
            if why is not None:
                raise _UnsafeError(why)
            if not _verified(lib):  # another process may have built it while we waited
                if lib.exists():
                    print(
                        f"wdr-control: cached {lib.name} is damaged (size or checksum); rebuilding",
                        file=sys.stderr,
                        flush=True,
                    )
                    lib.unlink()
                if _build_failed is not None:
                    raise _NoBuildError(_build_failed)
                _build(fn, cc, opt, lib)
    try:
        return _external(name, lib)
    except RuntimeError:  # verified, yet not a loadable library: garbage with a matching .json
        print(
            f"wdr-control: cached {lib.name} is not a library this machine can load; rebuilding",
            file=sys.stderr,
            flush=True,
        )
    with FileLock(str(folder / f"{lib.name}.lock")):
        lib.unlink(missing_ok=True)
        if _build_failed is not None:
            raise _NoBuildError(_build_failed)
        _build(fn, cc, opt, lib)
    try:
        return _external(name, lib)
    except RuntimeError as exc:
        raise OSError(f"the rebuilt {lib.name} cannot be loaded either ({str(exc).strip()[:200]})") from None


def _external(name: str, lib: Path) -> ca.Function:
    with _CASADI:
        return ca.external(name, str(lib))


class _UnsafeError(OSError):
    """An artefact another user could have written appeared while waiting for its lock."""


class _NoBuildError(Exception):
    """A build was needed after one failed in this process (full disk): none is tried."""
