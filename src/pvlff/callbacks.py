"""Training callbacks: a held-out view rendered as a panel every few steps, and checkpoints
that include the last step."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from lightning import Callback, LightningModule, Trainer  # noqa: E402
from lightning.pytorch.callbacks import ModelCheckpoint  # noqa: E402

from data_modules.scene import Scene  # noqa: E402
from pvlff.pictures import pca_basis, pca_rgb  # noqa: E402


def panel_image(scene: Scene, frame: int, out: dict[str, torch.Tensor], step: int) -> np.ndarray:
    """[H', W', 3] uint8 picture: GT and rendered RGB, depth, PCA of F_S and of F_I."""
    panels = [(scene.rgb[frame], "ground truth"), (out["rgb"].clamp(0, 1).numpy(), "rendered")]
    panels.append((out["depth"].numpy(), "depth [m]"))
    for key, title in (("semantic", "PCA of F_S"), ("instance", "PCA of F_I")):
        if key in out:
            feats = out[key].numpy()
            panels.append((pca_rgb(feats, pca_basis(feats, 20000, 0)), title))
    fig, axes = plt.subplots(1, len(panels), figsize=(2.8 * len(panels), 2.6))
    for ax, (img, title) in zip(axes, panels, strict=True):
        ax.imshow(img, cmap="turbo" if img.ndim == 2 else None)
        ax.set_title(title, fontsize=9)
        ax.axis("off")
    fig.suptitle(f"{scene.name}: held-out view {scene.frame_ids[frame]}, step {step}", fontsize=10)
    fig.tight_layout()
    fig.canvas.draw()
    picture = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return picture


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
        gt = torch.from_numpy(self.scene.rgb[self.frame] / 255.0).float()
        psnr = float(-10 * torch.log10(((out["rgb"] - gt) ** 2).mean()))
        step = trainer.global_step
        picture = panel_image(self.scene, self.frame, out, step)
        self.dirpath.mkdir(parents=True, exist_ok=True)
        plt.imsave(self.dirpath / f"step-{step:06d}.png", picture)
        for logger in trainer.loggers:
            logger.log_metrics({"val/psnr": psnr}, step=step)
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
    """ModelCheckpoint that also saves the step training ends on. Lightning's own moves last.ckpt
    only with the every-n-steps checkpoints, so a run of 2800 steps saved every 500 left
    last.ckpt (what pvlff-eval and resuming read) at step 2500."""

    def on_train_end(self, trainer: Trainer, module: LightningModule) -> None:
        if self._last_global_step_saved != trainer.global_step:
            candidates = self._monitor_candidates(trainer)
            self._save_topk_checkpoint(trainer, candidates)
            self._save_last_checkpoint(trainer, candidates)
        super().on_train_end(trainer, module)
