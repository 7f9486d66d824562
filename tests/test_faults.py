"""The fault suite: every command, fed bad files and bad options, fails cleanly.

Clean means: exit code 2, exactly one line on stderr, no traceback, and nothing left behind (an
output that did not exist before still does not). The tables are generated where they can be:
every numeric option of every command (read from the parser) gets values outside its range,
NaN and infinities; every input file gets truncations at several offsets and NaN/inf in its
fields. Kill-and-resume tests (SIGKILL at several points, then a rerun) are in
``test_faults_resume.py``.
"""

from __future__ import annotations

import argparse
import errno
import json
import math
import os
import struct
from pathlib import Path

import numpy as np
import pytest

from satsplat_addon.cli import build_parser, main
from satsplat_addon.cli.options import SEED_MAX

from _tiny_scene import TINY_DETECTOR, build_tiny_scene


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """A tiny scene, its rig, renders and detections, and a plain file (shared, never modified)."""
    root = tmp_path_factory.mktemp("faults")
    scene = build_tiny_scene(root / "scene", n=6, width=48, height=36, gaussians=400)
    assert main(["rig", "--poses", str(scene), "--m", "1", "--out", str(root / "rig"), "--no-plot"]) == 0
    assert main(["render", "--model", str(scene / "gaussians.ply"), "--rig", str(root / "rig"),
                 "--out", str(root / "renders")]) == 0
    assert main(["detect", "--model", str(TINY_DETECTOR), "--images", str(scene / "images"),
                 "--out", str(root / "det"), "--no-draw"]) == 0
    (root / "a_file").write_text("a plain file\n")
    return {"root": root, "scene": scene, "ply": scene / "gaussians.ply", "rig": root / "rig",
            "renders": root / "renders", "det": root / "det", "file": root / "a_file"}


def base_argv(command: str, w: dict, out: Path) -> list[str]:
    """A valid command line for ``command`` writing to ``out`` (the bad option is added to it)."""
    s = w["scene"]
    return {
        "rig": ["rig", "--poses", str(s), "--out", str(out), "--no-plot"],
        "render": ["render", "--model", str(w["ply"]), "--rig", str(w["rig"]), "--out", str(out)],
        "detect": ["detect", "--model", str(TINY_DETECTOR), "--images", str(s / "images"), "--out", str(out)],
        "evaluate": ["evaluate", "--pred", str(w["det"]), "--gt", str(s / "annotations.json"), "--json", str(out)],
        "sfm": ["sfm", "--images", str(s / "images"), "--out", str(out)],
        "train": ["train", "--scene", str(s), "--out", str(out), "--iterations", "2", "--quiet"],
        "run": ["run", "--scene", str(s), "--detector", str(TINY_DETECTOR), "--m", "1", "--frames", "2",
                "--out", str(out)],
        "demo": ["demo", "--frames", "1", "--m", "1", "--out", str(out)],
        "experiment": ["experiment", "--scenes", str(out / "scenes"), "--detector", str(TINY_DETECTOR),
                       "--out", str(out)],
        "synth scene": ["synth", "scene", "--frames", "1", "--width", "16", "--height", "16", "--samples", "1",
                        "--out", str(out)],
        "synth dataset": ["synth", "dataset", "--designs", "1", "--views-per-design", "1", "--width", "16",
                          "--height", "16", "--samples", "1", "--out", str(out)],
        "train-detector": ["train-detector", "--data", str(out / "data.yaml"), "--epochs", "1", "--out", str(out)],
        "partmap": ["partmap", "--scene", str(s), "--detections", str(w["det"]), "--out", str(out)],
    }[command]


def assert_clean_failure(capsys, argv, out: Path | None = None, match: str | None = None) -> str:
    existed = out is not None and out.exists()
    rc = main(argv)  # an uncaught exception (a traceback) fails the test here
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.splitlines() if ln.strip()]
    assert rc == 2, f"exit {rc} for {argv}: {cap.err or cap.out[-300:]}"
    assert len(lines) == 1, f"{len(lines)} lines on stderr: {cap.err}"
    assert "Traceback" not in cap.err and lines[0].startswith("satsplat")
    if out is not None and not existed:
        assert not out.exists(), f"{out} was left behind"
    if match is not None:
        assert match in lines[0], lines[0]
    return lines[0]


