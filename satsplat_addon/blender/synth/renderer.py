"""A target (spacecraft design or CAD model) in its own Blender scene, rendered frame by frame.

``BlenderSceneRenderer`` implements ``synth.render_api.SceneRenderer``: per frame a beauty
render (PNG, the spec's Cycles settings) and a mask render (the exact object-index and
position passes, see ``cycles.set_mask``). Everything it creates lives in a new scene and is
removed by ``close()``, so it can run inside a user's open file.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import tempfile
from pathlib import Path

import bpy
import numpy as np

from ...cameras import Camera
from ...errors import SatSplatError
from ...io.images import read_image
from ...synth.cad_labels import load_label_map
from ...synth.design import SpacecraftDesign
from ...synth.lighting import Lighting
from ...synth.render_api import FrameRender, MaskRender
from ...synth.render_settings import RenderSettings
from ...synth.scene_spec import TargetSpec
from ..camera_sync import apply_camera
from . import cycles, passes
from .cad import import_cad
from .mesh_objects import world_triangles
from .spacecraft import build_spacecraft
from .world import Lights, setup_world


@contextlib.contextmanager
def _quiet_stdout(quiet: bool):
    """Silence Blender's per-render chatter ("Fra:1 Mem:...", "Saved: ...") on file descriptor 1."""
    if not quiet:
        yield
        return
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def _world_key(lighting: Lighting) -> tuple:
    """What the world shader depends on (a change rebuilds it)."""
    return (lighting.stars, lighting.star_seed, lighting.earth_visible, lighting.earth_radius_deg,
            lighting.earth_brightness, tuple(lighting.earth_direction) if lighting.earth_visible else None)


