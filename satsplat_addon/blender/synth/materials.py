"""Shader node trees for ``synth.materials.MaterialSpec`` (Cycles, Principled BSDF).

MLI foil: metallic, a crinkled bump from distorted noise in object space, slight colour
mottling. Solar cells and radiator tiles: a Brick texture used as a grid (no offset) -- on
each panel's 0..1 UVs for cells (``rows x cols`` cells with gap lines), on the metric face
UVs for radiator tiles. The rest: plain Principled BSDF.
"""

from __future__ import annotations

import bpy

from ...synth.materials import MaterialSpec


def _socket(sockets, identifier: str):
    """A socket by identifier (the Mix node has several sockets named "A", "B", "Result")."""
    return next(s for s in sockets if s.identifier == identifier)


def _principled(nt):
    nodes = nt.nodes
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    bsdf = nodes.new("ShaderNodeBsdfPrincipled")
    nt.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return bsdf


def _grid(nt, vector_socket, rows: float, cols: float, gap: float, color, gap_color, variation: float = 0.15):
    """A Brick texture as a rows x cols grid over a unit square; returns its Color output."""
    brick = nt.nodes.new("ShaderNodeTexBrick")
    brick.offset = 0.0
    brick.squash = 1.0
    brick.inputs["Scale"].default_value = 1.0
    brick.inputs["Brick Width"].default_value = 1.0 / max(cols, 1)
    brick.inputs["Row Height"].default_value = 1.0 / max(rows, 1)
    brick.inputs["Mortar Size"].default_value = gap / max(rows, cols, 1)
    brick.inputs["Mortar Smooth"].default_value = 0.0
    brick.inputs["Bias"].default_value = 0.0
    c2 = tuple(min(1.0, c * (1.0 + variation)) for c in color)
    brick.inputs["Color1"].default_value = (*color, 1.0)
    brick.inputs["Color2"].default_value = (*c2, 1.0)
    brick.inputs["Mortar"].default_value = (*gap_color, 1.0)
    nt.links.new(vector_socket, brick.inputs["Vector"])
    return brick


def build_material(spec: MaterialSpec, name: str) -> "bpy.types.Material":
    mat = bpy.data.materials.new(name)
    nt = mat.node_tree
    bsdf = _principled(nt)
    bsdf.inputs["Base Color"].default_value = (*spec.color, 1.0)
    bsdf.inputs["Roughness"].default_value = spec.roughness
    bsdf.inputs["Metallic"].default_value = spec.metallic
    coord = nt.nodes.new("ShaderNodeTexCoord")
    if spec.bump > 0:  # crinkled foil
        noise = nt.nodes.new("ShaderNodeTexNoise")
        noise.inputs["Scale"].default_value = 9.0
        noise.inputs["Detail"].default_value = 6.0
        noise.inputs["Roughness"].default_value = 0.6
        noise.inputs["Distortion"].default_value = 1.2
        nt.links.new(coord.outputs["Object"], noise.inputs["Vector"])
        bump = nt.nodes.new("ShaderNodeBump")
        bump.inputs["Strength"].default_value = min(1.0, spec.bump)
        bump.inputs["Distance"].default_value = 0.02
        nt.links.new(noise.outputs["Factor"], bump.inputs["Height"])
        nt.links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
        mix = nt.nodes.new("ShaderNodeMix")
        mix.data_type = "RGBA"
        mix.blend_type = "MULTIPLY"
        _socket(mix.inputs, "Factor_Float").default_value = 0.25
        _socket(mix.inputs, "A_Color").default_value = (*spec.color, 1.0)
        nt.links.new(noise.outputs["Color"], _socket(mix.inputs, "B_Color"))
        nt.links.new(_socket(mix.outputs, "Result_Color"), bsdf.inputs["Base Color"])
    pat = spec.pattern
    if spec.kind == "solar_cells" and pat:
        grid = _grid(nt, coord.outputs["UV"], pat["rows"], pat["cols"], pat["gap"], spec.color, pat["gap_color"])
        nt.links.new(grid.outputs["Color"], bsdf.inputs["Base Color"])
        bsdf.inputs["Coat Weight"].default_value = 0.3  # cover glass
        bsdf.inputs["Coat Roughness"].default_value = 0.05
    elif spec.kind in ("radiator", "osr_mirror") and pat:
        mapping = nt.nodes.new("ShaderNodeMapping")
        mapping.inputs["Scale"].default_value = (1 / 0.6, 1 / 0.6, 1.0)  # a 0.6 m tile repeat of the grid
        nt.links.new(coord.outputs["UV"], mapping.inputs["Vector"])
        grid = _grid(nt, mapping.outputs["Vector"], pat["rows"] / 2, pat["cols"] / 2, pat["gap"], spec.color,
                     pat["gap_color"], variation=0.03)
        nt.links.new(grid.outputs["Color"], bsdf.inputs["Base Color"])
    return mat
