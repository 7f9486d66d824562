"""Photometric pose refinement: camera poses refined through a 3DGS model of the images (CPU or CUDA).

``refine_poses(poses, ...)`` trains a 3DGS model (the project's trainer, :mod:`..train`) on every
posed image while it optimises one small rigid correction per camera, and returns the corrected
cameras. The loss is the trainer's (L1 + D-SSIM, the void penalty); the gradient reaches the
corrections through the renderer's own backward (torch or numba): for view ``i`` the Gaussians
are moved by the inverse of its correction before rendering with the camera as it was,

    X' = A_i (X - c) + c + e b_i,    q' = q(A_i) q

(``A_i = exp(w_i)``, ``w_i`` an axis-angle 3-vector, ``b_i`` a translation in units of the
scene's extent ``e``, ``c`` the centre of the scene bound), which is the same image as the camera
``R' = R A_i``, ``t' = t + R (c - A_i c + e b_i)`` sees of the unmoved Gaussians. Rotating about
the object's centre rather than the camera's keeps the two kinds of correction apart (a
rotation about ``c`` changes the view of the object, a translation shifts it on the image).
View-dependent colour (SH) is evaluated with the moved Gaussians' directions unrotated; for
corrections of a degree or less the difference is far below what the images resolve.

Choices:

- every camera has its own Adam state, stepped only when its view is rendered (a camera is seen
  once per pass over the images: a shared Adam would keep moving it by momentum in between);
- ``warmup`` Gaussian-only steps first (the poses cannot be refined against a model that does not
  yet resemble the images), then rates rising from 0 over the first ``rate_ramp`` of the pose
  steps and decaying log-linearly by ``lr_final_mult`` to the end (:func:`pose_rate_multiplier`).
  The ramp matters: Adam's first steps are about the rate in every coordinate, whatever the
  gradient's size, so without it every camera jumps early in a direction a young model chose
  (measured: Sentinel-6's first frames went from 2.4 % to 5.2 % in two visits and stayed there);
- the gauge (a common rigid motion of all cameras and the model changes no image) is fixed by
  removing the mean correction after every pose step, so the model's frame stays the input's;
- all images train (no held-out split): every pose must be seen;
- ``silhouette_weight`` (1; None: the trainer's own) sets the trainer's void term (alpha over
  black space, 0.1 in plain training) and its cover term (``1 - alpha`` inside the silhouette, off
  in plain training) together. On
  the dark side of a satellite the colour loss is almost blind (surfaces of 1-2 of 255 look like
  space to it), but the outline against empty space is sharp in every view, and an outline is made
  by the parts seen edge-on, so it ties each view to views a quarter-orbit away: the long-range
  constraint that a bend along the orbit violates;
- ``rounds``: the whole refinement again from the refined poses, with a new model. A model fitted
  to bent poses has absorbed part of the bend into its shape; one built afresh from better poses
  has absorbed less, so the next round can take more of it out;
- ``orbit_modes`` (0: off): besides its own correction, camera ``i`` takes the share
  ``phi_k(i)`` of shared coefficients, ``phi`` smooth functions of the image order along the orbit
  (:func:`orbit_basis`: harmonics of a closed orbit, cosines of an arc). Their gradient comes from
  every view, one after another, so a bend (a smooth error along the orbit, which the model
  absorbs as fast as one camera at a time takes it out) moves as one; their rates are
  ``mode_rate`` (0.1) times the cameras', with the same ramp and decay. Measured (docs/sfm.md):
  more of a bend out in one round, mixed over two, and worse on a close orbit, so off by default;
- ``smooth_frames`` and ``pass_smooth_frames`` (0: off; ``satsplat sfm`` sets 2 and 4 frames after
  the orbit mapper's smooth path, whose errors are smooth along the orbit): after each round every
  camera's correction is replaced by a Gaussian average of its neighbours' along the orbit; during
  a round, after every pass over the views (as many pose steps as cameras), so is the change each
  correction made in that pass (``PoseTrainer.smooth_pass``). A camera's own gradient is noisy,
  and the model follows whatever the cameras do, so averaging the changes keeps the model from
  fitting each camera's noise; the corrections' smooth part still builds up over the passes.
  Measured (docs/sfm.md): the bent orbits' rotation errors fall by 0.06-0.1 deg, the other two
  orbits stay under the bars;
- the rates bound how far a camera can travel: it is rendered once per pass over the images, so
  it gets only about (iterations - warmup) / views Adam steps, each of about the rate (3e-3: about
  a degree and a half in all). A bent orbit needs more: 1e-2 (with the ramp; without it, 1e-2
  jostles the orbits that were already close).

Inputs and outputs are plain data (a :class:`PoseSet` with its images; cameras back); errors on
bad input raise :class:`SatSplatError`. Nothing here writes files (:mod:`.sfm` writes the result).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import SatSplatError
from ..io.progress import Cancelled, ProgressCallback
from .sfm_geometry import rotation_angle_deg, so3_exp
from .types import PoseSet


@dataclass(frozen=True)
class PhotometricOptions:
    iterations: int = 3000  # trainer steps in all (one image each)
    warmup: int = 1000  # of them Gaussian-only, before the poses move
    rotation_lr: float = 1e-2  # Adam rate of the axis-angle corrections (radians per step)
    translation_lr: float = 1e-2  # Adam rate of the translations (fraction of the scene extent per step)
    silhouette_weight: float | None = 1.0  # the trainer's void and cover alpha weights (None: its own, 0.1 and 0)
    lr_final_mult: float = 0.1  # the pose rates decay log-linearly to this fraction at the last step
    rate_ramp: float = 0.25  # the pose rates rise linearly from 0 over this fraction of the pose steps
    rounds: int = 1  # times the whole refinement runs, each time a new model from the last poses
    remove_mean: bool = True  # fix the gauge by removing the mean correction after each pose step
    orbit_modes: int = 0  # smooth corrections shared along the orbit: this many harmonics of the image order
    closed: bool = True  # the images are a closed orbit (harmonics) rather than an arc (cosines)
    mode_rate: float = 0.1  # their Adam rates, as a fraction of the per-camera rates
    smooth_frames: float = 0.0  # after each round, the corrections smoothed along the orbit (Gaussian sigma, frames)
    pass_smooth_frames: float = 0.0  # during a round, each pass's changes of the corrections smoothed likewise
    seed: int = 0
    threads: int = 2
    device: str = "auto"  # cpu, cuda, or auto (cuda when available)
    train: dict = field(default_factory=dict)  # TrainConfig overrides (e.g. sh_degree, densify_until)

    def check(self) -> None:
        if self.iterations < 1:
            raise SatSplatError(f"photometric refinement needs at least 1 iteration, got {self.iterations}")
        if not 1 <= self.rounds <= 100:
            raise SatSplatError(f"photometric refinement runs 1 to 100 rounds, got {self.rounds}")
        if not 0 <= self.warmup < self.iterations:
            raise SatSplatError(f"the photometric warm-up ({self.warmup} steps) must be shorter than the refinement "
                                f"({self.iterations} steps)")
        for name in ("rotation_lr", "translation_lr", "lr_final_mult"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise SatSplatError(f"photometric {name} must be a positive number, got {v}")
        if not 0 <= self.orbit_modes <= 20:
            raise SatSplatError(f"photometric orbit_modes takes 0 to 20 harmonics, got {self.orbit_modes}")
        for name in ("smooth_frames", "pass_smooth_frames"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0 <= v <= 100):
                raise SatSplatError(f"photometric {name} must be 0 (off) to 100 frames, got {v}")
        if not (math.isfinite(self.mode_rate) and self.mode_rate > 0):
            raise SatSplatError(f"photometric mode_rate must be a positive number, got {self.mode_rate}")
        if not (math.isfinite(self.rate_ramp) and 0 <= self.rate_ramp <= 1):
            raise SatSplatError(f"photometric rate_ramp must be a fraction from 0 to 1, got {self.rate_ramp}")
        if self.silhouette_weight is not None and not (math.isfinite(self.silhouette_weight)
                                                       and self.silhouette_weight >= 0):
            raise SatSplatError(f"photometric silhouette_weight must be 0 or more, got {self.silhouette_weight}")

    def train_config(self):
        from ..train import TrainConfig

        base = dict(iterations=self.iterations, seed=self.seed, threads=self.threads, device=self.device,
                    test_every=0, eval_every=0, checkpoint_every=0)
        if self.silhouette_weight is not None:
            base.update(void_alpha_weight=self.silhouette_weight, cover_alpha_weight=self.silhouette_weight)
        unknown = sorted(set(self.train) & {"iterations", "test_every"})
        if unknown:
            raise SatSplatError(f"photometric refinement sets {', '.join(unknown)} itself")
        return TrainConfig.from_json({}, **{**base, **self.train})


# satsplat sfm's smoothing of the corrections (frames) when the orbit mapper held its path smooth: its
# errors are then smooth along the orbit, and a correction that jumps from frame to frame is noise
SMOOTH_AFTER_PATH_PRIOR = 2.0
# and during a round each pass's changes over this many times as many frames (measured: 2x, docs/sfm.md)
PASS_SMOOTH_FACTOR = 2.0


def photometric_options(iterations: int, seed: int = 0, threads: int = -1,
                        rate: float = PhotometricOptions.rotation_lr,
                        silhouette: float | None = PhotometricOptions.silhouette_weight,
                        rounds: int = PhotometricOptions.rounds, modes: int = PhotometricOptions.orbit_modes,
                        closed: bool = True, smooth: float = PhotometricOptions.smooth_frames,
                        pass_smooth: float | None = None) -> PhotometricOptions:
    """The settings of ``satsplat sfm --refine-photometric iterations``: the first third
    Gaussian-only; ``rate`` both pose rates (``--photometric-rate``); ``silhouette`` the
    silhouettes' weight (``--photometric-silhouette``, None: the trainer's own); ``rounds``
    (``--photometric-rounds``); ``modes`` the orbit modes (``--photometric-modes``, harmonics when
    ``closed``, else cosines of the arc); ``smooth`` the corrections' smoothing along the orbit
    (``--photometric-smooth``, frames; 0: off) after each round, and ``pass_smooth`` (None:
    ``PASS_SMOOTH_FACTOR`` times ``smooth``) that of each pass's changes during a round; the ramp
    :class:`PhotometricOptions`' own; ``threads`` -1: torch's default."""
    if pass_smooth is None:
        pass_smooth = PASS_SMOOTH_FACTOR * float(smooth)
    return PhotometricOptions(iterations=int(iterations), warmup=int(iterations) // 3, seed=seed,
                              rotation_lr=float(rate), translation_lr=float(rate), silhouette_weight=silhouette,
                              rounds=int(rounds), orbit_modes=int(modes), closed=bool(closed),
                              smooth_frames=float(smooth), pass_smooth_frames=float(pass_smooth),
                              threads=0 if threads is None or threads < 0 else int(threads))


def _smoothed(before, after, opts: PhotometricOptions) -> tuple:
    """A round's cameras with their corrections smoothed along the orbit (``opts.smooth_frames``), the
    cameras taken in the order of their image names (the orbit's order) and returned in theirs."""
    from .sfm_smooth import smooth_corrections

    order = sorted(range(len(after)), key=lambda i: after[i].name)
    got = smooth_corrections([before[i] for i in order], [after[i] for i in order], opts.smooth_frames,
                             opts.closed)
    out = list(after)
    for j, i in enumerate(order):
        out[i] = got[j]
    return tuple(out)


@dataclass
class PhotometricResult:
    cameras: tuple  # the corrected cameras, in the input's order
    rotation_deg: np.ndarray  # (N,) size of each camera's rotation correction
    shift: np.ndarray  # (N,) how far each camera centre moved (scene units)
    seconds: float
    log: dict  # settings, loss at intervals, the model's size


def _axis_angle_quat(w):
    """Unit quaternion (w, x, y, z) of the axis-angle vector ``w`` (3,), smooth at 0."""
    import torch

    theta = torch.sqrt((w * w).sum() + 1e-30)
    k = torch.where(theta < 1e-4, 0.5 - theta * theta / 48.0, torch.sin(0.5 * theta) / theta)
    return torch.cat([torch.cos(0.5 * theta).reshape(1), k * w])


def _quat_mul(a, b):
    """Hamilton product a * b of a (4,) quaternion and (N, 4) quaternions (w, x, y, z)."""
    import torch

    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                        aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], -1)


