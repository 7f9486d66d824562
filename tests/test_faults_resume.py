"""Kill and resume: a job killed with SIGKILL at several points, then run again, ends with outputs
byte-identical to an uninterrupted run, and leaves no temporary files behind.

Each killed run is a real ``python -m satsplat_addon`` process, killed when its output folder
reaches a given point (so the kill lands at a different place of the work each time); the rerun
and the uninterrupted reference run in this process. Renders and training use one thread, so
their bytes do not depend on how the work was split between the runs.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from satsplat_addon.cli import main

from _tiny_scene import TINY_DETECTOR, build_tiny_scene

REPO = Path(__file__).resolve().parents[1]


def spawn_and_kill(argv: list[str], ready, timeout: float = 180.0) -> int:
    """Run the CLI in a child process and SIGKILL it as soon as ``ready()``; returns its exit code."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
           "OMP_NUM_THREADS": "1"}
    p = subprocess.Popen([sys.executable, "-m", "satsplat_addon", *argv], env=env, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE)
    deadline = time.monotonic() + timeout
    try:
        while p.poll() is None and time.monotonic() < deadline:
            if ready():
                p.send_signal(signal.SIGKILL)
                break
            time.sleep(0.002)
        rc = p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    err = p.stderr.read().decode(errors="replace")
    p.stderr.close()
    assert rc == -signal.SIGKILL, f"the job was not killed (exit {rc}; make its work larger): {err[-500:]}"
    return rc


def snapshot(folder: Path, skip=()) -> dict[str, bytes]:
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        if p.is_file() and not any(rel == s or rel.startswith(s + "/") for s in skip):
            out[rel] = p.read_bytes()
    return out


def no_temps(folder: Path) -> list[str]:
    return [str(p.relative_to(folder)) for p in folder.rglob("*") if ".tmp" in p.name]


def count(folder: Path, pattern: str) -> int:
    return len(list(folder.glob(pattern))) if folder.exists() else 0


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return build_tiny_scene(tmp_path_factory.mktemp("resume") / "scene", n=6, width=64, height=48, gaussians=800)


@pytest.fixture(scope="module")
def rig(scene, tmp_path_factory):
    out = tmp_path_factory.mktemp("rig") / "rig"
    assert main(["rig", "--poses", str(scene), "--m", "6", "--out", str(out), "--no-plot"]) == 0
    return out


