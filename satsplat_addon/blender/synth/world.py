"""Space lighting in Blender: a black world (optional star field and Earth disc) and sun lamps.

The sun is a sun lamp whose +Z axis points at the sun (light travels along -Z) with the
spec's angular diameter; the Earth-albedo fill is a second, broad (120 deg), bluish sun lamp
pointing from the Earth. Stars and the Earth disc are seen by camera rays only (they light
nothing; the fill lamp stands for the Earth's light).
"""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Matrix

from ...cameras import Camera
from ...synth.lighting import Lighting, sun_direction

EARTH_COLOR = (0.55, 0.65, 0.85)


def setup_world(scene, lighting: Lighting) -> "bpy.types.World":
    world = bpy.data.worlds.new(f"{scene.name}_world")
    nt = world.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputWorld")
    black = nt.nodes.new("ShaderNodeBackground")
    black.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    black.inputs["Strength"].default_value = 0.0
    if not lighting.stars and not lighting.earth_visible:
        nt.links.new(black.outputs["Background"], out.inputs["Surface"])
        scene.world = world
        return world
    coord = nt.nodes.new("ShaderNodeTexCoord")  # in a world shader, Generated is the ray direction
    seen = black.outputs["Background"]
    if lighting.stars:
        seen = _star_field(nt, coord, black, lighting.star_seed)
    if lighting.earth_visible:
        seen = _earth_disc(nt, coord, seen, lighting)
    path = nt.nodes.new("ShaderNodeLightPath")
    mix = nt.nodes.new("ShaderNodeMixShader")
    nt.links.new(path.outputs["Is Camera Ray"], mix.inputs["Factor"])
    nt.links.new(black.outputs["Background"], mix.inputs[1])
    nt.links.new(seen, mix.inputs[2])
    nt.links.new(mix.outputs["Shader"], out.inputs["Surface"])
    scene.world = world
    return world


def _star_field(nt, coord, black, star_seed: int):
    """A sparse star field (Voronoi feature points above a threshold) over black."""
    vor = nt.nodes.new("ShaderNodeTexVoronoi")
    vor.voronoi_dimensions = "4D"  # W (the 4th coordinate) picks the star field
    vor.inputs["Scale"].default_value = 180.0
    vor.inputs["W"].default_value = float(star_seed % 1000)
    nt.links.new(coord.outputs["Generated"], vor.inputs["Vector"])
    # a star where the cell's random colour passes a threshold and we are near its feature point
    sep = nt.nodes.new("ShaderNodeSeparateColor")
    nt.links.new(vor.outputs["Color"], sep.inputs["Color"])
    pick = nt.nodes.new("ShaderNodeMath")
    pick.operation = "GREATER_THAN"
    pick.inputs[1].default_value = 0.93
    nt.links.new(sep.outputs["Red"], pick.inputs[0])
    near = nt.nodes.new("ShaderNodeMath")
    near.operation = "LESS_THAN"
    near.inputs[1].default_value = 0.09
    nt.links.new(vor.outputs["Distance"], near.inputs[0])
    star = nt.nodes.new("ShaderNodeMath")
    star.operation = "MULTIPLY"
    nt.links.new(pick.outputs[0], star.inputs[0])
    nt.links.new(near.outputs[0], star.inputs[1])
    bright = nt.nodes.new("ShaderNodeMath")
    bright.operation = "MULTIPLY_ADD"
    nt.links.new(sep.outputs["Green"], bright.inputs[0])
    bright.inputs[1].default_value = 6.0
    bright.inputs[2].default_value = 1.0
    strength = nt.nodes.new("ShaderNodeMath")
    strength.operation = "MULTIPLY"
    nt.links.new(star.outputs[0], strength.inputs[0])
    nt.links.new(bright.outputs[0], strength.inputs[1])
    emit = nt.nodes.new("ShaderNodeBackground")
    emit.inputs["Color"].default_value = (1.0, 0.97, 0.92, 1.0)
    nt.links.new(strength.outputs[0], emit.inputs["Strength"])
    return emit.outputs["Background"]


