"""Where torch comes from when the host (Blender's own Python) has none; which device to use.

Blender ships no PyTorch. The add-on finds one in a ``site-packages`` folder the user points at
(any environment with a matching Python) or installs one with pip into a folder of its own.
Nothing here imports torch unless asked to (``resolve_device``), so the torch-free stages stay
torch-free.
"""

from __future__ import annotations

import importlib.util
import os
import site
import sys
from pathlib import Path

from .errors import SatSplatError

#: The torch the project is tested with (constraints/core.txt), installed by the add-on's button.
TORCH_REQUIREMENT = "torch==2.13.0"
CPU_INDEX_URL = "https://download.pytorch.org/whl/cpu"
DEVICES = ("auto", "cpu", "cuda")


def torch_origin() -> str | None:
    """Where ``import torch`` would load from (None: not importable from sys.path).

    A look-up only (no import), cheap enough for a UI poll; an import can still fail later
    (e.g. a torch built for another Python), which :func:`check_site_packages` screens for.
    """
    loaded = sys.modules.get("torch", False)
    if loaded is None:  # import blocked (sys.modules["torch"] = None)
        return None
    if loaded is not False:
        return getattr(loaded, "__file__", None) or "torch (loaded)"
    try:
        spec = importlib.util.find_spec("torch")
    except (ImportError, ValueError):
        return None
    return None if spec is None else (spec.origin or "torch")


def torch_available() -> bool:
    return torch_origin() is not None


def torch_missing_message() -> str:
    return "torch is not available: set its site-packages in the add-on preferences or install it"


def check_site_packages(path: str | os.PathLike) -> str | None:
    """What is wrong with ``path`` as a source of torch for this Python (None: nothing)."""
    p = Path(path)
    if not p.is_dir():
        return f"{p} is not a folder"
    torch_dir = p / "torch"
    if not (torch_dir / "__init__.py").exists():
        return f"{p} has no torch package (expected {torch_dir}/__init__.py)"
    tag = sys.implementation.cache_tag  # e.g. cpython-311
    built = sorted({f.name.split(".")[1] for f in torch_dir.glob("_C.*.so")} |
                   {f.name.split(".")[1] for f in torch_dir.glob("_C.*.pyd")})
    if built and not any(b.startswith(tag) for b in built):
        return f"the torch in {p} is built for {', '.join(built)}, but this Python is {tag}"
    return None


def add_site_packages(path: str | os.PathLike) -> bool:
    """Add ``path`` (and its .pth files) to sys.path, after the host's own folders; True if it was added."""
    p = str(Path(path).resolve())
    if p in sys.path or not Path(p).is_dir():
        return False
    site.addsitedir(p)
    importlib.invalidate_caches()
    return True


def remove_site_packages(path: str | os.PathLike) -> bool:
    """Take ``path`` off sys.path again (modules already imported from it stay loaded)."""
    p = str(Path(path).resolve())
    if p not in sys.path:
        return False
    while p in sys.path:
        sys.path.remove(p)
    importlib.invalidate_caches()
    return True


def pip_install_command(target: str | os.PathLike, requirement: str = TORCH_REQUIREMENT, cpu_only: bool = True,
                        python: str | None = None, extra: tuple[str, ...] = ()) -> list[str]:
    """``python -m pip install --target TARGET REQUIREMENT`` (with PyTorch's CPU index when ``cpu_only``)."""
    cmd = [python or sys.executable, "-m", "pip", "install", "--disable-pip-version-check", "--no-input",
           "--upgrade", "--target", str(target)]
    if cpu_only:
        cmd += ["--index-url", CPU_INDEX_URL]
    return cmd + list(extra) + [requirement]


def downloads(pip_args: tuple[str, ...] = ()) -> bool:
    """Whether a pip install with these extra arguments reaches the internet (``--no-index``: no)."""
    return "--no-index" not in pip_args


def offline_message(what: str) -> str:
    """Why a download was refused while Blender's online access is off, and how to allow it."""
    return (f"{what} needs the internet, and Blender's online access is off: allow it in Edit > Preferences > "
            "System > Network > Allow Online Access (or start Blender with --online-mode), then try again")


def resolve_device(name: str | None) -> str | None:
    """The project's one device resolver (CLI, operators, trainer).

    'auto' -> 'cuda' when torch sees a GPU, else None; 'cpu' (or None, '') -> None: the CPU, where
    the renderer keeps the tensors as read. 'cuda' / 'cuda:N' -> itself, or a SatSplatError when
    torch sees no CUDA GPU; any other name is a SatSplatError.
    """
    if name in (None, "", "cpu"):
        return None
    if name != "auto" and name != "cuda" and not str(name).startswith("cuda:"):
        raise SatSplatError(f"unknown device {name!r} (auto, cpu or cuda)")
    import torch

    if name == "auto":
        return "cuda" if torch.cuda.is_available() else None
    if not torch.cuda.is_available():
        raise SatSplatError(f"device {name!r} requested but torch sees no CUDA GPU (use cpu or auto)")
    return name


def torch_device(name: str | None):
    """:func:`resolve_device` as a ``torch.device`` (the CPU for None)."""
    import torch

    return torch.device(resolve_device(name) or "cpu")
