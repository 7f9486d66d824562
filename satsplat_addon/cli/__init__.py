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


class Parser(argparse.ArgumentParser):
    """argparse with the project's error format: one line, exit 2 (``--help`` shows the usage)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = Parser(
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
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # a usage error (one line, exit 2) or --help/--version (exit 0)
        return e.code if isinstance(e.code, int) else 2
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
        print(f"satsplat: error: {_one_line(str(e))}", file=sys.stderr)
        return 2
    except OSError as e:  # the file system refused (a full disk, a vanished folder): no traceback either
        if os.environ.get("SATSPLAT_DEBUG"):
            raise
        where = f"{e.filename}: " if getattr(e, "filename", None) else ""
        print(f"satsplat: error: {where}{_one_line(e.strerror or str(e))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("satsplat: interrupted (finished outputs are kept; run again to resume)", file=sys.stderr)
        return 130


def _one_line(text: str) -> str:
    return " ".join(text.split())


if __name__ == "__main__":  # python -m satsplat_addon.cli
    sys.exit(main())
