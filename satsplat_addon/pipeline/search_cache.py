"""Resumable threshold searches: a rig's search result, kept beside the run, is not redone.

In the full setting one rig's searches take minutes (about 1,000 combinations over the
validation frames), so an experiment killed while tuning would start its tuning over. Each
search's result is written atomically to ``<run>/search/<rig>__<label>.json`` with the
fingerprint of everything it was computed from -- the real frames' and the renders' detections,
the ground truth, the split, the grid and base parameters, the kind of search, the render
folder's manifest (the depth the registration reads) and the source of the ensemble and the
evaluator -- and is reused only when that fingerprint matches.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

from ..ensemble.search import SearchResult, Split
from ..errors import SatSplatError
from ..io.atomic import read_json, write_json
from ..io.cache import MANIFEST_NAME, canonical, file_digest, fingerprint
from .params_io import params_from_json, params_to_json

SEARCH_DIR = "search"
#: The packages whose code decides a search's result.
_CODE = ("ensemble", "evaluate", "boxes.py", "detections.py")


@lru_cache(maxsize=1)
def code_digest() -> str:
    """SHA-256 over the source files of the ensemble and the evaluator (a change there is a new search)."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for name in _CODE:
        path = root / name
        for f in sorted(path.rglob("*.py")) if path.is_dir() else [path]:
            h.update(f.relative_to(root).as_posix().encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def _dets(dets) -> list:
    return [[d.boxes, d.classes, d.scores] for d in dets]


def search_data(real, renders, gts) -> dict:
    """A rig's search data (the real frames' and the renders' detections, the ground truth) in the
    fingerprint's canonical form (arrays as their digests): hashed once per rig for all its searches."""
    return canonical({"real": _dets(real), "renders": [_dets(r) for r in renders],
                       "gts": [[g.boxes, g.classes] for g in gts]})


def search_fingerprint(data: dict, split: Split, grid: dict | None, base, method: str, search: str,
                       renders_dir: Path | None = None) -> str:
    """The fingerprint of one search's inputs: ``data`` (:func:`search_data`) and the rest
    (``renders_dir``: the rig's render folder, whose manifest stands for the depth maps when the
    registration reads them)."""
    manifest = None
    if renders_dir is not None and (renders_dir / MANIFEST_NAME).exists():
        manifest = file_digest(renders_dir / MANIFEST_NAME)
    return fingerprint({
        **data, "split": [list(split.val), list(split.test)],
        "grid": {k: list(v) for k, v in (grid or {}).items()}, "base": None if base is None else repr(base),
        "method": method, "search": search, "renders_manifest": manifest, "code": code_digest()})


def result_from_json(data: dict) -> SearchResult:
    """A :class:`SearchResult` back from :meth:`SearchResult.to_json`."""
    try:
        return SearchResult(data["method"], params_from_json(data["method"], data["params"]), dict(data["best"]),
                            float(data["val_score"]), float(data["test_score"]), float(data["baseline_val"]),
                            float(data["baseline_test"]), list(data["table"]),
                            Split(tuple(data["split"]["val"]), tuple(data["split"]["test"])))
    except (KeyError, TypeError, ValueError) as e:
        raise SatSplatError(f"not a search result ({type(e).__name__}: {e})") from None


def load_search(path: Path, fp: str) -> SearchResult | None:
    """The stored result when ``path`` holds one made from the same inputs, else None (a missing,
    unreadable or stale file is searched again)."""
    if not path.exists():
        return None
    try:
        data = read_json(path)
        if data.get("fingerprint") != fp:
            return None
        return result_from_json(data["result"])
    except (SatSplatError, AttributeError, KeyError):
        return None


def store_search(path: Path, fp: str, result: SearchResult) -> None:
    """Write ``result`` (its parameters as strict JSON) with its fingerprint, atomically."""
    write_json(path, {"fingerprint": fp, "result": {**result.to_json(), "params": params_to_json(result.params)}})


def cached_search(path: Path | None, fp: str, run) -> tuple[SearchResult, bool]:
    """(the search's result, whether it came from ``path``); ``run()`` searches when it must
    (``path`` None: always, nothing stored)."""
    if path is not None:
        hit = load_search(path, fp)
        if hit is not None:
            return hit, True
    result = run()
    if path is not None:
        store_search(path, fp, result)
    return result, False
