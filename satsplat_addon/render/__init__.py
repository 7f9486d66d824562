"""The embedded 3DGS renderer: INRIA's pass, differentiable; compiled (numba) on the CPU, torch anywhere."""

from .renderer import BLOCK_SIZE, RenderOutput, render
from .rig_render import RigRenderResult, model_digest, output_name, render_rig

__all__ = ["render", "RenderOutput", "BLOCK_SIZE", "render_rig", "RigRenderResult", "model_digest", "output_name"]