# ------------------------------------------------------------------------------- numeric options
def _subcommands(parser, prefix=()):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _subcommands(sub, prefix + (name,))
    if prefix:
        yield " ".join(prefix), parser


def _bad_values(kind, lo, hi, open_lo, open_hi) -> list[str]:
    if kind == "number":
        bad = ["nan", "inf", "-inf", "abc"]
        if lo is not None:
            bad.append(repr(lo) if open_lo else repr(lo - max(1.0, abs(lo)) * 0.5))
        if hi is not None:
            bad.append(repr(hi) if open_hi else repr(hi + max(1.0, abs(hi)) * 0.5))
        return bad
    bad = ["1.5", "abc"]
    if lo is not None:
        bad.append(str(lo - 1))
    if hi is not None:
        bad.append(str(hi + 1))
    return bad


# Commands whose numeric options are left out of the generated table (none: every command's are checked).
UNCHECKED: set = set()


def numeric_cases():
    cases = []
    for command, parser in _subcommands(build_parser()):
        if command in UNCHECKED:
            continue
        for action in parser._actions:
            kind = getattr(action.type, "__name__", None)
            if kind not in ("integer", "number"):
                continue
            t = action.type
            flag = action.option_strings[-1]
            for value in _bad_values(kind, t.lo, t.hi, t.open_lo, t.open_hi):
                cases.append(pytest.param(command, flag, value, id=f"{command}-{flag}={value}"))
    return cases


def test_every_numeric_option_is_checked():
    """No command takes a bare int or float (so a new option cannot skip the checks)."""
    loose = []
    for command, parser in _subcommands(build_parser()):
        if command in UNCHECKED:
            continue
        groups = {id(a): g.title for g in parser._action_groups for a in g._group_actions}
        for action in parser._actions:
            if action.type in (int, float) and not (command == "train" and "training settings" in
                                                    (groups.get(id(action)) or "")):
                loose.append(f"{command} {action.option_strings[-1]}")
    assert not loose, f"numeric options without range checks: {loose}"


@pytest.mark.parametrize("command,flag,value", numeric_cases())
def test_bad_numeric_option(world, tmp_path, capsys, command, flag, value):
    out = tmp_path / "out"
    argv = base_argv(command, world, out)
    nargs = 2 if flag == "--imgsz" else 1
    assert_clean_failure(capsys, argv + [flag] + [value] * nargs, out, match=flag)


@pytest.mark.parametrize("setting,value", [
    ("position_lr_init", "nan"), ("position_lr_init", "-1"), ("feature_lr", "inf"), ("opacity_lr", "-inf"),
    ("iterations", "0"), ("init_opacity", "1"), ("lambda_dssim", "2"), ("threads", "-1"), ("min_opacity", "-0.5"),
    ("densify_grad_threshold", "nan"), ("seed", "-1"), ("densify_from", "-3"),
])
def test_bad_training_setting_on_the_command_line(world, tmp_path, capsys, setting, value):
    out = tmp_path / "m.ply"
    argv = base_argv("train", world, out) + ["--" + setting.replace("_", "-"), value]
    assert_clean_failure(capsys, argv, out)
    assert not list(tmp_path.iterdir())


def _wrong_types():
    from dataclasses import fields

    from satsplat_addon.train.config import TrainConfig

    for f in fields(TrainConfig):
        for value in ("lots", None, [1], {"a": 1}):
            if isinstance(f.default, str) and value == "lots":
                continue
            yield pytest.param(f.name, value, id=f"{f.name}={value!r}")
        if isinstance(f.default, int) and not isinstance(f.default, bool):
            yield pytest.param(f.name, 1.5, id=f"{f.name}=1.5")


