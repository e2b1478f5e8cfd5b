"""Result folders that never delete or replace what the toolkit did not write.

Rules (the same for every command that writes results):

* an output path that is a file, a symbolic link, or in an unwritable place is refused;
* an existing folder is used only if it is empty or carries the marker file
  :data:`MARKER`, which the toolkit writes into every folder it makes and which lists, per
  command, the files that command wrote there;
* the marker is untrusted input: only plain relative names inside the folder are ever
  replaced or removed (no absolute path, no ``..``, no component that is a symbolic link, and
  only regular files, never a link or a folder); anything else it lists is ignored;
* nothing is written through a symbolic link: a sub-folder (e.g. a sweep's ``cases/``) or a
  file that is a link is refused (the file: the link itself is replaced, never its target);
* commands share a folder: re-running a command replaces only the files *that command* wrote
  there.  ``bode`` and ``rlocus`` share one (:data:`FAMILY`); a folder holding the results of
  another kind of command (``run`` into a sweep's folder) is refused unless ``force``, and even
  then the other command's files are kept;
* a folder is locked (``filelock``, :data:`LOCK` inside it) while a command works in it: a
  second command into the same folder stops at once with one line naming the holder;
* results are written into a staging folder beside the target; on success each file moves
  into the target (``os.replace``, atomic per file), files the command wrote there before and
  did not write again are removed, and every other file is left alone; on failure the
  staging folder is removed, so nothing half-written is left;
* folders get ordinary permissions (``0o777`` less the umask).

Check a path with :func:`check_out_dir` before any long work, so that a bad ``--out``
fails at once; a command holds the folder with :func:`results_folder` while it works.
"""

from __future__ import annotations

import contextvars
import json
import os
import shutil
import socket
import stat
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

from ..errors import OutputError

#: The marker file of a results folder the toolkit made
#: (JSON: ``{"files": [all], "commands": {command: [files]}}``).
MARKER = ".wdr-control-results"
#: The lock file of a results folder (holds the holder's pid and command while locked).
LOCK = ".wdr-control.lock"
#: Commands that share a results folder as one (their files are kept apart all the same).
FAMILY = {"bode": "analysis", "rlocus": "analysis"}
#: Files listed by a marker of an older version (no per-command lists): a command replaces
#: one it writes again, and never removes the others (it cannot tell whose they are).
LEGACY = ""

#: (folder, command, force) of the :func:`results_folder` this process is working in
_SESSION: contextvars.ContextVar[tuple[Path, str, bool] | None] = contextvars.ContextVar("wdr_results", default=None)


#: (command, force) a command line set for the whole process (:func:`use_command`)
_DEFAULT: contextvars.ContextVar[tuple[str, bool]] = contextvars.ContextVar("wdr_command", default=("run", False))


def use_command(command: str, force: bool = False) -> None:
    """Name the command whose results this process writes (default ``run``), and whether
    ``--force`` lets it write beside another command's results."""
    _DEFAULT.set((command, force))


def family(command: str) -> str:
    return FAMILY.get(command, command)


def plain_name(name: object) -> bool:
    """A name the marker may list: relative, inside the folder (no ``..``, ``.``, empty or
    absolute components, no backslash or NUL)."""
    if not isinstance(name, str) or not name or len(name) > 4096:
        return False
    if "\0" in name or "\\" in name or name.startswith("/"):
        return False
    parts = name.split("/")
    return all(p not in ("", ".", "..") for p in parts) and parts[0] not in (MARKER, LOCK)


def inside(folder: Path, name: str) -> Path | None:
    """``folder/name`` if ``name`` is plain and no folder on the way is a symbolic link (or not
    a folder); None otherwise.  The last component is not checked."""
    if not (plain_name(name) or name in (MARKER, LOCK)):
        return None
    parts = name.split("/")
    p = folder
    for part in parts[:-1]:
        p = p / part
        try:
            st = os.lstat(p)
        except FileNotFoundError:
            return folder / name  # nothing there yet: nothing to go through
        except OSError:
            return None
        if not stat.S_ISDIR(st.st_mode):
            return None
    return folder / name


def read_marker(folder: Path) -> dict[str, list[str]] | None:
    """``{command: [files]}`` of a folder's marker (None when it has no valid marker); names
    that are not plain are dropped."""
    m = Path(folder) / MARKER
    try:
        if not stat.S_ISREG(os.lstat(m).st_mode):
            return None
        data = json.loads(m.read_text())
        if not isinstance(data, dict):
            return None
        commands = data.get("commands")
        if isinstance(commands, dict):
            out = {}
            for cmd, files in commands.items():
                if isinstance(cmd, str) and isinstance(files, list):
                    out[cmd] = [f for f in files if plain_name(f)]
            return out
        files = data["files"]
        if not isinstance(files, list):
            return None
        return {LEGACY: [f for f in files if plain_name(f)]}
    except (OSError, ValueError, KeyError, TypeError, RecursionError):
        return None