def corrected_camera(cam, w: np.ndarray, b: np.ndarray, centre: np.ndarray, extent: float):
    """The camera whose image of the scene is ``cam``'s of the Gaussians moved by (w, b) (module docstring)."""
    from dataclasses import replace

    A = so3_exp(np.asarray(w, np.float64))
    R = cam.R @ A
    t = cam.t + cam.R @ (centre - A @ centre + extent * np.asarray(b, np.float64))
    # re-orthonormalise against rounding
    U, _, Vt = np.linalg.svd(R)
    return replace(cam, R=U @ Vt, t=t)


def moved_gaussians(model, w, b, centre, extent: float):
    """``model`` (a :class:`GaussianModel`) moved by the correction ``(w, b)`` (torch (3,) tensors,
    differentiable): ``X' = A (X - c) + c + e b``, quaternions rotated by ``A = exp(w)``."""
    from ..gaussians import GaussianModel
    from ..gaussians.activations import rotation_matrices

    q = _axis_angle_quat(w)
    A = rotation_matrices(q)
    means = (model.means - centre) @ A.T + centre + extent * b
    return GaussianModel(means=means, f_dc=model.f_dc, f_rest=model.f_rest, opacity=model.opacity,
                         log_scales=model.log_scales, quats=_quat_mul(q, model.quats))


