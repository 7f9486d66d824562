"""Learning a 3DGS model from posed images (INRIA's recipe on the embedded renderer, CPU or CUDA).

``TrainConfig`` imports without torch (the Blender panel and the CLI take their defaults from
it); everything else loads torch and is imported on first use.
"""

from importlib import import_module

from .config import TrainConfig

_LAZY = {
    "SceneData": "data", "View": "data", "load_scene_data": "data",
    "ImageQuality": "quality", "evaluate": "quality", "lpips_status": "quality",
    "l1_loss": "losses", "photometric_loss": "losses", "psnr": "losses", "ssim": "losses",
    "GaussianTrainResult": "trainer", "Trainer": "trainer", "resume_config": "trainer", "train": "trainer",
}

__all__ = ["TrainConfig", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
