"""Output paths checked before any work starts: a command that cannot write its results
says so at once, instead of failing with a traceback after minutes of work."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import SatSplatError


def _existing_ancestor(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_creatable(path: Path, what: str) -> None:
    """``path`` does not exist: its nearest existing ancestor must be a writable folder."""
    anc = _existing_ancestor(path)
    if not anc.is_dir():
        raise SatSplatError(f"cannot create the {what} here: {anc} is a file, not a folder", path)
    if not os.access(anc, os.W_OK | os.X_OK):
        raise SatSplatError(f"cannot create the {what} here: {anc} is not writable", path)


def check_output_dir(path: str | os.PathLike, what: str = "output folder", marker: str | None = None) -> Path:
    """``path`` can be this command's output folder: a writable folder or one that can be created.

    ``marker``: a file only this kind of folder has (``rig.json``); a non-empty folder without it is
    refused, since the command replaces the folder as a whole.
    """
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise SatSplatError(f"exists and is not a folder; the {what} must be a folder", path)
        if not os.access(path, os.W_OK | os.X_OK):
            raise SatSplatError(f"the {what} is not writable", path)
        if marker is not None and not (path / marker).exists() and any(path.iterdir()):
            raise SatSplatError(f"the {what} exists, is not empty and has no {marker}: this command replaces "
                                "it as a whole, so choose a new or empty folder", path)
        return path
    _check_creatable(path, what)
    return path


def check_output_file(path: str | os.PathLike, what: str = "output file") -> Path:
    """``path`` can be written as a file: not a folder, in a folder that exists or can be created."""
    path = Path(path)
    if path.is_dir():
        raise SatSplatError(f"is a folder; the {what} must be a file path", path)
    if path.exists():
        if not os.access(path.parent, os.W_OK | os.X_OK):
            raise SatSplatError(f"cannot replace the {what}: its folder is not writable", path)
        return path
    _check_creatable(path, what)
    return path
