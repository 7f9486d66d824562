"""The 3D part map: evidence through the renderer's backward, labels, class images, boxes, PLY."""

import numpy as np
import pytest
import torch
from _render_reference import reference_render
from _render_scenes import random_camera, random_scene  # noqa: F401

from satsplat_addon.cameras import Camera, look_at_rotation
from satsplat_addon.detections import CLASS_ID, Detections
from satsplat_addon.errors import SatSplatError
from satsplat_addon.gaussians import GaussianModel
from satsplat_addon.partmap import (boxes_from_class_image, class_probabilities, collect_evidence,
                                    partmap_detections, read_partmap_ply, render_class_image, write_partmap_ply)
from satsplat_addon.partmap._weights import masked_weights
from satsplat_addon.partmap.evidence import box_masks


def test_masked_weights_are_the_reference_renderers_gradient():
    rng = np.random.default_rng(3)
    params, cam = random_scene(rng, n=60, degree=0, camera=random_camera(rng, centred=True, size=(48, 36)))
    model = GaussianModel.from_numpy(**params, dtype=torch.float64)
    masks = rng.random((2, cam.height, cam.width))
    got, alpha = masked_weights(model, cam, masks)
    # reference: the float64 brute-force renderer with every colour 1, differentiated by autograd
    C0 = 0.28209479177387814
    p = {k: torch.as_tensor(v, dtype=torch.float64) for k, v in params.items()}
    p["f_dc"] = torch.full_like(p["f_dc"], 0.5 / C0).requires_grad_(True)
    p["f_rest"] = torch.zeros((len(p["means"]), 0, 3), dtype=torch.float64)
    ref = reference_render(p, cam, sh_degree=0)
    M = torch.zeros_like(ref["rgb"])
    M[..., :2] = torch.as_tensor(np.moveaxis(masks, 0, -1))
    (ref["rgb"] * M).sum().backward()
    want = p["f_dc"].grad[:, :2].numpy() / C0
    ok = ~ref["fragile"].numpy() if "fragile" in ref else np.ones(alpha.shape, bool)
    assert ok.mean() > 0.95
    assert np.abs(got - want).max() < 1e-6 * max(1.0, np.abs(want).max())
    np.testing.assert_allclose(alpha, ref["alpha"].detach().numpy(), atol=1e-9)


def test_the_smallest_box_labels_a_pixel():
    d = Detections(np.array([[0, 0, 10, 10], [2, 2, 5, 5], [20, 0, 24, 4]]), np.array([1, 0, 3]),
                   np.array([0.9, 0.6, 0.1]))
    m = box_masks(d, 30, 12, conf=0.25)
    assert m[1, 0, 0] == 0.9 and m[1, 3, 3] == 0 and m[0, 3, 3] == 0.6  # the antenna inside the body's box
    assert m[3].max() == 0 and m[4, 1, 21] == 1  # the thruster box is below conf: outside
    assert np.allclose(m[:4].sum(0) > 0, m[4] == 0)


