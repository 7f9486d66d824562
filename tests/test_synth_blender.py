"""Synthetic scenes through Blender (the bpy wheel): labels, poses, layout, CAD import, operator.

Tiny images and 1-2 samples keep this fast; the CAD and subprocess tests are marked slow.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from bpy_extras.object_utils import world_to_camera_view  # noqa: E402
from mathutils import Vector  # noqa: E402

from satsplat_addon.cameras import Camera, look_at_rotation  # noqa: E402
from satsplat_addon.detections import CLASSES  # noqa: E402
from satsplat_addon.errors import SatSplatError  # noqa: E402
from satsplat_addon.poses import load_poses, read_colmap  # noqa: E402
from satsplat_addon.synth.capture import CaptureSpec, intrinsics_for  # noqa: E402
from satsplat_addon.synth.dataset import DatasetSpec, build_dataset  # noqa: E402
from satsplat_addon.synth.design import Part, SpacecraftDesign  # noqa: E402
from satsplat_addon.synth.frame_labels import label_frame  # noqa: E402
from satsplat_addon.synth.labels import LabelRules  # noqa: E402
from satsplat_addon.synth.layout import rotation_about  # noqa: E402
from satsplat_addon.synth.lighting import Lighting, full_light  # noqa: E402
from satsplat_addon.synth.materials import make_material  # noqa: E402
from satsplat_addon.synth.meshing import part_mesh  # noqa: E402
from satsplat_addon.synth.render_settings import RenderSettings  # noqa: E402
from satsplat_addon.synth.scene_builder import build_scene  # noqa: E402
from satsplat_addon.synth.scene_spec import SceneSpec, TargetSpec  # noqa: E402
from satsplat_addon.synth.silhouette import rasterize_triangles  # noqa: E402

from satsplat_addon.blender.synth.renderer import BlenderSceneRenderer, make_renderer  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
# the shared data (not in the repository): SATSPLAT_SHARED_DATA, by default shared/data beside the checkout
SHARED = Path(os.environ.get("SATSPLAT_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
W, H = 96, 72
TINY = RenderSettings(width=W, height=H, samples=2, denoise=False)


def box(name, cls, size, loc, R=np.eye(3)):
    return Part(name, cls, "box", {"sx": size[0], "sy": size[1], "sz": size[2]}, loc, R,
                (make_material("white_paint"),))


def hand_design():
    """Known boxes in known places: a rotated bus, a small antenna box, a panel far out along +Y
    (partly out of frame), a thruster box hidden behind the bus, a horn box half behind it."""
    R = rotation_about("z", 0.4) @ rotation_about("x", 0.3)
    return SpacecraftDesign("hand", 0, (
        box("bus", "body", (1.0, 0.8, 0.6), (0, 0, 0), R),
        box("antenna", "antenna", (0.3, 0.3, 0.3), (0.2, 1.5, 0.5)),
        box("panel", "solar_panel", (0.6, 1.0, 0.6), (0.0, 3.2, 0.0)),
        box("hidden", "thruster", (0.2, 0.2, 0.2), (-1.0, 0.0, 0.0)),
        box("half", "antenna", (0.3, 0.4, 0.3), (-0.9, -0.55, 0.0)),
        Part("boom", None, "rod", {"radius": 0.03, "length": 1.0}, (0, 0.3, 0), rotation_about("x", -np.pi / 2),
             (make_material("aluminium"),)),
    ))


def camera_at(centre, target=(0.0, 0.0, 0.0), fov=50.0):
    R = look_at_rotation(centre, target, (0, 0, 1.0), fallback_right=(0, 1.0, 0))
    return Camera(**intrinsics_for(W, H, fov), R=R, t=-R @ np.asarray(centre, float), name="x.png")


def projected_bbox(cam, part):
    m = part_mesh(part).transformed(part.matrix)
    uv, z = cam.project(np.asarray(m.vertices))
    assert np.all(z > 0)
    return np.array([*uv.min(0), *uv.max(0)])


@pytest.fixture(scope="module")
def hand_renderer():
    design = hand_design()
    r = BlenderSceneRenderer(TargetSpec(design=design), design, TINY)
    yield design, r
    r.close()


def test_labels_match_projected_silhouettes(hand_renderer):
    design, r = hand_renderer
    parts = {p.name: p for p in design.parts}
    cam = camera_at((6.0, 0.0, 0.6))
    frame = r.render(cam, Lighting())
    labels = {lab.name: lab for lab in label_frame(frame, cam, r.instances, r.triangles(), LabelRules(0.25, 3))}
    tris = r.triangles()
    for k, name in ((1, "bus"), (2, "antenna")):  # unoccluded convex parts: the tight box is the vertex bbox
        assert labels[name].kept and labels[name].visible_fraction > 0.99
        assert np.abs(np.array(labels[name].box) - projected_bbox(cam, parts[name])).max() <= 1.0
        # the index pass is the silhouette sampled at pixel centres (up to edges within 0.005 px of a centre)
        assert ((frame.index == k) ^ rasterize_triangles(cam, *tris[k])).sum() <= 2
    # the panel reaches past the right border: its box is the projection clipped to the image
    ref = projected_bbox(cam, parts["panel"])
    assert ref[2] > W + 2
    clipped = np.clip(ref, 0, [W, H, W, H])
    assert labels["panel"].kept and labels["panel"].box[2] == W
    assert np.abs(np.array(labels["panel"].box) - clipped).max() <= 1.0
    # behind the bus: dropped
    assert not labels["hidden"].kept and labels["hidden"].reason in ("not visible", "occluded")
    assert labels["boom"].reason == "unlabelled"
    assert 0.0 < labels["half"].visible_fraction < 0.95
    # the fraction is the mask pixels over the silhouette pixels
    assert labels["half"].visible_px == int((frame.index == r.instances[4].index).sum())


def test_mask_only_views_are_labelled_as_the_frames_are(hand_renderer):
    """label_views (the object-index pass alone, e.g. for rig cameras) gives a frame's labels exactly."""
    from satsplat_addon.synth.frame_labels import label_views

    design, r = hand_renderer
    cams = [camera_at((6.0, 0.0, 0.6)), camera_at((0.5, 6.0, 1.0))]
    rules = LabelRules(0.25, 3)
    views = label_views(r, cams, rules)
    for cam, labs in zip(cams, views):
        frame = r.render(cam, Lighting())
        assert labs == label_frame(frame, cam, r.instances, r.triangles(), rules)
        np.testing.assert_array_equal(r.render_mask(cam).index, frame.index)
    assert [lab.box for lab in views[0]] != [lab.box for lab in views[1]]  # two views, two sets of boxes
    with pytest.raises(SatSplatError, match="render settings"):
        r.render_mask(Camera(50, 50, 16, 16, 32, 32, np.eye(3), np.array([0, 0, 6.0]), "small.png"))


