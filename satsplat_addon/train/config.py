"""Every knob of the trainer, with defaults for small dark-background scenes at inspection resolution.

INRIA's recipe (30k iterations on a GPU) is the reference; the defaults compress it into a
CPU budget of a few thousand iterations (README/bench: the 84-view 320x240 default scene in
<= 30 min on 2 cores). Where a default departs from INRIA the field's help says so. Each field's
``metadata["help"]`` is the CLI help text (``satsplat train`` builds one option per field).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

from ..errors import SatSplatError


def _k(default, help: str, **kw):
    return field(default=default, metadata={"help": help, **kw})


def _type_problems(cfg) -> list[str]:
    """Each setting has its default's type (an int field takes a whole number, a float field any
    finite number, a bool field true/false, the background three numbers)."""
    import math

    problems = []
    for f in fields(cfg):
        v, default = getattr(cfg, f.name), f.default
        if isinstance(default, bool):
            ok = isinstance(v, bool)
            want = "true or false"
        elif isinstance(default, int):
            ok = isinstance(v, int) and not isinstance(v, bool)
            want = "a whole number"
        elif isinstance(default, float):
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            want = "a finite number"
            if ok:
                setattr(cfg, f.name, float(v))
        elif isinstance(default, str):
            ok = isinstance(v, str)
            want = "a string"
        else:  # the background
            ok = (isinstance(v, (list, tuple)) and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                       and math.isfinite(x) for x in v))
            want = "a list of finite numbers"
        if not ok:
            problems.append(f"{f.name} must be {want} (got {v!r})")
    return problems


@dataclass
class TrainConfig:
    # ---------------------------------------------------------------- run
    iterations: int = _k(3000, "optimisation steps (INRIA: 30000)")
    seed: int = _k(0, "seed of the view order, split sampling, random init and backgrounds")
    device: str = _k("auto", "cpu, cuda, or auto (cuda when available)", choices=("auto", "cpu", "cuda"))
    threads: int = _k(2, "torch CPU threads (0: leave torch's default)")
    test_every: int = _k(8, "hold out every N-th image for evaluation, idx % N == 0 (INRIA --eval); 0: none")
    eval_every: int = _k(500, "evaluate on the held-out views every N steps (0: only at the end)")
    checkpoint_every: int = _k(500, "write a resumable checkpoint every N steps (0: only at the end)")
    block_size: int = _k(4, "renderer pixel block (speed only: 4 suits the small Gaussians of inspection scenes "
                            "on a CPU, 8 or 16 larger ones or a GPU)", choices=(1, 2, 4, 8, 16))
    backend: str = _k("auto", "rasterizer: numba (compiled, CPU), torch (any device), or auto (numba on the CPU "
                              "when it loads, else torch); the same images and gradients",
                      choices=("auto", "torch", "numba"))
    # ---------------------------------------------------------------- resolution schedule
    resolution_scale: float = _k(1.0, "train at this fraction of the image size (evaluation too)")
    coarse_scale: float = _k(0.5, "resolution fraction of the coarse phase (coarse-to-fine)")
    coarse_iterations: int = _k(0, "steps of the coarse phase at coarse_scale (0: none; measured on the default "
                                   "scene: no gain, the blending cost of small Gaussians barely falls with resolution)")
    # ---------------------------------------------------------------- model
    sh_degree: int = _k(1, "highest SH degree (INRIA: 3); 1 suits diffuse-ish satellites and keeps the .ply small",
                        choices=(0, 1, 2, 3))
    sh_increase_every: int = _k(500, "raise the active SH degree every N steps (INRIA: 1000)")
    max_gaussians: int = _k(90_000, "cap on the number of Gaussians (densification stops adding at the cap); "
                                    "90k at SH degree 1 keeps the .ply under 10 MB")
    init_opacity: float = _k(0.1, "opacity of the initial Gaussians (INRIA: 0.1)")
    max_init_points: int = _k(60_000, "subsample the scene's 3D points to at most this many")
    random_init_points: int = _k(20_000, "Gaussians in the view volume when the scene has no 3D points")
    # ---------------------------------------------------------------- learning rates (INRIA's)
    position_lr_init: float = _k(1.6e-4, "position learning rate at step 0, times the scene extent")
    position_lr_final: float = _k(1.6e-6, "position learning rate at the last step, times the scene extent")
    position_lr_delay_mult: float = _k(0.01, "INRIA's warm-up multiplier (used with position_lr_delay_steps)")
    position_lr_delay_steps: int = _k(0, "steps of the position lr warm-up (INRIA: 0)")
    feature_lr: float = _k(0.0025, "SH degree-0 learning rate (higher SH: feature_lr / 20)")
    opacity_lr: float = _k(0.025, "opacity logit learning rate")
    scaling_lr: float = _k(0.005, "log-scale learning rate")
    rotation_lr: float = _k(0.001, "quaternion learning rate")
    adam_eps: float = _k(1e-15, "Adam epsilon (INRIA: 1e-15)")
    # ---------------------------------------------------------------- loss
    lambda_dssim: float = _k(0.2, "weight of D-SSIM in (1 - w) L1 + w (1 - SSIM)")
    # ---------------------------------------------------------------- densification (INRIA's rules)
    densify_from: int = _k(200, "first densification step (INRIA: 500)")
    densify_until: int = _k(1500, "last densification step (INRIA: 15000)")
    densify_every: int = _k(100, "densify and prune every N steps")
    densify_grad_threshold: float = _k(0.0002, "mean view-space gradient (NDC units) that triggers clone/split")
    percent_dense: float = _k(0.01, "clone if the largest scale <= this x extent, else split in 2 (scale / 1.6)")
    min_opacity: float = _k(0.005, "prune Gaussians below this opacity")
    opacity_reset_every: int = _k(1000, "reset opacities to <= 0.01 every N steps (0: never; INRIA: 3000)")
    max_screen_size: float = _k(20.0, "after the first opacity reset, prune Gaussians whose screen radius "
                                      "exceeds this many pixels at full resolution (0: never)")
    max_world_size: float = _k(0.1, "with max_screen_size, also prune Gaussians larger than this x extent")
    prune_at_end: bool = _k(True, "drop Gaussians below min_opacity before writing the model")
    # ---------------------------------------------------------------- black space
    background: tuple = _k((0.0, 0.0, 0.0), "background colour of the renders (r g b in 0..1)", nargs=3)
    random_background: bool = _k(False, "random background colour per step (INRIA); ground truth composited with "
                                         "its alpha channel, or with the void mask when the images have none "
                                         "(then biased at anti-aliased edges: the void penalty is the default)")
    void_alpha_weight: float = _k(0.1, "weight of the mean rendered alpha over void pixels (black space)")
    cover_alpha_weight: float = _k(0.0, "weight of the mean (1 - rendered alpha) over the pixels whose 3x3 "
                                        "neighbourhood is all inside the satellite's silhouette (above "
                                        "void_threshold, or alpha > 0.5): surfaces too dark for the colour loss "
                                        "stay opaque (0: off)")
    void_threshold: float = _k(0.5 / 255, "a pixel is void when every channel is <= this (images without alpha)")
    void_erode: int = _k(1, "shrink the void mask by N pixels (keeps the penalty off anti-aliased edges)")
    bound_scale: float = _k(2.0, "prune Gaussians farther from the scene centre than this x the scene radius "
                                 "(0: never)")
    # ---------------------------------------------------------------- evaluation
    lpips_weights: str = _k("", "LPIPS model file, TorchScript .pt or torch.export .pt2 (img, ref in [-1, 1], "
                                "NCHW -> distance); default: the lpips package if its weights are already on disk")

    def __post_init__(self) -> None:
        problems = _type_problems(self)
        if problems:
            raise SatSplatError("invalid training settings: " + "; ".join(problems))
        self.background = tuple(float(v) for v in self.background)
        for name in ("position_lr_init", "position_lr_final", "position_lr_delay_mult", "feature_lr", "opacity_lr",
                     "scaling_lr", "rotation_lr", "adam_eps", "densify_grad_threshold", "percent_dense",
                     "min_opacity", "max_screen_size", "max_world_size", "void_alpha_weight", "cover_alpha_weight",
                     "void_threshold",
                     "bound_scale", "position_lr_delay_steps", "densify_from", "densify_until"):
            if getattr(self, name) < 0:
                problems.append(f"{name} must be >= 0 (got {getattr(self, name)})")
        if self.iterations < 1:
            problems.append("iterations must be >= 1")
        if not 0 <= self.seed < 2**32:
            problems.append("seed must be in 0..4294967295")
        if len(self.background) != 3 or not all(0.0 <= v <= 1.0 for v in self.background):
            problems.append("background must be 3 numbers in 0..1")
        for name in ("resolution_scale", "coarse_scale"):
            if not 0.0 < getattr(self, name) <= 1.0:
                problems.append(f"{name} must be in (0, 1]")
        for name in ("test_every", "eval_every", "checkpoint_every", "coarse_iterations", "densify_every",
                     "opacity_reset_every", "sh_increase_every", "threads", "void_erode", "max_init_points"):
            if getattr(self, name) < 0:
                problems.append(f"{name} must be >= 0")
        if self.block_size not in (1, 2, 4, 8, 16):
            problems.append("block_size must be 1, 2, 4, 8 or 16")
        if self.backend not in ("auto", "torch", "numba"):
            problems.append("backend must be auto, torch or numba")
        if self.sh_degree not in (0, 1, 2, 3):
            problems.append("sh_degree must be 0..3")
        if self.max_gaussians < 1 or self.random_init_points < 1:
            problems.append("max_gaussians and random_init_points must be >= 1")
        if not 0.0 < self.init_opacity < 1.0:
            problems.append("init_opacity must be in (0, 1)")
        if self.device not in ("auto", "cpu", "cuda"):
            problems.append("device must be auto, cpu or cuda")
        if not 0.0 <= self.lambda_dssim <= 1.0:
            problems.append("lambda_dssim must be in [0, 1]")
        if problems:
            raise SatSplatError("invalid training settings: " + "; ".join(problems))

    def to_json(self) -> dict:
        d = asdict(self)
        d["background"] = list(self.background)
        return d

    @classmethod
    def from_json(cls, data: dict, **overrides) -> "TrainConfig":
        """From :meth:`to_json` output; unknown keys are an error (a typo must not pass silently)."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names) + sorted(set(overrides) - names)
        if unknown:
            raise SatSplatError(f"unknown training settings: {unknown}")
        merged = {**data, **overrides}
        if isinstance(merged.get("background"), list):
            merged["background"] = tuple(merged["background"])
        return cls(**merged)

    def replace(self, **changes) -> "TrainConfig":
        return TrainConfig.from_json(self.to_json(), **changes)
