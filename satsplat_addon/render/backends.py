"""Which rasterizer renders: ``torch`` (any device, the reference and the CUDA path) or ``numba``
(the compiled CPU rasterizer, :mod:`.numba_kernels`), or ``auto`` (numba on the CPU when it loads,
else torch).

numba is an optional dependency: when ``numba`` is asked for but cannot load (not installed, a
CPU or platform its wheel does not support) or cannot serve the device (it renders on the CPU
only), rendering falls back to torch and says so once with a :class:`BackendFallback` warning.
An unknown backend name is a user error (:class:`SatSplatError`).
"""

from __future__ import annotations

import importlib
import warnings

from ..errors import SatSplatError

BACKENDS = ("auto", "torch", "numba")
_numba_error: str | None = None
_numba_checked = False


class BackendFallback(UserWarning):
    """The requested compiled backend could not render; torch did."""


def numba_unavailable() -> str | None:
    """Why the numba backend cannot load (None when it can). Checked once per process."""
    global _numba_checked, _numba_error
    if not _numba_checked:
        _numba_checked = True
        try:
            importlib.import_module(".numba_kernels", __package__)  # imports numba; compiles nothing yet
        except Exception as exc:  # ImportError, or llvmlite failing on this CPU/platform
            _numba_error = f"{type(exc).__name__}: {exc}"
    return _numba_error


def numba_installed() -> bool:
    """Whether numba can be found on sys.path (a look-up, no import: cheap enough for a UI poll;
    :func:`numba_unavailable` says whether it also loads)."""
    import importlib.util

    try:
        return importlib.util.find_spec("numba") is not None
    except (ImportError, ValueError):
        return False


def check_backend(name: str) -> str:
    if name not in BACKENDS:
        raise SatSplatError(f"unknown render backend {name!r}; choose one of {', '.join(BACKENDS)}")
    return name


def resolve_backend(name: str, device) -> str:
    """The backend that will render on ``device`` ('torch' or 'numba') for the requested ``name``."""
    check_backend(name)
    on_cpu = getattr(device, "type", str(device)) == "cpu"
    if name == "torch":
        return "torch"
    if name == "auto":
        return "numba" if on_cpu and numba_unavailable() is None else "torch"
    if not on_cpu:
        warnings.warn(f"the numba backend renders on the CPU only; falling back to torch on {device}",
                      BackendFallback, stacklevel=3)
        return "torch"
    reason = numba_unavailable()
    if reason is not None:
        warnings.warn(f"the numba backend cannot load ({reason}); install numba (pip install numba, or the "
                      "satsplat[fast] extra) -- falling back to the torch renderer", BackendFallback, stacklevel=3)
        return "torch"
    return "numba"
