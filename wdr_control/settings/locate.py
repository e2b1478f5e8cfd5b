"""Finding input files by name: the user's folders first, then the files shipped with the package.

A study names its vehicle (``model = "ocean_rambler"``) and its controllers
(``config = "pid_paper"``) by name or by path.  A *name* ``NAME`` of kind ``KIND``
(``models``, ``controllers``, ``studies``) is looked up, in this order, as

1. ``KIND/NAME.toml`` in the current working directory,
2. ``KIND/NAME.toml`` beside the referring file and in its parent folder (a user's
   project laid out like this repository),
3. the file shipped inside the package (``wdr_control/data/KIND/NAME.toml``, read with
   :mod:`importlib.resources`, so it works from a wheel as well as from a checkout).

A *path* (it ends in ``.toml`` or contains a separator) is taken relative to the referring
file's folder, then to the working directory.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ..errors import ConfigError

KINDS = ("models", "controllers", "studies")


def shipped_dir(kind: str) -> Path:
    """Folder of the shipped files of one kind (``models``, ``controllers``, ``studies``)."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    return Path(str(resources.files("wdr_control") / "data" / kind))


def shipped_file(kind: str, name: str) -> Path:
    """Path of a shipped file, e.g. ``shipped_file("studies", "default")``."""
    return shipped_dir(kind) / f"{name}.toml"


def shipped_names(kind: str) -> list[str]:
    """Names of the shipped files of one kind (sorted)."""
    return sorted(p.stem for p in shipped_dir(kind).glob("*.toml"))


def _is_path(ref: str) -> bool:
    return ref.endswith(".toml") or "/" in ref or "\\" in ref


def resolve_named_file(ref: str, kind: str, referrer: str | Path | None = None, key: str | None = None) -> Path:
    """Resolve a file reference (name or path) of one kind to an existing file.

    Parameters
    ----------
    ref : str
        ``"ocean_rambler"`` (a name) or ``"my/boat.toml"`` (a path).
    kind : str
        ``"models"``, ``"controllers"`` or ``"studies"``.
    referrer : str or Path, optional
        The file that names ``ref`` (for relative paths and error messages); None for the
        command line.
    key : str, optional
        The key of ``referrer`` that holds ``ref`` (for the error message).

    Returns
    -------
    Path
        The resolved, absolute path.

    Raises
    ------
    ConfigError
        Naming ``referrer`` and ``key`` when nothing is found.
    """
    base = Path(referrer).resolve().parent if referrer is not None else None
    candidates: list[Path] = []
    given = Path(ref)
    if _is_path(ref):
        if given.is_absolute():
            candidates.append(given)
        else:
            if base is not None:
                candidates.append(base / given)
            candidates.append(Path.cwd() / given)
    else:
        candidates.append(Path.cwd() / kind / f"{ref}.toml")
        if base is not None:
            candidates += [base / kind / f"{ref}.toml", base.parent / kind / f"{ref}.toml"]
        candidates.append(shipped_file(kind, ref))
    for c in candidates:
        try:
            if c.is_file():
                return c.resolve()
            if _is_path(ref) and c.exists():
                what = "a folder" if c.is_dir() else "not a regular file (a device or a pipe?)"
                raise ConfigError(referrer, key, f"'{ref}' is {what}, expected a .toml file")
        except (OSError, ValueError, RuntimeError) as exc:  # a name too long, a NUL, a link loop
            shown = ref if len(ref) <= 80 else ref[:77] + "..."
            reason = getattr(exc, "strerror", None) or str(exc)
            raise ConfigError(referrer, key, f"'{shown}' cannot be looked up ({reason})") from None
    shipped = ", ".join(shipped_names(kind)) or "none"
    raise ConfigError(
        referrer,
        key,
        f"'{ref}' not found (looked for {kind}/{ref}.toml in the working folder"
        f"{' and beside the file' if base is not None else ''}, then the shipped {kind}: {shipped}; "
        "or give a path to a .toml file)"
        if not _is_path(ref)
        else f"'{ref}' not found",
    )
