"""Mapping class names found in files and model metadata onto the project's ``CLASSES``.

Names are compared case-insensitively with spaces and hyphens read as underscores, plus a few
aliases: the Web Satellite Dataset's ``solar`` is our ``solar_panel``, and plurals are accepted.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from ..detections import CLASS_ID, CLASSES, Detections

_ALIASES = {
    "solar": "solar_panel", "solarpanel": "solar_panel", "solar_panels": "solar_panel", "panel": "solar_panel",
    "antennas": "antenna", "antennae": "antenna", "bodies": "body", "thrusters": "thruster",
}


def canonical_class_id(name: str) -> int | None:
    """The project class id of ``name`` (``"Solar"`` -> 2), or None when it is not one of ours."""
    key = str(name).strip().lower().replace(" ", "_").replace("-", "_")
    return CLASS_ID.get(_ALIASES.get(key, key))


def class_id_map(names: Mapping[int, str] | Sequence[str]) -> dict[int, int] | None:
    """Map a file's/model's own class ids to project ids, or None if any name is not a project class.

    None means "report the ids as they are": a model or label set with other classes stays usable.
    Two names mapping to the same project class also give None (the mapping would lose information).
    """
    items = names.items() if isinstance(names, Mapping) else enumerate(names)
    mapping: dict[int, int] = {}
    for own_id, name in items:
        pid = canonical_class_id(name)
        if pid is None:
            return None
        mapping[int(own_id)] = pid
    if len(set(mapping.values())) != len(mapping):
        return None
    return mapping


def class_counts(dets_list: Sequence[Detections], names: Sequence[str] = CLASSES) -> dict[str, int]:
    """How many boxes of each class ``dets_list`` holds, by name."""
    counts = np.zeros(len(names), dtype=np.int64)
    for d in dets_list:
        if len(d):
            counts += np.bincount(d.classes, minlength=len(names))[: len(names)]
    return {n: int(c) for n, c in zip(names, counts)}
