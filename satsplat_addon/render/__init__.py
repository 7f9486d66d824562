"""The embedded 3DGS renderer: INRIA's pass, differentiable; compiled (numba) on the CPU, torch anywhere.

Names are loaded on first use: :func:`render_arrays` (and :func:`render_rig` given
:class:`~satsplat_addon.gaussians.GaussianArrays`) render without torch, on the compiled
rasterizer, where torch is not installed (inside Blender).
"""

from ..lazy_exports import lazy_exports

_WHERE = {
    "render": "renderer", "RenderOutput": "renderer", "BLOCK_SIZE": "renderer",
    "render_rig": "rig_render", "RigRenderResult": "rig_render", "model_digest": "rig_render",
    "output_name": "rig_render",
    "render_arrays": "cpu_forward", "ArrayRender": "cpu_forward",
}

__all__ = sorted(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