def pose_rate_multiplier(step: int, opts: PhotometricOptions) -> float:
    """The fraction of the pose rates used at trainer step ``step`` (1-based; the poses move after
    ``opts.warmup``): with ``f`` the fraction of the pose steps done, ``lr_final_mult ** f``
    (log-linear decay), times ``f / rate_ramp`` while ``f < rate_ramp`` (the ramp from 0; why:
    the module docstring)."""
    frac = min(max((step - opts.warmup) / max(1, opts.iterations - opts.warmup), 0.0), 1.0)
    mult = math.exp(math.log(opts.lr_final_mult) * frac)
    if opts.rate_ramp > 0:
        mult *= min(1.0, frac / opts.rate_ramp)
    return mult


def _make_trainer(data, cfg, device, opts: PhotometricOptions):
    import torch

    from ..train.trainer import Trainer

    class PoseTrainer(Trainer):
        """The trainer with one rigid correction per camera applied to the Gaussians of its view."""

        def __init__(self):
            super().__init__(data, cfg, device)
            n = len(data.poses.cameras)
            dt = torch.float32
            self.w = [torch.zeros(3, dtype=dt, device=device, requires_grad=True) for _ in range(n)]
            self.b = [torch.zeros(3, dtype=dt, device=device, requires_grad=True) for _ in range(n)]
            self.pose_opt = torch.optim.Adam([{"params": self.w, "lr": opts.rotation_lr, "name": "w"},
                                              {"params": self.b, "lr": opts.translation_lr, "name": "b"}],
                                             lr=0.0, eps=1e-15)
            self.centre = torch.as_tensor(np.asarray(data.centre, np.float64), dtype=dt, device=device)
            self.extent = float(data.extent)
            self.posing = False
            self.mode_opt = None
            self.smoother, self.pose_steps = None, 0
            if opts.pass_smooth_frames > 0 and n >= 3:
                K = pass_smoothing_matrix([c.name for c in data.poses.cameras], opts.pass_smooth_frames, opts.closed)
                self.smoother = torch.as_tensor(K, dtype=dt, device=device)
                # the corrections as the last pass's smoothing left them
                self.anchor = [torch.zeros(n, 3, dtype=dt, device=device) for _ in range(2)]
            if opts.orbit_modes:
                self.basis = torch.as_tensor(orbit_basis(n, opts.orbit_modes, opts.closed), dtype=dt, device=device)
                k = self.basis.shape[1]
                self.mw = torch.zeros(k, 3, dtype=dt, device=device, requires_grad=True)
                self.mb = torch.zeros(k, 3, dtype=dt, device=device, requires_grad=True)
                self.mode_opt = torch.optim.Adam([{"params": [self.mw], "lr": 0.0, "name": "w"},
                                                  {"params": [self.mb], "lr": 0.0, "name": "b"}], lr=0.0, eps=1e-15)

        def correction(self, i: int):
            """Camera ``i``'s correction (w, b): its own plus the orbit modes' share."""
            if self.mode_opt is None:
                return self.w[i], self.b[i]
            return self.w[i] + self.basis[i] @ self.mw, self.b[i] + self.basis[i] @ self.mb

        def view_model(self, view):
            base = self.tr.model()
            if not self.posing:
                return base
            w, b = self.correction(view.index)
            return moved_gaussians(base, w, b, self.centre, self.extent)

        def pose_step(self, it: int) -> None:
            if not self.posing:
                return
            mult = pose_rate_multiplier(it, opts)
            for g in self.pose_opt.param_groups:
                g["lr"] = mult * (opts.rotation_lr if g["name"] == "w" else opts.translation_lr)
            self.pose_opt.step()
            self.pose_opt.zero_grad(set_to_none=True)
            if self.mode_opt is not None:
                for g in self.mode_opt.param_groups:
                    g["lr"] = mult * opts.mode_rate * (opts.rotation_lr if g["name"] == "w" else opts.translation_lr)
                self.mode_opt.step()
                self.mode_opt.zero_grad(set_to_none=True)
            self.pose_steps += 1
            if self.smoother is not None and self.pose_steps % len(self.w) == 0:
                self.smooth_pass()
            if opts.remove_mean:
                with torch.no_grad():
                    for group in (self.w, self.b):
                        mean = torch.stack(group).mean(0)
                        for p in group:
                            p.sub_(mean)

        def smooth_pass(self) -> None:
            """Replace the change of every camera's correction since the last pass by the average of
            its neighbours' changes along the orbit (``opts.pass_smooth_frames``). A constant change
            stays what it was (the rows of the smoothing sum to 1), so the gauge is untouched."""
            with torch.no_grad():
                for j, group in enumerate((self.w, self.b)):
                    cur = torch.stack(group)
                    new = self.anchor[j] + self.smoother @ (cur - self.anchor[j])
                    for p, v in zip(group, new):
                        p.copy_(v)
                    self.anchor[j] = new

    return PoseTrainer()


