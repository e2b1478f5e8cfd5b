"""Result folders that never delete or replace what the toolkit did not write.

Rules (the same for every command that writes results):

* an output path that is a file, a symbolic link, or in an unwritable place is refused;
* an existing folder is used only if it is empty or carries the marker file
  :data:`MARKER`, which the toolkit writes into every folder it makes and which lists the
  files it wrote there;
* results are written into a staging folder beside the target; on success each file moves
  into the target (``os.replace``, atomic per file), files the toolkit wrote there before and
  did not write again are removed, and every other file is left alone; on failure the
  staging folder is removed, so nothing half-written is left;
* folders get ordinary permissions (``0o777`` less the umask).

Check a path with :func:`check_out_dir` before any long work, so that a bad ``--out``
fails at once.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ..errors import OutputError

#: The marker file of a results folder the toolkit made (JSON: {"files": [...]}).
MARKER = ".wdr-control-results"


def _owned_files(folder: Path) -> list[str] | None:
    """Files the toolkit wrote into ``folder`` (None when it has no valid marker)."""
    try:
        data = json.loads((folder / MARKER).read_text())
        files = data["files"]
        if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
            return None
        return files
    except (OSError, ValueError, KeyError, TypeError):
        return None


def check_out_dir(out: str | Path) -> Path:
    """Check that ``out`` can receive results; return it as an absolute path.

    Raises
    ------
    OutputError
        One line saying why: a file, a symbolic link, a folder holding data the toolkit did
        not write, or a place that cannot be written.
    """
    out = Path(out)
    if out.is_symlink():
        raise OutputError(f"{out}: is a symbolic link; give the real folder (results are never written through a link)")
    out = Path(os.path.abspath(out))
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a folder")
    if out.is_dir():
        entries = [p.name for p in out.iterdir()]
        if entries and _owned_files(out) is None:
            raise OutputError(
                f"{out}: the folder exists and holds files wdr-control did not write "
                f"(no {MARKER} marker); choose a new or empty folder"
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
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _write_marker(folder: Path, files: list[str]) -> None:
    tmp = folder / (MARKER + ".part")
    tmp.write_text(json.dumps({"files": sorted(set(files))}, indent=1) + "\n")
    os.replace(tmp, folder / MARKER)


def claim_dir(out: str | Path) -> Path:
    """Create (or reuse, under the rules above) a results folder for files written in place,
    e.g. rows appended as a sweep goes; returns the absolute path.  Record the files with
    :func:`record_files`."""
    out = check_out_dir(out)
    out.mkdir(parents=True, exist_ok=True)
    if _owned_files(out) is None:
        _write_marker(out, [])
    return out


def record_files(out: Path, names: list[str]) -> None:
    """Add file names (relative to ``out``) to the folder's marker."""
    _write_marker(out, (_owned_files(out) or []) + list(names))


@contextmanager
def staged_dir(out: str | Path) -> Iterator[Path]:
    """Yield a staging folder; on success move its files into ``out`` (see the module rules)."""
    out = check_out_dir(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.staging-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    try:
        yield tmp
        _publish(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _publish(tmp: Path, out: Path) -> None:
    new = sorted(str(p.relative_to(tmp)) for p in tmp.rglob("*") if p.is_file())
    out.mkdir(exist_ok=True)
    old = _owned_files(out) or []
    _write_marker(out, old + new)  # claim first: an interruption leaves a folder we can clean
    for name in new:
        dst = out / name
        dst.parent.mkdir(parents=True, exist_ok=True)
        os.replace(tmp / name, dst)
    for name in set(old) - set(new):
        stale = out / name
        if stale.is_file() and not stale.is_symlink():
            stale.unlink()
    _write_marker(out, new)