def test_occluded_below_threshold_is_dropped(hand_renderer):
    design, r = hand_renderer
    cam = camera_at((6.0, 0.0, 0.6))
    frame = r.render(cam, Lighting())
    frac = {lab.name: lab.visible_fraction for lab in label_frame(frame, cam, r.instances, r.triangles(), LabelRules())}
    strict = LabelRules(min_visible_fraction=min(1.0, frac["half"] + 0.05), min_size_px=1)
    loose = LabelRules(min_visible_fraction=max(0.0, frac["half"] - 0.05), min_size_px=1)
    get = lambda rules: {lab.name: lab for lab in label_frame(frame, cam, r.instances, r.triangles(), rules)}  # noqa
    assert get(strict)["half"].reason == "occluded" and get(loose)["half"].kept


def test_exported_colmap_reproduces_blenders_projection(tmp_path):
    design = hand_design()
    seen = []

    class Spy(BlenderSceneRenderer):
        def render(self, camera, lighting, motion_to=None):
            frame = super().render(camera, lighting, motion_to)
            pts = [Vector(v) for v in np.asarray(part_mesh(design.parts[0]).transformed(design.parts[0].matrix)
                                                 .vertices)[::3]]
            ndc = [world_to_camera_view(self.scene, self.camera, p) for p in pts]
            seen.append((camera.name, np.array([[q.x * W, (1.0 - q.y) * H] for q in ndc]),
                         np.array([list(p) for p in pts]), frame.index.copy()))
            return frame

    spec = SceneSpec(target=TargetSpec(design=design), capture=CaptureSpec("orion", frames=3, range_m=7.0,
                                                                           yaw_step_deg=40.0, elevation_deg=10.0),
                     render=TINY, points_per_frame=300)
    res = build_scene(spec, tmp_path / "scene", lambda t, d, s: Spy(t, d, s))
    assert res.rendered == 3
    model = read_colmap(tmp_path / "scene" / "sparse" / "0")
    by_name = {c.name: c for c in model.cameras}
    for name, blender_px, X, index in seen:
        uv, z = by_name[name].project(X)
        assert np.all(z > 0)
        assert np.abs(uv - blender_px).max() < 0.5
        # and the rendered mask shows the bus at the bus's projected centre
        c = by_name[name].project(np.zeros((1, 3)))[0][0]
        assert index[int(c[1]), int(c[0])] == 1
    # points3D lie on the target's visible surfaces (inside the design's bounding sphere)
    centre, radius = design.bounding_sphere()
    assert len(model.points_xyz) > 100
    assert np.all(np.linalg.norm(model.points_xyz - centre, axis=1) <= radius + 1e-3)


