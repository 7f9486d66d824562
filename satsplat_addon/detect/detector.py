"""YOLO detection over ONNX Runtime: letterbox, batched inference, decode, class-aware NMS.

Pre-processing follows ultralytics' predictor (see ``letterbox``): RGB uint8 -> letterbox ->
float /255 -> NCHW. A model with a fixed input size gets exactly that size. A model whose input
height and width are dynamic gets, like ultralytics' ``predict`` (``rect=True``), the minimal
stride-multiple rectangle inside ``imgsz``; images of one batch are grouped by size for that, so
an image's detections never depend on which images share its batch. Post-processing: scores strictly above ``conf``, at most 30000 candidates
by score (ultralytics' ``max_nms``), class-aware NMS at ``iou`` (no NMS for end-to-end outputs),
the best ``max_det``, boxes mapped back to the original image and clipped.

Images are RGB (HxWx3, uint8, or float in [0, 1], rounded to uint8 as when saved to PNG).
Class ids are reported in the project's ``CLASSES`` when the model's names are project classes
(see :func:`report_names`), else as the model's own ids, named in ``Detector.names``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from ..detections import CLASSES, Detections
from ..errors import SatSplatError
from ..io.images import to_uint8
from ..io.progress import ProgressCallback, track
from .layouts import END2END, Layout, candidates, infer_layout
from .letterbox import Letterbox, letterbox
from .model import ModelInfo, model_digest, open_session, read_model_info, report_names
from ..boxes import batched_nms, nms

MAX_NMS = 30000
DEFAULT_CONF, DEFAULT_IOU, DEFAULT_MAX_DET, DEFAULT_BATCH = 0.25, 0.7, 300, 64
#: The confidence threshold for detections that are evaluated (mAP needs the low-score tail): the real frames.
EVAL_CONF = 0.001


def read_rgb8(path: str | os.PathLike) -> np.ndarray:
    """Read an image file as RGB uint8, the way ultralytics reads it (OpenCV colour decode, alpha dropped)."""
    import cv2

    path = Path(path)
    if path.is_dir():
        raise SatSplatError("is a folder, not an image file", path)
    if not path.is_file():
        raise SatSplatError("image file not found", path)
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError as e:
        raise SatSplatError(f"cannot read image: {e.strerror}", path) from None
    if data.size == 0:
        raise SatSplatError("the image file is empty (0 bytes)", path)
    img = cv2.imdecode(data, cv2.IMREAD_COLOR)
    if img is None:
        raise SatSplatError("not a readable image (corrupt or unsupported format)", path)
    return np.ascontiguousarray(img[..., ::-1])


def _as_rgb8(image: np.ndarray, index: int) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    if img.ndim != 3 or img.shape[2] not in (3, 4) or img.shape[0] < 1 or img.shape[1] < 1:
        raise SatSplatError(f"image {index}: expected an HxWx3 RGB array, got shape {img.shape}")
    if img.dtype != np.uint8:
        if not np.all(np.isfinite(img)):
            raise SatSplatError(f"image {index}: contains NaN or infinite values")
        img = to_uint8(img)
    return img[..., :3]


class Detector:
    """A YOLO ONNX model with its thresholds; call :meth:`detect` on RGB images or :meth:`detect_files`."""

    def __init__(self, model: str | os.PathLike, conf: float = DEFAULT_CONF, iou: float = DEFAULT_IOU,
                 max_det: int = DEFAULT_MAX_DET, imgsz: int | tuple[int, int] | None = None, agnostic: bool = False,
                 rect: bool = True, threads: int | None = None, providers: list[str] | None = None):
        if not 0.0 <= conf <= 1.0 or not 0.0 <= iou <= 1.0:
            raise SatSplatError(f"conf and iou must lie in [0, 1], got conf={conf}, iou={iou}")
        if int(max_det) < 1:
            raise SatSplatError(f"max_det must be at least 1, got {max_det}")
        self.path = Path(model)
        self.conf, self.iou, self.max_det, self.agnostic = float(conf), float(iou), int(max_det), bool(agnostic)
        self.threads, self.providers = threads, None if providers is None else list(providers)
        self._session = open_session(self.path, threads, providers)
        self.info: ModelInfo = read_model_info(self._session, self.path, imgsz)
        self.rect = bool(rect) and self.info.dynamic_hw  # minimal rectangles need a dynamic input size
        self._layout: Layout | None = None
        self._digest: str | None = None
        if all(d is not None for d in self.info.output_shape):
            self._set_layout(self.info.output_shape)

    # -- model facts -------------------------------------------------------------------------
    @property
    def input_hw(self) -> tuple[int, int]:
        return self.info.input_hw

    @property
    def layout(self) -> Layout:
        """The output layout (read from the static output shape, else from one probe inference)."""
        if self._layout is None:
            self.infer(np.full((1, 3, *self.input_hw), 114 / 255, dtype=self.info.input_dtype))
        return self._layout

    def _set_layout(self, shape, input_hw: tuple[int, int] | None = None) -> None:
        nc_names = None if self.info.names is None else len(self.info.names)
        self._layout = infer_layout(tuple(shape), input_hw or self.input_hw, nc_names, self.info.end2end, self.path)
        nc = self._layout.nc or (nc_names or 0)
        self._names, self._class_map = report_names(self.info.names, nc)

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the reported class ids (``CLASSES`` when the model's classes are the project's)."""
        _ = self.layout  # the class count comes with the layout
        return self._names

    @property
    def class_map(self) -> dict[int, int] | None:
        """Model class id -> reported (project) class id, or None when ids are reported unchanged."""
        _ = self.layout
        return self._class_map

    @property
    def uses_project_classes(self) -> bool:
        return self.names == CLASSES

    @property
    def digest(self) -> str:
        if self._digest is None:
            self._digest = model_digest(self.path)
        return self._digest

    def spec(self) -> dict:
        """Keyword arguments that make this detector again (e.g. in a Ray worker): ``Detector(**spec)``."""
        return {"model": str(self.path), "conf": self.conf, "iou": self.iou, "max_det": self.max_det,
                "imgsz": tuple(self.input_hw), "agnostic": self.agnostic, "rect": self.rect, "threads": self.threads,
                "providers": self.providers}

    def settings(self) -> dict:
        """Everything besides the model and image that decides the detections (for resume fingerprints)."""
        return {"conf": self.conf, "iou": self.iou, "max_det": self.max_det, "imgsz": list(self.input_hw),
                "agnostic": self.agnostic, "rect": self.rect}

    # -- pipeline ----------------------------------------------------------------------------
    def preprocess(self, images: Sequence[np.ndarray], auto: bool = False) -> tuple[np.ndarray, list[Letterbox]]:
        """RGB images -> (NCHW float input, letterbox placements); ``auto``: minimal rectangles (same-size images)."""
        arrays, boxes = [], []
        for i, image in enumerate(images):
            padded, lb = letterbox(_as_rgb8(image, i), self.input_hw, stride=self.info.stride, auto=auto)
            arrays.append(padded)
            boxes.append(lb)
        x = np.stack(arrays).transpose(0, 3, 1, 2).astype(np.float32) / np.float32(255)
        return np.ascontiguousarray(x.astype(self.info.input_dtype, copy=False)), boxes

    def _run(self, x: np.ndarray) -> np.ndarray:
        try:
            out = self._session.run([self.info.output_name], {self.info.input_name: x})[0]
        except Exception as e:  # onnxruntime's own error types
            raise SatSplatError(f"inference failed: {str(e).splitlines()[0][:300]}", self.path) from None
        out = np.asarray(out)
        if self._layout is None:
            self._set_layout(out.shape, tuple(x.shape[2:]))
        if out.ndim != 3 or out.shape[0] != x.shape[0]:
            raise SatSplatError(f"output shape {out.shape} does not match a batch of {x.shape[0]}", self.path)
        return out

    def infer(self, x: np.ndarray) -> np.ndarray:
        """Run the network on a preprocessed batch of any size (split or padded to a fixed batch)."""
        fixed = self.info.fixed_batch
        if fixed is None or fixed == len(x):
            return self._run(x)
        outs = []
        for start in range(0, len(x), fixed):
            chunk = x[start:start + fixed]
            n = len(chunk)
            if n < fixed:
                chunk = np.concatenate([chunk, np.repeat(chunk[-1:], fixed - n, axis=0)])
            outs.append(self._run(chunk)[:n])
        return np.concatenate(outs)

    def postprocess(self, output: np.ndarray, lb: Letterbox) -> Detections:
        """One image's raw output -> detections in original pixels."""
        layout = self.layout
        boxes, scores, cls = candidates(output, layout, self.conf)
        if layout.kind == END2END:
            keep = np.arange(min(len(scores), self.max_det))
        else:
            if len(scores) > MAX_NMS:
                top = np.argsort(-scores, kind="stable")[:MAX_NMS]
                boxes, scores, cls = boxes[top], scores[top], cls[top]
            keep = (nms(boxes, scores, self.iou) if self.agnostic else batched_nms(boxes, scores, cls, self.iou))
            keep = keep[:self.max_det]
        cls = cls[keep]
        if self.class_map is not None:
            unknown = set(np.unique(cls).tolist()) - set(self.class_map)
            if unknown:
                raise SatSplatError(f"the model output class ids {sorted(unknown)} beyond its names", self.path)
            cls = np.array([self.class_map[int(c)] for c in cls], dtype=np.int64)
        return Detections(lb.to_original(boxes[keep]), cls, scores[keep])

    def detect(self, images: Sequence[np.ndarray], batch: int = DEFAULT_BATCH, progress: ProgressCallback | None = None,
               desc: str = "detect") -> list[Detections]:
        """Detections for each RGB image, processed ``batch`` images at a time."""
        return list(self.detect_iter(images, batch, progress, desc))

    def __call__(self, images: Sequence[np.ndarray]) -> list[Detections]:
        """``detector(images)``: the ``detect(images) -> list[Detections]`` callable the ensemble takes."""
        return self.detect(images)

    def detect_iter(self, images: Sequence[np.ndarray] | Iterable[np.ndarray], batch: int = DEFAULT_BATCH,
                    progress: ProgressCallback | None = None, desc: str = "detect"):
        """Like :meth:`detect` but yields per image and accepts a lazy iterable (e.g. images read per batch)."""
        if int(batch) < 1:
            raise SatSplatError(f"batch must be at least 1, got {batch}")
        try:
            total = len(images)  # type: ignore[arg-type]
        except TypeError:
            total = None
        chunks = _chunks(images, int(batch))
        n_chunks = None if total is None else -(-total // int(batch))
        for chunk in track(chunks, total=n_chunks, desc=desc, callback=progress):
            yield from self.detect_batch(chunk)

    def detect_batch(self, images: Sequence[np.ndarray]) -> list[Detections]:
        """Detections for one batch of RGB images, in a single inference call where the model allows."""
        if not self.rect:
            x, lbs = self.preprocess(images)
            return [self.postprocess(o, lb) for o, lb in zip(self.infer(x), lbs)]
        groups: dict[tuple, list[int]] = {}
        for i, image in enumerate(images):
            groups.setdefault(tuple(np.shape(image)[:2]), []).append(i)
        out: list[Detections | None] = [None] * len(images)
        for idx in groups.values():
            x, lbs = self.preprocess([images[i] for i in idx], auto=True)
            for i, o, lb in zip(idx, self.infer(x), lbs):
                out[i] = self.postprocess(o, lb)
        return out

    def detect_files(self, paths: Sequence[str | os.PathLike], batch: int = DEFAULT_BATCH,
                     progress: ProgressCallback | None = None) -> list[Detections]:
        """Detections for image files, read one batch at a time."""
        return list(self.detect_iter(_LazyImages(paths), batch, progress))


class _LazyImages:
    """A sized, lazily read sequence of image files (so progress knows the total)."""

    def __init__(self, paths):
        self.paths = list(paths)

    def __len__(self):
        return len(self.paths)

    def __iter__(self):
        return (read_rgb8(p) for p in self.paths)


def _chunks(items, size: int):
    chunk = []
    for item in items:
        chunk.append(item)
        if len(chunk) == size:
            yield chunk
            chunk = []
    if chunk:
        yield chunk

