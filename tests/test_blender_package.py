"""Packaging: the manifest passes Blender's validator, its wheels match the pins and the
platform, and Blender's own blender_ext.py builds a zip without tests, tools or caches."""

import sys
import tomllib
import zipfile

import pytest

from _extension import build_zip, run_blender_ext
from conftest import REPO

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.bpy

sys.path.insert(0, str(REPO / "tools"))
import fetch_wheels  # noqa: E402

MANIFEST = tomllib.loads((REPO / "blender_manifest.toml").read_text())


def test_manifest_passes_blenders_validator():
    r = run_blender_ext("validate", REPO)
    assert r.returncode == 0, r.stdout + r.stderr


def test_every_manifest_wheel_matches_the_pins_and_linux_x64_python_311():
    pins = fetch_wheels.pins()
    wheels = [w.split("/")[-1] for w in MANIFEST["wheels"]]
    assert {fetch_wheels.wheel_name_version(w)[0] for w in wheels} == {
        "onnxruntime", "opencv_python_headless", "flatbuffers", "packaging", "protobuf", "numba", "llvmlite"}
    for w in wheels:
        name, version = fetch_wheels.wheel_name_version(w)
        assert pins[name] == version, (w, pins.get(name))
        python, abi, platform = w[:-4].split("-")[-3:]
        assert platform == "any" or all("x86_64" in p and ("manylinux" in p) for p in platform.split(".")), w
        assert abi in ("cp311", "abi3", "none"), w
        assert python in ("cp311", "py3", "py2.py3") or (python.startswith("cp3") and abi == "abi3"
                                                          and int(python[3:]) <= 11), w
    assert not any(n in ("numpy", "torch") for n in (fetch_wheels.wheel_name_version(w)[0] for w in wheels))
    assert MANIFEST["platforms"] == ["linux-x64"]
    assert fetch_wheels.problems() == []


def test_a_mismatched_pin_is_reported(tmp_path):
    (tmp_path / "constraints").mkdir()
    (tmp_path / "blender_manifest.toml").write_text((REPO / "blender_manifest.toml").read_text())
    core = (REPO / "constraints" / "core.txt").read_text()
    (tmp_path / "constraints" / "core.txt").write_text(core.replace("protobuf==7.37.0", "protobuf==7.0.0"))
    assert fetch_wheels.problems(tmp_path) == [
        "protobuf-7.37.0-cp310-abi3-manylinux2014_x86_64.whl: constraints/core.txt pins protobuf to 7.0.0"]


def test_build_with_blenders_tool_excludes_tests_tools_and_caches(tmp_path):
    zip_path, dropped = build_zip(tmp_path, with_wheels=False)
    names = zipfile.ZipFile(zip_path).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert "satsplat_addon/blender/ops_render.py" in names and "satsplat_addon/pipeline/stepwise.py" in names
    bad = [n for n in names if n.startswith(("tests/", "bench/", "tools/", "headless/", "constraints/", "docs/",
                                             "results/", "assets/default_scene/"))
           or "__pycache__" in n or n.endswith((".pyc", "Makefile", "pyproject.toml"))]
    assert not bad, bad
    # what the add-on needs at run time: the shipped detector (the preferences' default) and its card
    assert {"assets/detector/satsplat_yolo11n.onnx", "assets/detector/MODEL_CARD.md", "LICENSE"} <= set(names)
    assert zip_path.stat().st_size < 15e6  # the detector and the code; the wheels come on top


def test_manifest_declares_the_network_and_files_it_uses():
    """Install torch runs pip (a download); every operator reads or writes files."""
    assert set(MANIFEST["permissions"]) == {"files", "network"}


def test_build_with_the_fetched_wheels_ships_them(tmp_path):
    missing = [w for w in MANIFEST["wheels"] if not (REPO / w).exists()]
    if missing:
        pytest.skip(f"wheels/ lacks {len(missing)} wheels: run `python tools/fetch_wheels.py` first")
    zip_path, dropped = build_zip(tmp_path, with_wheels=True)
    assert dropped == []
    names = zipfile.ZipFile(zip_path).namelist()
    assert sorted(n for n in names if n.startswith("wheels/")) == sorted(w.removeprefix("./") for w in MANIFEST["wheels"])