def _earth_disc(nt, coord, behind, lighting: Lighting):
    """The Earth seen by camera rays: a disc of ``earth_radius_deg`` around ``earth_direction``,
    ocean blue under noise clouds, in front of ``behind`` (the stars or black)."""
    norm = nt.nodes.new("ShaderNodeVectorMath")
    norm.operation = "NORMALIZE"
    nt.links.new(coord.outputs["Generated"], norm.inputs[0])
    dot = nt.nodes.new("ShaderNodeVectorMath")
    dot.operation = "DOT_PRODUCT"
    nt.links.new(norm.outputs["Vector"], dot.inputs[0])
    dot.inputs[1].default_value = tuple(lighting.earth_direction)
    inside = nt.nodes.new("ShaderNodeMath")
    inside.operation = "GREATER_THAN"
    inside.inputs[1].default_value = float(np.cos(np.radians(lighting.earth_radius_deg)))
    nt.links.new(dot.outputs["Value"], inside.inputs[0])
    noise = nt.nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = 3.0 + (lighting.star_seed % 7)
    noise.inputs["Detail"].default_value = 8.0
    noise.inputs["Roughness"].default_value = 0.6
    noise.noise_dimensions = "4D"  # W picks the cloud pattern
    noise.inputs["W"].default_value = float(lighting.star_seed % 997)
    nt.links.new(norm.outputs["Vector"], noise.inputs["Vector"])
    ramp = nt.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].position = 0.5
    ramp.color_ramp.elements[0].color = (0.01, 0.04, 0.14, 1.0)
    ramp.color_ramp.elements[1].position = 0.62
    ramp.color_ramp.elements[1].color = (0.8, 0.82, 0.85, 1.0)
    nt.links.new(noise.outputs["Factor"], ramp.inputs["Fac"])
    earth = nt.nodes.new("ShaderNodeBackground")
    earth.inputs["Strength"].default_value = float(lighting.earth_brightness)
    nt.links.new(ramp.outputs["Color"], earth.inputs["Color"])
    mix = nt.nodes.new("ShaderNodeMixShader")
    nt.links.new(inside.outputs[0], mix.inputs["Factor"])
    nt.links.new(behind, mix.inputs[1])
    nt.links.new(earth.outputs["Background"], mix.inputs[2])
    return mix.outputs["Shader"]


def _sun(name: str, collection) -> "bpy.types.Object":
    data = bpy.data.lights.new(name, type="SUN")
    obj = bpy.data.objects.new(name, data)
    collection.objects.link(obj)
    return obj


def _point_along(obj, direction) -> None:
    z = np.asarray(direction, dtype=np.float64)
    z = z / np.linalg.norm(z)
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    M = np.eye(4)
    M[:3, :3] = np.stack([x, y, z], axis=1)
    obj.matrix_world = Matrix(M.tolist())


class Lights:
    """The sun and the Earth fill of one scene."""

    def __init__(self, collection):
        self.sun = _sun("satsplat_sun", collection)
        self.fill = _sun("satsplat_earth_albedo", collection)

    def apply(self, lighting: Lighting, camera: Camera) -> None:
        s = self.sun.data
        s.energy = lighting.sun_strength
        s.angle = np.radians(lighting.sun_angle_deg)
        s.color = (1.0, 1.0, 1.0)
        _point_along(self.sun, sun_direction(lighting, camera))
        f = self.fill.data
        f.energy = lighting.earth_albedo
        f.angle = np.radians(120.0)
        f.color = EARTH_COLOR
        self.fill.hide_render = lighting.earth_albedo <= 0
        _point_along(self.fill, lighting.earth_direction)

    def objects(self) -> list:
        return [self.sun, self.fill]
