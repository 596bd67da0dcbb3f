"""Training callbacks: a held-out view rendered as a panel every few steps, checkpoints that
include the last step, and each step's time and the run's peak memory on the dashboards."""

from __future__ import annotations

import resource
import time
from pathlib import Path

import numpy as np
import torch
from lightning import Callback, LightningModule, Trainer
from lightning.pytorch.callbacks import ModelCheckpoint
from PIL import Image

from data_modules.scene import Scene
from pvlff.model.losses import psnr
from pvlff.model.view_alignment import AlignmentSettings, align_cameras
from pvlff.viz.features import pca_basis, pca_rgb
from pvlff.viz.figure import Picture, figure_pixels, picture_grid


def panel_image(scene: Scene, frame: int, out: dict[str, torch.Tensor], step: int) -> np.ndarray:
    """[H', W', 3] uint8 picture: GT and rendered RGB, depth, PCA of F_S and of F_I."""
    row = [Picture(scene.rgb[frame], "ground truth"), Picture(out["rgb"].clamp(0, 1).numpy(), "rendered")]
    row.append(Picture(out["depth"].numpy(), "depth [m]"))
    for key, title in (("semantic", "PCA of F_S"), ("instance", "PCA of F_I")):
        if key in out:
            feats = out[key].numpy()
            row.append(Picture(pca_rgb(feats, pca_basis(feats, 20000, 0)), title))
    title = f"{scene.name}: held-out view {scene.frame_ids[frame]}, step {step}"
    return figure_pixels(picture_grid([row], title, cell=(2.8, 2.6)))


class HeldOutPanel(Callback):
    """Every `every_n_steps` steps (and at the end, unless that step was just rendered): render
    one held-out view of the training scene, log its PSNR as val/psnr, write the panel to
    `dirpath` and to loggers that take images (on the first DDP rank only)."""

    def __init__(self, view: int, every_n_steps: int, dirpath: str, chunk: int):
        self.view, self.every_n_steps, self.dirpath, self.chunk = view, every_n_steps, Path(dirpath), chunk
        self.scene: Scene | None = None

    def on_train_start(self, trainer, module) -> None:
        self.scene = trainer.datamodule.sampler.scene  # the scene the rays come from
        self.frame = int(self.scene.split["test"][self.view])

    def _render(self, trainer: Trainer, module: LightningModule) -> None:
        was_training = module.training
        module.eval()
        out = module.render_image(self.frame, self.scene.image_size, self.chunk)
        module.train(was_training)
        score = float(psnr(out["rgb"], torch.from_numpy(self.scene.rgb[self.frame] / 255.0).float()))
        step = trainer.global_step
        picture = panel_image(self.scene, self.frame, out, step)
        self.dirpath.mkdir(parents=True, exist_ok=True)
        Image.fromarray(picture).save(self.dirpath / f"step-{step:06d}.png")
        for logger in trainer.loggers:
            logger.log_metrics({"val/psnr": score}, step=step)
            experiment = getattr(logger, "experiment", None)
            if hasattr(experiment, "add_image"):  # TensorBoard
                experiment.add_image("val/panel", picture, step, dataformats="HWC")
            elif hasattr(logger, "log_image"):  # wandb
                logger.log_image("val/panel", [picture], step=step)

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        if trainer.is_global_zero and trainer.global_step % self.every_n_steps == 0:
            self._render(trainer, module)

    def on_train_end(self, trainer, module) -> None:
        if trainer.is_global_zero and trainer.global_step % self.every_n_steps:
            self._render(trainer, module)