def pass_smoothing_matrix(names, sigma_frames: float, closed: bool) -> np.ndarray:
    """(n, n) the Gaussian smoothing along the orbit (:func:`.sfm_smooth.smoothing_matrix`) of the
    cameras named ``names``, in their own order: the orbit's order is that of the names."""
    from .sfm_smooth import smoothing_matrix

    order = sorted(range(len(names)), key=lambda i: names[i])
    K = smoothing_matrix(len(names), sigma_frames, closed)
    out = np.empty_like(K)
    out[np.ix_(order, order)] = K
    return out


def orbit_basis(n: int, modes: int, closed: bool = True) -> np.ndarray:
    """(n, 2 modes) smooth functions of the order ``i`` of the n (registered) images along the
    orbit, each summing to zero over it (so they leave the mean correction alone): for a closed
    orbit the harmonics ``cos, sin(2 pi k i / n)``, k = 1..modes; for an arc the cosines
    ``cos(pi k (i + 1/2) / n)``, k = 1..2 modes (no tie between its two ends); (n, 0) for none."""
    i = np.arange(n, dtype=np.float64)[:, None]
    if closed:
        a = 2.0 * np.pi * np.arange(1, modes + 1, dtype=np.float64)[None, :] * i / n
        return np.concatenate([np.cos(a), np.sin(a)], axis=1)
    return np.cos(np.pi * np.arange(1, 2 * modes + 1, dtype=np.float64)[None, :] * (i + 0.5) / n)


