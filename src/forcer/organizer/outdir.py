"""Output folders of ``forcer run/demo/report --out DIR [--overwrite]``.

A folder Forcer writes carries the marker file :data:`MARKER`. ``--overwrite`` clears only
folders that carry it, so a mistyped ``--out`` cannot wipe a folder of someone else's files.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from forcer.errors import OutputDirError

__all__ = ["MARKER", "check_out_dir", "prepare_out_dir"]

MARKER = ".forcer-output"


def _nearest_existing(path: Path) -> Path:
    """The path itself or its closest ancestor that exists (followed through symlinks)."""
    for candidate in (path, *path.parents):
        if candidate.exists():
            return candidate
    return Path(path.anchor)


def _protected_role(path: Path) -> str | None:
    """Why clearing ``path`` would be a disaster, or None when it would not."""
    target = path.resolve()
    places = [
        ("the root folder", Path(target.anchor)),
        ("the current directory", Path.cwd()),
        ("the home directory", Path.home()),
    ]
    for name, place in places:
        if target == place.resolve():
            return name
    for name, place in places[1:]:
        if place.resolve().is_relative_to(target):
            return f"a parent of {name}"
    return None


def check_out_dir(path: str | os.PathLike, overwrite: bool) -> Path:
    """Checks that ``path`` can become an output folder; changes nothing.

    Args:
        path: The folder; it need not exist yet.
        overwrite: Whether the user passed ``--overwrite`` (a non-empty Forcer output folder
            may then be cleared).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        OutputDirError: A file is in the way, the folder (or, if it does not exist yet, its
            nearest existing ancestor) is not writable, or the folder is not empty and may not
            be cleared. The one-line message names the folder and what to do.
    """
    out = Path(path)
    head = f"output folder {out}"
    if out.is_symlink() and not out.exists():
        raise OutputDirError(f"{head} is a broken symbolic link; remove it or choose another --out")
    if out.exists() and not out.is_dir():
        raise OutputDirError(f"{head} is an existing file, not a folder; choose another --out")
    existing = _nearest_existing(out.absolute())
    if not existing.is_dir():
        raise OutputDirError(f"{head} is under a file ({existing}); choose another --out")
    if not os.access(existing, os.W_OK | os.X_OK):
        where = "" if existing == out.absolute() else f" ({existing})"
        raise OutputDirError(
            f"{head} is not writable{where}; fix its permissions or choose another --out"
        )
    if not out.is_dir() or not any(out.iterdir()):
        return out
    if not overwrite:
        raise OutputDirError(
            f"{head} exists and is not empty; pass --overwrite to replace it, "
            "or choose another --out"
        )
    role = _protected_role(out)
    if role:
        raise OutputDirError(f"{head} is {role}; refusing to clear it; choose another --out")
    if not (out / MARKER).is_file():
        raise OutputDirError(
            f"{head} was not written by forcer (no {MARKER}); refusing to "
            "clear it; choose another --out"
        )
    return out


def prepare_out_dir(path: str | os.PathLike, overwrite: bool) -> Path:
    """Makes ``path`` a fresh output folder: checked, cleared if ``overwrite``, marked.

    Args:
        path: The folder; missing parents are created.
        overwrite: Delete everything already in the folder (allowed only for folders that
            carry :data:`MARKER`, see :func:`check_out_dir`).

    Returns:
        ``path`` as a :class:`~pathlib.Path`, existing and holding the marker file.

    Raises:
        OutputDirError: As :func:`check_out_dir`, or when the folder cannot be cleared or
            created.
    """
    out = check_out_dir(path, overwrite)
    try:
        if overwrite and out.is_dir():
            for child in out.iterdir():
                if child.is_dir() and not child.is_symlink():
                    shutil.rmtree(child)
                else:
                    child.unlink()
        out.mkdir(parents=True, exist_ok=True)
        (out / MARKER).write_text("written by forcer; `--overwrite` may clear this folder\n")
    except OSError as exc:
        raise OutputDirError(
            f"output folder {out}: cannot prepare it ({exc.strerror or exc}); choose another --out"
        ) from exc
    return out
