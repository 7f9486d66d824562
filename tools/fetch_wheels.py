"""Download the wheels the Blender extension ships (blender_manifest.toml's ``wheels``) into wheels/.

    python tools/fetch_wheels.py [--dest wheels] [--check]

Each wheel is fetched by name and the version pinned in constraints/core.txt, for Blender 5.0's
Python 3.11 on linux-x64 (``pip download --only-binary=:all: --no-deps --platform ...``), and
the downloaded files must be exactly the manifest's list: a pin that changed without the
manifest (or the reverse) fails here instead of at install time. ``--check`` only compares the
manifest with the pins (no download). Then build with
``blender --command extension build`` (or the bpy wheel's blender_ext.py).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLATFORMS = ("manylinux_2_28_x86_64", "manylinux_2_27_x86_64", "manylinux_2_17_x86_64", "manylinux2014_x86_64")
PYTHON = "3.11"
ABIS = ("cp311", "abi3", "none")


def manifest_wheels(root: Path = ROOT) -> list[str]:
    """File names of the manifest's wheels."""
    data = tomllib.loads((root / "blender_manifest.toml").read_text())
    return [Path(w).name for w in data.get("wheels", [])]


def pins(root: Path = ROOT) -> dict[str, str]:
    """Normalised project name -> pinned version, from constraints/core.txt."""
    out = {}
    for line in (root / "constraints" / "core.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if "==" in line:
            name, version = (s.strip() for s in line.split("==", 1))
            out[normalise(name)] = version
    return out


def normalise(name: str) -> str:
    return re.sub(r"[-_.]+", "_", name).lower()


def wheel_name_version(filename: str) -> tuple[str, str]:
    parts = filename[:-4].split("-")
    return normalise(parts[0]), parts[1]


def problems(root: Path = ROOT) -> list[str]:
    """Manifest wheels whose version differs from (or is missing in) the pins."""
    pinned = pins(root)
    out = []
    for w in manifest_wheels(root):
        name, version = wheel_name_version(w)
        if pinned.get(name) != version:
            out.append(f"{w}: constraints/core.txt pins {name} to {pinned.get(name)}")
    return out


def download(dest: Path, root: Path = ROOT) -> list[str]:
    reqs = [f"{name}=={version}" for name, version in (wheel_name_version(w) for w in manifest_wheels(root))]
    cmd = [sys.executable, "-m", "pip", "download", "--only-binary=:all:", "--no-deps", "--python-version", PYTHON,
           "--implementation", "cp", "-d", str(dest)]
    for p in PLATFORMS:
        cmd += ["--platform", p]
    for a in ABIS:
        cmd += ["--abi", a]
    subprocess.run(cmd + reqs, check=True)
    return sorted(p.name for p in dest.glob("*.whl"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dest", default=str(ROOT / "wheels"))
    ap.add_argument("--check", action="store_true", help="only check the manifest against the pins")
    args = ap.parse_args(argv)
    bad = problems()
    if bad:
        print("manifest and pins disagree:\n  " + "\n  ".join(bad), file=sys.stderr)
        return 1
    if args.check:
        print(f"{len(manifest_wheels())} manifest wheels match constraints/core.txt")
        return 0
    dest = Path(args.dest)
    dest.mkdir(parents=True, exist_ok=True)
    got = set(download(dest))
    want = set(manifest_wheels())
    if not want <= got:
        print(f"pip did not produce {sorted(want - got)} (it gave {sorted(got)})", file=sys.stderr)
        return 1
    print(f"{len(want)} wheels in {dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
