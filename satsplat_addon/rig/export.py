"""Writing a rig out so other tools can render it: COLMAP text + transforms.json + rig.json.

```
rig_dir/
  sparse/0/{cameras,images,points3D}.txt   the novel cameras (PINHOLE)
  transforms.json                          the same, OpenGL convention (file_path images/<name>)
  rig.json                                 method, radius, m, seed, attention point, parents
```
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SatSplatError
from ..io.atomic import atomic_dir, read_json, write_json
from ..io.outputs import check_output_dir
from ..poses import load_poses, write_colmap_text, write_transforms_json
from .rigs import Rig

RIG_JSON = "rig.json"


def write_rig(out_dir: str | Path, rig: Rig, real_cameras, extra: dict | None = None, also=None) -> Path:
    """Write the rig folder as a whole: built in a temporary sibling, then swapped in, so a failed
    or killed write leaves the old rig (never a mix of two). ``also(folder)`` adds files (a plot)
    to the new folder before the swap."""
    out = check_output_dir(out_dir, "rig folder", marker=RIG_JSON)
    with atomic_dir(out) as tmp:
        _write_rig_files(tmp, rig, real_cameras, extra)
        if also is not None:
            also(tmp)
    return out


def _write_rig_files(out: Path, rig: Rig, real_cameras, extra: dict | None) -> None:
    write_colmap_text(out / "sparse" / "0", rig.cameras)
    write_transforms_json(out / "transforms.json", rig.cameras)
    meta = {
        "method": rig.method,
        "radius": rig.radius,
        "m": rig.m,
        "seed": rig.seed,
        "attention_point": rig.attention_point.tolist(),
        "real_cameras": [c.name for c in real_cameras],
        "cameras": [{"name": c.name, "parent": int(p)} for c, p in zip(rig.cameras, rig.parents)],
    }
    if extra:
        meta.update(extra)
    write_json(out / RIG_JSON, meta)


def read_rig(rig_dir: str | Path) -> Rig:
    """Read back what ``write_rig`` wrote (poses from sparse/0, metadata from rig.json)."""
    rig_dir = Path(rig_dir)
    meta_path = rig_dir / RIG_JSON
    if not meta_path.exists():
        raise SatSplatError("not a rig folder (no rig.json)", rig_dir)
    meta = read_json(meta_path)
    poses = load_poses(rig_dir)
    by_name = {c.name: c for c in poses.cameras}
    try:
        cams = tuple(by_name[e["name"]] for e in meta["cameras"])
        parents = np.array([int(e["parent"]) for e in meta["cameras"]], dtype=np.int64)
        return Rig(cams, parents, np.asarray(meta["attention_point"], float), meta["method"],
                   float(meta["radius"]), int(meta["m"]), int(meta["seed"]))
    except (KeyError, TypeError, ValueError) as e:
        raise SatSplatError(f"rig.json does not match the rig's cameras: {e}", meta_path) from None
