"""The ``satsplat`` command line.

Each sub-command lives in its own module under this package with ``register(subparsers)``,
which adds a parser whose ``func(args) -> int`` does the work by calling core functions.
Project errors (``SatSplatError``) are printed as ``satsplat: error: ...`` without a
traceback, exit code 2; ``SATSPLAT_DEBUG=1`` shows the traceback. The core installs without
Blender (``pip install satsplat``); a command that needs Blender's ``bpy`` module (synthetic
scenes and datasets) says how to get it in the same one-line form.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from ..errors import SatSplatError

# Sub-command modules, in the order of the pipeline.
COMMANDS: tuple[str, ...] = (
    "synth",
    "sfm",
    "train",
    "rig",
    "render",
    "detect",
    "evaluate",
    "train-detector",
    "run",
    "partmap",
    "experiment",
    "demo",
)

BPY_MISSING = ("`satsplat {command}` needs Blender's Python module bpy (5.0.1, Python 3.11), which is not installed: "
               "pip install 'satsplat[blender]' (make demo and make test set it up in .venv)")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="satsplat",
        description="SatSplatYOLO: 3DGS novel views + YOLO ensembling for satellite-component detection.",
    )
    parser.add_argument("--version", action="version", version=f"satsplat {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f".{name.replace('-', '_')}", __name__).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    # Before torch starts OpenMP: busy-waiting worker threads make 2-thread runs on a loaded
    # 2-core machine 5-20x slower (measured, bench/render_bench.py). A user's own setting wins.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ModuleNotFoundError as e:
        if e.name != "bpy" or os.environ.get("SATSPLAT_DEBUG"):
            raise
        print(f"satsplat: error: {BPY_MISSING.format(command=args.command)}", file=sys.stderr)
        return 2
    except SatSplatError as e:
        if os.environ.get("SATSPLAT_DEBUG"):
            raise
        print(f"satsplat: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("satsplat: interrupted (finished outputs are kept; run again to resume)", file=sys.stderr)
        return 130


if __name__ == "__main__":  # python -m satsplat_addon.cli
    sys.exit(main())