class StepCheckpoint(ModelCheckpoint):
    """ModelCheckpoint that also saves the step training ends on, and last.ckpt at least every
    `every_minutes` of training (null: steps only). Lightning's own moves last.ckpt only with the
    every-n-steps checkpoints, so a run of 2800 steps saved every 500 left last.ckpt (what
    pvlff-eval and resuming read) at step 2500, and a kill lost up to 500 steps at any speed."""

    def __init__(self, every_minutes: float | None, **kwargs):
        super().__init__(**kwargs)
        self.step_interval = kwargs.get("every_n_train_steps")
        if every_minutes is not None and every_minutes <= 0:
            raise ValueError(f"callbacks.checkpoint.every_minutes must be positive or null, got {every_minutes}")
        self.every_seconds = None if every_minutes is None else 60.0 * every_minutes
        self.saved_at = time.monotonic()

    def _last_path(self) -> Path:
        return Path(self.dirpath) / f"{self.CHECKPOINT_NAME_LAST}{self.FILE_EXTENSION}"

    def on_train_start(self, trainer: Trainer, module: LightningModule) -> None:
        super().on_train_start(trainer, module)
        self.saved_at = time.monotonic()

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        super().on_train_batch_end(trainer, module, outputs, batch, batch_idx)
        if self.step_interval and trainer.global_step % self.step_interval == 0:  # the step's own checkpoint
            self.saved_at = time.monotonic()
        elif self.every_seconds is not None:
            due = time.monotonic() - self.saved_at >= self.every_seconds
            # every DDP rank saves together (saving synchronises them), when any rank's clock says so
            if trainer.strategy.reduce_boolean_decision(due, all=False):
                trainer.save_checkpoint(self._last_path(), self.save_weights_only)
                self.saved_at = time.monotonic()

    def on_train_end(self, trainer: Trainer, module: LightningModule) -> None:
        # public API only: the step's file named by format_checkpoint_name, written by the trainer
        # (on every DDP rank: saving synchronises them); best_k_models holds every file saved so far
        metrics = {"epoch": torch.tensor(trainer.current_epoch), "step": torch.tensor(trainer.global_step)}
        step_file = self.format_checkpoint_name(metrics)
        if step_file not in self.best_k_models:
            trainer.save_checkpoint(step_file, self.save_weights_only)
            if self.save_last:
                trainer.save_checkpoint(self._last_path(), self.save_weights_only)
        super().on_train_end(trainer, module)


class Throughput(Callback):
    """Logs train/step_ms, the median time of the steps since the last log (a whole iteration:
    batch, forward, backward, optimizer, the other callbacks; the median leaves out the steps that
    render a panel or save a checkpoint), and train/peak_memory_mb: the device's peak allocation on
    CUDA, the process's peak RSS on CPU."""

    def __init__(self) -> None:
        self.last: float | None = None
        self.periods: list[float] = []

    @staticmethod
    def _now(module: LightningModule) -> float:
        if module.device.type == "cuda":  # kernels run asynchronously: a step ends when its kernels do
            torch.cuda.synchronize(module.device)
        return time.perf_counter()

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        now = self._now(module)
        if self.last is not None:
            self.periods.append(now - self.last)
        self.last = now
        if self.periods:  # the interval's median so far: what the loggers write at its end
            if module.device.type == "cuda":
                peak_mb = torch.cuda.max_memory_allocated(module.device) / 2**20
            else:
                peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux
            module.log("train/step_ms", float(np.median(self.periods)) * 1000)
            module.log("train/peak_memory_mb", peak_mb)
        if trainer.global_step % trainer.log_every_n_steps == 0:
            self.periods = []


class CameraAlignment(Callback):
    """Every `every_n_steps` steps of a run that refines its cameras (model.camera_opt), each
    training camera aligned to its own image with the field frozen (pvlff.model.view_alignment),
    from its current correction: between the joint steps, as a tracker alternates tracking and
    mapping. A joint step moves a frame's pose by one noisy gradient of its few rays whenever the
    frame is drawn; an alignment takes many rays of one frame at once. None: never."""

    def __init__(self, every_n_steps: int | None, steps: int, rays: int, lr: float, final_lr_share: float):
        self.every_n_steps = every_n_steps
        self.settings = AlignmentSettings(True, steps, rays, lr, final_lr_share)

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        if self.every_n_steps is None or module.camera.mode == "off" or trainer.global_step % self.every_n_steps:
            return
        sampler = trainer.datamodule.sampler
        align_cameras(module, sampler.scene, sampler.frames, self.settings, trainer.global_step, False)