def test_scene_layout_resume_and_readers(tmp_path):
    pytest.importorskip("pycocotools")
    from pycocotools.coco import COCO

    spec = SceneSpec(target=TargetSpec("known", 4), capture=CaptureSpec("circumnavigation", frames=3),
                     render=TINY, points_per_frame=200)
    out = tmp_path / "scene"
    res = build_scene(spec, out, make_renderer)
    assert res.rendered == 3 and res.reused == 0
    names = sorted(p.name for p in (out / "images").iterdir())
    assert names == ["frame_00000.png", "frame_00001.png", "frame_00002.png"]
    assert sorted(p.name for p in (out / "labels").iterdir()) == [n.replace(".png", ".txt") for n in names]
    poses = load_poses(out / "transforms.json")
    colmap = read_colmap(out / "sparse" / "0")
    for a, b in zip(poses.cameras, colmap.cameras):
        assert a.same_as(b, atol=1e-9) and a.name == b.name
    coco = COCO(str(out / "annotations.json"))
    assert [c["name"] for c in coco.loadCats(coco.getCatIds())] == list(CLASSES)
    scene = json.loads((out / "scene.json").read_text())
    assert scene["target"]["family"] == "known" and scene["target"]["seed"] == 4
    assert scene["target"]["role"] == "train"
    assert scene["label_rules"] == {"min_visible_fraction": 0.25, "min_size_px": 6.0}
    assert scene["renderer"]["engine"] == "CYCLES" and scene["renderer"]["threads"] >= 1
    assert sum(scene["boxes_per_class"].values()) == len(coco.getAnnIds())
    # resume: nothing is rendered again, the renderer is not even built
    calls = []
    res2 = build_scene(spec, out, lambda *a: calls.append(a) or make_renderer(*a))
    assert res2.rendered == 0 and res2.reused == 3 and not calls
    # the CLI rebuilds the same scene from its scene.json
    from satsplat_addon.cli import main

    assert main(["synth", "scene", "--out", str(tmp_path / "again"), "--from-scene", str(out / "scene.json")]) == 0
    assert (json.loads((tmp_path / "again" / "annotations.json").read_text())
            == json.loads((out / "annotations.json").read_text()))
    assert main(["synth", "scene", "--out", str(tmp_path / "x"), "--from-scene", str(out / "annotations.json")]) == 2
    # a changed setting re-renders
    spec3 = SceneSpec(target=spec.target, capture=spec.capture, render=TINY, labels=LabelRules(0.5, 4),
                      points_per_frame=200)
    assert build_scene(spec3, out, make_renderer).rendered == 3


