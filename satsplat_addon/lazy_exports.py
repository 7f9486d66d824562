"""Package names that load their module on first use (PEP 562), so importing a package does not
import what only some of its modules need (torch, for the renderer's and the model's torch parts)."""

from __future__ import annotations

import sys
from importlib import import_module


def lazy_exports(package: str, where: dict[str, str]):
    """``(__getattr__, __dir__)`` for ``package`` whose name ``n`` lives in submodule ``where[n]``."""

    def __getattr__(name: str):
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(import_module(f".{where[name]}", package), name)
        setattr(sys.modules[package], name, value)  # later look-ups are plain attributes
        return value

    def __dir__():
        return sorted(where)

    return __getattr__, __dir__