def _owned_files(folder: Path) -> list[str] | None:
    """All files the toolkit wrote into ``folder`` (None when it has no valid marker)."""
    m = read_marker(folder)
    return None if m is None else sorted({f for files in m.values() for f in files})


def owners(folder: Path) -> set[str]:
    """The commands whose files a folder holds."""
    m = read_marker(folder) or {}
    return {c for c, files in m.items() if files and c != LEGACY}


def check_out_dir(out: str | Path, command: str | None = None, force: bool = False) -> Path:
    """Check that ``out`` can receive results; return it as an absolute path.

    Parameters
    ----------
    out : path
    command : str, optional
        The command that will write there (default: the one named by :func:`use_command`, or
        ``run``): a folder holding the results of another kind of command is refused unless
        ``force``.
    force : bool

    Raises
    ------
    OutputError
        One line saying why: a file, a symbolic link, a folder holding data the toolkit did
        not write or another command's results, or a place that cannot be written.
    """
    if command is None:
        command, force = _DEFAULT.get()
    out = Path(out)
    if out.is_symlink():
        raise OutputError(f"{out}: is a symbolic link; give the real folder (results are never written through a link)")
    out = Path(os.path.abspath(out))
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a folder")
    if out.is_dir():
        entries = [p.name for p in out.iterdir() if p.name != LOCK]
        if entries and _owned_files(out) is None:
            raise OutputError(
                f"{out}: the folder exists and holds files wdr-control did not write "
                f"(no {MARKER} marker); choose a new or empty folder"
            )
        if not force:
            others = sorted(c for c in owners(out) if family(c) != family(command))
            if others:
                raise OutputError(
                    f"{out}: holds the results of `wdr-control {others[0]}`; choose another --out, or add --force "
                    f"to write the {command} results beside them (their files are kept)"
                )
        if not os.access(out, os.W_OK | os.X_OK):
            raise OutputError(f"{out}: the folder is not writable")
    parent = _existing_ancestor(out.parent)
    if not parent.is_dir():
        raise OutputError(f"{parent}: is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{parent}: not writable, cannot create {out}")
    return out


def _existing_ancestor(p: Path) -> Path:
    while not os.path.lexists(p) and p != p.parent:
        p = p.parent
    return p


def write_text(folder: Path, name: str, text: str | bytes) -> Path:
    """Write ``folder/name`` atomically (a fresh temporary file beside it, then ``os.replace``):
    a link at ``name`` is replaced, never written through; the folders on the way must be real."""
    dst = inside(folder, name)
    if dst is None:
        raise OutputError(f"{folder / name}: a folder on the way is a symbolic link or not a folder; not written")
    if "/" in name:
        ensure_subdir(folder, str(Path(name).parent))
    fd, tmp = tempfile.mkstemp(prefix=f".{dst.name}.", suffix=".part", dir=dst.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(text.encode() if isinstance(text, str) else text)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, dst)
    except BaseException:
        with suppress(OSError):
            os.unlink(tmp)
        raise
    return dst


def _umask() -> int:
    m = os.umask(0o022)
    os.umask(m)
    return m


def ensure_subdir(folder: Path, rel: str) -> Path:
    """Create (or reuse) the sub-folder ``folder/rel``; refuse one that is a symbolic link or a
    file (results are never written through a link)."""
    if rel in ("", "."):
        return folder
    if not plain_name(rel):
        raise OutputError(f"{folder / rel}: not a plain sub-folder name")
    p = folder
    for part in rel.split("/"):
        p = p / part
        try:
            st = os.lstat(p)
        except FileNotFoundError:
            p.mkdir()
            continue
        if stat.S_ISLNK(st.st_mode):
            raise OutputError(
                f"{p}: is a symbolic link; results are never written through a link (remove it or choose another --out)"
            )
        if not stat.S_ISDIR(st.st_mode):
            raise OutputError(f"{p}: exists and is not a folder")
    return p


def _write_marker(folder: Path, commands: dict[str, list[str]]) -> None:
    # a name that goes through a link (or a file) on the way is not ours: never listed again
    commands = {c: sorted({n for n in f if inside(folder, n) is not None}) for c, f in commands.items() if f}
    commands = {c: f for c, f in commands.items() if f}
    data = {"files": sorted({f for files in commands.values() for f in files}), "commands": commands}
    write_text(folder, MARKER, json.dumps(data, indent=1) + "\n")


def _command() -> str:
    s = _SESSION.get()
    return s[1] if s else _DEFAULT.get()[0]


def _force() -> bool:
    s = _SESSION.get()
    return s[2] if s else _DEFAULT.get()[1]