@pytest.mark.parametrize("setting,value", list(_wrong_types()))
def test_train_config_file_with_a_wrong_type(world, tmp_path, capsys, setting, value):
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"iterations": 2, setting: value}))  # the file's own iterations (2 if right)
    out = tmp_path / "m.ply"
    argv = [a for a in base_argv("train", world, out) if a not in ("--iterations", "2")]
    assert_clean_failure(capsys, argv + ["--config", str(cfg)], out, match=setting)


def test_train_config_file_with_nan(world, tmp_path, capsys):
    cfg = tmp_path / "cfg.json"
    cfg.write_text('{"scaling_lr": NaN}')
    out = tmp_path / "m.ply"
    assert_clean_failure(capsys, base_argv("train", world, out) + ["--config", str(cfg)], out, match="scaling_lr")


def test_a_rig_too_large_is_refused(world, tmp_path, capsys):
    out = tmp_path / "r"
    assert_clean_failure(capsys, base_argv("rig", world, out) + ["--m", "1024", "--poses", str(_many_cameras(tmp_path))],
                         out, match="at most")


def _many_cameras(tmp_path):
    from conftest import orbit_cameras

    from satsplat_addon.poses import write_transforms_json

    return write_transforms_json(tmp_path / "transforms.json", orbit_cameras(300))


# ------------------------------------------------------------------------------- output paths
OUT_COMMANDS = ["rig", "render", "detect", "sfm", "train", "run", "synth scene", "synth dataset", "evaluate",
                "experiment"]


@pytest.mark.parametrize("command", OUT_COMMANDS)
@pytest.mark.parametrize("where", ["is-a-file", "under-a-file"])
def test_unusable_output_path(world, tmp_path, capsys, command, where):
    blocker = tmp_path / "blocker"
    blocker.write_text("keep me\n")
    out = blocker if where == "is-a-file" else blocker / "sub" / "out"
    if command in ("evaluate", "train") and where == "is-a-file":
        blocker.unlink()
        blocker.mkdir()  # these write files: a folder is what they cannot use
        (blocker / "keep").write_text("keep me\n")
    argv = base_argv(command, world, out)
    if command == "experiment":
        argv[argv.index("--scenes") + 1] = str(tmp_path / "scenes")
    assert_clean_failure(capsys, argv, out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blocker"]


def test_train_into_an_existing_folder_fails_before_training(world, tmp_path, capsys):
    (tmp_path / "exists").mkdir()
    assert_clean_failure(capsys, base_argv("train", world, tmp_path / "exists"), match="is a folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exists"]


def test_rig_refuses_to_replace_a_folder_that_is_not_a_rig(world, tmp_path, capsys):
    (tmp_path / "mine.txt").write_text("user data\n")
    assert_clean_failure(capsys, base_argv("rig", world, tmp_path), match="no rig.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.txt"]


def test_experiment_scenes_must_be_a_folder(world, tmp_path, capsys):
    argv = base_argv("experiment", world, tmp_path / "e")
    argv[argv.index("--scenes") + 1] = str(world["file"])
    assert_clean_failure(capsys, argv, tmp_path / "e", match="not a folder")


@pytest.mark.parametrize("fail_at", [1, 3, 5])
def test_a_write_failing_midway_leaves_the_old_rig_whole(world, tmp_path, capsys, monkeypatch, fail_at):
    """The issue's case: a disk-full during `rig` left the new sparse/0 beside the old rig.json."""
    out = tmp_path / "rig"
    assert main(base_argv("rig", world, out) + ["--m", "1"]) == 0
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    calls = {"n": 0}
    real_fsync = os.fsync

    def fsync(fd):
        calls["n"] += 1
        if calls["n"] == fail_at:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_fsync(fd)

    capsys.readouterr()
    with monkeypatch.context() as m:
        m.setattr(os, "fsync", fsync)
        assert_clean_failure(capsys, base_argv("rig", world, out) + ["--m", "3"], match="No space left")
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rig"]


def test_a_render_write_failing_midway_keeps_what_is_finished(world, tmp_path, capsys, monkeypatch):
    out = tmp_path / "r"
    calls = {"n": 0}
    real_fsync = os.fsync

    def fsync(fd):
        calls["n"] += 1
        if calls["n"] == 5:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_fsync(fd)

    with monkeypatch.context() as m:
        m.setattr(os, "fsync", fsync)
        assert_clean_failure(capsys, base_argv("render", world, out), match="No space left")
    assert main(base_argv("render", world, out)) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in world["renders"].iterdir())
    for p in world["renders"].glob("*.png"):
        assert (out / p.name).read_bytes() == p.read_bytes()