def _blob_model():
    """Two compact blobs: a 'body' at the origin and an 'antenna' at +Y."""
    rng = np.random.default_rng(0)
    n = 40
    means = np.concatenate([rng.normal(0, 0.25, (n, 3)), rng.normal(0, 0.06, (n // 2, 3)) + [0, 1.1, 0.0]])
    N = len(means)
    return GaussianModel.from_numpy(means=means, f_dc=np.zeros((N, 3)), f_rest=np.zeros((N, 0, 3)),
                                    opacity=np.full(N, 3.0), log_scales=np.full((N, 3), np.log(0.12)),
                                    quats=np.tile([1.0, 0, 0, 0], (N, 1)), dtype=torch.float64), n


def _orbit(k=6, W=56, H=42):
    cams = []
    for i in range(k):
        a = 2 * np.pi * i / k
        c = np.array([5 * np.cos(a), 5 * np.sin(a) * 0.3, 5 * np.sin(a)])
        R = look_at_rotation(c, np.zeros(3), (0, 1, 0.2))
        f = W / (2 * np.tan(np.radians(25)))
        cams.append(Camera(fx=f, fy=f, cx=W / 2, cy=H / 2, width=W, height=H, R=R, t=-R @ c, name=f"f{i:02d}.png"))
    return cams


def _project_box(cam, pts, pad):
    x = (cam.R @ pts.T).T + cam.t
    u = cam.fx * x[:, 0] / x[:, 2] + cam.cx
    v = cam.fy * x[:, 1] / x[:, 2] + cam.cy
    return [u.min() - pad, v.min() - pad, u.max() + pad, v.max() + pad]


def test_whole_orbit_voting_reaches_the_frames_where_the_detector_missed():
    model, n = _blob_model()
    cams = _orbit()
    means = model.means.numpy()
    dets = {}
    for i, cam in enumerate(cams):
        boxes = [_project_box(cam, means[:n], 3.0)]
        classes = [CLASS_ID["body"]]
        if i % 3 == 0:  # the antenna is detected in a third of the frames only
            boxes.append(_project_box(cam, means[n:], 2.0))
            classes.append(CLASS_ID["antenna"])
        dets[cam.name] = Detections(np.array(boxes), np.array(classes), np.full(len(boxes), 0.8))
    ev = collect_evidence(model, cams, dets)
    probs = class_probabilities(ev)
    assert ev.frames == 6 and ev.frames_with_boxes == 6 and ev.on_model > 0.5
    assert (np.argmax(probs[n:], 1) == CLASS_ID["antenna"]).mean() >= 0.6  # some are hidden in the boxed frames
    assert (np.argmax(probs[:n], 1) == CLASS_ID["body"]).mean() > 0.9
    out = partmap_detections(model, cams, probs)
    truth_probs = np.zeros_like(probs)  # the ideal map: every Gaussian labelled with its true part
    truth_probs[:n, CLASS_ID["body"]] = truth_probs[n:, CLASS_ID["antenna"]] = 1.0
    truth = partmap_detections(model, cams, truth_probs)
    for cam in cams:
        got, want = out[cam.name], truth[cam.name]
        ant = got.subset(got.classes == CLASS_ID["antenna"])
        assert len(ant) >= 1, cam.name  # in every frame, missed ones included
        b = ant.boxes[np.argmax(ant.scores)]
        t = want.boxes[want.classes == CLASS_ID["antenna"]][0]
        inter = np.clip(np.minimum(b[2:], t[2:]) - np.maximum(b[:2], t[:2]), 0, None).prod()
        union = np.prod(b[2:] - b[:2]) + np.prod(t[2:] - t[:2]) - inter
        assert inter / union > 0.6, (cam.name, b, t)


def test_class_image_is_the_blend_of_probabilities():
    model, n = _blob_model()
    cam = _orbit()[1]
    probs = np.zeros((len(model), 5))
    probs[:, 4] = 1.0
    img, alpha = render_class_image(model, cam, probs)
    np.testing.assert_allclose(img[..., 4], alpha, atol=1e-9)  # a constant feature blends to alpha
    assert np.abs(img[..., :4]).max() < 1e-12
    assert len(boxes_from_class_image(img, alpha)) == 0  # everything is "none"


def test_bad_input_is_refused():
    model, n = _blob_model()
    cams = _orbit(4)
    with pytest.raises(SatSplatError, match="no camera is named like"):
        collect_evidence(model, cams, {"other.png": Detections.empty()})
    with pytest.raises(SatSplatError, match="no frame has a detection"):
        collect_evidence(model, cams, {c.name: Detections.empty() for c in cams})
    far = {c.name: Detections(np.array([[0, 0, 6, 6]]), np.array([0]), np.array([0.9])) for c in cams}
    with pytest.raises(SatSplatError, match="different scenes"):
        collect_evidence(model, cams, far)  # boxes in a corner where the model is not


def test_partmap_ply_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    means, probs = rng.normal(size=(7, 3)), rng.dirichlet(np.ones(5), 7)
    write_partmap_ply(tmp_path / "m.ply", means, probs)
    m2, p2 = read_partmap_ply(tmp_path / "m.ply")
    np.testing.assert_allclose(m2, means, atol=1e-6)
    np.testing.assert_allclose(p2, probs, atol=1e-6)
    data = (tmp_path / "m.ply").read_bytes()
    (tmp_path / "cut.ply").write_bytes(data[:-5])
    with pytest.raises(SatSplatError, match="the header says 7"):
        read_partmap_ply(tmp_path / "cut.ply")


def test_blender_shows_the_part_map_coloured_by_class(tmp_path, addon):
    bpy = pytest.importorskip("bpy")
    from satsplat_addon.partmap.ply import CLASS_COLORS

    means = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    probs = np.array([[0.9, 0, 0, 0, 0.1], [0, 0.8, 0, 0, 0.2], [0, 0, 0.1, 0, 0.9], [0, 0, 0, 0.7, 0.3]])
    write_partmap_ply(tmp_path / "pm.ply", means, probs)
    assert bpy.ops.satsplat.import_partmap(filepath=str(tmp_path / "pm.ply")) == {"FINISHED"}
    obj = bpy.data.objects["SatSplat Part Map"]
    assert len(obj.data.vertices) == 4
    col = np.empty(16, np.float32)
    obj.data.color_attributes["Col"].data.foreach_get("color_srgb", col)
    np.testing.assert_allclose(col.reshape(4, 4)[:, :3] * 255, CLASS_COLORS[[0, 1, 4, 3]], atol=1.0)
    assert bpy.ops.satsplat.import_partmap(filepath=str(tmp_path / "pm.ply"), labelled_only=True) == {"FINISHED"}
    assert len(bpy.data.objects["SatSplat Part Map"].data.vertices) == 3
    with pytest.raises(RuntimeError, match="cannot read the part map"):  # an error report, no traceback
        bpy.ops.satsplat.import_partmap(filepath=str(tmp_path / "none.ply"))


def test_fusion_adds_only_what_the_frame_misses():
    from satsplat_addon.partmap import fuse_with_frame

    real = Detections(np.array([[0, 0, 10, 10], [50, 50, 60, 60]]), np.array([1, 0]), np.array([0.9, 0.1]))
    pm = Detections(np.array([[1, 1, 10, 10], [50, 50, 60, 60], [20, 20, 30, 30], [0, 0, 10, 10]]),
                    np.array([1, 0, 3, 2]), np.array([0.8, 0.7, 0.6, 0.4]))
    f = fuse_with_frame(real, pm, conf=0.25)
    assert np.array_equal(f.boxes[:2], real.boxes) and np.array_equal(f.scores[:2], real.scores)  # untouched
    # the covered body box is not added; the antenna (its real box is below conf), thruster and panel are
    assert f.classes[2:].tolist() == [0, 3, 2] and np.allclose(f.scores[2:], [0.35, 0.3, 0.2])
