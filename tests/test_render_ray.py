"""Batch rendering on a local 2-worker Ray instance gives the in-process run's files byte for
byte, resumes like it, survives a worker that dies, and falls back to in process with a message
when Ray cannot serve. Needs the optional ``satsplat[cluster]`` extra (Ray)."""

import os
from pathlib import Path

import pytest
from conftest import orbit_cameras

ray = pytest.importorskip("ray")

from satsplat_addon.cli import main  # noqa: E402
from satsplat_addon.gaussians import write_ply  # noqa: E402
from satsplat_addon.gaussians.synthetic import satellite_model  # noqa: E402
from satsplat_addon.poses import write_transforms_json  # noqa: E402
from satsplat_addon.render import render_rig  # noqa: E402
from satsplat_addon.render.executors import InProcess, RayExecutor, make_executor  # noqa: E402

pytestmark = pytest.mark.slow


def test_unreachable_cluster_falls_back_to_in_process(capsys):
    if ray.is_initialized():
        pytest.skip("needs a process without a Ray instance (this test runs before the module's instance starts)")
    ex = make_executor("ray", address="127.0.0.1:1")
    assert isinstance(ex, InProcess) and not ray.is_initialized()
    err = capsys.readouterr().err
    assert "the Ray cluster at 127.0.0.1:1 does not answer" in err and "rendering in process instead" in err
    assert list(ex.map(lambda shared, item: shared + item, 1, [1, 2])) == [2, 3]


@pytest.fixture(scope="module")
def executor():
    """One local Ray instance with 2 worker CPUs for the module (started by make_executor)."""
    if ray.is_initialized():
        pytest.skip("a Ray instance is already running in this process")
    saved = os.environ.get("PYTHONPATH")
    # the workers import this module's task functions (the package itself is put on their path)
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(Path(__file__).parent), saved) if p)
    try:
        ex = make_executor("ray", workers=2)
    finally:
        if saved is None:
            del os.environ["PYTHONPATH"]
        else:
            os.environ["PYTHONPATH"] = saved
    assert isinstance(ex, RayExecutor) and ray.cluster_resources()["CPU"] == 2
    yield ex
    ex.close()
    assert not ray.is_initialized()


@pytest.fixture(scope="module")
def model():
    return satellite_model(3000, seed=4)


def _cams(n=10):
    return orbit_cameras(n, radius=9.0, width=48, height=40, f=45.0)


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_ray_run_is_the_in_process_run_byte_for_byte(tmp_path, model, executor):
    cams = _cams()
    local = render_rig(model, cams, tmp_path / "local")
    remote = render_rig(model, cams, tmp_path / "ray", executor=executor, block=3)
    assert [p.name for p in remote.rendered] == [p.name for p in local.rendered] and len(local.rendered) == 10
    files = _files(tmp_path / "ray")
    assert files == _files(tmp_path / "local") and ".satsplat-manifest.json" in files and len(files) == 11
    # a rerun redoes nothing; a missing image is redone, and only it
    assert render_rig(model, cams, tmp_path / "ray", executor=executor, block=3).rendered == []
    (tmp_path / "ray" / "frame_00004.png").unlink()
    redo = render_rig(model, cams, tmp_path / "ray", executor=executor, block=3)
    assert [p.name for p in redo.rendered] == ["frame_00004.png"] and _files(tmp_path / "ray") == files


def _dies_once(marker_dir, item):
    """Kills its worker the first time it sees an item (Ray retries the task on a new worker)."""
    marker = Path(marker_dir) / f"seen_{item}"
    if not marker.exists():
        marker.write_text("")
        os._exit(1)
    return item * 10


def test_a_worker_that_dies_is_retried(tmp_path, executor):
    assert list(executor.map(_dies_once, str(tmp_path), [1, 2, 3])) == [10, 20, 30]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["seen_1", "seen_2", "seen_3"]


def _fails_on_workers(driver_pid, item):
    if os.getpid() != driver_pid:
        raise RuntimeError("this worker cannot render")
    return item + 1


def test_a_task_that_keeps_failing_is_done_in_process(executor, capsys):
    assert list(executor.map(_fails_on_workers, os.getpid(), [1, 2])) == [2, 3]
    err = capsys.readouterr().err
    assert err.count("a Ray task failed") == 2 and "redoing it in process" in err


def test_satsplat_render_executor_ray_writes_the_same_files(tmp_path, model, executor, capsys):
    ply = write_ply(tmp_path / "m.ply", model)
    write_transforms_json(tmp_path / "rig" / "transforms.json", _cams(6))
    base = ["render", "--model", str(ply), "--rig", str(tmp_path / "rig"), "--background", "0,0,0.3"]
    assert main(base + ["--out", str(tmp_path / "local")]) == 0
    assert main(base + ["--out", str(tmp_path / "ray"), "--executor", "ray"]) == 0
    assert "ray executor" in capsys.readouterr().out
    assert _files(tmp_path / "ray") == _files(tmp_path / "local")
    assert ray.is_initialized()  # the CLI joined the running instance and left it running


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_experiment_on_ray_is_the_in_process_experiment_byte_for_byte(tmp_path, executor, capsys):
    """The CI-sized experiment (12 frames x 4 renders x 4 rig methods of the unknown satellite),
    in process and on the 2-worker instance: every file the same, results.json but for its timings."""
    import json

    runs = {}
    for name, extra in (("local", []), ("ray", ["--executor", "ray"])):
        out = tmp_path / name
        assert main(["experiment", "--setting", "quick", "--out", str(out), "--scenes", str(tmp_path / "scenes")]
                    + extra) == 0
        runs[name] = _tree(out)
    local, remote = runs["local"], runs["ray"]
    assert set(local) == set(remote) and sum(k.endswith(".png") and "/renders/" in k for k in local) == 4 * 48
    results = "unknown/results.json"
    assert [k for k in local if local[k] != remote[k]] == [results]
    strip = [json.loads(r[results]) for r in (local, remote)]
    for r in strip:
        r.pop("timings_s")
    assert strip[0] == strip[1]


def test_detection_on_ray_is_the_in_process_detection_byte_for_byte(tmp_path, model, executor):
    from _tiny_scene import TINY_DETECTOR

    from satsplat_addon.detect import Detector
    from satsplat_addon.detect.folder import detect_files

    render_rig(model, _cams(7), tmp_path / "renders")
    images = sorted((tmp_path / "renders").glob("*.png"))
    det = Detector(TINY_DETECTOR, conf=0.01)
    local = detect_files(det, images, tmp_path / "local", batch=3)
    remote = detect_files(det, images, tmp_path / "ray", batch=3, executor=executor)
    assert (local.detected, remote.detected) == (7, 7)
    assert _tree(tmp_path / "ray") == _tree(tmp_path / "local") and len(_tree(tmp_path / "local")) == 22
    assert detect_files(det, images, tmp_path / "ray", batch=3, executor=executor).detected == 0