def _holder(lock: Path) -> str:
    try:
        fd = os.open(lock, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
        try:
            text = os.read(fd, 4096).decode(errors="replace").strip()
        finally:
            os.close(fd)
        info = json.loads(text)
        line = " ".join(f"pid {int(info['pid'])} on {str(info['host'])[:64]}: {str(info['command'])[:200]}".split())
        return line  # one line whatever the holder's command line holds
    except (OSError, ValueError, KeyError, TypeError):
        return "another process"


def _lock(folder: Path, command: str):
    """Hold the folder's lock (one line naming the holder if another process has it)."""
    from filelock import FileLock, Timeout

    info = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "command": " ".join(sys.argv) or command})

    def stamp(fd: int) -> None:
        os.ftruncate(fd, 0)
        os.pwrite(fd, info.encode(), 0)

    lock = FileLock(folder / LOCK, timeout=0, on_acquired=stamp, is_singleton=False)
    try:
        lock.acquire()
    except Timeout:
        raise OutputError(
            f"{folder}: in use by another wdr-control ({_holder(folder / LOCK)}); "
            "wait for it to finish or choose another --out"
        ) from None
    return lock


@contextmanager
def results_folder(out: str | Path, command: str, force: bool = False) -> Iterator[Path]:
    """Hold a results folder for ``command`` while it works: check it, create it (with its
    marker), lock it.  A folder this call created and that got no results is removed again on
    the way out (a failed or interrupted run leaves nothing).  Inside, :func:`staged_dir` and
    :func:`claim_dir` record their files under ``command``."""
    held = _SESSION.get()
    if held is not None and held[0] == Path(os.path.abspath(out)):
        yield held[0]  # already held by this process (a library call inside a command)
        return
    out = check_out_dir(out, command, force)
    created = []
    p = out
    while not os.path.lexists(p):
        created.append(p)
        p = p.parent
    out.mkdir(parents=True, exist_ok=True)
    if read_marker(out) is None:
        _write_marker(out, {})
    lock = _lock(out, command)
    token = _SESSION.set((out, command, force))
    try:
        yield out
    finally:
        _SESSION.reset(token)
        try:
            if created and not _owned_files(out) and {e.name for e in out.iterdir()} <= {MARKER, LOCK}:
                for name in (MARKER, LOCK):
                    (out / name).unlink(missing_ok=True)
                for d in created:  # innermost first: only the folders this call made, if empty
                    try:
                        d.rmdir()
                    except OSError:
                        break
        finally:
            lock.release()


def claim_dir(out: str | Path) -> Path:
    """Create (or reuse, under the rules above) a results folder for files written in place,
    e.g. rows appended as a sweep goes; returns the absolute path.  Record the files with
    :func:`record_files`."""
    out = check_out_dir(out, _command(), _force())
    out.mkdir(parents=True, exist_ok=True)
    if read_marker(out) is None:
        _write_marker(out, {})
    return out


def record_files(out: Path, names: list[str]) -> None:
    """Add file names (relative to ``out``) to the marker, as files of the current command."""
    cmd, mine = _command(), {n for n in names if plain_name(n)}
    m = {c: [f for f in files if f not in mine] for c, files in (read_marker(out) or {}).items() if c != cmd}
    m[cmd] = sorted(set((read_marker(out) or {}).get(cmd, [])) | mine)
    _write_marker(out, m)


@contextmanager
def staged_dir(out: str | Path) -> Iterator[Path]:
    """Yield a staging folder; on success move its files into ``out`` (see the module rules)."""
    s = _SESSION.get()
    command = _command()
    out = check_out_dir(out, command, _force())
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.staging-", dir=out.parent))
    os.chmod(tmp, 0o777 & ~_umask())
    try:
        yield tmp
        if s is not None and s[0] == out:
            _publish(tmp, out, command)
        else:  # a library call outside a command: hold the lock while publishing
            out.mkdir(exist_ok=True)
            lock = _lock(out, command)
            try:
                _publish(tmp, out, command)
            finally:
                lock.release()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _publish(tmp: Path, out: Path, command: str) -> None:
    new = sorted(str(p.relative_to(tmp)) for p in tmp.rglob("*") if p.is_file())
    out.mkdir(exist_ok=True)
    # check every destination before moving anything: no folder on the way may be a link
    for name in new:
        if "/" in name:
            ensure_subdir(out, str(Path(name).parent))
        dst = inside(out, name)
        if dst is None:
            raise OutputError(f"{out / name}: a folder on the way is a symbolic link or not a folder; nothing written")
        if dst.is_dir() and not dst.is_symlink():
            raise OutputError(f"{dst}: is a folder; nothing written")
    m = read_marker(out) or {}
    old = set(m.get(command, []))  # files of an older marker (LEGACY) are replaced if written again, never removed
    claimed = {c: [f for f in files if f not in new] for c, files in m.items() if c != command}
    # claim first: an interruption leaves a folder we can clean
    _write_marker(out, {**claimed, command: sorted(old | set(new))})
    for name in new:
        os.replace(tmp / name, out / name)  # a link at the name is replaced, not its target
    for name in old - set(new):
        stale = inside(out, name)
        if stale is not None and stat.S_ISREG(_lstat_mode(stale)):
            stale.unlink()
    _write_marker(out, {**claimed, command: new})


def _lstat_mode(p: Path) -> int:
    try:
        return os.lstat(p).st_mode
    except OSError:
        return 0