def _cameras(trainer, poses: PoseSet, data) -> tuple:
    import torch

    centre, extent = np.asarray(data.centre, np.float64), float(data.extent)
    with torch.no_grad():
        pairs = [trainer.correction(i) for i in range(len(trainer.w))]
    W = [w.detach().cpu().double().numpy() for w, _ in pairs]
    B = [b.detach().cpu().double().numpy() for _, b in pairs]
    return tuple(corrected_camera(c, w, b, centre, extent) for c, w, b in zip(poses.cameras, W, B))


def _round(poses: PoseSet, image_dir, opts: PhotometricOptions, cfg, device, step0: int, total: int,
           progress, monitor, monitor_every: int):
    """One round: a model trained from scratch on ``poses`` while the corrections move them."""
    from ..train.data import load_scene_data

    data = load_scene_data(poses, image_dir, 0, cfg.void_threshold, cfg.void_erode, device, cfg.resolution_scale)
    trainer = _make_trainer(data, cfg, device, opts)
    losses = []
    for it in range(1, opts.iterations + 1):
        trainer.posing = it > opts.warmup
        info = trainer.train_step()
        trainer.pose_step(it)
        if it % 100 == 0 or it == opts.iterations:
            losses.append([step0 + it, round(info["loss"], 6), round(info["psnr"], 3), info["n"]])
        if monitor is not None and trainer.posing and it % monitor_every == 0:
            monitor(step0 + it, _cameras(trainer, poses, data))
        if progress is not None and progress(step0 + it, total) is False:
            raise Cancelled(f"photometric refinement cancelled at step {step0 + it} of {total}")
    return _cameras(trainer, poses, data), losses, len(trainer.tr), data