@pytest.fixture(scope="module")
def render_reference(scene, rig, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "renders"
    assert main(render_argv(scene, rig, out)) == 0
    return out


def render_argv(scene, rig, out):
    return ["render", "--model", str(scene / "gaussians.ply"), "--rig", str(rig), "--out", str(out), "--threads", "1"]


@pytest.mark.slow
@pytest.mark.parametrize("point", [1, 20])
def test_render_killed_then_resumed(scene, rig, render_reference, tmp_path, point):
    out = tmp_path / "renders"
    spawn_and_kill(render_argv(scene, rig, out), lambda: count(out, "*.png") >= point)
    assert main(render_argv(scene, rig, out)) == 0
    assert not no_temps(out)
    assert snapshot(out) == snapshot(render_reference)


@pytest.mark.slow
def test_render_redoes_a_damaged_output(scene, rig, render_reference, tmp_path, capsys):
    """A finished render truncated or zeroed later used to stay "up to date" for ever."""
    import shutil

    out = tmp_path / "renders"
    shutil.copytree(render_reference, out)
    pngs = sorted(out.glob("*.png"))
    pngs[0].write_bytes(pngs[0].read_bytes()[:50])
    pngs[1].write_bytes(bytes(len(pngs[1].read_bytes())))
    (out / "..satsplat-manifest.abcd1234.tmp.json").write_text("{")  # a killed writer's leftover
    capsys.readouterr()
    assert main(render_argv(scene, rig, out)) == 0
    assert "rendered 2, up to date 34" in capsys.readouterr().out
    assert snapshot(out) == snapshot(render_reference)


def detect_argv(images, out):
    return ["detect", "--model", str(TINY_DETECTOR), "--images", str(images), "--out", str(out), "--batch", "1",
            "--threads", "1"]


@pytest.fixture(scope="module")
def detect_reference(render_reference, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "det"
    assert main(detect_argv(render_reference, out)) == 0
    return out


@pytest.mark.slow
@pytest.mark.parametrize("point", [10])
def test_detect_killed_then_resumed(render_reference, detect_reference, tmp_path, point):
    out = tmp_path / "det"
    spawn_and_kill(detect_argv(render_reference, out), lambda: count(out, "detections/*.json") >= point)
    assert main(detect_argv(render_reference, out)) == 0
    assert not no_temps(out)
    assert snapshot(out) == snapshot(detect_reference)


def test_detect_removes_the_outputs_of_removed_images(render_reference, detect_reference, tmp_path, capsys):
    import shutil

    images, out = tmp_path / "images", tmp_path / "det"
    shutil.copytree(render_reference, images)
    shutil.copytree(detect_reference, out)
    gone = sorted(images.glob("*.png"))[:2]
    for p in gone:
        p.unlink()
    capsys.readouterr()
    assert main(detect_argv(images, out)) == 0
    assert "removed the outputs of 2 images" in capsys.readouterr().out
    left = {p.stem for p in (out / "detections").glob("*.json")}
    assert left == {p.stem for p in images.glob("*.png")}
    assert not any((out / sub / f"{p.stem}{ext}").exists() for p in gone
                   for sub, ext in (("labels", ".txt"), ("drawn", ".png")))


def train_argv(scene, out, iterations=16):
    return ["train", "--scene", str(scene), "--out", str(out), "--quiet", "--threads", "1", "--iterations",
            str(iterations), "--checkpoint-every", "4", "--eval-every", "0", "--densify-from", "4",
            "--densify-every", "4", "--densify-until", "12"]


@pytest.fixture(scope="module")
def train_scene(tmp_path_factory):
    return build_tiny_scene(tmp_path_factory.mktemp("train") / "scene", n=6, width=48, height=36, gaussians=400)


@pytest.fixture(scope="module")
def train_reference(train_scene, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "m.ply"
    assert main(train_argv(train_scene, out)) == 0
    return out


def _checkpoint_step(ckpt: Path) -> int:
    if not ckpt.exists():
        return -1
    import torch

    try:
        return int(torch.load(ckpt, map_location="cpu", weights_only=False)["step"])
    except Exception:  # being replaced right now
        return -1


@pytest.mark.slow
@pytest.mark.parametrize("step", [4, 12])
def test_train_killed_then_rerun_resumes(train_scene, train_reference, tmp_path, capsys, step):
    """Rerun without --resume: it continues from the checkpoint (it used to restart from step 0)."""
    out = tmp_path / "m.ply"
    ckpt = tmp_path / "m.ckpt.pt"
    spawn_and_kill(train_argv(train_scene, out), lambda: _checkpoint_step(ckpt) >= step)
    capsys.readouterr()
    assert main(train_argv(train_scene, out)) == 0
    said = capsys.readouterr().out
    assert "resuming from step" in said
    assert out.read_bytes() == train_reference.read_bytes()
    assert not no_temps(tmp_path)


def test_train_restart_starts_over(train_scene, train_reference, tmp_path, capsys):
    out = tmp_path / "m.ply"
    assert main(train_argv(train_scene, out, iterations=4)) == 0
    capsys.readouterr()
    assert main(train_argv(train_scene, out) + ["--restart"]) == 0
    assert "resuming" not in capsys.readouterr().out
    assert out.read_bytes() == train_reference.read_bytes()


def run_argv(scene, out):
    return ["run", "--scene", str(scene), "--detector", str(TINY_DETECTOR), "--m", "4", "--frames", "4",
            "--methods", "real", "satsplat", "wbf", "--device", "cpu", "--report-frames", "1", "--out", str(out)]


def run_snapshot(out: Path) -> dict:
    snap = snapshot(out, skip=("report", "results.json"))
    results = json.loads((out / "results.json").read_text())
    results.pop("timings_s")
    snap["results.json"] = json.dumps(results, sort_keys=True).encode()
    return snap


@pytest.fixture(scope="module")
def run_reference(scene, tmp_path_factory):
    import torch

    out = tmp_path_factory.mktemp("ref") / "run"
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        assert main(run_argv(scene, out)) == 0
    finally:
        torch.set_num_threads(threads)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("point", ["renders", "render detections"])
def test_run_killed_then_resumed(scene, run_reference, tmp_path, point):
    import torch

    out = tmp_path / "run"
    ready = {"renders": lambda: count(out, "rigs/*/renders/*.png") >= 5,
             "render detections": lambda: count(out, "rigs/*/detections/detections/*.json") >= 1}[point]
    spawn_and_kill(run_argv(scene, out), ready)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        assert main(run_argv(scene, out)) == 0
    finally:
        torch.set_num_threads(threads)
    assert not no_temps(out)
    assert run_snapshot(out) == run_snapshot(run_reference)


@pytest.mark.slow
@pytest.mark.bpy
def test_synth_scene_killed_then_resumed(tmp_path):
    pytest.importorskip("bpy")
    argv = ["synth", "scene", "--frames", "4", "--width", "32", "--height", "24", "--samples", "1",
            "--points-per-frame", "50"]
    ref, out = tmp_path / "ref", tmp_path / "out"
    spawn_and_kill(argv + ["--out", str(out)], lambda: count(out, "images/*.png") >= 1, timeout=600)
    assert main(argv + ["--out", str(out)]) == 0
    assert main(argv + ["--out", str(ref)]) == 0
    assert not no_temps(out)
    skip = ("scene.json", ".synth", ".satsplat-manifest.json")  # render times, and digests of the records of them
    assert snapshot(out, skip) == snapshot(ref, skip)
