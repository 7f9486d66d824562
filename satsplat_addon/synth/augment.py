"""Image degradations for detector datasets, applied to a rendered 8-bit frame (numpy + OpenCV).

What a real inspection camera adds to a clean render, and the paper's training augmentations,
each with its own probability (``ImageAugment``; all seeded per image):

* exposure error: a gain of 2^U(-1.2, 1.0) and a gamma of U(0.75, 1.35);
* vignetting: brightness falling to 1 - U(0.2, 0.6) at the corners;
* motion blur: a line kernel of 3-9 px at a random angle; Gaussian blur: sigma 0.5-1.5 px;
* sensor noise: shot + read noise (``synth.noise``), read sigma 1-6 levels;
* salt-and-pepper: 0.05-0.6 % of the pixels set to black or white;
* JPEG: re-encoded at quality 30-90;
* cutout: 1-3 rectangles of 5-20 % of the image side filled with grey, black or noise.

Labels are unchanged by all of them (as in the paper's cutout: a box stays when part of its
object is hidden). Shear and rotation change the boxes; they are left to the trainer's own
geometric augmentation (``satsplat train-detector``'s defaults), which is cheaper.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..errors import SatSplatError
from .noise import add_sensor_noise

_STEPS = ("exposure", "vignette", "motion_blur", "blur", "noise", "salt_pepper", "jpeg", "cutout")


@dataclass(frozen=True)
class ImageAugment:
    exposure: float = 0.0
    vignette: float = 0.0
    motion_blur: float = 0.0
    blur: float = 0.0
    noise: float = 0.0
    salt_pepper: float = 0.0
    jpeg: float = 0.0
    cutout: float = 0.0

    def __post_init__(self) -> None:
        for k in _STEPS:
            v = getattr(self, k)
            if not (0.0 <= float(v) <= 1.0):
                raise SatSplatError(f"augmentation probability {k} must be in [0, 1], got {v}")

    @property
    def active(self) -> bool:
        return any(getattr(self, k) > 0 for k in _STEPS)

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict) -> "ImageAugment":
        try:
            return cls(**d)
        except TypeError as e:
            raise SatSplatError(f"malformed augmentation record: {e}") from None


#: The part-library datasets' mix (``--augment varied``).
VARIED = ImageAugment(exposure=0.5, vignette=0.25, motion_blur=0.15, blur=0.15, noise=0.5, salt_pepper=0.1,
                      jpeg=0.3, cutout=0.15)
PRESETS = {"none": ImageAugment(), "varied": VARIED}


def augment_image(rgb: np.ndarray, aug: ImageAugment, rng: np.random.Generator) -> tuple[np.ndarray, list[str]]:
    """The degraded image (uint8, same shape) and the names of the steps applied, in order."""
    import cv2

    img = np.asarray(rgb, dtype=np.uint8)
    H, W = img.shape[:2]
    done: list[str] = []
    draws = {k: rng.random() for k in _STEPS}  # one draw per step: the choice of one never shifts another
    if draws["exposure"] < aug.exposure:
        gain, gamma = 2.0 ** rng.uniform(-1.2, 1.0), rng.uniform(0.75, 1.35)
        f = np.clip((img.astype(np.float64) / 255.0 * gain), 0, 1) ** gamma
        img = np.round(f * 255).astype(np.uint8)
        done.append("exposure")
    if draws["vignette"] < aug.vignette:
        y, x = np.mgrid[0:H, 0:W]
        r2 = ((x - W / 2) / (W / 2)) ** 2 + ((y - H / 2) / (H / 2)) ** 2
        fall = 1.0 - rng.uniform(0.2, 0.6) * np.clip(r2 / 2.0, 0, 1)
        img = np.round(img * fall[..., None]).astype(np.uint8)
        done.append("vignette")
    if draws["motion_blur"] < aug.motion_blur:
        n = int(rng.integers(3, 10))
        k = np.zeros((n, n), np.float32)
        k[n // 2, :] = 1.0
        M = cv2.getRotationMatrix2D(((n - 1) / 2, (n - 1) / 2), float(rng.uniform(0, 180)), 1.0)
        k = cv2.warpAffine(k, M, (n, n))
        k /= max(k.sum(), 1e-6)
        img = cv2.filter2D(img, -1, k, borderType=cv2.BORDER_REPLICATE)
        done.append("motion_blur")
    if draws["blur"] < aug.blur:
        img = cv2.GaussianBlur(img, (0, 0), float(rng.uniform(0.5, 1.5)))
        done.append("blur")
    if draws["noise"] < aug.noise:
        img = add_sensor_noise(img, float(rng.uniform(1.0, 6.0)), rng)
        done.append("noise")
    if draws["salt_pepper"] < aug.salt_pepper:
        frac = rng.uniform(0.0005, 0.006)
        mask = rng.random((H, W)) < frac
        img = img.copy()
        img[mask] = np.where(rng.random((int(mask.sum()), 1)) < 0.5, 0, 255).astype(np.uint8)
        done.append("salt_pepper")
    if draws["jpeg"] < aug.jpeg:
        ok, buf = cv2.imencode(".jpg", img[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(30, 91))])
        if ok:
            img = cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1].copy()
            done.append("jpeg")
    if draws["cutout"] < aug.cutout:
        img = img.copy()
        for _ in range(int(rng.integers(1, 4))):
            s = rng.uniform(0.05, 0.2) * min(H, W)
            h, w = int(max(2, s * rng.uniform(0.6, 1.6))), int(max(2, s * rng.uniform(0.6, 1.6)))
            y0, x0 = int(rng.integers(0, max(1, H - h))), int(rng.integers(0, max(1, W - w)))
            fill = int(rng.integers(3))
            if fill == 0:
                img[y0:y0 + h, x0:x0 + w] = 114
            elif fill == 1:
                img[y0:y0 + h, x0:x0 + w] = 0
            else:
                img[y0:y0 + h, x0:x0 + w] = rng.integers(0, 256, (min(h, H - y0), min(w, W - x0), 3), dtype=np.uint8)
        done.append("cutout")
    return img, done
