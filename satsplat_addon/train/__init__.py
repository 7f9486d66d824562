"""Learning a 3DGS model from posed images (INRIA's recipe on the embedded renderer, CPU or CUDA)."""

from .config import TrainConfig
from .data import SceneData, View, load_scene_data
from .quality import ImageQuality, evaluate, lpips_status
from .losses import l1_loss, photometric_loss, psnr, ssim
from .trainer import GaussianTrainResult, Trainer, resume_config, train

__all__ = ["TrainConfig", "SceneData", "View", "load_scene_data", "ImageQuality", "evaluate", "lpips_status",
           "l1_loss", "photometric_loss", "psnr", "ssim", "GaussianTrainResult", "Trainer", "resume_config", "train"]
