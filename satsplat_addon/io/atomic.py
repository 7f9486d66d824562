"""Atomic outputs: write to a temporary sibling, then ``os.replace`` it into place.

A reader never sees a half-written file, and a killed job leaves either the old file or the
new one, never a truncated one (so resumable jobs can trust what exists). A folder of several
files (a rig) is built the same way: in a temporary sibling folder, swapped in as a whole.

Temporary names carry the writer's process id (``.<stem>.tmp-<pid>-<random><ext>``), so a later
run can tell the leftovers of a killed job from a live writer's files and remove them
(:func:`clean_stale_temps`). Files get the mode the user's umask gives new files, as ``open``
would (``mkstemp`` alone makes them 0600). Failures of the file system (a full disk, a folder
that cannot be written) are ``SatSplatError`` naming the path.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Iterator

from ..errors import SatSplatError

_TEMP = re.compile(r"^\..+\.tmp-(\d+)-[^.]+")  # .<stem>.tmp-<pid>-<random>[<ext>]
_LEGACY_TEMP = re.compile(r"^\..+\.[a-z0-9_]{8}\.tmp(\.[A-Za-z0-9]+)?$")  # mkstemp names of earlier versions


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def os_error(e: OSError, path, doing: str = "cannot write") -> SatSplatError:
    """An ``OSError`` as the project's error, naming the path (``e.filename`` when it has one)."""
    where = e.filename if getattr(e, "filename", None) else path
    return SatSplatError(f"{doing}: {e.strerror or e}", where)


def make_parent(path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise os_error(e, path.parent, "cannot create folder") from None
    if not path.parent.is_dir():
        raise SatSplatError("exists and is not a folder", path.parent)


def _temp_name(path: Path) -> str:
    return f".{path.stem}.tmp-{os.getpid()}-"


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; on success it is renamed onto ``path``.

    The temporary name keeps the target's extension (or ``suffix``) so writers that pick a
    format from the extension (OpenCV, PLY) still work.
    """
    path = Path(path)
    if path.is_dir():
        raise SatSplatError("is a folder; expected a file path here", path)
    make_parent(path)
    ext = path.suffix if suffix is None else suffix
    try:
        fd, tmp = tempfile.mkstemp(prefix=_temp_name(path), suffix=ext, dir=path.parent)
        os.close(fd)
        os.chmod(tmp, 0o666 & ~_umask())
    except OSError as e:
        raise os_error(e, path) from None
    tmp = Path(tmp)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(e, OSError):
            raise os_error(e, path) from None
        raise


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary sibling folder; on success it replaces the folder ``path`` as a whole.

    An existing ``path`` is moved aside first and removed after the swap, so a killed job leaves
    the old folder or the new one (and, at worst, a ``.<name>.tmp-<pid>-*`` leftover that the next
    run's :func:`clean_stale_temps` of the parent removes).
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise SatSplatError("exists and is not a folder", path)
    make_parent(path)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=_temp_name(path), dir=path.parent))
        os.chmod(tmp, 0o777 & ~_umask())
    except OSError as e:
        raise os_error(e, path) from None
    try:
        yield tmp
        old = None
        if path.exists():
            old = Path(tempfile.mkdtemp(prefix=_temp_name(path), suffix=".old", dir=path.parent))
            os.rmdir(old)
            os.replace(path, old)
        os.replace(tmp, path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException as e:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(e, OSError):
            raise os_error(e, path) from None
        raise


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # exists, owned by someone else
    return True


def is_stale_temp(name: str) -> bool:
    """A temporary name of :func:`atomic_path`/:func:`atomic_dir` whose writer is gone."""
    m = _TEMP.match(name)
    if m:
        return not _alive(int(m.group(1)))
    return bool(_LEGACY_TEMP.match(name))


def clean_stale_temps(folder: str | os.PathLike, depth: int = 1) -> int:
    """Remove the leftovers of killed writers in ``folder`` (and its subfolders, ``depth`` deep)."""
    folder = Path(folder)
    removed = 0
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return 0
    for e in entries:
        if is_stale_temp(e.name):
            with contextlib.suppress(OSError):
                if e.is_dir(follow_symlinks=False):
                    shutil.rmtree(e.path)
                else:
                    os.unlink(e.path)
                removed += 1
        elif depth > 0 and e.is_dir(follow_symlinks=False):
            removed += clean_stale_temps(e.path, depth - 1)
    return removed


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    return Path(path)


def write_text(path: str | os.PathLike, text: str) -> Path:
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: str | os.PathLike, obj, indent: int | None = 2) -> Path:
    return write_text(path, json.dumps(obj, indent=indent) + "\n")


def read_json(path: str | os.PathLike):
    """Parse a JSON file; an unreadable or malformed file is a ``SatSplatError`` naming it."""
    try:
        return json.loads(Path(path).read_text())
    except OSError as e:
        raise SatSplatError(f"cannot read: {e.strerror}", path) from None
    except ValueError as e:
        raise SatSplatError(f"not valid JSON: {e}", path) from None
