"""Blender scene <-> core data: the real cameras, the rig's cameras, collections we own."""

from __future__ import annotations

import bpy

from .camera_sync import camera_from_object, new_camera_object
from .props import INDEX, PARENT, RIG_COLLECTION, ROLE


def ensure_collection(name: str, parent=None):
    col = bpy.data.collections.get(name)
    if col is None:
        col = bpy.data.collections.new(name)
    parent = parent or bpy.context.scene.collection
    if col.name not in parent.children:
        parent.children.link(col)
    return col


def clear_collection(col) -> None:
    """Remove every object (and camera data) in ``col`` and its child collections, then the children."""
    for child in list(col.children):
        clear_collection(child)
        bpy.data.collections.remove(child)
    for obj in list(col.objects):
        remove_object(obj)


def objects_with_role(role: str):
    objs = [o for o in bpy.data.objects if o.get(ROLE) == role and o.type == "CAMERA"]
    return sorted(objs, key=lambda o: (o.get(PARENT, -1), o.get(INDEX, 0), o.name))


def real_camera_objects():
    return objects_with_role("real")


def real_cameras(scene=None):
    """The imported real cameras as core Cameras, in import order (names are image names)."""
    return [camera_from_object(o, scene, name=o.get("satsplat_image", o.name)) for o in real_camera_objects()]


def add_cameras(cams, collection, role: str, scene=None, parents=None):
    objs = []
    for i, cam in enumerate(cams):
        obj = new_camera_object(cam, collection, scene)
        obj[ROLE] = role
        obj[INDEX] = i
        obj["satsplat_image"] = cam.name
        if parents is not None:
            obj[PARENT] = int(parents[i])
        objs.append(obj)
    return objs


def rig_collection():
    return bpy.data.collections.get(RIG_COLLECTION)


def remove_object(obj) -> None:
    data = obj.data
    bpy.data.objects.remove(obj, do_unlink=True)
    if data is not None and data.users == 0:
        if isinstance(data, bpy.types.Camera):
            bpy.data.cameras.remove(data)
        elif isinstance(data, bpy.types.Mesh):
            bpy.data.meshes.remove(data)


def sync_rig_cameras(cams, parents, collections, scene=None) -> list:
    """Make the rig's camera objects exactly ``cams`` (``parents[i]``: the global index of camera
    i's real camera, ``collections[i]``: where it goes), reusing objects by camera name.

    Reuse keeps a live preview cheap: a changed radius moves the existing objects instead of
    deleting and creating hundreds of them.
    """
    from .camera_sync import apply_camera

    existing = {o.get("satsplat_image", o.name): o for o in objects_with_role("rig")}
    objs = []
    for i, (cam, parent, col) in enumerate(zip(cams, parents, collections)):
        obj = existing.pop(cam.name, None)
        if obj is None:
            obj = new_camera_object(cam, col, scene)
            obj[ROLE] = "rig"
            obj["satsplat_image"] = cam.name
        else:
            apply_camera(obj, cam, scene, set_render=False)
            if col not in obj.users_collection:
                for other in list(obj.users_collection):
                    other.objects.unlink(obj)
                col.objects.link(obj)
        obj[INDEX] = i
        obj[PARENT] = int(parent)
        objs.append(obj)
    for obj in existing.values():
        remove_object(obj)
    return objs
