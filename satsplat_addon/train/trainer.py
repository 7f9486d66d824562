"""The training loop: INRIA's recipe on the embedded renderer, CPU or CUDA, resumable.

One step (1-based ``it``, as INRIA): set the position lr, raise the SH degree every
``sh_increase_every``, take the next training view of a shuffled pass, render it (at
``coarse_scale`` during the first ``coarse_iterations``), loss ``(1 - w) L1 + w D-SSIM`` plus
``void_alpha_weight x`` the mean alpha over void pixels (and, when ``cover_alpha_weight`` > 0,
that weight x the mean ``1 - alpha`` over the pixels well inside the silhouette,
:func:`.data.cover_mask`, so that surfaces too dark for the colour loss stay opaque), backward,
accumulate view-space gradients (until ``densify_until``), Adam step. Density control for step
``it`` (densify and prune every ``densify_every`` after ``densify_from``, reset opacities every
``opacity_reset_every``) runs at the start of step ``it + 1``, so evaluations see the optimised
model rather than one just reset. Choice: the Adam step comes before density control (INRIA
densifies first, which drops that step's update of every Gaussian).

Black space: renders use ``background`` (black); the void term makes Gaussians in front of
black space transparent, and Gaussians outside the scene bound are pruned (see
:mod:`.data`, :mod:`.densify`). ``random_background`` is INRIA's alternative for images with an
alpha channel.

Outputs: the INRIA ``.ply`` at the end, a checkpoint every ``checkpoint_every`` steps (and at the
end or on cancel), a JSON log (evaluations with wall time, densification events, final metrics).
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..errors import SatSplatError
from ..gaussians import GaussianModel, write_ply
from ..io.atomic import write_json
from ..io.progress import Cancelled, ProgressCallback
from ..render import render
from ..torch_env import torch_device
from .checkpoint import load_checkpoint, save_checkpoint
from .config import TrainConfig
from .data import SceneData, View, cover_mask, load_scene_data
from .densify import DensifyStats, densify_and_prune, reset_opacity
from .quality import ImageQuality, LpipsStatus, evaluate, lpips_status
from .init import initial_gaussians
from .losses import l1_loss, photometric_loss
from .optim import Trainable, active_sh_degree


def default_paths(out_ply: str | os.PathLike) -> tuple[Path, Path]:
    """(checkpoint, log) beside the output: ``X.ply`` -> ``X.ckpt.pt``, ``X.train.json``."""
    out = Path(out_ply)
    return out.with_name(out.stem + ".ckpt.pt"), out.with_name(out.stem + ".train.json")


@dataclass
class GaussianTrainResult:
    model: GaussianModel
    steps: int
    train_s: float  # wall time in training steps (evaluations excluded)
    cpu_s: float  # CPU time of the process in training steps, all threads (steadier on a shared machine)
    wall_s: float  # total wall time, evaluations included, over all sessions of a resumed run
    final: ImageQuality | None
    log: dict
    ply_path: Path | None
    log_path: Path | None
    checkpoint_path: Path | None


class Trainer:
    """The state of one training run; :func:`train` drives it (module docstring)."""

    def __init__(self, data: SceneData, cfg: TrainConfig, device: torch.device):
        self.data, self.cfg, self.device = data, cfg, device
        self.rng = np.random.default_rng(cfg.seed)
        self.gen = torch.Generator().manual_seed(cfg.seed)
        model, how = initial_gaussians(*data.points, cfg.sh_degree, data.centre, data.radius, self.rng,
                                       cfg.max_init_points, cfg.random_init_points, cfg.init_opacity,
                                       device=device)
        self.tr = Trainable(model, cfg, data.extent)
        self.stats = DensifyStats.zeros(len(self.tr), device)
        self.step = 0
        self.order: list[int] = []
        self.train_s = 0.0
        self.cpu_s = 0.0
        self.wall_s = 0.0
        self.ema_loss = None
        self.ema_psnr = None
        self._covers: dict = {}
        self.log = {"evaluations": [], "densify": [], "init": how, "extent": data.extent,
                    "bound": {"centre": np.asarray(data.centre).tolist(), "radius": data.radius}}

    # ------------------------------------------------------------------ one step
    def _next_view(self) -> int:
        if not self.order:
            self.order = self.rng.permutation(len(self.data.train)).tolist()
        return self.order.pop(0)

    def _scale(self, it: int) -> float:
        return self.cfg.coarse_scale if it <= self.cfg.coarse_iterations else 1.0

    def _target(self, view: View, bg: torch.Tensor | None) -> torch.Tensor:
        if bg is None:
            return view.image
        cover = view.alpha if view.alpha is not None else (~view.void).to(view.image.dtype)
        return view.image + (1.0 - cover).unsqueeze(-1) * bg

    def _cover(self, view: View) -> torch.Tensor:
        key = (view.index, view.image.shape[0])
        if key not in self._covers:
            self._covers[key] = cover_mask(view.image, view.alpha, self.cfg.void_threshold)
        return self._covers[key]

    def density_control(self, done: int) -> None:
        """INRIA's density control after step ``done`` (run at the start of the next step, so an
        evaluation after step ``done`` sees the model its optimisation made)."""
        cfg = self.cfg
        if done < 1 or done > cfg.densify_until:
            return
        with torch.no_grad():
            if done > cfg.densify_from and done % cfg.densify_every == 0:
                reset_done = cfg.opacity_reset_every and done > cfg.opacity_reset_every
                bound = (self.data.centre, cfg.bound_scale * self.data.radius) if cfg.bound_scale > 0 else None
                self.stats, report = densify_and_prune(
                    self.tr, self.stats, cfg.densify_grad_threshold, cfg.percent_dense, cfg.min_opacity,
                    self.data.extent, self.gen, max_screen_size=cfg.max_screen_size if reset_done else 0.0,
                    max_world_size=cfg.max_world_size, max_gaussians=cfg.max_gaussians, bound=bound)
                self.log["densify"].append({"step": done, **report.to_json()})
            if cfg.opacity_reset_every and done % cfg.opacity_reset_every == 0:
                reset_opacity(self.tr)

    def view_model(self, view: View) -> GaussianModel:
        """The Gaussians rendered for ``view`` in a training step: the trainable model (a subclass
        may move them per view, e.g. by a pose correction, :mod:`..poses.sfm_photometric`)."""
        return self.tr.model()

    def train_step(self) -> dict:
        cfg = self.cfg
        it = self.step + 1
        self.density_control(it - 1)
        self.tr.update_learning_rate(it)
        degree = active_sh_degree(it, cfg.sh_degree, cfg.sh_increase_every)
        scale = self._scale(it)
        view = self.data.train_views(scale)[self._next_view()]
        if cfg.random_background:
            bg = torch.rand(3, generator=self.gen).to(self.device)
        else:
            bg = None
        background = bg if bg is not None else torch.tensor(cfg.background, device=self.device)
        out = render(self.view_model(view), view.camera, background=background, sh_degree=degree,
                     block_size=cfg.block_size, backend=cfg.backend)
        target = self._target(view, bg)
        loss = photometric_loss(out.rgb, target, cfg.lambda_dssim)
        if cfg.void_alpha_weight > 0 and bool(view.void.any()):
            loss = loss + cfg.void_alpha_weight * out.alpha[view.void].mean()
        if cfg.cover_alpha_weight > 0:
            cover = self._cover(view)
            if bool(cover.any()):
                loss = loss + cfg.cover_alpha_weight * (1.0 - out.alpha[cover]).mean()
        if not torch.isfinite(loss):
            raise SatSplatError(f"the loss became {float(loss)} at step {it} (lower the learning rates?)")
        loss.backward()
        with torch.no_grad():
            l1 = float(l1_loss(out.rgb, target))
            mse = float(((out.rgb - target) ** 2).mean())
            if it <= cfg.densify_until:
                self.stats.add(out.viewspace_points.grad, out.visible, out.radii, 1.0 / scale)
        self.tr.step()
        self.step = it
        loss_v = float(loss.detach())
        psnr_v = 10 * math.log10(1 / mse) if mse > 0 else 99.0
        self.ema_loss = loss_v if self.ema_loss is None else 0.4 * loss_v + 0.6 * self.ema_loss
        self.ema_psnr = psnr_v if self.ema_psnr is None else 0.4 * psnr_v + 0.6 * self.ema_psnr
        return {"loss": loss_v, "l1": l1, "psnr": psnr_v, "n": len(self.tr), "scale": scale, "sh": degree}

    def prune_transparent(self) -> int:
        """Final clean-up: drop Gaussians below ``min_opacity`` (they are invisible in any render)."""
        with torch.no_grad():
            keep = torch.sigmoid(self.tr.params["opacity"].detach()) >= self.cfg.min_opacity
        dropped = int((~keep).sum())
        if dropped and int(keep.sum()) > 0:
            self.tr.keep(keep)
            self.stats = self.stats.subset(keep)
        return dropped

    # ------------------------------------------------------------------ evaluation
    def eval_views(self) -> tuple[list[View], str]:
        if self.data.test:
            return self.data.test, "test"
        return self.data.train, "train"

    def evaluate(self, lpips: LpipsStatus | None = None, save_dir=None) -> ImageQuality:
        views, _ = self.eval_views()
        return evaluate(self.tr.detached(), views, self.cfg.background, lpips=lpips, save_dir=save_dir,
                        block_size=self.cfg.block_size, backend=self.cfg.backend)

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> dict:
        return {"config": self.cfg.to_json(), "step": self.step, "order": list(self.order),
                "rng": self.rng.bit_generator.state, "gen": self.gen.get_state(),
                "trainable": self.tr.state_dict(), "stats": self.stats.state_dict(),
                "train_s": self.train_s, "cpu_s": self.cpu_s, "wall_s": self.wall_s,
                "ema": [self.ema_loss, self.ema_psnr],
                "log": self.log, "n_views": len(self.data.train) + len(self.data.test)}

    def load_state_dict(self, state: dict) -> None:
        if state["n_views"] != len(self.data.train) + len(self.data.test):
            raise SatSplatError(f"the checkpoint was made with {state['n_views']} images, the scene has "
                                f"{len(self.data.train) + len(self.data.test)}")
        self.step = int(state["step"])
        self.order = list(state["order"])
        self.rng.bit_generator.state = state["rng"]
        self.gen.set_state(state["gen"])
        self.tr.load_state_dict(state["trainable"])
        self.stats = DensifyStats.from_state_dict(state["stats"], self.device)
        self.train_s, self.wall_s = float(state["train_s"]), float(state["wall_s"])
        self.cpu_s = float(state["cpu_s"])
        self.ema_loss, self.ema_psnr = state["ema"]
        self.log = state["log"]


def resume_config(checkpoint_path: str | os.PathLike, **changes) -> TrainConfig:
    """The configuration saved in a checkpoint, with ``changes`` (e.g. ``iterations=...``)."""
    return TrainConfig.from_json(load_checkpoint(checkpoint_path)["config"], **changes)


class _Bar:
    """tqdm with loss / PSNR / count in the postfix, or the caller's callback (Blender)."""

    def __init__(self, total: int, start: int, callback: ProgressCallback | None, disable: bool | None):
        self.callback = callback
        self.bar = None
        self.total = total
        if callback is None:
            from tqdm import tqdm

            if disable is None:
                disable = not sys.stderr.isatty()
            self.bar = tqdm(total=total, initial=start, desc="train", dynamic_ncols=True, disable=disable)

    def update(self, it: int, postfix: dict | None) -> bool:
        if self.callback is not None:
            return self.callback(it, self.total) is not False
        self.bar.update(1)
        if postfix is not None:
            self.bar.set_postfix(postfix, refresh=False)
        return True

    def close(self):
        if self.bar is not None:
            self.bar.close()


