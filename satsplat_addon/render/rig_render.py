"""Render a model from many cameras to disk: resumable, atomic, with progress.

Each camera gives ``<out_dir>/<stem of camera.name>.png``, an RGBA PNG: RGB is the render
composited over the background colour (exactly ``RenderOutput.rgb``, what a detector sees) and
A is the accumulated opacity ``1 - T_final`` (a soft object mask). With ``depth`` it also gives
``<stem>.depth.npz`` (``depth``: the expected view-space depth, ``RenderOutput.expected_depth``,
float32, 0 where nothing is hit; :func:`read_depth`), what registration through depth needs
(``SatSplatParams(registration="depth")``). Files are written atomically
and recorded in the folder's :class:`~satsplat_addon.io.cache.Manifest` under a fingerprint of
the model (file digest, or a digest of its tensors), the camera (intrinsics, size, pose) and the
render settings, so a rerun skips every image that is already up to date.

The model is a :class:`~..gaussians.model.GaussianModel` (torch) or a
:class:`~..gaussians.arrays.GaussianArrays` (numpy), which renders on the compiled CPU
rasterizer without torch (inside Blender); both give the same files and the same fingerprints.
"""

from __future__ import annotations

import hashlib
import io
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cameras import Camera
from ..errors import SatSplatError
from ..gaussians.arrays import GaussianArrays
from ..io.atomic import write_bytes
from ..io.cache import Manifest, fingerprint
from ..io.images import write_image
from ..io.progress import ProgressCallback, track
from .backends import check_backend

#: Bump when the renderer's output changes, so cached images are redone.
RENDERER_VERSION = "inria-1"
MANIFEST_SAVE_S = 1.0


@dataclass
class RigRenderResult:
    rendered: list[Path] = field(default_factory=list)
    skipped: list[Path] = field(default_factory=list)  # already up to date
    removed: list[str] = field(default_factory=list)  # renders of cameras no longer asked for (``prune``)

    @property
    def paths(self) -> list[Path]:
        return sorted(self.rendered + self.skipped)