def refine_poses(poses: PoseSet, image_dir=None, options: PhotometricOptions | None = None, *,
                 progress: ProgressCallback | None = None, monitor=None, monitor_every: int = 250
                 ) -> PhotometricResult:
    """Refine the poses of ``poses`` (with its images: ``poses.image_dir`` or ``image_dir``) through
    a 3DGS model trained on them (module docstring), ``options.rounds`` times, each round a new model
    from the last round's poses. ``progress(done, total)`` returning False cancels
    (:class:`Cancelled`); ``monitor(step, cameras)`` is called with the corrected cameras every
    ``monitor_every`` steps once the poses move (for diagnostics; steps count on across rounds)."""
    import torch

    from ..torch_env import torch_device

    opts = options if options is not None else PhotometricOptions()
    opts.check()
    if not isinstance(poses, PoseSet):
        raise SatSplatError(f"photometric refinement takes a PoseSet, got {type(poses).__name__}")
    if len(poses.cameras) < 2:
        raise SatSplatError(f"photometric refinement needs at least 2 posed images, got {len(poses.cameras)}",
                            poses.source)
    cfg = opts.train_config()
    device = torch_device(cfg.device)
    threads_before = torch.get_num_threads()
    if cfg.threads and device.type == "cpu":
        torch.set_num_threads(cfg.threads)
    t0 = time.perf_counter()
    total = opts.rounds * opts.iterations
    current, losses, rounds = poses, [], []
    try:
        for r in range(opts.rounds):
            cams, round_losses, n, data = _round(current, image_dir, opts, cfg, device, r * opts.iterations, total,
                                                 progress, monitor, monitor_every)
            cams = _smoothed(current.cameras, cams, opts)
            losses += round_losses
            rounds.append({"round": r + 1, "gaussians": n, "elapsed_s": round(time.perf_counter() - t0, 1)})
            current = PoseSet(cams, poses.source, current.image_dir, poses.points_xyz, poses.points_rgb)
    finally:
        torch.set_num_threads(threads_before)
    cams = current.cameras
    centre, extent = np.asarray(data.centre, np.float64), float(data.extent)
    rot = np.array([rotation_angle_deg(a.R, c.R) for a, c in zip(cams, poses.cameras)])  # from its input pose
    shift = np.array([np.linalg.norm(a.center - c.center) for a, c in zip(cams, poses.cameras)])
    log = {"options": {k: v for k, v in asdict(opts).items()}, "train": cfg.to_json(), "losses": losses,
           "rounds": rounds, "gaussians": n, "extent": extent, "centre": centre.tolist(),
           "correction_deg_median": float(np.median(rot)), "correction_deg_max": float(rot.max()),
           "shift_median": float(np.median(shift)), "shift_max": float(shift.max())}
    return PhotometricResult(tuple(cams), rot, shift, time.perf_counter() - t0, log)