def train(scene, out_ply: str | os.PathLike | None, cfg: TrainConfig | None = None, *, image_dir=None,
          resume: bool = False, checkpoint_path: str | os.PathLike | None = None,
          log_path: str | os.PathLike | None = None, progress: ProgressCallback | None = None,
          progress_disable: bool | None = None, data: SceneData | None = None,
          on_eval=None, eval_dir: str | os.PathLike | None = None) -> GaussianTrainResult:
    """Train a 3DGS model of ``scene`` (a scene folder, COLMAP model or transforms.json) and write
    it to ``out_ply`` (None: write nothing but the checkpoint and log, if paths are given).

    ``resume``: continue from the checkpoint, with its configuration when ``cfg`` is None (else
    ``cfg``, e.g. :func:`resume_config` with a few changes such as more iterations).
    ``progress(done, total)`` returning False stops after a checkpoint (``Cancelled``).
    ``on_eval(step, train_s, ImageQuality)`` is called at each evaluation.
    ``eval_dir``: write the final held-out renders there.
    """
    ckpt_default, log_default = default_paths(out_ply) if out_ply is not None else (None, None)
    ckpt = Path(checkpoint_path) if checkpoint_path is not None else ckpt_default
    logp = Path(log_path) if log_path is not None else log_default
    state = None
    if resume:
        if ckpt is None:
            raise SatSplatError("resume needs a checkpoint path (or an output path beside which it lies)")
        state = load_checkpoint(ckpt)
        if cfg is None:
            cfg = TrainConfig.from_json(state["config"])
    cfg = cfg if cfg is not None else TrainConfig()
    device = torch_device(cfg.device)
    threads_before = torch.get_num_threads()
    if cfg.threads and device.type == "cpu":
        torch.set_num_threads(cfg.threads)
    try:
        if data is None:
            data = load_scene_data(scene, image_dir, cfg.test_every, cfg.void_threshold, cfg.void_erode, device,
                              cfg.resolution_scale)
        lp = lpips_status(cfg.lpips_weights or None, device)
        trainer = Trainer(data, cfg, device)
        if state is not None:
            trainer.load_state_dict(state)
        trainer.log.update({"config": cfg.to_json(), "scene": str(data.poses.source), "device": str(device),
                            "train_views": len(data.train), "test_views": len(data.test),
                            "eval_split": trainer.eval_views()[1], "lpips": lp.reason})
        return _run(trainer, cfg, lp, out_ply, ckpt, logp, progress, progress_disable, on_eval, eval_dir)
    finally:
        torch.set_num_threads(threads_before)


