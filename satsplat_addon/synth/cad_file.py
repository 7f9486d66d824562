"""A cheap check of a CAD model file before Blender opens it: Blender's importers fail on an empty
or damaged file with an error that names neither the file nor the problem.

``.glb``: the binary glTF header (magic ``glTF``, version 2, the declared length equal to the
file's size) and a JSON chunk that parses; ``.gltf``: JSON with an ``asset`` object; ``.blend``:
Blender's ``BLENDER`` header, or a gzip or zstd stream (compressed .blend files).
"""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path

from ..errors import SatSplatError

CAD_EXTENSIONS = (".glb", ".gltf", ".blend")


def check_cad_file(path: str | os.PathLike) -> Path:
    path = Path(path)
    if not path.is_file():
        raise SatSplatError("CAD model not found" if not path.exists() else "the CAD model is not a file", path)
    ext = path.suffix.lower()
    if ext not in CAD_EXTENSIONS:
        raise SatSplatError(f"unsupported CAD format {ext or '(no extension)'}; use {', '.join(CAD_EXTENSIONS)}",
                            path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise SatSplatError(f"cannot read the CAD model: {e.strerror}", path) from None
    if not data:
        raise SatSplatError("the CAD model is empty (0 bytes)", path)
    if ext == ".glb":
        _check_glb(path, data)
    elif ext == ".gltf":
        try:
            doc = json.loads(data)
        except ValueError as e:
            raise SatSplatError(f"not a glTF file (not valid JSON: {e})", path) from None
        if not isinstance(doc, dict) or not isinstance(doc.get("asset"), dict):
            raise SatSplatError("not a glTF file (no 'asset' object)", path)
    elif not (data.startswith(b"BLENDER") or data[:2] == b"\x1f\x8b" or data[:4] == b"\x28\xb5\x2f\xfd"):
        raise SatSplatError("not a .blend file (no BLENDER header)", path)
    return path


def _check_glb(path: Path, data: bytes) -> None:
    if len(data) < 20 or data[:4] != b"glTF":
        raise SatSplatError("not a binary glTF file (it does not start with 'glTF')", path)
    version, length = struct.unpack_from("<II", data, 4)
    if version != 2:
        raise SatSplatError(f"binary glTF version {version} is not supported (expected 2)", path)
    if length != len(data):
        raise SatSplatError(f"the binary glTF header declares {length} bytes, the file has {len(data)} "
                            "(truncated or damaged)", path)
    chunk_len, chunk_type = struct.unpack_from("<II", data, 12)
    if chunk_type != 0x4E4F534A or 20 + chunk_len > len(data):
        raise SatSplatError("the binary glTF file has no whole JSON chunk (damaged)", path)
    try:
        json.loads(data[20:20 + chunk_len])
    except ValueError as e:
        raise SatSplatError(f"the binary glTF file's JSON chunk does not parse: {e}", path) from None