def test_same_seed_same_labels(tmp_path):
    noisy = RenderSettings(width=W, height=H, samples=2, denoise=False, noise=4.0)
    spec = SceneSpec(target=TargetSpec("unknown", 2), capture=CaptureSpec("orion", frames=2, yaw_step_deg=90),
                     render=noisy, points_per_frame=50)
    build_scene(spec, tmp_path / "a", make_renderer)
    build_scene(spec, tmp_path / "b", make_renderer)
    for k in range(2):  # seeded sensor noise: the same images too
        name = f"images/frame_{k:05d}.png"
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    la = json.loads((tmp_path / "a" / "annotations.json").read_text())
    lb = json.loads((tmp_path / "b" / "annotations.json").read_text())
    assert la == lb and len(la["annotations"]) > 0
    sa = json.loads((tmp_path / "a" / "scene.json").read_text())["target"]["design"]
    assert sa == json.loads((tmp_path / "b" / "scene.json").read_text())["target"]["design"]


def test_lighting_options_noise_stars_and_motion_blur(hand_renderer):
    design, r = hand_renderer
    cam = camera_at((6.0, 0.0, 0.6))
    plain = r.render(cam, Lighting(earth_albedo=0.0))
    full = r.render(cam, full_light())
    assert full.rgb[plain.index == 1].mean() > plain.rgb[plain.index == 1].mean()  # the worst case is brighter
    assert np.array_equal(full.index, plain.index)
    starry = r.render(cam, Lighting(stars=True, star_seed=3))
    import cv2

    sky = cv2.dilate((plain.index > 0).astype(np.uint8), np.ones((7, 7), np.uint8)) == 0  # away from filter bleed
    assert plain.rgb[sky].max() <= 8  # a black sky (up to sub-pixel slivers of the thin boom)
    assert starry.rgb[sky].max() > 100  # stars
    blurred = BlenderSceneRenderer(TargetSpec(design=design), design,
                                   RenderSettings(width=W, height=H, samples=2, denoise=False, motion_blur=1.0))
    try:
        moved = camera_at((6.0, 1.5, 0.6))
        fb = blurred.render(cam, Lighting(), motion_to=moved)
        assert np.array_equal(fb.index, plain.index)  # masks are never blurred: the pose is the shutter start
        assert (fb.rgb.astype(int) - plain.rgb).__abs__().mean() > 1.0
    finally:
        blurred.close()


@pytest.mark.slow
@pytest.mark.skipif(not (SHARED / "Sentinel-6.glb").exists(), reason=f"shared test data not found at {SHARED}")
def test_sentinel6_import_yields_mapped_classes_only(tmp_path):
    """Through ``satsplat synth scene --cad`` in its own process, as a user builds a CAD scene (and a
    crash inside Blender fails this test with its report, not the whole run)."""
    label_map = json.loads((SHARED / "sentinel6_labels.json").read_text())["objects"]
    r = subprocess.run([sys.executable, "-m", "satsplat_addon", "synth", "scene", "--out", str(tmp_path / "s6"),
                        "--cad", str(SHARED / "Sentinel-6.glb"), "--labels", str(SHARED / "sentinel6_labels.json"),
                        "--trajectory", "circumnavigation", "--frames", "4", "--points-per-frame", "100",
                        "--width", "320", "--height", "240", "--samples", "1", "--no-denoise"],
                       capture_output=True, text=True, timeout=600, cwd=REPO)
    assert r.returncode == 0, f"exit {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    scene = json.loads((tmp_path / "s6" / "scene.json").read_text())
    spec = scene["spec"]
    assert spec["capture"]["trajectory"] == "circumnavigation" and len(scene["frames"]) == 4
    assert (spec["render"]["width"], spec["render"]["height"], spec["render"]["samples"]) == (320, 240, 1)
    assert scene["target"]["import_report"] == {"unmapped": [], "missing": []}
    for inst in scene["instances"]:
        assert inst["class"] == label_map[inst["name"]]
    kept = [lab for fr in scene["frames"] for lab in fr["labels"] if lab["kept"]]
    assert kept and all(lab["cls"] == label_map[lab["name"]] is not None for lab in kept)
    assert {lab["cls"] for lab in kept} >= {"body", "solar_panel", "antenna"}
    names = {lab["name"] for lab in kept}
    assert not names & {n for n, c in label_map.items() if c is None}
    assert not names & {"XBA", "SHA", "DORIS-A"}  # a few cm across: under the minimum box size
    tiny = [lab for fr in scene["frames"] for lab in fr["labels"] if lab["name"] in ("XBA", "SHA", "DORIS-A")]
    assert all(lab["reason"] in ("too small", "not visible", "occluded") for lab in tiny)