def model_digest(model) -> str:
    """SHA-256 of the model's parameters as float32 (for models that did not come from a file);
    a ``GaussianModel`` and the ``GaussianArrays`` of the same values give the same digest."""
    h = hashlib.sha256()
    for name, value in model.numpy().items():
        a = np.ascontiguousarray(value, dtype=np.float32)
        h.update(name.encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def output_name(camera: Camera) -> str:
    """``frame_00000_r003.png`` for a camera named ``frame_00000_r003.png`` (or ``.jpg``, or no extension)."""
    stem = Path(camera.name).stem if camera.name else ""
    if not stem:
        raise SatSplatError("a camera has no name; cannot name its render")
    return f"{stem}.png"


def depth_name(camera: Camera) -> str:
    """``frame_00000_r003.depth.npz``: the depth beside the render ``frame_00000_r003.png``."""
    return output_name(camera)[:-len(".png")] + ".depth.npz"


def write_depth(path: Path, depth) -> None:
    buf = io.BytesIO()
    np.savez_compressed(buf, depth=np.asarray(depth, dtype=np.float32))
    write_bytes(path, buf.getvalue())


def read_depth(path: str | os.PathLike) -> np.ndarray:
    """The (H, W) float32 expected depth :func:`render_rig` wrote with ``depth=True``."""
    try:
        with np.load(path) as z:
            d = np.asarray(z["depth"], dtype=np.float32)
    except FileNotFoundError:
        raise SatSplatError("no depth for this render: render the rig with depth", path) from None
    except Exception as e:  # a damaged or foreign file (zip, pickle, key errors)
        raise SatSplatError(f"not a depth file of satsplat render ({type(e).__name__})", path) from None
    if d.ndim != 2 or not np.all(np.isfinite(d)) or np.any(d < 0):
        raise SatSplatError("depth file holds no (H, W) map of finite non-negative depths", path)
    return d


def _camera_record(cam: Camera) -> dict:
    return {"K": [cam.fx, cam.fy, cam.cx, cam.cy], "size": [cam.width, cam.height], "R": cam.R, "t": cam.t}


def render_rig(model, cameras, out_dir: str | os.PathLike, *, background=(0.0, 0.0, 0.0),
               sh_degree: int | None = None, model_id: str | None = None, device=None,
               progress: ProgressCallback | None = None, backend: str = "auto", executor=None,
               block: int = 8, prune: bool = False, depth: bool = False) -> RigRenderResult:
    """Render ``model`` from every camera into ``out_dir`` (module docstring); returns what was
    rendered and what was skipped as up to date. ``model_id`` identifies the model for the resume
    cache (pass the PLY's file digest); by default it is a digest of the tensors. ``device``: where
    to render (default: the model's device). ``backend``: the rasterizer (:mod:`.backends`; every
    backend gives the same image, so the resume cache does not record it). ``executor``
    (:mod:`.executors`, default in process) renders the out-of-date cameras in blocks of
    ``block``; the images and the manifest are the same files whichever executor renders.
    ``prune``: remove the recorded renders of cameras that are not in ``cameras`` (the folder
    then holds this rig's renders only). ``depth``: also write each camera's ``.depth.npz`` (a
    camera whose image is up to date but whose depth is not is rendered again)."""
    cameras = list(cameras)
    out = Path(out_dir)
    names = [output_name(c) for c in cameras]
    dnames = [depth_name(c) for c in cameras]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SatSplatError(f"several cameras would write the same file: {dup[:5]}", out)
    check_backend(backend)
    if isinstance(model, GaussianArrays):
        if device is not None and str(device) != "cpu":
            raise SatSplatError(f"a numpy model renders on the CPU only, not on {device}")
        if backend == "torch":
            raise SatSplatError("the torch backend renders a GaussianModel; this model is numpy arrays "
                                "(read it with read_ply, or choose the numba backend)")
    elif device is not None:
        model = model.to(device=device)
    settings = {"background": [float(v) for v in background], "sh_degree": sh_degree, "renderer": RENDERER_VERSION}
    mid = model_id or model_digest(model)
    out.mkdir(parents=True, exist_ok=True)
    manifest = Manifest(out)
    result = RigRenderResult()
    if prune:
        result.removed = manifest.forget(sorted(set(manifest.names()) - set(names) - set(dnames)))

    def fresh(name: str, dname: str, fp: str) -> bool:
        return manifest.is_fresh(name, fp) and (not depth or manifest.is_fresh(dname, fp))

    if executor is None:
        saved = time.monotonic()
        try:
            for cam, name, dname in track(list(zip(cameras, names, dnames)), desc="render", callback=progress):
                fp = fingerprint(mid, _camera_record(cam), settings)
                path = out / name
                if fresh(name, dname, fp):
                    result.skipped.append(path)
                    continue
                _render_one(model, cam, path, background, sh_degree, backend, out / dname if depth else None)
                # the manifest is rewritten about once a second, not per image (it grows with the rig);
                # a kill loses at most that second's records, whose renders are redone identically
                due = time.monotonic() - saved > MANIFEST_SAVE_S
                if depth:
                    manifest.record(dname, fp, save=False)
                manifest.record(name, fp, save=due)
                if due:
                    saved = time.monotonic()
                result.rendered.append(path)
        finally:
            if result.rendered:
                manifest.save()
        return result
    todo = []
    for cam, name, dname in zip(cameras, names, dnames):
        fp = fingerprint(mid, _camera_record(cam), settings)
        if fresh(name, dname, fp):
            result.skipped.append(out / name)
        else:
            todo.append((cam, name, fp))
    blocks = [todo[i:i + block] for i in range(0, len(todo), max(1, block))]
    shared = (model, str(out), tuple(float(v) for v in background), sh_degree, backend, bool(depth))
    done = 0
    for names_done in track(executor.map(_render_block, shared, [[c for c, _, _ in b] for b in blocks]),
                            total=len(blocks), desc="render", callback=_per_block(progress, blocks, len(todo))):
        for name in names_done:  # in camera order: the manifest is the in-process run's file
            if depth:
                manifest.record(name[:-len(".png")] + ".depth.npz", todo[done][2], save=False)
            manifest.record(name, todo[done][2], save=False)
            result.rendered.append(out / name)
            done += 1
        manifest.save()
    return result


def _per_block(progress, blocks, total):
    """Report progress in cameras when the executor reports blocks."""
    if progress is None:
        return None
    sizes = [len(b) for b in blocks]

    def callback(done_blocks, _):
        return progress(sum(sizes[:done_blocks]), total)
    return callback


def _render_one(model, cam, path: Path, background, sh_degree, backend, depth_path: Path | None = None) -> None:
    if isinstance(model, GaussianArrays):
        from .cpu_forward import render_arrays

        image = render_arrays(model, cam, background=background, sh_degree=sh_degree)
        if depth_path is not None:
            write_depth(depth_path, image.expected_depth)
        write_image(path, image.rgb, alpha=image.alpha)
        return
    import torch

    from .renderer import render

    with torch.inference_mode():
        image = render(model, cam, background=background, sh_degree=sh_degree, backend=backend,
                       return_depth=depth_path is not None)
    if depth_path is not None:
        write_depth(depth_path, image.expected_depth.cpu().numpy())
    write_image(path, image.rgb.cpu().numpy(), alpha=image.alpha.cpu().numpy())


def _render_block(shared, cameras) -> list[str]:
    """One executor task: render ``cameras`` to their files (written atomically); their names."""
    model, out, background, sh_degree, backend, depth = shared
    names = []
    for cam in cameras:
        name = output_name(cam)
        _render_one(model, cam, Path(out) / name, background, sh_degree, backend,
                    Path(out) / depth_name(cam) if depth else None)
        names.append(name)
    return names