class BlenderSceneRenderer:
    def __init__(self, target: TargetSpec, design: SpacecraftDesign | None, settings: RenderSettings,
                 lighting: Lighting | None = None, quiet: bool = True):
        self.settings = settings
        self.quiet = quiet
        self._tmp = Path(tempfile.mkdtemp(prefix="satsplat-synth-"))
        self._before = {kind: set(getattr(bpy.data, kind)) for kind in
                        ("objects", "meshes", "materials", "lights", "cameras", "worlds", "node_groups",
                         "collections", "images", "actions")}
        self.scene = bpy.data.scenes.new("SatSplat synth")
        self.collection = bpy.data.collections.new("SatSplat target")
        self.scene.collection.children.link(self.collection)
        self.report: dict = {}
        try:
            if target.kind == "design":
                if design is None:
                    raise SatSplatError("a design target needs its design")
                self.instances, self._objects = build_spacecraft(design, self.collection)
            else:
                label_map = load_label_map(target.labels_path)
                self.instances, self._objects, self.report = import_cad(target.cad_path, label_map, self.collection)
            cam_data = bpy.data.cameras.new("satsplat_camera")
            cam_data.clip_start = 0.05
            cam_data.clip_end = 1.0e5
            self.camera = bpy.data.objects.new("satsplat_camera", cam_data)
            self.camera.rotation_mode = "QUATERNION"
            self.scene.collection.objects.link(self.camera)
            self.scene.camera = self.camera
            self.lights = Lights(self.scene.collection)
            self._world_lighting = lighting or Lighting()
            setup_world(self.scene, self._world_lighting)
            self.info = cycles.configure_common(self.scene, settings)
            passes.setup_pass_outputs(self.scene, self._tmp)
            self.scene.frame_set(1)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ geometry
    def triangles(self) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        dg = bpy.context.evaluated_depsgraph_get() if self.scene is bpy.context.scene else None
        if dg is None:
            dg = self.scene.view_layers[0].depsgraph
            dg.update()
        return {i: world_triangles(objs, dg) for i, objs in self._objects.items()}

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        V = np.concatenate([v for v, _ in self.triangles().values() if len(v)])
        return V.min(axis=0), V.max(axis=0)

    # ------------------------------------------------------------------ rendering
    def _render(self, write_still: bool) -> None:
        with _quiet_stdout(self.quiet):
            result = bpy.ops.render.render(write_still=write_still, scene=self.scene.name)
        if "FINISHED" not in result:
            raise SatSplatError(f"Blender render failed ({result})")

    def _place_camera(self, camera: Camera, motion_to: Camera | None) -> None:
        cam = self.camera
        if cam.animation_data is not None:
            cam.animation_data_clear()
        apply_camera(cam, camera, self.scene)
        if motion_to is not None and self.settings.motion_blur > 0:
            q0 = cam.matrix_world.to_quaternion()
            cam.rotation_quaternion = q0
            cam.keyframe_insert("location", frame=1)
            cam.keyframe_insert("rotation_quaternion", frame=1)
            apply_camera(cam, motion_to, self.scene)
            q1 = cam.matrix_world.to_quaternion()
            if q0.dot(q1) < 0:
                q1.negate()
            cam.rotation_quaternion = q1
            cam.keyframe_insert("location", frame=2)
            cam.keyframe_insert("rotation_quaternion", frame=2)
            self.scene.frame_set(1)

    def render(self, camera: Camera, lighting: Lighting, motion_to: Camera | None = None) -> FrameRender:
        if (camera.width, camera.height) != (self.settings.width, self.settings.height):
            raise SatSplatError(f"camera {camera.name!r} is {camera.width}x{camera.height}, the render settings "
                                f"{self.settings.width}x{self.settings.height}")
        if _world_key(lighting) != _world_key(self._world_lighting):
            old = self.scene.world
            self._world_lighting = lighting
            setup_world(self.scene, lighting)
            if old is not None and old.users == 0:
                bpy.data.worlds.remove(old)
        self.lights.apply(lighting, camera)
        self._place_camera(camera, motion_to)
        beauty = self._tmp / "beauty.png"
        self.scene.render.filepath = str(beauty)
        cycles.set_beauty(self.scene, self.settings)
        self._render(write_still=True)
        rgb = np.round(read_image(beauty) * 255.0).astype(np.uint8)
        index, position = self._mask_passes()
        return FrameRender(rgb, index, position)

    def _mask_passes(self) -> tuple[np.ndarray, np.ndarray]:
        cycles.set_mask(self.scene)
        self._render(write_still=False)
        index = passes.read_exr(passes.pass_path(self._tmp, "IndexOB"))[..., 0]
        position = passes.read_exr(passes.pass_path(self._tmp, "Position"))[..., :3]
        return np.rint(index).astype(np.int32), position.astype(np.float32)

    def render_mask(self, camera: Camera) -> MaskRender:
        """Only the exact passes of ``camera``'s view (object index, world position), no beauty render:
        what the labels need (lighting does not enter), at a fraction of a frame's cost."""
        if (camera.width, camera.height) != (self.settings.width, self.settings.height):
            raise SatSplatError(f"camera {camera.name!r} is {camera.width}x{camera.height}, the render settings "
                                f"{self.settings.width}x{self.settings.height}")
        self._place_camera(camera, None)
        return MaskRender(*self._mask_passes())

    # ------------------------------------------------------------------ cleanup
    def close(self) -> None:
        scene = getattr(self, "scene", None)
        if scene is not None:
            self.scene = None
            bpy.data.scenes.remove(scene)
        for kind, before in getattr(self, "_before", {}).items():
            coll = getattr(bpy.data, kind)
            for block in [b for b in coll if b not in before]:
                coll.remove(block)
        tmp = getattr(self, "_tmp", None)
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
            self._tmp = None


def make_renderer(target: TargetSpec, design: SpacecraftDesign | None, settings: RenderSettings) -> BlenderSceneRenderer:
    """The factory the core builders take (``synth.scene_builder.build_scene``)."""
    return BlenderSceneRenderer(target, design, settings)