def test_outputs_get_the_umask_mode(world, tmp_path):
    old = os.umask(0o027)
    try:
        assert main(base_argv("render", world, tmp_path / "r")) == 0
        assert main(base_argv("rig", world, tmp_path / "g")) == 0
    finally:
        os.umask(old)
    files = list((tmp_path / "r").iterdir()) + [p for p in (tmp_path / "g").rglob("*") if p.is_file()]
    assert files and {oct(p.stat().st_mode & 0o777) for p in files} == {oct(0o640)}
    assert oct((tmp_path / "g").stat().st_mode & 0o777) == oct(0o750)


# ------------------------------------------------------------------------------- bad input files
def _offsets(size: int, header: int | None = None) -> list[int]:
    """Truncation points: the start, a few bytes in, around the header's end, the middle, the end."""
    pts = {0, 3, size // 2, size - 1}
    if header is not None:
        pts |= {header - 5, header, header + 7}
    return sorted(p for p in pts if 0 <= p < size)


def _ply_header_len(data: bytes) -> int:
    return data.index(b"end_header\n") + len(b"end_header\n")


@pytest.mark.parametrize("k", range(7))
def test_render_truncated_ply(world, tmp_path, capsys, k):
    data = world["ply"].read_bytes()
    cuts = _offsets(len(data), _ply_header_len(data))
    if k >= len(cuts):
        pytest.skip("fewer distinct offsets")
    bad = tmp_path / "m.ply"
    bad.write_bytes(data[:cuts[k]])
    argv = base_argv("render", world, tmp_path / "out")
    argv[argv.index("--model") + 1] = str(bad)
    assert_clean_failure(capsys, argv, tmp_path / "out", match="m.ply")


PLY_FIELDS = ["x", "z", "f_dc_0", "f_rest_0", "opacity", "scale_0", "scale_2", "rot_0", "rot_3"]


def _ply_with_value(world, tmp_path, field, value, row=3) -> Path:
    data = world["ply"].read_bytes()
    hl = _ply_header_len(data)
    names = [ln.split()[-1] for ln in data[:hl].decode().splitlines() if ln.startswith("property")]
    buf = bytearray(data)
    struct.pack_into("<f", buf, hl + 4 * (row * len(names) + names.index(field)), value)
    p = tmp_path / "m.ply"
    p.write_bytes(bytes(buf))
    return p


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("field", PLY_FIELDS)
def test_render_ply_with_nan_or_inf(world, tmp_path, capsys, field, value):
    bad = _ply_with_value(world, tmp_path, field, value)
    argv = base_argv("render", world, tmp_path / "out")
    argv[argv.index("--model") + 1] = str(bad)
    assert_clean_failure(capsys, argv, tmp_path / "out", match=field)


@pytest.mark.parametrize("field", ["scale_0", "scale_1", "scale_2"])
def test_render_ply_with_a_huge_log_scale(world, tmp_path, capsys, field):
    """Log-scale 100 used to render blank with exit 0."""
    bad = _ply_with_value(world, tmp_path, field, 100.0)
    argv = base_argv("render", world, tmp_path / "out")
    argv[argv.index("--model") + 1] = str(bad)
    assert_clean_failure(capsys, argv, tmp_path / "out", match="log-scales above")


@pytest.mark.parametrize("factor", [0.5, 0.99])
def test_ply_whose_vertex_count_is_below_its_data(world, tmp_path, capsys, factor):
    data = world["ply"].read_bytes()
    hl = _ply_header_len(data)
    header = data[:hl].decode()
    n = int(header.split("element vertex ")[1].split()[0])
    bad = tmp_path / "m.ply"
    bad.write_bytes(header.replace(f"element vertex {n}\n", f"element vertex {int(n * factor)}\n").encode()
                    + data[hl:])
    argv = base_argv("render", world, tmp_path / "out")
    argv[argv.index("--model") + 1] = str(bad)
    assert_clean_failure(capsys, argv, tmp_path / "out", match="more bytes")


def _inside_line_offsets(text: str, n: int = 8) -> list[int]:
    """Cut points inside data lines (a cut exactly at a line end leaves a well-formed shorter file)."""
    data_starts = [i for i, ch in enumerate(text) if ch != "\n" and (i == 0 or text[i - 1] == "\n")
                   and text[i] != "#"]
    pts = []
    for s in data_starts:
        e = text.index("\n", s)
        pts += [s + 1, (s + e) // 2, e - 1]  # the first field, the middle (a name, a number), the last character
    step = max(1, len(pts) // n)
    return pts[::step][:n]


def _scene_copy(world, tmp_path) -> Path:
    import shutil

    dst = tmp_path / "scene"
    shutil.copytree(world["scene"], dst)
    return dst


@pytest.mark.parametrize("name,k", [("images.txt", k) for k in range(8)] + [("cameras.txt", k) for k in range(3)])
def test_rig_on_a_truncated_colmap_file(world, tmp_path, capsys, name, k):
    scene = _scene_copy(world, tmp_path)
    path = scene / "sparse" / "0" / name
    text = path.read_text()
    cuts = _inside_line_offsets(text)
    if k >= len(cuts):
        pytest.skip("fewer data lines")
    path.write_text(text[:cuts[k]])
    out = tmp_path / "out"
    argv = base_argv("rig", world, out)
    argv[argv.index("--poses") + 1] = str(scene)
    assert_clean_failure(capsys, argv, out, match=name)


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
@pytest.mark.parametrize("column", range(1, 8))
def test_rig_on_images_txt_with_nan(world, tmp_path, capsys, column, value):
    scene = _scene_copy(world, tmp_path)
    path = scene / "sparse" / "0" / "images.txt"
    lines = path.read_text().splitlines(keepends=True)
    i = next(k for k, ln in enumerate(lines) if ln.strip() and not ln.startswith("#"))
    parts = lines[i].split(" ")
    parts[column] = value
    lines[i] = " ".join(parts)
    path.write_text("".join(lines))
    out = tmp_path / "out"
    argv = base_argv("rig", world, out)
    argv[argv.index("--poses") + 1] = str(scene)
    assert_clean_failure(capsys, argv, out, match="images.txt")


@pytest.mark.parametrize("column,value", [(c, v) for c in range(4, 8) for v in ("nan", "inf", "0", "-5")
                                          if c < 6 or v in ("nan", "inf")])  # any finite principal point is legal
def test_rig_on_cameras_txt_with_bad_intrinsics(world, tmp_path, capsys, column, value):
    scene = _scene_copy(world, tmp_path)
    path = scene / "sparse" / "0" / "cameras.txt"
    lines = path.read_text().splitlines(keepends=True)
    i = next(k for k, ln in enumerate(lines) if ln.strip() and not ln.startswith("#"))
    parts = lines[i].rstrip("\n").split(" ")
    parts[column] = value
    lines[i] = " ".join(parts) + "\n"
    path.write_text("".join(lines))
    out = tmp_path / "out"
    argv = base_argv("rig", world, out)
    argv[argv.index("--poses") + 1] = str(scene)
    assert_clean_failure(capsys, argv, out)


@pytest.mark.parametrize("k", range(5))
def test_rig_on_a_truncated_transforms_json(world, tmp_path, capsys, k):
    from satsplat_addon.poses import load_poses, write_transforms_json

    src = write_transforms_json(tmp_path / "transforms.json", load_poses(world["scene"]).cameras)
    data = src.read_bytes()
    cuts = _offsets(len(data) - 1)  # the file ends "}\n": cutting only the newline leaves valid JSON
    if k >= len(cuts):
        pytest.skip("fewer distinct offsets")
    src.write_bytes(data[:cuts[k]])
    out = tmp_path / "out"
    argv = base_argv("rig", world, out)
    argv[argv.index("--poses") + 1] = str(src)
    assert_clean_failure(capsys, argv, out, match="transforms.json")


@pytest.mark.parametrize("value", ["NaN", "Infinity"])
@pytest.mark.parametrize("where", ["fl_x", "matrix"])
def test_rig_on_transforms_json_with_nan(world, tmp_path, capsys, where, value):
    from satsplat_addon.poses import load_poses, write_transforms_json

    src = write_transforms_json(tmp_path / "transforms.json", load_poses(world["scene"]).cameras)
    doc = json.loads(src.read_text())
    if where == "fl_x":
        doc["frames"][1]["fl_x"] = float(value.replace("Infinity", "inf"))
    else:
        doc["frames"][1]["transform_matrix"][0][3] = float(value.replace("Infinity", "inf"))
    src.write_text(json.dumps(doc))
    out = tmp_path / "out"
    argv = base_argv("rig", world, out)
    argv[argv.index("--poses") + 1] = str(src)
    assert_clean_failure(capsys, argv, out)


@pytest.mark.parametrize("k", range(4))
def test_detect_with_a_truncated_model(world, tmp_path, capsys, k):
    data = TINY_DETECTOR.read_bytes()
    cuts = [0, 10, len(data) // 2, len(data) - 3]
    bad = tmp_path / "m.onnx"
    bad.write_bytes(data[:cuts[k]])
    argv = base_argv("detect", world, tmp_path / "out")
    argv[argv.index("--model") + 1] = str(bad)
    assert_clean_failure(capsys, argv, tmp_path / "out", match="m.onnx")


@pytest.mark.parametrize("damage", ["zero-bytes", "cut-8", "cut-half", "folder"])
@pytest.mark.parametrize("command", ["detect", "train"])
def test_a_damaged_image(world, tmp_path, capsys, command, damage):
    """Zero bytes or a folder named x.png used to give cv2.error / IsADirectoryError in `train`."""
    scene = _scene_copy(world, tmp_path)
    victim = sorted((scene / "images").glob("*.png"))[0]
    data = victim.read_bytes()
    victim.unlink()
    if damage == "folder":
        victim.mkdir()
        if command == "detect":
            pytest.skip("detect lists image files only: a folder is not an image")
    else:
        victim.write_bytes({"zero-bytes": b"", "cut-8": data[:8], "cut-half": data[:len(data) // 2]}[damage])
    out = tmp_path / ("out.ply" if command == "train" else "out")
    argv = base_argv(command, world, out)
    argv[argv.index("--scene" if command == "train" else "--images") + 1] = str(
        scene if command == "train" else scene / "images")
    if damage == "cut-half" and command == "detect":
        # a PNG cut in its image data may still decode (libpng fills the rest): the one line or success
        rc = main(argv)
        capsys.readouterr()
        assert rc in (0, 2)
        return
    assert_clean_failure(capsys, argv, out, match=victim.name)


@pytest.mark.parametrize("k", range(3))
def test_evaluate_with_a_truncated_record(world, tmp_path, capsys, k):
    import shutil

    pred = tmp_path / "det"
    shutil.copytree(world["det"], pred)
    rec = sorted((pred / "detections").glob("*.json"))[0]
    data = rec.read_bytes()
    rec.write_bytes(data[:[0, 5, len(data) // 2][k]])
    argv = base_argv("evaluate", world, tmp_path / "m.json")
    argv[argv.index("--pred") + 1] = str(pred)
    assert_clean_failure(capsys, argv, tmp_path / "m.json", match=rec.name)


@pytest.mark.parametrize("k", range(3))
def test_train_resume_from_a_truncated_checkpoint(world, tmp_path, capsys, k):
    out = tmp_path / "m.ply"
    assert main(base_argv("train", world, out) + ["--threads", "1"]) == 0
    capsys.readouterr()
    ckpt = tmp_path / "m.ckpt.pt"
    data = ckpt.read_bytes()
    ckpt.write_bytes(data[:[0, 100, len(data) // 2][k]])
    assert_clean_failure(capsys, base_argv("train", world, out) + ["--resume"], match="m.ckpt.pt")


@pytest.mark.parametrize("content", [b"", b"glTF", b"glTF\x02\x00\x00\x00\xff\x00\x00\x00" + bytes(8),
                                     os.urandom(64), b"{not json"])
@pytest.mark.parametrize("ext", [".glb", ".gltf", ".blend"])
def test_synth_with_a_garbage_cad_model(world, tmp_path, capsys, content, ext):
    """An empty or garbage .glb used to reach Blender's importer (RuntimeError)."""
    cad = tmp_path / f"model{ext}"
    cad.write_bytes(content)
    labels = tmp_path / "labels.json"
    labels.write_text('{"objects": {"Body": "body"}}')
    out = tmp_path / "s"
    argv = base_argv("synth scene", world, out) + ["--cad", str(cad), "--labels", str(labels)]
    assert_clean_failure(capsys, argv, out, match=cad.name)


def test_cad_check_accepts_a_whole_glb(tmp_path):
    from satsplat_addon.synth.cad_file import check_cad_file

    doc = json.dumps({"asset": {"version": "2.0"}}).encode()
    doc += b" " * (-len(doc) % 4)
    glb = b"glTF" + struct.pack("<II", 2, 20 + len(doc)) + struct.pack("<II", len(doc), 0x4E4F534A) + doc
    (tmp_path / "m.glb").write_bytes(glb)
    assert check_cad_file(tmp_path / "m.glb") == tmp_path / "m.glb"
    (tmp_path / "m.gltf").write_text('{"asset": {"version": "2.0"}}')
    assert check_cad_file(tmp_path / "m.gltf") == tmp_path / "m.gltf"


@pytest.mark.parametrize("extra,match", [
    (["--design-index", "100"], "not in the dataset's 0..99"),
    (["--design-index", "3", "--dataset-designs", "3"], "not in the dataset's 0..2"),
    (["--dataset-seed", "1"], "--design-index"),
    (["--family", "known", "--seed", "3", "--design-index", "2"], "not both"),
    (["--family", "unknown", "--design-index", "0"], "test-only"),
    (["--design-index", "0", "--design", "d.json"], "give one target"),
])
def test_synth_scene_of_a_dataset_design_refuses_what_names_no_design(world, tmp_path, capsys, extra, match):
    out = tmp_path / "s"
    assert_clean_failure(capsys, base_argv("synth scene", world, out) + extra, out, match=match)


@pytest.mark.parametrize("kind", ["one camera", "parallel cameras"])
def test_degenerate_cameras_name_the_file(tmp_path, capsys, kind):
    from satsplat_addon.cameras import Camera
    from satsplat_addon.poses import write_transforms_json

    from conftest import orbit_cameras

    cams = (orbit_cameras(1) if kind == "one camera" else
            [Camera(100, 100, 32, 24, 64, 48, np.eye(3), np.array([float(i), 0.0, 5.0]), f"f{i}.png")
             for i in range(4)])
    src = write_transforms_json(tmp_path / "transforms.json", cams)
    assert_clean_failure(capsys, ["rig", "--poses", str(src), "--out", str(tmp_path / "r")], tmp_path / "r",
                         match=str(src))


def test_seed_range_is_numpys():
    np.random.default_rng(SEED_MAX)  # the largest accepted seed works


def test_leftovers_of_dead_writers_are_removed_and_live_ones_kept(tmp_path):
    from satsplat_addon.io.cache import Manifest

    live = tmp_path / f".a.tmp-{os.getpid()}-x1y2z3.png"
    dead = tmp_path / ".a.tmp-99999999-x1y2z3.png"  # above any Linux pid_max
    legacy = tmp_path / "..satsplat-manifest.k1ll3d_x.tmp.json"  # an earlier version's name
    sub = tmp_path / "detections"
    sub.mkdir()
    dead_in_sub = sub / ".b.tmp-99999999-abc.json"
    kept = tmp_path / "notes.tmp.txt"  # not a temporary name of ours
    for p in (live, dead, legacy, dead_in_sub, kept):
        p.write_text("x")
    Manifest(tmp_path)
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == sorted([live.name, kept.name])
