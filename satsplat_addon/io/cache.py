"""Resume support: an output that exists and matches its inputs is not redone.

Each stage keeps a small JSON manifest in its output folder mapping an output's name to the
fingerprint of everything that made it (input file digests, parameters, code version). A job
asks ``manifest.is_fresh(name, fp)`` before the work and calls ``manifest.record(name, fp)``
after writing the output atomically.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from ..errors import SatSplatError
from .atomic import clean_stale_temps, os_error, write_json

MANIFEST_NAME = ".satsplat-manifest.json"


def _canonical(obj):
    if isinstance(obj, dict):
        return {str(k): _canonical(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return {"__ndarray__": hashlib.sha256(np.ascontiguousarray(obj).tobytes()).hexdigest(),
                "shape": list(obj.shape), "dtype": str(obj.dtype)}
    if isinstance(obj, (np.floating, float)):
        return float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def canonical(obj):
    """Plain data as :func:`fingerprint` hashes it (arrays replaced by their digests): a part
    shared by many fingerprints can be converted once and passed in this form."""
    return _canonical(obj)


def fingerprint(*parts) -> str:
    """A stable SHA-256 of plain data (dicts, lists, numbers, strings, numpy arrays)."""
    blob = json.dumps(_canonical(list(parts)), sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


def file_digest(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            while block := f.read(chunk):
                h.update(block)
    except OSError as e:
        raise SatSplatError(f"cannot read file: {e.strerror}", path) from None
    return h.hexdigest()


def looks_whole(path: str | os.PathLike) -> bool:
    """A cheap decode: an image opens, a JSON file parses, a text file is UTF-8 (and nothing is empty)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError:
        return False
    if not data:
        return path.suffix.lower() == ".txt"  # an image without detections has an empty YOLO file
    ext = path.suffix.lower()
    try:
        if ext in (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp"):
            import cv2

            return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) is not None
        if ext == ".json":
            json.loads(data)
            return True
        data.decode("utf-8")
        return True
    except Exception:  # any decoder failure means "damaged"
        return False


class Manifest:
    """Name -> (fingerprint, SHA-256 of the output) records for the outputs of one folder.

    An output counts as fresh only when its fingerprint matches and its bytes are still the ones
    that were written (a file truncated, zeroed or replaced later is redone). Records of earlier
    versions (a fingerprint alone) are checked with a cheap decode instead and upgraded. Opening
    a manifest removes the temporary files that killed writers left in its folder.
    """

    def __init__(self, folder: str | os.PathLike, name: str = MANIFEST_NAME):
        self.folder = Path(folder)
        self.path = self.folder / name
        self._records: dict[str, dict | str] = {}
        if self.folder.is_dir():
            clean_stale_temps(self.folder, depth=1)
        if self.path.exists():
            try:
                records = json.loads(self.path.read_text())
                self._records = {str(k): v for k, v in dict(records).items() if isinstance(v, (str, dict))}
            except (ValueError, TypeError, OSError):
                self._records = {}  # a damaged manifest only costs a redo

    def is_fresh(self, name: str, fp: str) -> bool:
        """True when output ``name`` exists, was made from fingerprint ``fp`` and is undamaged."""
        rec = self._records.get(name)
        path = self.folder / name
        if rec is None or not path.is_file():
            return False
        if isinstance(rec, str):  # an earlier version's record: no digest to compare
            if rec != fp or not looks_whole(path):
                return False
            self._records[name] = {"fp": fp, "sha256": file_digest(path)}
            return True
        if rec.get("fp") != fp:
            return False
        try:
            return file_digest(path) == rec.get("sha256")
        except SatSplatError:
            return False

    def record(self, name: str, fp: str, save: bool = True) -> None:
        self._records[name] = {"fp": fp, "sha256": file_digest(self.folder / name)}
        if save:
            self.save()

    def __contains__(self, name: str) -> bool:
        return name in self._records

    def names(self) -> list[str]:
        return sorted(self._records)

    def forget(self, names, remove_files: bool = True) -> list[str]:
        """Drop the records of ``names`` (and their files): the outputs of inputs that are gone."""
        gone = []
        for n in names:
            if self._records.pop(n, None) is not None:
                gone.append(n)
            if remove_files:
                try:
                    (self.folder / n).unlink()
                except FileNotFoundError:
                    pass
                except OSError as e:
                    raise os_error(e, self.folder / n, "cannot remove a stale output") from None
        if gone:
            self.save()
        return gone

    def save(self) -> None:
        write_json(self.path, self._records, indent=None)