def _run(trainer: Trainer, cfg: TrainConfig, lp: LpipsStatus, out_ply, ckpt: Path | None, logp: Path | None,
         progress, progress_disable, on_eval, eval_dir) -> GaussianTrainResult:
    session_start = time.perf_counter()
    wall_base = trainer.wall_s

    def wall() -> float:
        return wall_base + time.perf_counter() - session_start

    def record_eval(final: bool = False) -> ImageQuality:
        res = trainer.evaluate(lp, save_dir=eval_dir if final else None)
        entry = {"step": trainer.step, "train_s": trainer.train_s, "cpu_s": trainer.cpu_s, "wall_s": wall(),
                 "n_gaussians": len(trainer.tr),
                 **{k: v for k, v in res.to_json().items() if k != "per_view"}}
        trainer.log["evaluations"].append(entry)
        if on_eval is not None:
            on_eval(trainer.step, trainer.train_s, res)
        return res

    def checkpoint():
        if ckpt is not None:
            trainer.wall_s = wall()
            save_checkpoint(ckpt, trainer.state_dict())

    def write_log(final: ImageQuality | None = None):
        if logp is not None:
            trainer.log.update(steps=trainer.step, train_s=trainer.train_s, cpu_s=trainer.cpu_s, wall_s=wall())
            if final is not None:
                trainer.log["final"] = final.to_json()
            write_json(logp, trainer.log)

    bar = _Bar(cfg.iterations, trainer.step, progress, progress_disable)
    try:
        if trainer.step == 0 and cfg.eval_every:
            record_eval()
            write_log()
        while trainer.step < cfg.iterations:
            t0, c0 = time.perf_counter(), time.process_time()
            info = trainer.train_step()
            trainer.train_s += time.perf_counter() - t0
            trainer.cpu_s += time.process_time() - c0
            it = trainer.step
            postfix = None
            if it % 10 == 0 or it == cfg.iterations:
                postfix = {"loss": f"{trainer.ema_loss:.4f}", "psnr": f"{trainer.ema_psnr:.2f}", "n": info["n"]}
            if cfg.eval_every and it % cfg.eval_every == 0 and it < cfg.iterations:
                record_eval()
                write_log()
            if cfg.checkpoint_every and it % cfg.checkpoint_every == 0 and it < cfg.iterations:
                checkpoint()
            if not bar.update(it, postfix):
                checkpoint()
                write_log()
                raise Cancelled(f"training stopped at step {it} of {cfg.iterations}; run again with resume to continue")
    finally:
        bar.close()
    if cfg.prune_at_end:
        dropped = trainer.prune_transparent()
        trainer.log["final_prune"] = dropped
    final = record_eval(final=True)
    checkpoint()
    write_log(final)
    model = trainer.tr.detached()
    ply = None
    if out_ply is not None:
        ply = write_ply(out_ply, model.to(device="cpu"))
    return GaussianTrainResult(model, trainer.step, trainer.train_s, trainer.cpu_s, wall(), final, trainer.log, ply, logp,
                       ckpt)