def test_blend_import_children_inherit_the_mapped_class(tmp_path):
    """A .blend CAD model: meshes under a mapped object share its class and its box; null and
    unmapped objects are rendered but never boxed."""
    me_box = bpy.data.meshes.new("cad_box")
    from satsplat_addon.synth.meshing import MeshData

    m = MeshData()
    m.add_box((0, 0, 0), (1.0, 1.0, 1.0))
    me_box.from_pydata(m.vertices, [], m.polygons)
    objs = {}
    for name, loc, parent in (("Bus", (0, 0, 0), None), ("Wing", (0, 1.6, 0), None), ("WingTip", (0, 1.2, 0), "Wing"),
                              ("Clamp", (0, -1.2, 0), None), ("Loose", (0, -2.6, 0), None)):
        o = bpy.data.objects.new(name, me_box)
        o.location = loc
        if parent:
            o.parent = objs[parent]
        objs[name] = o
    path = tmp_path / "model.blend"
    bpy.data.libraries.write(str(path), set(objs.values()), fake_user=True)
    for o in objs.values():
        bpy.data.objects.remove(o)
    bpy.data.meshes.remove(me_box)
    (tmp_path / "map.json").write_text(json.dumps({"objects": {"Bus": "body", "Wing": "solar_panel", "Clamp": None}}))
    r = make_renderer(TargetSpec(cad_path=str(path), labels_path=str(tmp_path / "map.json")), None, TINY)
    try:
        inst = {i.name: i for i in r.instances}
        assert set(inst) == {"Bus", "Wing", "Clamp", "unmapped"}
        assert inst["Wing"].cls == "solar_panel" and inst["Wing"].objects == ("Wing", "WingTip")
        assert inst["Clamp"].cls is None and inst["unmapped"].objects == ("Loose",)
        assert r.report == {"unmapped": ["Loose"], "missing": []}
        cam = camera_at((9.0, 0.0, 0.0), fov=60.0)
        frame = r.render(cam, Lighting())
        labels = {lab.name: lab for lab in label_frame(frame, cam, r.instances, r.triangles(), LabelRules())}
        assert labels["Bus"].kept and labels["Wing"].kept
        assert not labels["Clamp"].kept and not labels["unmapped"].kept and labels["Clamp"].visible_px > 0
        # one box over the wing (y in [1.1, 2.1]) and its child (parented: world y in [2.3, 3.3])
        uv, _ = cam.project(np.array([[0.5, 1.1, 0.0], [0.5, 3.3, 0.0]]))
        assert abs(labels["Wing"].box[0] - uv[:, 0].min()) <= 1.0 and abs(labels["Wing"].box[2] - uv[:, 0].max()) <= 1.0
    finally:
        r.close()


def test_cad_errors(tmp_path):
    scenes_before = set(bpy.data.scenes)
    (tmp_path / "map.json").write_text(json.dumps({"objects": {"BUS": "wing"}}))
    with pytest.raises(SatSplatError, match="classes that are not"):
        make_renderer(TargetSpec(cad_path=str(tmp_path / "x.glb"), labels_path=str(tmp_path / "map.json")), None, TINY)
    (tmp_path / "map.json").write_text(json.dumps({"objects": {"BUS": "body"}}))
    with pytest.raises(SatSplatError, match="not found"):
        make_renderer(TargetSpec(cad_path=str(tmp_path / "x.glb"), labels_path=str(tmp_path / "map.json")), None, TINY)
    assert set(bpy.data.scenes) == scenes_before  # cleaned up after the failure


