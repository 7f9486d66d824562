"""Binary PLY files: the header and a memory map of the ``vertex`` element (numpy only, no torch).

The 3DGS reader (:mod:`satsplat_addon.gaussians.ply`) gives the columns their meaning; this
module only locates them, so a torch-free preview (:mod:`satsplat_addon.splat_points`) can read
the same files. Refused with a ``SatSplatError`` naming the file: not a PLY, ASCII PLY, an
unparsable header, list properties in (or before) the vertex element, no vertex element, a
truncated file.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SatSplatError

PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_MAX_HEADER = 1 << 20  # bytes; real headers are a few kB


@dataclass(frozen=True)
class PlyElement:
    name: str
    count: int
    properties: list  # [(name, numpy type code)] ; list properties are (name, None)


@dataclass(frozen=True)
class VertexData:
    """Where the vertex element's rows are: ``count`` rows of ``dtype`` from byte ``offset``."""

    path: Path
    count: int
    dtype: np.dtype
    offset: int
    after: int | None = 0  # bytes of the elements after the vertex rows (None: unknown, list properties)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.dtype.names)


def parse_header(path: Path) -> tuple[str, list[PlyElement], int]:
    """(format, elements, header length in bytes)."""
    try:
        with open(path, "rb") as f:
            head = f.read(_MAX_HEADER)
    except OSError as e:
        raise SatSplatError(f"cannot read PLY file: {e.strerror}", path) from None
    if not head.startswith(b"ply"):
        raise SatSplatError("not a PLY file (it does not start with 'ply')", path)
    end = re.search(rb"end_header\r?\n", head)
    if end is None:
        raise SatSplatError("PLY header has no 'end_header' line (not a PLY file, or truncated)", path)
    lines = head[: end.start()].decode("ascii", errors="replace").splitlines()
    fmt = None
    elements: list[PlyElement] = []
    for number, line in enumerate(lines[1:], start=2):
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format" and len(words) >= 2:
            fmt = words[1]
        elif words[0] == "element" and len(words) == 3 and words[2].isdigit():
            elements.append(PlyElement(words[1], int(words[2]), []))
        elif words[0] == "property" and elements:
            if len(words) == 5 and words[1] == "list":
                elements[-1].properties.append((words[4], None))
            elif len(words) == 3 and words[1] in PLY_TYPES:
                elements[-1].properties.append((words[2], PLY_TYPES[words[1]]))
            else:
                raise SatSplatError(f"PLY header line {number}: unsupported property declaration {line!r}", path)
        else:
            raise SatSplatError(f"PLY header line {number}: cannot parse {line!r}", path)
    if fmt is None:
        raise SatSplatError("PLY header has no 'format' line", path)
    if fmt == "ascii":
        raise SatSplatError("ASCII PLY is not supported; 3DGS models are binary "
                            "(re-export as binary_little_endian)", path)
    if fmt not in ("binary_little_endian", "binary_big_endian"):
        raise SatSplatError(f"unknown PLY format {fmt!r}", path)
    return fmt, elements, end.end()


def vertex_data(path: str | os.PathLike) -> VertexData:
    """Locate the vertex element of a binary PLY file (its rows are not read)."""
    path = Path(path)
    fmt, elements, header_len = parse_header(path)
    endian = "<" if fmt == "binary_little_endian" else ">"
    skip = 0
    for index, el in enumerate(elements):
        lists = [name for name, code in el.properties if code is None]
        if el.name == "vertex":
            if lists:
                raise SatSplatError(f"vertex element has list properties {lists}; a 3DGS model has scalars only", path)
            names = [name for name, _ in el.properties]
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise SatSplatError(f"vertex element declares properties twice: {dup}", path)
            dtype = np.dtype([(name, endian + code) for name, code in el.properties])
            later = elements[index + 1:]
            after = (None if any(code is None for e in later for _, code in e.properties)
                     else sum(e.count * sum(np.dtype(c).itemsize for _, c in e.properties) for e in later))
            return VertexData(path, el.count, dtype, header_len + skip, after)
        if lists:
            raise SatSplatError(f"element {el.name!r} with list properties comes before 'vertex'; "
                                "cannot locate the vertex data", path)
        skip += el.count * sum(np.dtype(code).itemsize for _, code in el.properties)
    raise SatSplatError("PLY file has no 'vertex' element", path)


def map_vertices(vd: VertexData, what: str = "vertices") -> np.memmap:
    """A read-only memory map of the vertex rows (a structured array); refuses a truncated file."""
    need = vd.offset + vd.count * vd.dtype.itemsize
    size = vd.path.stat().st_size
    if size < need:
        raise SatSplatError(f"truncated PLY: {vd.count} {what} need {need} bytes, the file has {size}", vd.path)
    if vd.after is not None and size != need + vd.after:
        extra = size - need - vd.after
        raise SatSplatError(f"the header declares {vd.count} {what} but the file holds {extra} more bytes "
                            f"({extra / vd.dtype.itemsize:g} more rows): a wrong vertex count or a damaged "
                            "file", vd.path)
    return np.memmap(vd.path, dtype=vd.dtype, mode="r", offset=vd.offset, shape=(vd.count,))