def test_dataset_split_by_design_and_resume(tmp_path):
    spec = DatasetSpec(family="known", designs=3, views_per_design=2, seed=5, val_fraction=0.34,
                       render=RenderSettings(width=64, height=48, samples=1, denoise=False))
    out = tmp_path / "ds"
    res = build_dataset(spec, out, make_renderer)
    assert res.images == 6 and res.rendered == 6
    by_split = {s: sorted(p.name for p in (out / "images" / s).iterdir()) for s in ("train", "val")}
    assert len(by_split["train"]) == 4 and len(by_split["val"]) == 2
    designs = {s: {n.split("_v")[0] for n in names} for s, names in by_split.items()}
    assert not designs["train"] & designs["val"]  # no design in both splits
    for s, names in by_split.items():
        assert sorted(p.name for p in (out / "labels" / s).iterdir()) == [n.replace(".png", ".txt") for n in names]
    yaml = (out / "data.yaml").read_text()
    assert "train: 'images/train'" in yaml and "val: 'images/val'" in yaml
    assert [line.split(": ")[1].strip("'") for line in yaml.splitlines() if line.startswith("  ")] == list(CLASSES)
    meta = json.loads((out / "dataset.json").read_text())
    assert meta["family_role"] == "train" and len(meta["splits"]["val"]) == 1
    assert sum(meta["boxes_per_class"].values()) == sum(
        len((out / "labels" / s / n.replace(".png", ".txt")).read_text().splitlines())
        for s, names in by_split.items() for n in names)
    rec = json.loads((out / "designs" / "d00000.json").read_text())
    assert rec["seed"] == 5_000_000 and len(rec["views"]) == 2
    assert build_dataset(spec, out, make_renderer).rendered == 0
    (out / "images" / "train" / by_split["train"][1]).unlink()  # an interrupted job: one image missing
    again = build_dataset(spec, out, make_renderer)
    assert again.rendered == 1 and again.reused == 5
    assert json.loads((out / "dataset.json").read_text())["boxes_per_class"] == meta["boxes_per_class"]


def test_operator_builds_a_scene(tmp_path):
    import satsplat_addon

    satsplat_addon.register()
    try:
        result = bpy.ops.satsplat.synth_scene(out_dir=str(tmp_path / "op"), family="known", seed=1, frames=2,
                                              width=64, height=48, samples=1, denoise=False, points_per_frame=50)
        assert result == {"FINISHED"}
        scene = json.loads((tmp_path / "op" / "scene.json").read_text())
        assert scene["target"]["family"] == "known" and scene["spec"]["render"]["samples"] == 1
        # a detector dataset's design: the operator's record is the CLI's (float32 properties rounded)
        from satsplat_addon.synth.options import scene_spec_from_options

        assert bpy.ops.satsplat.synth_scene(out_dir=str(tmp_path / "ds"), design_index=2, frames=1, width=64,
                                            height=48, samples=1, denoise=False, points_per_frame=50) == {"FINISHED"}
        target = json.loads((tmp_path / "ds" / "scene.json").read_text())["spec"]["target"]
        assert target == scene_spec_from_options(design_index=2).target.to_json()
        with pytest.raises(RuntimeError, match="label map"):  # a CAD model without its label map
            bpy.ops.satsplat.synth_scene(out_dir=str(tmp_path / "bad"), cad_path=str(tmp_path / "none.glb"),
                                         frames=1, width=64, height=48)
    finally:
        satsplat_addon.unregister()
    assert not hasattr(bpy.types, "SATSPLAT_OT_synth_scene")


@pytest.mark.slow
def test_headless_script(tmp_path):
    script = REPO / "headless" / "synth_scene.py"
    env = {"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"}
    ok = subprocess.run([sys.executable, str(script), "--out", str(tmp_path / "h"), "--family", "unknown", "--seed",
                         "1", "--frames", "2", "--width", "64", "--height", "48", "--samples", "1", "--no-denoise"],
                        capture_output=True, text=True, env=env, timeout=300)
    assert ok.returncode == 0, ok.stderr[-2000:]
    assert len(list((tmp_path / "h" / "images").iterdir())) == 2
    # the arguments after "--" (as under blender -b -P script -- args) are the script's
    bad = subprocess.run([sys.executable, str(script), "--", "--out", str(tmp_path / "b"), "--cad",
                          str(tmp_path / "missing.glb"), "--labels", str(tmp_path / "missing.json"), "--frames", "1"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert bad.returncode == 2 and "CAD model not found" in bad.stderr
